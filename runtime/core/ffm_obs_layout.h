/* The observation layout: the ONE definition (SPEC section 5, paper Eq. 11 with quaternions).
 *
 * Everything else derives from these two tables: the caller's state struct (ffm_state), the observation
 * offsets, the plausible-range guards, the layout hash, and what the shared library libffm_obs.so reports
 * to Python (names, sizes, offsets). Change a row -> bump FFM_OBS_LAYOUT_VERSION; the hash changes by itself
 * and every exported header / checkpoint made for the old layout is refused.
 *
 * State fields, in observation order: X(name, count, lo, hi, kind)
 *   kind: FFM_KIND_PLAIN, FFM_KIND_QUAT (normalized, sign-fixed) or FFM_KIND_ANGLE (wrapped into [-pi, pi)).
 *   inertial frame, SI units, quaternions (w, x, y, z). lo/hi are the plausible range of every component:
 *   outside it the measurement is taken as corrupt (fault flag, safe action). Why these numbers:
 *   - joint_pos: the joints are continuous (URDF): the light wrist winds up tens of radians in an episode
 *     under moderate torques (measured: 32 rad at 10 % of its bound), so the builder wraps each angle into
 *     [-pi, pi) (the configuration is periodic) and only an input beyond 1000 rad is taken as corrupt.
 *   - joint_vel, *_ang_vel: 20 rad/s is twice the URDF velocity limit.
 *   - positions: 10 m from the inertial origin; the arm reaches < 3 m and the base drifts centimetres.
 *   - linear velocities: 10 m/s, an order of magnitude above what 6 Nm can give a 1.9 t system's arm tip.
 *   - quaternion components: 1.5 before normalization; the norm itself is checked separately
 *     (FFM_OBS_QUAT_NORM_TOL), so a quaternion that is not nearly unit is a fault, not silently fixed.
 */
#ifndef FFM_OBS_LAYOUT_H
#define FFM_OBS_LAYOUT_H

#define FFM_OBS_LAYOUT_VERSION 2

#define FFM_PI 3.14159265358979323846

#define FFM_KIND_PLAIN 0
#define FFM_KIND_QUAT 1
#define FFM_KIND_ANGLE 2

#define FFM_STATE_FIELDS(X) \
    X(joint_pos,      6, -1000.0, 1000.0, FFM_KIND_ANGLE) \
    X(joint_vel,      6, -20.0, 20.0, FFM_KIND_PLAIN) \
    X(ee_pos,         3, -10.0, 10.0, FFM_KIND_PLAIN) \
    X(ee_quat,        4,  -1.5,  1.5, FFM_KIND_QUAT) \
    X(ee_lin_vel,     3, -10.0, 10.0, FFM_KIND_PLAIN) \
    X(ee_ang_vel,     3, -20.0, 20.0, FFM_KIND_PLAIN) \
    X(target_pos,     3, -10.0, 10.0, FFM_KIND_PLAIN) \
    X(target_quat,    4,  -1.5,  1.5, FFM_KIND_QUAT) \
    X(target_lin_vel, 3, -10.0, 10.0, FFM_KIND_PLAIN) \
    X(target_ang_vel, 3, -20.0, 20.0, FFM_KIND_PLAIN) \
    X(obstacle_pos,   3, -10.0, 10.0, FFM_KIND_PLAIN)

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
