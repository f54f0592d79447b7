/* The observation layout: the ONE definition (SPEC section 5, paper Eq. 11 with quaternions).
 *
 * Everything else derives from these two tables: the caller's state struct (ffm_state), the observation
 * offsets, the plausible-range guards, the layout hash, and what the shared library libffm_obs.so reports
 * to Python (names, sizes, offsets). Change a row -> bump FFM_OBS_LAYOUT_VERSION; the hash changes by itself
 * and every exported header / checkpoint made for the old layout is refused.
 *
 * State fields, in observation order: X(name, count, lo, hi, is_quat)
 *   inertial frame, SI units, quaternions (w, x, y, z). lo/hi are the plausible range of every component:
 *   outside it the measurement is taken as corrupt (fault flag, safe action). Why these numbers:
 *   - joint_pos: the joints are continuous (URDF) and the builder does not wrap them; two turns either way
 *     is far more than a 10 s episode at <= 10 rad/s can wind up from a near-zero start.
 *   - joint_vel, *_ang_vel: 20 rad/s is twice the URDF velocity limit.
 *   - positions: 10 m from the inertial origin; the arm reaches < 3 m and the base drifts centimetres.
 *   - linear velocities: 10 m/s, an order of magnitude above what 6 Nm can give a 1.9 t system's arm tip.
 *   - quaternion components: 1.5 before normalization; the norm itself is checked separately
 *     (FFM_OBS_QUAT_NORM_TOL), so a quaternion that is not nearly unit is a fault, not silently fixed.
 */
#ifndef FFM_OBS_LAYOUT_H
#define FFM_OBS_LAYOUT_H

#define FFM_OBS_LAYOUT_VERSION 1

#define FFM_PI 3.14159265358979323846

#define FFM_STATE_FIELDS(X) \
    X(joint_pos,      6, -4.0 * FFM_PI, 4.0 * FFM_PI, 0) \
    X(joint_vel,      6, -20.0, 20.0, 0) \
    X(ee_pos,         3, -10.0, 10.0, 0) \
    X(ee_quat,        4,  -1.5,  1.5, 1) \
    X(ee_lin_vel,     3, -10.0, 10.0, 0) \
    X(ee_ang_vel,     3, -20.0, 20.0, 0) \
    X(target_pos,     3, -10.0, 10.0, 0) \
    X(target_quat,    4,  -1.5,  1.5, 1) \
    X(target_lin_vel, 3, -10.0, 10.0, 0) \
    X(target_ang_vel, 3, -20.0, 20.0, 0) \
    X(obstacle_pos,   3, -10.0, 10.0, 0)

/* Derived fields, appended after the state fields: X(name, lo, hi)
 *   d     = |target_pos - ee_pos| (m); at most the diagonal of the position box.
 *   theta = 2 acos(|<target_quat, ee_quat>|) (rad), in [0, pi]. */
#define FFM_DERIVED_FIELDS(X) \
    X(d,     0.0, 34.7) \
    X(theta, 0.0, FFM_PI)

/* The sum of the counts above, for the preprocessor (#if in ffm_policy_compiled.c cannot see enums);
 * ffm_obs.c refuses to compile when it disagrees with the table. */
#define FFM_OBS_DIM_PP 43

/* A quaternion whose norm is off by more than this is a corrupt measurement, not rounding. */
#define FFM_OBS_QUAT_NORM_TOL 0.1

#endif
