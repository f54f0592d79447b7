#include "flight_input.h"

#include <limits.h>
#include <string.h>

int flight_decode_state(ffm_robot_state_t *out, const void *bytes, size_t len)
{
    if (out == NULL || bytes == NULL || len > INT_MAX) return -1;
    /* robot_state_t has no variable-length fields: a decode allocates nothing, no cleanup needed */
    return ffm_robot_state_t_decode(bytes, 0, (int)len, out) < 0 ? -1 : 0;
}

void flight_state_to_core(ffm_state *s, const ffm_robot_state_t *m)
{
    memcpy(s->joint_pos, m->joint_pos, sizeof s->joint_pos);
    memcpy(s->joint_vel, m->joint_vel, sizeof s->joint_vel);
    memcpy(s->ee_pos, m->ee_pos, sizeof s->ee_pos);
    memcpy(s->ee_quat, m->ee_quat, sizeof s->ee_quat);
    memcpy(s->ee_lin_vel, m->ee_lin_vel, sizeof s->ee_lin_vel);
    memcpy(s->ee_ang_vel, m->ee_ang_vel, sizeof s->ee_ang_vel);
    memcpy(s->target_pos, m->target_pos, sizeof s->target_pos);
    memcpy(s->target_quat, m->target_quat, sizeof s->target_quat);
    memcpy(s->target_lin_vel, m->target_lin_vel, sizeof s->target_lin_vel);
    memcpy(s->target_ang_vel, m->target_ang_vel, sizeof s->target_ang_vel);
    memcpy(s->obstacle_pos, m->obstacle_pos, sizeof s->obstacle_pos);
}
