/* Controller pd-ik: saturated joint PD toward a fixed-base IK solution of the target, solved once per
 * stream on its first valid state (runtime/baselines/). */
#include "controller_baseline.h"

#include <stdio.h>

static uint32_t pd_ik_init(flight_controller_storage *st, uint32_t *identity)
{
    return flight_baseline_init(st, FFM_CONTROLLER_PD_IK, identity);
}

/* Once per episode, the goal to stderr: what the IK found, so that a flight's output says it. */
static void pd_ik_report(flight_controller_storage *st, const ffm_robot_state_t *m, int quiet)
{
    flight_baseline_state *s = (flight_baseline_state *)(void *)st->bytes;
    const ffm_baseline *b = &s->bl;
    if (b->goals_solved == s->goals_reported) return;
    s->goals_reported = b->goals_solved;
    if (quiet) return;
    fprintf(stderr, "ffm-flight: pd-ik goal q* = (%.4f, %.4f, %.4f, %.4f, %.4f, %.4f) rad, IK residual %.2g after %d "
                    "iterations (episode %d, seq %lld)\n",
            b->q_goal[0], b->q_goal[1], b->q_goal[2], b->q_goal[3], b->q_goal[4], b->q_goal[5], b->ik_residual,
            b->ik_iterations, (int)m->episode, (long long)m->seq);
}

const flight_controller flight_controller_pd_ik = {
    "pd-ik",
    "                              pd-ik          saturated joint PD toward a fixed-base IK solution of the\n"
    "                                             target, solved once per episode (base motion ignored)\n",
    pd_ik_init, flight_baseline_reset, flight_baseline_act, pd_ik_report, flight_baseline_describe, NULL, NULL,
};
