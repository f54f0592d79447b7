/* ffsim: the free-floating simulator's plain C ABI, for Python (ctypes) and the LCM node.
 * World frame inertial, SI units, quaternions (w, x, y, z) with w >= 0.
 * Every call returns 0 on success or a negative FFSIM_E* code; the handle's last error text says why.
 * A handle is not thread-safe; distinct handles may be stepped from distinct threads. */
#ifndef FFSIM_H
#define FFSIM_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define FFSIM_NUM_JOINTS 6
#define FFSIM_NUM_LINKS 7          /* base + 6 arm links */
#define FFSIM_NUM_SELF_PAIRS 15    /* non-adjacent body pairs: ffsim_self_pair (checked at build time) */
#define FFSIM_ABI_VERSION 4         /* 2: the verdict in ffsim_episode_result; 3: ffsim_step_delayed;
                                       4: ffsim_self_pair_count, ffsim_self_pair */

enum { FFSIM_OK = 0, FFSIM_EINVAL = -1, FFSIM_EMODEL = -2, FFSIM_EINTERNAL = -3 };

typedef struct ffsim ffsim;

typedef struct {
  double control_dt;        /* s, default 0.025 */
  double max_substep;       /* s, dWorldStep size bound, (0, 1e-3]; default FFSIM_DEFAULT_SUBSTEP */
  int32_t noise_on;         /* sensor noise (paper case 3), default 0 */
  double noise_amplitude;   /* R ~ U[-a, a], default 0.1 */
  int32_t noise_ee_relative;/* 1: noise on EE-relative vectors (default), 0: on inertial values */
  double capture_d0;        /* m, paper capture region of the verdict, default capture_d0_m of verdict.conf */
  double capture_theta0_deg;/* deg, default capture_theta0_deg of verdict.conf */
} ffsim_config;

typedef struct {
  double initial_joint_pos[FFSIM_NUM_JOINTS];
  double target_pos[3];
  double target_quat[4];
  double target_lin_vel[3];
  double target_ang_vel[3];
  double obstacle_pos[3];
  double target_radius;
  double obstacle_radius;
} ffsim_scenario;

/* The state as a flat record of doubles; its field table (ffsim_state_field) lets bindings build the
 * same layout without a second hand-written copy. */
#define FFSIM_STATE_FIELDS(X) \
  X(sim_time, 1)              \
  X(step, 1)                  \
  X(base_pos, 3)              \
  X(base_quat, 4)             \
  X(base_lin_vel, 3)          \
  X(base_ang_vel, 3)          \
  X(joint_pos, 6)             \
  X(joint_vel, 6)             \
  X(ee_pos, 3)                \
  X(ee_quat, 4)               \
  X(ee_lin_vel, 3)            \
  X(ee_ang_vel, 3)            \
  X(target_pos, 3)            \
  X(target_quat, 4)           \
  X(target_lin_vel, 3)        \
  X(target_ang_vel, 3)        \
  X(obstacle_pos, 3)          \
  X(applied_torque, 6)

#define FFSIM_DECLARE_FIELD(name, n) double name[n];
typedef struct { FFSIM_STATE_FIELDS(FFSIM_DECLARE_FIELD) } ffsim_state;
#undef FFSIM_DECLARE_FIELD

typedef struct {
  double self_min;                 /* m, over non-adjacent pairs; < 0 is a self-collision */
  int32_t self_pair_a, self_pair_b;
  double obstacle_min;             /* m, any body against the obstacle sphere */
  int32_t obstacle_link;
  double target_min;               /* m, any body but link 6 against the target sphere */
  int32_t target_link;
  double self_pairs[FFSIM_NUM_SELF_PAIRS];
  double obstacle_per_link[FFSIM_NUM_LINKS];
  double target_per_link[FFSIM_NUM_LINKS];
} ffsim_clearances;

/* The verdict's thresholds. Their one home is sim_ode/verdict.conf, compiled in at build time
 * (ffsim_default_verdict_config); a handle's paper region comes from its ffsim_config (capture_d0,
 * capture_theta0_deg, which default to the same file), the strict rule from the file alone. */
