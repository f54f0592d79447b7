/* The robot model the classical baselines compute with: a free base and a serial chain of six revolute
 * joints, exactly what sim_ode/robot/ffm_arm.urdf says. Nothing here is typed by hand: the values come
 * from a header generated at build time (gen_robot_model.cpp, through the simulator's own URDF parser
 * sim_ode/robot_model.cpp), so the simulator, its reference dynamics and this runtime fly one robot.
 *
 * Conventions (sim_ode/robot/README.md): body 0 is the base, body i (1..6) is link i; joint j (0..5) moves
 * body j + 1; the child frame relative to its parent is T(joint_xyz, joint_rot) * Rot(joint_axis, q_j), so
 * every joint axis passes through its child frame's origin. Matrices are ffm_mat3, m[row][column]. */
#ifndef FFM_ROBOT_MODEL_H
#define FFM_ROBOT_MODEL_H

#include <stdint.h>

#include "ffm_linalg.h"

#define FFM_NUM_JOINTS 6
#define FFM_NUM_BODIES 7   /* base + 6 links */
/* The self-collision pairs' count; the pairs themselves are the simulator's (self_pair below). Like the two
 * above, ffm_robot_model.c stops the build when the generated header's count differs. */
#define FFM_NUM_SELF_PAIRS 15

typedef struct {
    double mass[FFM_NUM_BODIES];                 /* kg */
    double com[FFM_NUM_BODIES][3];               /* centre of mass in the body frame, m */
    ffm_mat3 inertia[FFM_NUM_BODIES];            /* about the centre of mass, in the body frame, kg m^2 */
    double joint_xyz[FFM_NUM_JOINTS][3];         /* child frame origin in the parent frame at q = 0, m */
    ffm_mat3 joint_rot[FFM_NUM_JOINTS];          /* parent <- child rotation at q = 0 */
    double joint_axis[FFM_NUM_JOINTS][3];        /* unit axis, child frame */
    double effort_limit[FFM_NUM_JOINTS];         /* Nm: |u_j| <= effort_limit[j] (6, 6, 6, 3, 3, 3) */
    /* collision geometry, as the simulator's clearances see it (sim_ode/sim.cpp Simulator::clearances) */
    double capsule_p0[FFM_NUM_BODIES][3];        /* capsule segment start, body frame, m (body 0: unused, 0) */
    double capsule_p1[FFM_NUM_BODIES][3];        /* capsule segment end, body frame, m */
    double capsule_radius[FFM_NUM_BODIES];       /* m (body 0: 0) */
    double base_box_centre[3];                   /* the base's box: centre in the base frame, m */
    double base_box_half[3];                     /* half extents along the base frame's axes, m */
    /* the body pairs (a, b), a < b, whose clearance is a self clearance, in the simulator's order: written by the
     * generator from the simulator's one definition (sim_ode/robot_model.hpp ffm::self_collision_pairs());
     * pair (0, b) is the base's box against link b */
    int self_pair[FFM_NUM_SELF_PAIRS][2];
    double tcp_xyz[3];                           /* tool centre point in the last link's frame, m */
    ffm_mat3 tcp_rot;                            /* last link <- TCP */
    uint32_t urdf_crc32;                         /* CRC-32 (zlib) of the URDF file it was generated from */
} ffm_robot_model;

/* The model generated from sim_ode/robot/ffm_arm.urdf at build time. */
const ffm_robot_model *ffm_robot_model_urdf(void);

/* Flat C ABI for tests (ctypes): pair index of m's self pairs into *a, *b. Returns 0, or -1 on a NULL argument
 * or an index outside [0, FFM_NUM_SELF_PAIRS) (and writes nothing). */
int ffm_robot_model_self_pair(const ffm_robot_model *m, int index, int *a, int *b);

#endif
