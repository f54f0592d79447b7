/* plan: a trajectory planned on the ground for one scenario (training/time_optimal.py), uplinked as a text
 * file, tracked here in C, and then held by hold-avoid (ffm_baselines.h). ffm-flight --controller plan --plan
 * FILE flies it (runtime/flight/controller_plan.c); docs/baselines.md, section "plan", says why each number.
 *
 * ==== The plan file, format version 1: this comment is its one definition (training/plan_file.py writes it) ====
 *
 *   ffm-plan 1
 *   dt_s 0.025
 *   steps N
 *   obstacle_radius_m R
 *   start_joint_pos q1 q2 q3 q4 q5 q6
 *   target_pos x y z
 *   target_quat w x y z
 *   k tau1 tau2 tau3 tau4 tau5 tau6 q1 q2 q3 q4 q5 q6 qd1 qd2 qd3 qd4 qd5 qd6      N lines, k = 0, 1, ..., N-1
 *   crc32 xxxxxxxx
 *
 * - Printable ASCII (0x20-0x7e) and "\n" only; every line ends in "\n" (no "\r"); fields are separated by
 *   exactly one space; no comment, no blank line, no leading or trailing space. At most FFM_PLAN_MAX_BYTES.
 * - Numbers as C's %.17g (what Python's "%.17g" % x writes): read with strtod, the whole token consumed, only
 *   the characters 0-9 + - . e E (so no nan, inf, hex floats), finite. strtod reads the C locale's "." (ffm-flight
 *   never calls setlocale). Integers (N, k) in decimal, no sign, no leading zero.
 * - dt_s: the control period, FFM_PLAN_DT_S (the simulator's control_dt, one seq per step), within 1e-12.
 * - steps: N in 1..FFM_PLAN_MAX_STEPS; exactly N step lines follow.
 * - obstacle_radius_m: in [0, 10] m, the radius hold-avoid assumes once the plan has ended.
 * - start_joint_pos: rad, the joint angles the plan starts from, |q| <= 1000 (the core's plausible range).
 * - target_pos: m, the target the plan was made for, each in the core's plausible position range [-10, 10].
 * - target_quat: (w, x, y, z), unit within 1e-6; normalized when read.
 * - step line k: tau_k (Nm), the torque held during control step k, i.e. from t = k dt to (k + 1) dt after the plan
 *   started; q_k, qd_k (rad, rad/s): the reference joint state at the START of step k, before tau_k acts.
 *   |tau_j| <= the URDF effort limit of joint j (ffm_robot_model_urdf(): 6 6 6 3 3 3 Nm) + 1e-9; |q| <= 1000;
 *   |qd| <= 20 rad/s (the model carries no velocity limit: the simulator's parser does not read the URDF's
 *   velocity="10"; 20 is the core's plausible joint rate, so a reference beyond it is one no valid measurement
 *   could match). Step 0's q equals start_joint_pos within 1e-9. k counts 0, 1, ... in order.
 * - crc32: 8 lowercase hex digits, the CRC-32 (IEEE, zlib.crc32, ffm_crc32_bytes) of every byte of the file
 *   before the "crc32 " line; the last line, followed by exactly one "\n" and nothing else. It is checked first:
 *   a file that is truncated or corrupt is reported as such, whatever its content; every later error is the
 *   writer's.
 *
 * ==== What the tracker does with it (ffm_plan_tracker_act, one call per control tick) ====
 *
 *   WAIT   the first act of a stream: the start check. Every |wrap(q_j - start_q_j)| <= 1e-3 rad, every
 *          |qd_j| <= 1e-3 rad/s, and the measured target agrees with the plan's (the target check:
 *          |p_meas - p_plan| <= 0.02 m + 0.2 |p_meas - ee_pos| and the rotation between the two quaternions
 *          <= 25 deg). Passed: TRACK, s0 = seq. Failed: HOLD for the rest of the stream (the plan was made
 *          for another situation), the failed check kept for a report.
 *   TRACK  k = seq - s0 (a seq gap skips plan steps: the plan is indexed by time). k >= N: HOLD (completed).
 *          Any |wrap(q_j - q_k,j)| > 0.1 rad (tracking error) or the target check failing: HOLD (aborted).
 *          Else torque_j = clamp(tau_k,j + (H*(q) (Kp e_q + Kd e_qd))_j, +-effort_j), e_q = wrap(q_k - q),
 *          e_qd = qd_k - qd, H* the free-floating joint inertia at the measured state (ffm_kinematics.h),
 *          Kp = wn^2, Kd = 2 zeta wn (wn 4 rad/s, zeta 1).
 *   HOLD   hold-avoid (ffm_baseline_act, FFM_CONTROLLER_HOLD_AVOID at the plan's obstacle radius), unchanged.
 *
 * Any fault of the input check (ffm_baseline_check_input) gives its fault bits and zero torque, in every phase.
 * C99, libc/libm only (strtod and snprintf in the parser, which runs at start-up, never per tick), no heap,
 * no mutable globals. */