typedef struct {
  double capture_d0_m;       /* paper capture: inside when d < capture_d0_m and theta < capture_theta0_deg */
  double capture_theta0_deg;
  double strict_d_m;         /* strict docking capture: inside when d <= strict_d_m and theta <= strict_theta_deg */
  double strict_theta_deg;
  double strict_hold_s;      /* ... held without a break for at least this long */
} ffsim_verdict_config;

/* The one named verdict of an episode (ffsim_episode_result.verdict). Collision wins over everything;
 * verdict >= FFSIM_VERDICT_CAPTURED <=> paper_success; == FFSIM_VERDICT_DOCKED <=> paper and strict success.
 * A zeroed result reads as a failure. */
enum {
  FFSIM_VERDICT_NO_CAPTURE = 0,   /* never entered the paper region, no collision */
  FFSIM_VERDICT_LEFT_REGION = 1,  /* entered the paper region, then left it, no collision */
  FFSIM_VERDICT_COLLISION = 2,    /* a step with a self-collision or an obstacle collision */
  FFSIM_VERDICT_CAPTURED = 3,     /* paper capture (entered and stayed in until the end), no collision */
  FFSIM_VERDICT_DOCKED = 4        /* paper capture and strict docking capture, no collision */
};

/* The episode's result and verdict, accumulated from the truth at reset and after every step
 * (episode_metrics.hpp). A hold is the time from the first to the last of consecutive steps inside. */
typedef struct {
  int64_t steps;
  double min_distance_m;
  double min_orientation_error_deg;
  double time_to_capture_s;         /* first time in the capture region; -1 when never */
  int64_t ticks_after_entry;
  int64_t ticks_in_region_after_entry;
  double capture_hold_fraction;     /* share of the steps from first entry on spent in the region */
  double min_obstacle_clearance_m;
  double min_target_clearance_m;
  double min_self_clearance_m;
  int64_t self_collisions;          /* steps with a non-adjacent pair clearance < 0 */
  int64_t obstacle_collisions;      /* steps with obstacle clearance < 0 */
  double peak_joint_speed_sq;       /* max of sum(qdot^2), rad^2/s^2 */
  double final_distance_m;
  double final_orientation_error_deg;
  /* the verdict (ABI 2) */
  int32_t collision;                /* self_collisions > 0 or obstacle_collisions > 0 */
  int32_t paper_captured;           /* entered the paper region: time_to_capture_s >= 0 */
  int32_t paper_held;               /* entered it and inside at every step since, to the episode's end */
  int32_t paper_success;            /* paper_held and no collision */
  double paper_longest_hold_s;      /* longest continuous stay in the paper region */
  double strict_time_to_capture_s;  /* first time inside the strict region; -1 when never */
  double strict_longest_hold_s;     /* longest continuous stay in the strict region */
  int32_t strict_success;           /* strict_longest_hold_s >= strict_hold_s and no collision */
  int32_t verdict;                  /* FFSIM_VERDICT_* */
  ffsim_verdict_config thresholds;  /* the thresholds this result was judged by */
} ffsim_episode_result;

typedef struct {
  double p0[3], p1[3];             /* segment ends, world */
  double radius;
} ffsim_capsule;

int ffsim_abi_version(void);
double ffsim_default_substep(void);
void ffsim_default_config(ffsim_config* out);
void ffsim_default_scenario(ffsim_scenario* out);   /* the paper's (SPEC section 4) */
void ffsim_default_verdict_config(ffsim_verdict_config* out);   /* sim_ode/verdict.conf, as built */
/* "NO_CAPTURE", "LEFT_REGION", "COLLISION", "CAPTURED", "DOCKED"; NULL for any other value. */
const char* ffsim_verdict_name(int verdict);

/* urdf_path NULL: the model installed beside the library (sim_ode/robot/ffm_arm.urdf). On failure
 * returns NULL and writes the reason into err (when non-NULL). */
ffsim* ffsim_create(const char* urdf_path, const ffsim_config* config, char* err, size_t err_len);
void ffsim_destroy(ffsim* sim);
const char* ffsim_last_error(const ffsim* sim);

