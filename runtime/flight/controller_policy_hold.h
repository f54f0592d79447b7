/* What mlp-hold and mlp-rate share: the compiled-in policy reaches, and from the hand-over on (ffm_handover.h, sticky)
 * hold-avoid flies. Each controller gives the kind of policy it flies (FFM_ACTION_*), its hand-over thresholds, and
 * what it does with the policy's outputs before the hand-over. */
#ifndef FLIGHT_CONTROLLER_POLICY_HOLD_H
#define FLIGHT_CONTROLLER_POLICY_HOLD_H

#include "controller_baseline.h"
#include "ffm_handover.h"
#include "ffm_policy.h"

typedef struct {
    ffm_runtime rt;             /* the exported policy */
    ffm_baseline hold;          /* hold-avoid */
    ffm_handover ho;
    uint32_t policy_crc;
    int64_t reported;           /* ho.handovers already reported on stderr */
    int64_t seq;                /* the seq of the last act (for the report) */
} flight_policy_hold_state;

flight_policy_hold_state *flight_policy_hold(flight_controller_storage *st);
const flight_policy_hold_state *flight_policy_hold_const(const flight_controller_storage *st);
/* The policy (refused with FFM_FAULT_POLICY_SHAPE unless it commands `action`), hold-avoid, and the hand-over by
 * handover_init (ffm_handover_init or ffm_handover_init_rate). *identity: the policy's CRC, as for mlp. */
uint32_t flight_policy_hold_init(flight_controller_storage *st, int action, uint32_t (*handover_init)(ffm_handover *),
                                 uint32_t *identity);
void flight_policy_hold_reset(flight_controller_storage *st);
/* The hand-over's half of an act: writes *bin from the message; when hold-avoid flies this tick (HOLD) or the state
 * fails the baselines' check, writes torque and *faults and returns 1; else 0, and the policy is the caller's to fly. */
int flight_policy_hold_held(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in,
                            ffm_baseline_input *bin, uint32_t *faults);
/* After act: one line on stderr at a hand-over ("ffm-flight: NAME: hold-avoid holds from seq ..."). */
void flight_policy_hold_report(flight_controller_storage *st, const char *name, int quiet);
uint32_t flight_policy_hold_set_obstacle_radius(flight_controller_storage *st, double radius_m, uint32_t *identity);

#endif
