/* Three classical controllers, flown by ffm-flight in place of the policy (same loop, same supervisor):
 *
 *   pd-ik          Inverse kinematics of the measured target once per episode, for a FIXED base at the base
 *                  pose measured then; then a saturated joint-space PD toward that goal. It ignores that
 *                  the base turns as the arm moves, so the goal it holds is the wrong one: the reference a
 *                  learned or momentum-aware controller has to beat.
 *   resolved-rate  The C port of training/baselines.py::ResolvedRate: EE pose error -> speed-limited twist
 *                  -> damped least squares through the generalized Jacobian J_g (Eq. 9) -> joint-rate loop
 *                  scaled by the free-floating joint inertia H* -> clamp. J_g and H* are computed here from
 *                  the measured base pose and joint angles and the URDF's model (ffm_kinematics.h).
 *   hold-avoid     The C port of training/baselines.py::HoldAvoid: the coordinated twist through J_g, each
 *                  joint no faster than its torque bound can stop before the goal, projected onto velocity
 *                  dampers on every link's obstacle clearance and on the smallest self clearance
 *                  (ffm_clearance.h; their gradients by finite differences with the base's reaction), then a
 *                  joint-rate loop through the full H*, the whole vector scaled into the bounds. It reads the
 *                  measured obstacle centre; the radius is a parameter (the bus does not carry it).
 *
 * Usage (a caller-owned struct, no heap, no globals):
 *   ffm_baseline c;
 *   ffm_baseline_init(&c, FFM_CONTROLLER_RESOLVED_RATE, ffm_robot_model_urdf());
 *   ffm_baseline_new_episode(&c);                   (on a stream restart: pd-ik solves its goal again)
 *   faults = ffm_baseline_act(torque, &c, &input);  (each tick; faults != 0 -> torque is all zero)
 * Fault bits are the core's (ffm_faults.h) plus FFM_FAULT_BASELINE_NUMERIC. */
#ifndef FFM_BASELINES_H
#define FFM_BASELINES_H

#include <stddef.h>
#include <stdint.h>

#include "ffm_faults.h"
#include "ffm_kinematics.h"
#include "ffm_robot_model.h"

/* A linear solve met a matrix singular to working precision: nothing computed from it is flown. */
#define FFM_FAULT_BASELINE_NUMERIC 0x0400u

enum { FFM_CONTROLLER_MLP = 0, FFM_CONTROLLER_PD_IK = 1, FFM_CONTROLLER_RESOLVED_RATE = 2, FFM_CONTROLLER_HOLD_AVOID = 3 };

/* What a baseline reads of a robot_state_t: 36 doubles, in this order, no padding (the C ABI of the tests
 * passes a flat array). Inertial frame, SI units, quaternions (w, x, y, z). */
typedef struct {
    double base_pos[3];       /* base link frame origin, m */
    double base_quat[4];      /* W <- base */
    double joint_pos[6];      /* rad, URDF convention; continuous joints, any winding */
    double joint_vel[6];      /* rad/s */
    double ee_pos[3];         /* measured TCP position, m */
    double ee_quat[4];        /* measured TCP orientation */
    double target_pos[3];     /* measured target (noisy when the sensor noise is on) */
    double target_quat[4];
    double obstacle_pos[3];   /* measured obstacle centre (hold-avoid reads it; the others do not) */
} ffm_baseline_input;

typedef struct {              /* training/baselines.py::ResolvedRate, same names, same values */
    double kp_lin;            /* 1/s: EE position error -> EE velocity */
    double kp_ang;            /* 1/s: EE rotation error -> EE angular velocity */
    double v_max;             /* m/s: EE speed limit */
    double w_max;             /* rad/s: EE angular speed limit */
    double damping;           /* damped least squares lambda */
    double k_vel;             /* 1/s: joint-rate loop bandwidth, times diag(H*) */
} ffm_resolved_rate_gains;

typedef struct {              /* training/baselines.py::HoldAvoid, same names, same values */
    double kp_lin;            /* 1/s: near the goal the twist is min(kp_lin, kp_ang) times the pose error */
    double kp_ang;            /* 1/s */
    double v_max;             /* m/s: EE speed limit (the coordinated twist: the slower of the two sets the pace) */
    double w_max;             /* rad/s: EE angular speed limit */
    double damping;           /* damped least squares lambda */
    double k_vel;             /* 1/s: joint-rate loop bandwidth, through the full H* */
    double c_act;             /* m: an obstacle damper acts below this clearance */
    double c_safe;            /* m: the approach speed allowed is zero at this clearance */
    double xi;                /* m/s: the approach speed allowed at c_act */
    double self_act;          /* m: the same for the smallest self clearance */
    double self_safe;         /* m */
    double brake;             /* share of joints 1-3's torque-limited deceleration the speed limit counts on */
    double brake_wrist;       /* the same for joints 4-6 */
    double obstacle_radius;   /* m: the radius the dampers assume (the bus carries the obstacle's centre only) */
} ffm_hold_avoid_gains;

typedef struct {
    double wn;                /* rad/s: natural frequency of each joint's PD loop */
    double zeta;              /* damping ratio */
    int ik_max_iterations;    /* bound on the IK's damped least-squares iterations */
    double ik_tolerance;      /* stop when |[dp; dtheta]| (m, rad) is below this */
} ffm_pd_ik_gains;

