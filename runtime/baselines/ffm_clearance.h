/* Clearances of the arm at one configuration, in C, as the simulator measures them (sim_ode/sim.cpp
 * Simulator::clearances, sim_ode/geometry.hpp): the base is a box, every link a capsule (a segment swept by
 * a sphere), the obstacle a sphere. A clearance is a surface-to-surface distance in m, negative when the
 * shapes overlap (a capsule or sphere inside the box counts from the box's surface, 0 inside it).
 *
 * The self pairs are the simulator's, in its order: the model's self_pair list (ffm_robot_model.h), which
 * ffm-robot-model-gen writes from their one definition, sim_ode/robot_model.hpp ffm::self_collision_pairs();
 * pair (0, b) is the base box against link b. A pair that names no two bodies of the chain reads -INFINITY.
 *
 * tests/baselines/ holds these to the simulator's own clearances. C99, libm only, no heap, no globals. */
#ifndef FFM_CLEARANCE_H
#define FFM_CLEARANCE_H

#include "ffm_kinematics.h"
#include "ffm_robot_model.h"

typedef struct {
    double obstacle[FFM_NUM_BODIES];           /* body i to the obstacle sphere, m (0: the base box) */
    double self_pairs[FFM_NUM_SELF_PAIRS];     /* per pair of the model's self_pair list, in its order, m */
    double self_min;                           /* the smallest of self_pairs, m */
} ffm_clearances;

/* The clearances at the configuration of fk, against a sphere at obstacle_pos (W, m) of obstacle_radius (m). */
void ffm_clearance_compute(ffm_clearances *out, const ffm_robot_model *m, const ffm_fk *fk,
                           const double obstacle_pos[3], double obstacle_radius);

/* Flat C ABI for tests (ctypes): obstacle[7], self_pairs[15]; returns 0, or -1 on a NULL argument. */
int ffm_clearance_at(double obstacle[FFM_NUM_BODIES], double self_pairs[FFM_NUM_SELF_PAIRS], const ffm_robot_model *m,
                     const double base_pos[3], const double base_quat[4], const double q[FFM_NUM_JOINTS],
                     const double obstacle_pos[3], double obstacle_radius);

#endif
