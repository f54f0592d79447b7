/* Controller mlp-rate: the compiled-in policy commands joint rates, C flies them (issue 15; training/rate_loop.py).
 *
 * The policy (a FFM_ACTION_JOINT_RATE header: its outputs times action_scale are a joint-rate reference, rad/s) chooses
 * how the arm moves; hold-avoid's execution (ffm_hold_avoid_execute) keeps that reference clear of the obstacle (at
 * --obstacle-radius, default 0.2 m) and of the arm itself, and turns it into torques within the bounds through the
 * free-floating joint inertia; once the measured EE is within the paper's capture region of the target (0.2 m and
 * 30 deg, ffm_handover.h: FFM_HANDOVER_RATE_*), hold-avoid itself approaches and holds to the end of the stream. What the network outputs never reaches the motors
 * unfiltered: a policy that asks for anything (every rate at its scale) is still slowed near the obstacle and near
 * self-contact, and saturates within the bounds. Training flies exactly these C functions through ctypes.
 * A torque policy is refused at start-up (its numbers are Nm, not rad/s), as mlp and mlp-hold refuse a rate one. */
#include "controller_baseline.h"

#include <stdio.h>
#include <string.h>

#include "ffm_handover.h"
#include "ffm_policy.h"

typedef struct {
    ffm_runtime rt;             /* the exported policy */
    ffm_baseline hold;          /* hold-avoid: its execution flies the rates, and it holds after the hand-over */
    ffm_handover ho;
    uint32_t policy_crc;
    int64_t reported;           /* ho.handovers already reported on stderr */
    int64_t seq;                /* the seq of the last act (for the report) */
} flight_mlp_rate_state;

FLIGHT_STATIC_ASSERT(sizeof(flight_mlp_rate_state) <= sizeof(flight_controller_storage), mlp_rate_state_fits);
FLIGHT_STATIC_ASSERT(FFM_ACT_DIM == FLIGHT_TORQUE_DIM, mlp_rate_dim);

static flight_mlp_rate_state *mr_state(flight_controller_storage *st) { return (flight_mlp_rate_state *)(void *)st->bytes; }

static uint32_t mr_init(flight_controller_storage *st, uint32_t *identity)
{
    flight_mlp_rate_state *s = mr_state(st);
    uint32_t faults;
    int k;
    memset(s, 0, sizeof *s);
    faults = ffm_runtime_init(&s->rt, ffm_policy_compiled());
    faults |= ffm_baseline_init(&s->hold, FFM_CONTROLLER_HOLD_AVOID, ffm_robot_model_urdf());
    faults |= ffm_handover_init_rate(&s->ho);
    if (faults == 0 && s->rt.policy->action != FFM_ACTION_JOINT_RATE) faults |= FFM_FAULT_POLICY_SHAPE;
    for (k = 0; k < FFM_ACT_DIM && faults == 0; k++)   /* a scale the execution would refuse on every tick */
        if (!((double)s->rt.policy->mlp.action_scale[k] <= FFM_RATE_REF_MAX)) faults |= FFM_FAULT_POLICY_SHAPE;
    s->policy_crc = faults == 0 ? s->rt.policy->crc32 : 0;
    *identity = s->policy_crc;   /* as mlp: what the launcher, eval-set and ffm-act hold to the exported header */
    return faults;
}

static void mr_reset(flight_controller_storage *st)
{
    flight_mlp_rate_state *s = mr_state(st);
    ffm_baseline_new_episode(&s->hold);
    ffm_handover_reset(&s->ho);   /* a new stream: the policy reaches again */
}

static uint32_t mr_act(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in)
{
    flight_mlp_rate_state *s = mr_state(st);
    ffm_baseline_input bin, checked;
    double qd_ref[FFM_ACT_DIM];
    float u[FFM_ACT_DIM];
    uint32_t faults;
    int k;
    flight_baseline_input_from_state(&bin, in->msg);
    s->seq = in->msg->seq;
    faults = ffm_baseline_check_input(&checked, &bin);   /* the hand-over reads only checked numbers */
    if (faults == 0 && ffm_handover_update(&s->ho, &checked) == FFM_HANDOVER_HOLD)
        return ffm_baseline_act(torque, &s->hold, &bin);
    for (k = 0; k < FLIGHT_TORQUE_DIM; k++) torque[k] = 0.0;
    if (faults != 0) return faults;
    faults = ffm_act(u, &s->rt, in->state);              /* the core's guards, whole */
    if (faults != 0) return faults;
    for (k = 0; k < FFM_ACT_DIM; k++) qd_ref[k] = (double)u[k];
    return ffm_hold_avoid_execute(torque, &s->hold, &bin, qd_ref);
}

static void mr_report(flight_controller_storage *st, const ffm_robot_state_t *m, int quiet)
{
    flight_mlp_rate_state *s = mr_state(st);
    (void)m;
    if (s->ho.handovers == s->reported) return;
    s->reported = s->ho.handovers;
    if (quiet) return;
    fprintf(stderr, "ffm-flight: mlp-rate: hold-avoid holds from seq %lld (d %.3f m, theta %.2f deg)\n",
            (long long)s->seq, s->ho.d, s->ho.theta * 180.0 / FFM_PI);
}

static void mr_describe(const flight_controller_storage *st, uint32_t identity, char *out, size_t cap)
{
    const flight_mlp_rate_state *s = (const flight_mlp_rate_state *)(const void *)st->bytes;
    snprintf(out, cap, "mlp-rate, policy crc32 0x%08lx (%d-%d-%d-%d, joint rates) through hold-avoid's execution "
             "r=%g m, then hold-avoid within %g m and %g deg; hold-avoid crc32 0x%08lx", (unsigned long)s->policy_crc,
             s->rt.policy->mlp.n_in, s->rt.policy->mlp.n_h1, s->rt.policy->mlp.n_h2, s->rt.policy->mlp.n_out,
             s->hold.ha.obstacle_radius, s->ho.d_m, s->ho.theta_rad * 180.0 / FFM_PI,
             (unsigned long)ffm_baseline_identity(&s->hold));
    (void)identity;
}

static uint32_t mr_set_obstacle_radius(flight_controller_storage *st, double radius_m, uint32_t *identity)
{
    flight_mlp_rate_state *s = mr_state(st);
    (void)identity;   /* the policy's CRC: the radius does not change it (the description names the radius) */
    return ffm_hold_avoid_set_obstacle_radius(&s->hold, radius_m);
}

const flight_controller flight_controller_mlp_rate = {
    "mlp-rate",
    "                              mlp-rate       the compiled-in joint-rate policy; C keeps its rates clear of\n"
    "                                             the obstacle and the arm and makes the torques; within 0.2 m\n"
    "                                             and 30 deg hold-avoid holds (--obstacle-radius)\n",
    mr_init, mr_reset, mr_act, mr_report, mr_describe, mr_set_obstacle_radius, NULL,
};
