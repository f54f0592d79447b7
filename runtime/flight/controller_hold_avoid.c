/* Controller hold-avoid: braking-aware resolved rate with obstacle and self-collision dampers (runtime/baselines/). */
#include "controller_baseline.h"

static uint32_t ha_init(flight_controller_storage *st, uint32_t *identity)
{
    return flight_baseline_init(st, FFM_CONTROLLER_HOLD_AVOID, identity);
}

const flight_controller flight_controller_hold_avoid = {
    "hold-avoid",
    "                              hold-avoid     resolved rate through J_g that brakes in time to hold the\n"
    "                                             target and slides around the obstacle and itself\n"
    "                                             (training/baselines.py::HoldAvoid, in C; --obstacle-radius)\n",
    ha_init, flight_baseline_reset, flight_baseline_act, NULL, flight_baseline_describe,
    flight_baseline_set_obstacle_radius, NULL,
};
