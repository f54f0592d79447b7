/* Controller mlp-hold: the compiled-in exported policy reaches, hold-avoid holds. The hand-over rule is
 * runtime/baselines/ffm_handover.h (once the measured EE is within 0.1 m and 10 deg of the target, hold-avoid flies
 * to the end of the stream), hold-avoid keeps clear of the obstacle at --obstacle-radius (default 0.2 m, the
 * distribution's largest: the bus carries the centre only). The policy flies through the core's ffm_act, whole,
 * as controller mlp does; every act of either goes through its own input guards. A torque policy only: a joint-rate
 * one is mlp-rate's. The shared half: controller_policy_hold.c. */
#include "controller_policy_hold.h"

#include <stdio.h>

static uint32_t mh_init(flight_controller_storage *st, uint32_t *identity)
{
    return flight_policy_hold_init(st, FFM_ACTION_TORQUE, ffm_handover_init, identity);
}

static uint32_t mh_act(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in)
{
    flight_policy_hold_state *s = flight_policy_hold(st);
    ffm_baseline_input bin;
    float u[FFM_ACT_DIM];
    uint32_t faults;
    int k;
    if (flight_policy_hold_held(st, torque, in, &bin, &faults)) return faults;
    faults = ffm_act(u, &s->rt, in->state);
    for (k = 0; k < FFM_ACT_DIM; k++) torque[k] = (double)u[k];
    return faults;
}

static void mh_report(flight_controller_storage *st, const ffm_robot_state_t *m, int quiet)
{
    (void)m;
    flight_policy_hold_report(st, "mlp-hold", quiet);
}

static void mh_describe(const flight_controller_storage *st, uint32_t identity, char *out, size_t cap)
{
    const flight_policy_hold_state *s = flight_policy_hold_const(st);
    snprintf(out, cap, "mlp-hold, policy crc32 0x%08lx (%d-%d-%d-%d), then hold-avoid r=%g m within %g m and %g deg; "
             "hold-avoid crc32 0x%08lx", (unsigned long)s->policy_crc, s->rt.policy->mlp.n_in,
             s->rt.policy->mlp.n_h1, s->rt.policy->mlp.n_h2, s->rt.policy->mlp.n_out, s->hold.ha.obstacle_radius,
             s->ho.d_m, s->ho.theta_rad * 180.0 / FFM_PI, (unsigned long)ffm_baseline_identity(&s->hold));
    (void)identity;
}

const flight_controller flight_controller_mlp_hold = {
    "mlp-hold",
    "                              mlp-hold       the compiled-in policy reaches; within 0.1 m and 10 deg of\n"
    "                                             the target hold-avoid takes over and holds (--obstacle-radius)\n",
    mh_init, flight_policy_hold_reset, mh_act, mh_report, mh_describe, flight_policy_hold_set_obstacle_radius, NULL,
};
