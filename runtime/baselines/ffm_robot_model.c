/* The URDF's model as data: the generated header (build/gen/baselines/, from sim_ode/robot/ffm_arm.urdf)
 * holds the values; this file only checks that its shape is the one the struct has, and reads the self pairs
 * out for tests. */
#include "ffm_robot_model.h"

#include <stddef.h>

#include "ffm_robot_model_urdf.h"

/* C99 has no _Static_assert: a negative array size stops the build when the URDF's chain is not this one. */
typedef char ffm_urdf_joints_match[(FFM_URDF_NUM_JOINTS == FFM_NUM_JOINTS) ? 1 : -1];
typedef char ffm_urdf_bodies_match[(FFM_URDF_NUM_BODIES == FFM_NUM_BODIES) ? 1 : -1];
/* ... and when the simulator's pair list is not as long as the struct's (a shorter initializer would pad
 * with (0, 0) pairs, a longer one does not compile) */
typedef char ffm_urdf_self_pairs_match[(FFM_URDF_NUM_SELF_PAIRS == FFM_NUM_SELF_PAIRS) ? 1 : -1];

const ffm_robot_model *ffm_robot_model_urdf(void) { return &ffm_robot_model_from_urdf; }

int ffm_robot_model_self_pair(const ffm_robot_model *m, int index, int *a, int *b)
{
    if (m == NULL || a == NULL || b == NULL || index < 0 || index >= FFM_NUM_SELF_PAIRS) return -1;
    *a = m->self_pair[index][0];
    *b = m->self_pair[index][1];
    return 0;
}