int ffsim_reset(ffsim* sim, const ffsim_scenario* scenario, uint64_t seed);
int ffsim_step(ffsim* sim, const double torque[FFSIM_NUM_JOINTS]);
/* ffsim_step with the command taking effect delay_s into the step, rounded to whole substeps; until then the
 * torque applied over the previous step stays on (a plant that sees the command delay_s after the state it
 * answers was sampled). 0 <= delay_s < control_dt, else FFSIM_EINVAL; delay 0 is ffsim_step, bit for bit. */
int ffsim_step_delayed(ffsim* sim, const double torque[FFSIM_NUM_JOINTS], double delay_s);
/* Reads a scenario file (key = values lines, see sim_ode/scenarios/paper.scenario) over the defaults. */
int ffsim_load_scenario_file(const char* path, ffsim_scenario* out, char* err, size_t err_len);

/* Steps n independent simulators, torques row-major n x 6, on up to n_threads threads. */
int ffsim_step_many(ffsim* const* sims, int n, const double* torques, int n_threads);

int ffsim_get_state(const ffsim* sim, ffsim_state* out);     /* truth */
int ffsim_get_measured(const ffsim* sim, ffsim_state* out);  /* target and obstacle from the sensor model */
int ffsim_get_clearances(const ffsim* sim, ffsim_clearances* out);
int ffsim_get_episode_result(const ffsim* sim, ffsim_episode_result* out);
int ffsim_get_capsule(const ffsim* sim, int link, ffsim_capsule* out);   /* link 1..6 */
int ffsim_get_link_com(const ffsim* sim, int link, double out[3]);       /* link 0..6 */
int ffsim_get_momentum(const ffsim* sim, double linear[3], double angular[3]);
double ffsim_kinetic_energy(const ffsim* sim);
int ffsim_substeps_per_step(const ffsim* sim);
int64_t ffsim_nonfinite_torques(const ffsim* sim);
double ffsim_effort_limit(const ffsim* sim, int joint);

/* sizeof of each ABI struct, so a binding can refuse a layout it does not match. */
size_t ffsim_sizeof(const char* struct_name);   /* "config", "scenario", "state", "clearances", "episode_result", "capsule",
                                                  "verdict_config"; 0 if unknown */

int ffsim_state_num_fields(void);
int ffsim_state_field(int index, const char** name, int* offset_doubles, int* count);

/* The self-collision pairs the clearances and the verdict measure (ffsim_clearances.self_pairs[index] is
 * pair index): bodies *a < *b, 0 the base's box, 1..6 the links' capsules. Their one definition is
 * ffm::self_collision_pairs() (sim_ode/robot_model.hpp). ffsim_self_pair returns FFSIM_OK, or FFSIM_EINVAL
 * for a NULL a or b or an index outside [0, ffsim_self_pair_count()) (and writes nothing). */
int ffsim_self_pair_count(void);
int ffsim_self_pair(int index, int* a, int* b);

/* The independent reference (RK4 floating-base dynamics of the same URDF), for checks and studies:
 * from the simulator's current scenario at rest, integrate n_steps control steps of torques (n_steps x 6,
 * clamped like the simulator) with RK4 steps of at most rk4_dt, writing one ffsim_state per step
 * (n_steps + 1 rows, the initial state first; target and obstacle are the truth). */
int ffsim_reference_rollout(const ffsim* sim, const double* torques, int n_steps, double rk4_dt, ffsim_state* out);
/* Generalized Jacobian (Eq. 9, 6x6 row-major, TCP twist [v; w] from joint rates) at the simulator's
 * current joint angles and base attitude, computed by the reference model, and the base twist implied by
 * zero momentum for joint rates qd. */
int ffsim_reference_jacobian(const ffsim* sim, double out_jg[36]);
int ffsim_reference_base_twist(const ffsim* sim, const double qd[FFSIM_NUM_JOINTS], double out_twist[6]);
/* Joint-space inertia 6x6 at the current configuration: free-floating (generalized) and fixed-base. */
int ffsim_reference_joint_inertia(const ffsim* sim, double out_free[36], double out_fixed[36]);

#ifdef __cplusplus
}
#endif
#endif
