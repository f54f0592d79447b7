/* The classical baselines' side of the controller interface, shared by controller_pd_ik.c,
 * controller_resolved_rate.c and controller_hold_avoid.c. */
#include "controller_baseline.h"

#include <stdio.h>

#include <string.h>

#include "ffm_robot_state_t_fields.h"   /* generated from lcmtypes/robot_state_t.lcm (lcmtypes/gen_fields.py) */

FLIGHT_STATIC_ASSERT(sizeof(flight_baseline_state) <= sizeof(flight_controller_storage), baseline_state_fits);
FLIGHT_STATIC_ASSERT(FFM_NUM_JOINTS == FLIGHT_TORQUE_DIM, baseline_torque_dim);

/* The fields a baseline reads, by name: each one a field of the message with as many components (the
 * generated list), and together all of ffm_baseline_input, so the copy below cannot drift. */
#define FLIGHT_BASELINE_INPUT_FIELDS(X) \
    X(base_pos) X(base_quat) X(joint_pos) X(joint_vel) X(ee_pos) X(ee_quat) X(target_pos) X(target_quat) \
    X(obstacle_pos)

enum {
#define FLIGHT_X(type, name, n) FLIGHT_BL_RS_N_##name = (n),
    FFM_ROBOT_STATE_T_FIELDS(FLIGHT_X)
#undef FLIGHT_X
    FLIGHT_BL_RS_N_end_
};
#define FLIGHT_X(name) \
    FLIGHT_STATIC_ASSERT(sizeof(((ffm_baseline_input *)0)->name) == FLIGHT_BL_RS_N_##name * sizeof(double) && \
                         sizeof(((ffm_robot_state_t *)0)->name) == FLIGHT_BL_RS_N_##name * sizeof(double), baseline_##name);
FLIGHT_BASELINE_INPUT_FIELDS(FLIGHT_X)
#undef FLIGHT_X
#define FLIGHT_X(name) + sizeof(((ffm_baseline_input *)0)->name)   /* NOLINT(bugprone-macro-parentheses): a term of a sum */
FLIGHT_STATIC_ASSERT(sizeof(ffm_baseline_input) == (0 FLIGHT_BASELINE_INPUT_FIELDS(FLIGHT_X)), baseline_input_is_its_fields);
#undef FLIGHT_X

void flight_baseline_input_from_state(ffm_baseline_input *in, const ffm_robot_state_t *m)
{
#define FLIGHT_X(name) memcpy(in->name, m->name, sizeof in->name);
    FLIGHT_BASELINE_INPUT_FIELDS(FLIGHT_X)
#undef FLIGHT_X
}

uint32_t flight_baseline_init(flight_controller_storage *st, int kind, uint32_t *identity)
{
    flight_baseline_state *b = (flight_baseline_state *)(void *)st->bytes;
    uint32_t faults = ffm_baseline_init(&b->bl, kind, ffm_robot_model_urdf());
    b->goals_reported = 0;
    *identity = faults == 0 ? ffm_baseline_identity(&b->bl) : 0;
    return faults;
}

void flight_baseline_reset(flight_controller_storage *st)
{
    ffm_baseline_new_episode(&((flight_baseline_state *)(void *)st->bytes)->bl);   /* pd-ik solves its goal anew */
}

uint32_t flight_baseline_act(flight_controller_storage *st, double torque[FLIGHT_TORQUE_DIM], const flight_controller_input *in)
{
    flight_baseline_state *b = (flight_baseline_state *)(void *)st->bytes;
    ffm_baseline_input bin;
    flight_baseline_input_from_state(&bin, in->msg);
    return ffm_baseline_act(torque, &b->bl, &bin);
}

void flight_baseline_describe(const flight_controller_storage *st, uint32_t identity, char *out, size_t cap)
{
    const flight_baseline_state *b = (const flight_baseline_state *)(const void *)st->bytes;
    snprintf(out, cap, "%s, crc32 0x%08lx (name, gains, URDF)", ffm_controller_name(b->bl.kind), (unsigned long)identity);
}

uint32_t flight_baseline_set_obstacle_radius(flight_controller_storage *st, double radius_m, uint32_t *identity)
{
    flight_baseline_state *b = (flight_baseline_state *)(void *)st->bytes;
    uint32_t faults = ffm_hold_avoid_set_obstacle_radius(&b->bl, radius_m);
    if (faults == 0) *identity = ffm_baseline_identity(&b->bl);
    return faults;
}