#ifndef FFM_PLAN_H
#define FFM_PLAN_H

#include <stddef.h>
#include <stdint.h>

#include "ffm_baselines.h"

#define FFM_PLAN_FORMAT_VERSION 1
#define FFM_PLAN_MAX_STEPS 400        /* one 10 s episode at 25 ms */
#define FFM_PLAN_MAX_BYTES 1048576    /* refused before parsing above this; a full plan is < 190 kB */
#define FFM_PLAN_DT_S 0.025           /* s: the simulator's control_dt (sim_ode/sim.hpp), ffm-flight's 40 Hz */

/* The plan file is malformed or the tracker has no plan to fly: nothing from it is flown. */
#define FFM_FAULT_PLAN 0x0800u

/* A parsed plan: doubles (57,728 bytes), in this fixed order, no padding, so that ctypes can also read it by
 * offset: steps 0, crc 4, dt 8, obstacle_radius 16, start_q 24, target_pos 72, target_quat 96, tau 128,
 * q 19328, qd 38528 (ffm_plan.c checks these at compile time). Prefer the accessors below. */
typedef struct {
    int32_t steps;                                 /* N, 1..FFM_PLAN_MAX_STEPS; 0: not a parsed plan */
    uint32_t crc;                                  /* the file's crc32 line */
    double dt;                                     /* s */
    double obstacle_radius;                        /* m */
    double start_q[FFM_NUM_JOINTS];                /* rad */
    double target_pos[3];                          /* m, inertial */
    double target_quat[4];                         /* (w, x, y, z), normalized */
    double tau[FFM_PLAN_MAX_STEPS][FFM_NUM_JOINTS];    /* Nm, held during step k; rows >= steps are zero */
    double q[FFM_PLAN_MAX_STEPS][FFM_NUM_JOINTS];      /* rad, the reference at the start of step k */
    double qd[FFM_PLAN_MAX_STEPS][FFM_NUM_JOINTS];     /* rad/s, the same */
} ffm_plan;

/* Parses len bytes of text (need not be NUL-terminated) into *out. Returns 0, FFM_FAULT_NULL_ARG (out or text
 * NULL) or FFM_FAULT_PLAN, and then *out is all zero and err (when not NULL, err_cap > 0) holds one line naming
 * the line number and the field, e.g. "line 9: step 1: tau4 = 3.5 exceeds the effort limit 3 Nm". The effort
 * limits are the generated model's (ffm_robot_model_urdf()). */
uint32_t ffm_plan_parse(ffm_plan *out, const char *text, size_t len, char *err, size_t err_cap);

size_t ffm_plan_size(void);                        /* sizeof(ffm_plan), for ctypes */
int ffm_plan_steps(const ffm_plan *p);             /* N, or 0 when p is NULL or not a parsed plan */
/* Step k's torque and reference state; any output may be NULL. Returns 0, FFM_FAULT_NULL_ARG (p NULL) or
 * FFM_FAULT_INPUT_RANGE (k outside 0..N-1: nothing written). */
uint32_t ffm_plan_step(const ffm_plan *p, int k, double tau[FFM_NUM_JOINTS], double q[FFM_NUM_JOINTS],
                       double qd[FFM_NUM_JOINTS]);

/* ---- the tracker ---- */

