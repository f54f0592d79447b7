/* The policy-then-hold-avoid half that mlp-hold and mlp-rate share (controller_policy_hold.h). */
#include "controller_policy_hold.h"

#include <stdio.h>
#include <string.h>

FLIGHT_STATIC_ASSERT(sizeof(flight_policy_hold_state) <= sizeof(flight_controller_storage), policy_hold_state_fits);
FLIGHT_STATIC_ASSERT(FFM_ACT_DIM == FLIGHT_TORQUE_DIM, policy_hold_torque_dim);

flight_policy_hold_state *flight_policy_hold(flight_controller_storage *st) { return (flight_policy_hold_state *)(void *)st->bytes; }

const flight_policy_hold_state *flight_policy_hold_const(const flight_controller_storage *st)
{
    return (const flight_policy_hold_state *)(const void *)st->bytes;
}

uint32_t flight_policy_hold_init(flight_controller_storage *st, int action, uint32_t (*handover_init)(ffm_handover *),
                                 uint32_t *identity)
{
    flight_policy_hold_state *s = flight_policy_hold(st);
    uint32_t faults;
    memset(s, 0, sizeof *s);
    faults = ffm_runtime_init(&s->rt, ffm_policy_compiled());
    faults |= ffm_baseline_init(&s->hold, FFM_CONTROLLER_HOLD_AVOID, ffm_robot_model_urdf());
    faults |= handover_init(&s->ho);
    if (faults == 0 && s->rt.policy->action != action) faults |= FFM_FAULT_POLICY_SHAPE;   /* Nm and rad/s differ */
    s->policy_crc = faults == 0 ? s->rt.policy->crc32 : 0;
    /* health's policy_hash is the compiled-in policy's CRC, as for mlp: what the launcher, eval-set and ffm-act hold
     * to the exported header. Hold-avoid's settings are the build's and --obstacle-radius, which the start event's
     * description names. */
    *identity = s->policy_crc;
    return faults;
}

void flight_policy_hold_reset(flight_controller_storage *st)
{
    flight_policy_hold_state *s = flight_policy_hold(st);
    ffm_baseline_new_episode(&s->hold);
    ffm_handover_reset(&s->ho);   /* a new stream: the policy reaches again */
}

int flight_policy_hold_held(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in,
                            ffm_baseline_input *bin, uint32_t *faults)
{
    flight_policy_hold_state *s = flight_policy_hold(st);
    ffm_baseline_input checked;
    flight_baseline_input_from_state(bin, in->msg);
    s->seq = in->msg->seq;
    *faults = ffm_baseline_check_input(&checked, bin);   /* the hand-over reads only checked numbers */
    if (*faults == 0 && ffm_handover_update(&s->ho, &checked) == FFM_HANDOVER_HOLD) {
        *faults = ffm_baseline_act(torque, &s->hold, bin);
        return 1;
    }
    if (*faults != 0) {
        int k;
        for (k = 0; k < FLIGHT_TORQUE_DIM; k++) torque[k] = 0.0;
        return 1;
    }
    return 0;
}

void flight_policy_hold_report(flight_controller_storage *st, const char *name, int quiet)
{
    flight_policy_hold_state *s = flight_policy_hold(st);
    if (s->ho.handovers == s->reported) return;
    s->reported = s->ho.handovers;
    if (quiet) return;
    fprintf(stderr, "ffm-flight: %s: hold-avoid holds from seq %lld (d %.3f m, theta %.2f deg)\n", name,
            (long long)s->seq, s->ho.d, s->ho.theta * 180.0 / FFM_PI);
}

uint32_t flight_policy_hold_set_obstacle_radius(flight_controller_storage *st, double radius_m, uint32_t *identity)
{
    (void)identity;   /* the policy's CRC: the radius does not change it (the description names the radius) */
    return ffm_hold_avoid_set_obstacle_radius(&flight_policy_hold(st)->hold, radius_m);
}
