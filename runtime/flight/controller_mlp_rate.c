/* Controller mlp-rate: the compiled-in policy commands joint rates, C flies them (issue 15; training/rate_loop.py).
 *
 * The policy (a FFM_ACTION_JOINT_RATE header: its outputs times action_scale are a joint-rate reference, rad/s) chooses
 * how the arm moves; hold-avoid's execution (ffm_hold_avoid_execute) keeps that reference clear of the obstacle (at
 * --obstacle-radius, default 0.2 m) and of the arm itself, and turns it into torques within the bounds through the
 * free-floating joint inertia; once the measured EE is within the paper's capture region of the target (0.2 m and
 * 30 deg, ffm_handover.h: FFM_HANDOVER_RATE_*), hold-avoid itself approaches and holds to the end of the stream. What the network outputs never reaches the motors
 * unfiltered: a policy that asks for anything (every rate at its scale) is still slowed near the obstacle and near
 * self-contact, and saturates within the bounds. Training flies exactly these C functions through ctypes.
 * A residual policy (FFM_ACTION_JOINT_RATE_RESIDUAL; training/rate_loop.py ResidualRateActuator) commands what to add to
 * hold-avoid's own task rates at the measured state (ffm_hold_avoid_rates): the reference is their sum, executed the
 * same way, so a residual of zero flies hold-avoid.
 * A torque policy is refused at start-up (its numbers are Nm, not rad/s), as mlp and mlp-hold refuse a rate one.
 * The half it shares with mlp-hold (the policy, hold-avoid, the hand-over): controller_policy_hold.c. */
#include "controller_policy_hold.h"

#include <stdio.h>

/* The compiled-in policy's kind when it is one of the two this controller flies, else FFM_ACTION_JOINT_RATE (which
 * flight_policy_hold_init then refuses against the policy's own kind). */
static int rate_kind(void)
{
    const int kind = ffm_policy_compiled()->action;
    return kind == FFM_ACTION_JOINT_RATE_RESIDUAL ? kind : FFM_ACTION_JOINT_RATE;
}

static uint32_t mr_init(flight_controller_storage *st, uint32_t *identity)
{
    uint32_t faults = flight_policy_hold_init(st, rate_kind(), ffm_handover_init_rate, identity);
    const flight_policy_hold_state *s = flight_policy_hold(st);
    int k;
    for (k = 0; k < FFM_ACT_DIM && faults == 0; k++)   /* a scale the execution would refuse on every tick */
        if (!((double)s->rt.policy->mlp.action_scale[k] <= FFM_RATE_REF_MAX)) faults |= FFM_FAULT_POLICY_SHAPE;
    if (faults != 0) *identity = 0;
    return faults;
}

static uint32_t mr_act(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in)
{
    flight_policy_hold_state *s = flight_policy_hold(st);
    ffm_baseline_input bin;
    double qd_ref[FFM_ACT_DIM], qd_prior[FFM_ACT_DIM] = {0.0};
    float u[FFM_ACT_DIM];
    uint32_t faults;
    int k;
    if (flight_policy_hold_held(st, torque, in, &bin, &faults)) return faults;
    for (k = 0; k < FLIGHT_TORQUE_DIM; k++) torque[k] = 0.0;
    faults = ffm_act(u, &s->rt, in->state);              /* the core's guards, whole */
    if (faults != 0) return faults;
    if (s->rt.policy->action == FFM_ACTION_JOINT_RATE_RESIDUAL) {
        faults = ffm_hold_avoid_rates(qd_prior, &s->hold, &bin);   /* the prior the residual adds to */
        if (faults != 0) return faults;
    }
    for (k = 0; k < FFM_ACT_DIM; k++) qd_ref[k] = qd_prior[k] + (double)u[k];
    return ffm_hold_avoid_execute(torque, &s->hold, &bin, qd_ref);
}

static void mr_report(flight_controller_storage *st, const ffm_robot_state_t *m, int quiet)
{
    (void)m;
    flight_policy_hold_report(st, "mlp-rate", quiet);
}

static void mr_describe(const flight_controller_storage *st, uint32_t identity, char *out, size_t cap)
{
    const flight_policy_hold_state *s = flight_policy_hold_const(st);
    snprintf(out, cap, "mlp-rate, policy crc32 0x%08lx (%d-%d-%d-%d, %s) through hold-avoid's execution "
             "r=%g m, then hold-avoid within %g m and %g deg; hold-avoid crc32 0x%08lx", (unsigned long)s->policy_crc,
             s->rt.policy->mlp.n_in, s->rt.policy->mlp.n_h1, s->rt.policy->mlp.n_h2, s->rt.policy->mlp.n_out,
             s->rt.policy->action == FFM_ACTION_JOINT_RATE_RESIDUAL ? "joint rates added to hold-avoid's" : "joint rates",
             s->hold.ha.obstacle_radius, s->ho.d_m, s->ho.theta_rad * 180.0 / FFM_PI,
             (unsigned long)ffm_baseline_identity(&s->hold));
    (void)identity;
}

const flight_controller flight_controller_mlp_rate = {
    "mlp-rate",
    "                              mlp-rate       the compiled-in joint-rate policy (or residual on hold-avoid's\n"
    "                                             rates); C keeps its rates clear of\n"
    "                                             the obstacle and the arm and makes the torques; within 0.2 m\n"
    "                                             and 30 deg hold-avoid holds (--obstacle-radius)\n",
    mr_init, flight_policy_hold_reset, mr_act, mr_report, mr_describe, flight_policy_hold_set_obstacle_radius, NULL,
};
