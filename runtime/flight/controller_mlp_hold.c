/* Controller mlp-hold: the compiled-in exported policy reaches, hold-avoid holds. The hand-over rule is
 * runtime/baselines/ffm_handover.h (once the measured EE is within 0.1 m and 10 deg of the target, hold-avoid flies
 * to the end of the stream), hold-avoid keeps clear of the obstacle at --obstacle-radius (default 0.2 m, the
 * distribution's largest: the bus carries the centre only). The policy flies through the core's ffm_act, whole,
 * as controller mlp does; every act of either goes through its own input guards. */
#include "controller_baseline.h"

#include <stdio.h>
#include <string.h>

#include "ffm_handover.h"
#include "ffm_policy.h"

typedef struct {
    ffm_runtime rt;             /* the exported policy */
    ffm_baseline hold;          /* hold-avoid */
    ffm_handover ho;
    uint32_t policy_crc;
    int64_t reported;           /* ho.handovers already reported on stderr */
    int64_t seq;                /* the seq of the last act (for the report) */
} flight_mlp_hold_state;

FLIGHT_STATIC_ASSERT(sizeof(flight_mlp_hold_state) <= sizeof(flight_controller_storage), mlp_hold_state_fits);
FLIGHT_STATIC_ASSERT(FFM_ACT_DIM == FLIGHT_TORQUE_DIM, mlp_hold_torque_dim);

static flight_mlp_hold_state *mh_state(flight_controller_storage *st) { return (flight_mlp_hold_state *)(void *)st->bytes; }

static uint32_t mh_init(flight_controller_storage *st, uint32_t *identity)
{
    flight_mlp_hold_state *s = mh_state(st);
    uint32_t faults;
    memset(s, 0, sizeof *s);
    faults = ffm_runtime_init(&s->rt, ffm_policy_compiled());
    faults |= ffm_baseline_init(&s->hold, FFM_CONTROLLER_HOLD_AVOID, ffm_robot_model_urdf());
    faults |= ffm_handover_init(&s->ho);
    if (faults == 0 && s->rt.policy->action != FFM_ACTION_TORQUE) faults |= FFM_FAULT_POLICY_SHAPE;   /* rad/s: mlp-rate */
    s->policy_crc = faults == 0 ? s->rt.policy->crc32 : 0;
    /* health's policy_hash is the compiled-in policy's CRC, as for mlp: what the launcher, eval-set and ffm-act hold
     * to the exported header. Hold-avoid's settings are the build's and --obstacle-radius, which the start event's
     * description names. */
    *identity = s->policy_crc;
    return faults;
}

static void mh_reset(flight_controller_storage *st)
{
    flight_mlp_hold_state *s = mh_state(st);
    ffm_baseline_new_episode(&s->hold);
    ffm_handover_reset(&s->ho);   /* a new stream: the policy reaches again */
}

static uint32_t mh_act(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in)
{
    flight_mlp_hold_state *s = mh_state(st);
    ffm_baseline_input bin, checked;
    uint32_t faults;
    int k;
    flight_baseline_input_from_state(&bin, in->msg);
    s->seq = in->msg->seq;
    faults = ffm_baseline_check_input(&checked, &bin);   /* the hand-over reads only checked numbers */
    if (faults == 0 && ffm_handover_update(&s->ho, &checked) == FFM_HANDOVER_HOLD)
        return ffm_baseline_act(torque, &s->hold, &bin);
    if (faults != 0) {
        for (k = 0; k < FLIGHT_TORQUE_DIM; k++) torque[k] = 0.0;
        return faults;
    }
    {
        float u[FFM_ACT_DIM];
        faults = ffm_act(u, &s->rt, in->state);
        for (k = 0; k < FFM_ACT_DIM; k++) torque[k] = (double)u[k];
    }
    return faults;
}

static void mh_report(flight_controller_storage *st, const ffm_robot_state_t *m, int quiet)
{
    flight_mlp_hold_state *s = mh_state(st);
    (void)m;
    if (s->ho.handovers == s->reported) return;
    s->reported = s->ho.handovers;
    if (quiet) return;
    fprintf(stderr, "ffm-flight: mlp-hold: hold-avoid holds from seq %lld (d %.3f m, theta %.2f deg)\n",
            (long long)s->seq, s->ho.d, s->ho.theta * 180.0 / FFM_PI);
}

static void mh_describe(const flight_controller_storage *st, uint32_t identity, char *out, size_t cap)
{
    const flight_mlp_hold_state *s = (const flight_mlp_hold_state *)(const void *)st->bytes;
    snprintf(out, cap, "mlp-hold, policy crc32 0x%08lx (%d-%d-%d-%d), then hold-avoid r=%g m within %g m and %g deg; "
             "hold-avoid crc32 0x%08lx", (unsigned long)s->policy_crc, s->rt.policy->mlp.n_in,
             s->rt.policy->mlp.n_h1, s->rt.policy->mlp.n_h2, s->rt.policy->mlp.n_out, s->hold.ha.obstacle_radius,
             s->ho.d_m, s->ho.theta_rad * 180.0 / FFM_PI, (unsigned long)ffm_baseline_identity(&s->hold));
    (void)identity;
}

static uint32_t mh_set_obstacle_radius(flight_controller_storage *st, double radius_m, uint32_t *identity)
{
    flight_mlp_hold_state *s = mh_state(st);
    (void)identity;   /* the policy's CRC: the radius does not change it (the description names the radius) */
    return ffm_hold_avoid_set_obstacle_radius(&s->hold, radius_m);
}

const flight_controller flight_controller_mlp_hold = {
    "mlp-hold",
    "                              mlp-hold       the compiled-in policy reaches; within 0.1 m and 10 deg of\n"
    "                                             the target hold-avoid takes over and holds (--obstacle-radius)\n",
    mh_init, mh_reset, mh_act, mh_report, mh_describe, mh_set_obstacle_radius, NULL,
};