enum { FFM_PLAN_WAIT = 0, FFM_PLAN_TRACK = 1, FFM_PLAN_HOLD = 2 };
/* why this stream's HOLD began */
enum { FFM_PLAN_END_NONE = 0, FFM_PLAN_END_COMPLETED = 1, FFM_PLAN_END_REFUSED = 2, FFM_PLAN_END_ABORTED_TRACKING = 3,
       FFM_PLAN_END_ABORTED_TARGET = 4, FFM_PLAN_END_ABORTED_SEQ = 5 };
/* which check refused or aborted it */
enum { FFM_PLAN_CHECK_NONE = 0, FFM_PLAN_CHECK_JOINT_POS = 1, FFM_PLAN_CHECK_JOINT_VEL = 2, FFM_PLAN_CHECK_TARGET_POS = 3,
       FFM_PLAN_CHECK_TARGET_ROT = 4, FFM_PLAN_CHECK_TRACKING = 5, FFM_PLAN_CHECK_SEQ = 6 };

typedef struct {
    double wn;              /* rad/s: bandwidth of the tracking feedback, per joint, through H* */
    double zeta;            /* damping ratio */
    double start_q_tol;     /* rad: |wrap(q - start_q)| allowed at the start */
    double start_qd_tol;    /* rad/s: |qd| allowed at the start (the plan starts at rest) */
    double target_pos_tol;  /* m: target position disagreement allowed at zero range ... */
    double target_pos_rel;  /* ... plus this share of the measured range |target_pos - ee_pos| */
    double target_rot_tol;  /* rad: rotation between the measured and the plan's target quaternion */
    double track_q_tol;     /* rad: tracking error |wrap(q - q_k)| that aborts the plan */
} ffm_plan_gains;

typedef struct {
    const ffm_plan *plan;   /* not owned; must outlive the tracker */
    const ffm_robot_model *model;
    ffm_plan_gains g;
    ffm_baseline hold;      /* hold-avoid at the plan's obstacle radius: flies in HOLD */
    int phase;              /* FFM_PLAN_WAIT, _TRACK, _HOLD */
    int end;                /* FFM_PLAN_END_*: why this stream's HOLD began */
    int64_t s0;             /* the seq at which the plan started (TRACK began) */
    int64_t step;           /* the plan step of the last TRACK act, or the step at which the plan ended */
    int64_t end_seq;        /* the seq of the act at which HOLD began */
    /* the check that refused or aborted the plan (for a report): which, the joint (0-based, -1: none), the
     * value found and the bound it broke (rad, rad/s, m or rad as the check) */
    int check;
    int check_joint;
    double check_value;
    double check_limit;
    /* over the tracker's life, every stream: a report compares transitions with what it has printed */
    int64_t transitions;    /* phase changes */
    int64_t steps_flown;    /* acts that flew a plan step */
    int64_t starts, completions, refusals, aborts;
} ffm_plan_tracker;

/* Default gains and tolerances, hold-avoid at plan->obstacle_radius, phase WAIT. Returns 0, FFM_FAULT_NULL_ARG,
 * or FFM_FAULT_PLAN when plan is not a parsed plan (steps or dt out of range, radius refused), and then every
 * act faults with FFM_FAULT_PLAN. */
uint32_t ffm_plan_tracker_init(ffm_plan_tracker *t, const ffm_plan *plan, const ffm_robot_model *m);
/* A new stream (episode, restarted simulator): WAIT again; hold-avoid's episode memory cleared. */
void ffm_plan_tracker_reset(ffm_plan_tracker *t);
/* The torque (Nm, within the effort limits) for one measured state and its seq (the simulator's step counter).
 * On any fault torque is all zero. */
uint32_t ffm_plan_tracker_act(double torque[FFM_NUM_JOINTS], ffm_plan_tracker *t, const ffm_baseline_input *in,
                              int64_t seq);
/* CRC-32 over "plan", the gains, the plan's crc, hold-avoid's identity and the URDF's CRC: health's policy_hash.
 * 0 when t or its plan is NULL. */
uint32_t ffm_plan_tracker_identity(const ffm_plan_tracker *t);
size_t ffm_plan_tracker_size(void);                /* for ctypes */

#endif