typedef struct {
    int kind;                               /* FFM_CONTROLLER_PD_IK, _RESOLVED_RATE or _HOLD_AVOID */
    const ffm_robot_model *model;
    ffm_resolved_rate_gains rr;
    ffm_hold_avoid_gains ha;
    ffm_pd_ik_gains pd;
    /* pd-ik's episode memory: the goal, solved on the first valid state of the episode */
    int have_goal;
    int64_t goals_solved;                   /* counts IK solves (tells the caller a new goal was set) */
    double q_goal[FFM_NUM_JOINTS];          /* rad, IK solution: joint angles that put the TCP on the target */
    double kp[FFM_NUM_JOINTS];              /* Nm/rad: wn^2 min(H_mm,jj(q_start), H_mm,jj(q_goal)) */
    double kd[FFM_NUM_JOINTS];              /* Nm s/rad: 2 zeta wn min(the same) */
    double ik_residual;                     /* |[dp; dtheta]| left at q_goal, m + rad */
    int ik_iterations;
} ffm_baseline;

/* Default gains (see docs/baselines.md for why these). kind: FFM_CONTROLLER_PD_IK or _RESOLVED_RATE.
 * Returns 0, or FFM_FAULT_NULL_ARG / FFM_FAULT_POLICY_SHAPE (unknown kind) and then every act faults. */
uint32_t ffm_baseline_init(ffm_baseline *c, int kind, const ffm_robot_model *m);
void ffm_baseline_new_episode(ffm_baseline *c);
/* The torque (Nm, within the URDF's effort limits) for one measured state. On any fault torque is zero. */
uint32_t ffm_baseline_act(double torque[FFM_NUM_JOINTS], ffm_baseline *c, const ffm_baseline_input *in);

/* hold-avoid's assumed obstacle radius (m, finite, in [0, 10]): a mission parameter, not a measurement.
 * Returns 0, or FFM_FAULT_NULL_ARG, or FFM_FAULT_INPUT_RANGE (and the radius is unchanged). */
uint32_t ffm_hold_avoid_set_obstacle_radius(ffm_baseline *c, double radius);

/* hold-avoid in its two halves, for a policy that commands joint rates instead of torques (ffm-flight --controller
 * mlp-rate): the learned part chooses the rates, C keeps them clear of the obstacle and of the arm itself and turns
 * them into torques within the bounds.
 *   ffm_hold_avoid_rates    the rates hold-avoid's own task asks for at this state (rad/s: the coordinated twist
 *                           through J_g, braking-limited), before its dampers: the label a rate policy imitates.
 *   ffm_hold_avoid_execute  any joint-rate reference qd_ref (rad/s, each finite and |qd_ref_j| <= FFM_RATE_REF_MAX,
 *                           else FFM_FAULT_INPUT_RANGE) through the velocity dampers (obstacle at the set radius,
 *                           self clearance) and the joint-rate loop through H*, scaled into the bounds -> torque (Nm).
 * ffm_baseline_act(hold-avoid) is exactly execute(rates). Both check the input as ffm_baseline_act does; kind must
 * be FFM_CONTROLLER_HOLD_AVOID (else FFM_FAULT_POLICY_SHAPE). On any fault the output is all zero. */
#define FFM_RATE_REF_MAX 20.0   /* rad/s: the core's plausible joint rate (ffm_obs_layout.h), twice the URDF's limit */
uint32_t ffm_hold_avoid_rates(double qd[FFM_NUM_JOINTS], const ffm_baseline *c, const ffm_baseline_input *in);
uint32_t ffm_hold_avoid_execute(double torque[FFM_NUM_JOINTS], const ffm_baseline *c, const ffm_baseline_input *in,
                                const double qd_ref[FFM_NUM_JOINTS]);
/* pd-ik's loop gains (wn in rad/s, zeta), for studies (runtime/baselines/pd_ik_sweep.py); the next goal solve
 * uses them. Returns 0, or FFM_FAULT_NULL_ARG, or FFM_FAULT_INPUT_RANGE when either is not finite and positive. */
uint32_t ffm_pd_ik_set_gains(ffm_baseline *c, double wn, double zeta);

/* The pieces, for tests. Checks every field the baselines read: finite, in the core's plausible ranges
 * (ffm_obs_layout.h; the base position like any position), quaternions unit within FFM_OBS_QUAT_NORM_TOL.
 * Writes a copy with normalized quaternions. */
uint32_t ffm_baseline_check_input(ffm_baseline_input *out, const ffm_baseline_input *in);
/* Damped least-squares IK for the fixed base at base_pos/base_quat, from q_seed; writes the best iterate.
 * Returns the residual |[p_t - p; rotvec(q_t q^-1)]| (m, rad) and the iterations used. */
double ffm_ik_solve(double q_out[FFM_NUM_JOINTS], int *iterations, const ffm_robot_model *m, const double base_pos[3],
                    const double base_quat[4], const double target_pos[3], const double target_quat[4],
                    const double q_seed[FFM_NUM_JOINTS], int max_iterations, double tolerance);
/* A 32-bit identity of the controller (name, gains, the model's URDF CRC): what health's policy_hash
 * carries when a baseline flies. */
uint32_t ffm_baseline_identity(const ffm_baseline *c);
const char *ffm_controller_name(int kind);   /* "mlp", "pd-ik", "resolved-rate", "hold-avoid"; NULL when unknown */
int ffm_controller_from_name(const char *name);   /* FFM_CONTROLLER_*, or -1 */

/* For Python (ctypes): the struct's size, so a caller can own one without mirroring it. */
size_t ffm_baseline_size(void);

#endif
