/* Controller resolved-rate: damped least squares through the generalized Jacobian (runtime/baselines/). */
#include "controller_baseline.h"

static uint32_t rr_init(flight_controller_storage *st, uint32_t *identity)
{
    return flight_baseline_init(st, FFM_CONTROLLER_RESOLVED_RATE, identity);
}

const flight_controller flight_controller_resolved_rate = {
    "resolved-rate",
    "                              resolved-rate  damped least squares through the generalized Jacobian\n"
    "                                             (training/baselines.py::ResolvedRate, in C)\n",
    rr_init, flight_baseline_reset, flight_baseline_act, NULL, flight_baseline_describe, NULL, NULL,
};
