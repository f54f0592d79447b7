/* What pd-ik, resolved-rate and hold-avoid share: a classical baseline (runtime/baselines/) as a flight controller;
 * plan (controller_plan.c) reads the state the same way. */
#ifndef FLIGHT_CONTROLLER_BASELINE_H
#define FLIGHT_CONTROLLER_BASELINE_H

#include "controller.h"
#include "ffm_baselines.h"

typedef struct {
    ffm_baseline bl;
    int64_t goals_reported;
} flight_baseline_state;

/* The fields a baseline reads of the message, by name (checked against the generated field list at compile time). */
void flight_baseline_input_from_state(ffm_baseline_input *in, const ffm_robot_state_t *m);
uint32_t flight_baseline_init(flight_controller_storage *st, int kind, uint32_t *identity);
void flight_baseline_reset(flight_controller_storage *st);
uint32_t flight_baseline_act(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in);
void flight_baseline_describe(const flight_controller_storage *st, uint32_t identity, char *out, size_t cap);
uint32_t flight_baseline_set_obstacle_radius(flight_controller_storage *st, double radius_m, uint32_t *identity);

#endif
