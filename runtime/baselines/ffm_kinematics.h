/* Kinematics and momentum dynamics of the free-floating arm, from the measured base pose and joint angles
 * and the URDF's model (ffm_robot_model.h): forward kinematics, the fixed-base geometric Jacobian, and the
 * paper's generalized Jacobian J_g (Eq. 9) with the free-floating joint inertia H*.
 *
 * Everything is in the inertial frame W; twists are [v; w] with v the velocity of the TCP point. The
 * simulator's reference model (sim_ode/reference_dynamics.cpp) computes the same quantities another way;
 * tests/baselines/ holds the two together to 1e-9.
 *
 * C99, libm only, no heap, no globals; ffm_free_floating needs about 3 kB of stack (gcc -O2 -fstack-usage). */
#ifndef FFM_KINEMATICS_H
#define FFM_KINEMATICS_H

#include <stdint.h>

#include "ffm_linalg.h"
#include "ffm_robot_model.h"

/* Where every body is, from one pass down the chain. */
typedef struct {
    double pos[FFM_NUM_BODIES][3];        /* body frame origin in W, m (pos[0]: the base) */
    ffm_mat3 rot[FFM_NUM_BODIES];         /* W <- body */
    double com[FFM_NUM_BODIES][3];        /* body centre of mass in W, m */
    double axis[FFM_NUM_JOINTS][3];       /* joint j's unit axis in W; it passes through pos[j + 1] */
    double tcp_pos[3];                    /* tool centre point (the end effector) in W, m */
    ffm_mat3 tcp_rot;                     /* W <- TCP */
    double tcp_quat[4];                   /* the same as a quaternion (w, x, y, z), w >= 0 */
} ffm_fk;

/* What the controllers need of the dynamics at one configuration. */
typedef struct {
    ffm_mat6 jg;       /* generalized Jacobian J_g (Eq. 9), 6 x NJ: qd -> TCP twist [v; w] at zero momentum */
    ffm_mat6 h_free;   /* H* = H_mm - H_bm^T H_bb^-1 H_bm, NJ x NJ: the joint inertia with the base free */
    ffm_mat6 h_fixed;  /* H_mm, NJ x NJ: the joint inertia with the base held still */
    ffm_mat6 base_twist;   /* -H_bb^-1 H_bm, 6 x NJ: the base's [v0; w0] (v0 of the base frame origin, W) per
                            * unit joint rate at zero momentum: how the base reacts to the arm */
} ffm_free_floating_dyn;

/* base_quat must be unit (the caller checks and normalizes it); q in rad, any winding. */
void ffm_forward_kinematics(ffm_fk *out, const ffm_robot_model *m, const double base_pos[3],
                            const double base_quat[4], const double q[FFM_NUM_JOINTS]);

/* Fixed-base geometric Jacobian of the TCP, 6 x NJ: column j = [a_j x (p_tcp - p_j); a_j]. */
void ffm_fixed_base_jacobian(ffm_mat6 *out, const ffm_fk *fk);

/* J_g, H* and H_mm at the configuration of fk. Returns 0, or -1 when the base block of the mass matrix is
 * singular to working precision (impossible for a model with positive masses and inertias: a corrupt model
 * or a non-finite fk). */
int ffm_free_floating(ffm_free_floating_dyn *out, const ffm_robot_model *m, const ffm_fk *fk);

/* ---- flat C ABI (row-major arrays) for tests and tools: tests/baselines/ calls these through ctypes ---- */
/* TCP pose; returns 0, or -1 on a NULL argument. */
int ffm_kin_tcp_pose(double tcp_pos[3], double tcp_quat[4], const ffm_robot_model *m, const double base_pos[3],
                     const double base_quat[4], const double q[FFM_NUM_JOINTS]);
/* jg[36], h_free[36], h_fixed[36] (row-major); returns 0, or -1 on NULL or a singular base block. */
int ffm_kin_free_floating(double jg[36], double h_free[36], double h_fixed[36], const ffm_robot_model *m,
                          const double base_pos[3], const double base_quat[4], const double q[FFM_NUM_JOINTS]);
/* base_twist[36] (row-major, 6 x NJ: the base's [v0; w0] per unit joint rate); returns 0, or -1 as above. */
int ffm_kin_base_twist(double base_twist[36], const ffm_robot_model *m, const double base_pos[3],
                       const double base_quat[4], const double q[FFM_NUM_JOINTS]);

#endif
