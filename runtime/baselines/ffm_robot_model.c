/* The URDF's model as data: the generated header (build/gen/baselines/, from sim_ode/robot/ffm_arm.urdf)
 * holds the values; this file only checks that its shape is the one the struct has. */
#include "ffm_robot_model.h"

#include "ffm_robot_model_urdf.h"

/* C99 has no _Static_assert: a negative array size stops the build when the URDF's chain is not this one. */
typedef char ffm_urdf_joints_match[(FFM_URDF_NUM_JOINTS == FFM_NUM_JOINTS) ? 1 : -1];
typedef char ffm_urdf_bodies_match[(FFM_URDF_NUM_BODIES == FFM_NUM_BODIES) ? 1 : -1];

const ffm_robot_model *ffm_robot_model_urdf(void) { return &ffm_robot_model_from_urdf; }
