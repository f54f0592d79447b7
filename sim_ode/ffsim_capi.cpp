// The C ABI over ffm::Simulator. Exceptions never cross it: they become error codes and a message.
#include "ffsim.h"

#include <dlfcn.h>
#include <ode/ode.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "ffsim_internal.hpp"
#include "scenario_file.hpp"

using ffm::Joints;

// The C enum mirrors ffm::Verdict: one definition of the numbers, checked here.
static_assert(static_cast<int>(ffm::Verdict::kNoCapture) == FFSIM_VERDICT_NO_CAPTURE, "verdict mirror");
static_assert(static_cast<int>(ffm::Verdict::kLeftRegion) == FFSIM_VERDICT_LEFT_REGION, "verdict mirror");
static_assert(static_cast<int>(ffm::Verdict::kCollision) == FFSIM_VERDICT_COLLISION, "verdict mirror");
static_assert(static_cast<int>(ffm::Verdict::kCaptured) == FFSIM_VERDICT_CAPTURED, "verdict mirror");
static_assert(static_cast<int>(ffm::Verdict::kDocked) == FFSIM_VERDICT_DOCKED, "verdict mirror");
// The C sizes mirror the robot model's (ffm::self_collision_pairs() is the pair list's one definition).
static_assert(ffm::kNumSelfPairs == FFSIM_NUM_SELF_PAIRS, "FFSIM_NUM_SELF_PAIRS mirrors ffm::kNumSelfPairs");
static_assert(ffm::kNumBodies == FFSIM_NUM_LINKS, "FFSIM_NUM_LINKS mirrors ffm::kNumBodies");

namespace {

void write_err(char* err, size_t len, const std::string& msg) {
  if (err && len > 0) std::snprintf(err, len, "%s", msg.c_str());
}

std::string default_urdf_path() {
  if (const char* env = std::getenv("FFSIM_URDF")) return env;
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&ffsim_abi_version), &info) && info.dli_fname) {
    std::string lib = info.dli_fname;                       // <root>/build*/lib/libffsim.so
    const auto slash = lib.find_last_of('/');
    const std::string dir = slash == std::string::npos ? "." : lib.substr(0, slash);
    return dir + "/../../sim_ode/robot/ffm_arm.urdf";
  }
  return "sim_ode/robot/ffm_arm.urdf";
}

template <class F>
int guarded(ffsim* sim, F&& f) {
  if (!sim) return FFSIM_EINVAL;
  try {
    f();
    return FFSIM_OK;
  } catch (const std::invalid_argument& e) {
    sim->error = e.what();
    return FFSIM_EINVAL;
  } catch (const std::exception& e) {
    sim->error = e.what();
    return FFSIM_EINTERNAL;
  }
}

void put3(double* out, const ffm::Vec3& v) { for (int i = 0; i < 3; ++i) out[i] = v[i]; }
void put4(double* out, const ffm::Quat& q) { out[0] = q.w(); out[1] = q.x(); out[2] = q.y(); out[3] = q.z(); }

void from_scenario(const ffm::Scenario& s, ffsim_scenario* out) {
  for (int j = 0; j < FFSIM_NUM_JOINTS; ++j) out->initial_joint_pos[j] = s.initial_joint_pos[j];
  put3(out->target_pos, s.target_pos);
  put4(out->target_quat, s.target_quat.normalized());
  put3(out->target_lin_vel, s.target_lin_vel);
  put3(out->target_ang_vel, s.target_ang_vel);
  put3(out->obstacle_pos, s.obstacle_pos);
  out->target_radius = s.target_radius;
  out->obstacle_radius = s.obstacle_radius;
}

}  // namespace

ffm::SimConfig ffsim_to_config(const ffsim_config& c) {
  ffm::SimConfig out;
  out.control_dt = c.control_dt;
  out.max_substep = c.max_substep;
  out.sensor.noise_on = c.noise_on != 0;
  out.sensor.noise_amplitude = c.noise_amplitude;
  out.sensor.ee_relative = c.noise_ee_relative != 0;
  return out;
}

ffm::Scenario ffsim_to_scenario(const ffsim_scenario& s) {
  ffm::Scenario out;
  for (int j = 0; j < FFSIM_NUM_JOINTS; ++j) out.initial_joint_pos[j] = s.initial_joint_pos[j];
  out.target_pos = ffm::Vec3(s.target_pos[0], s.target_pos[1], s.target_pos[2]);
  out.target_quat = ffm::Quat(s.target_quat[0], s.target_quat[1], s.target_quat[2], s.target_quat[3]);
  out.target_lin_vel = ffm::Vec3(s.target_lin_vel[0], s.target_lin_vel[1], s.target_lin_vel[2]);
  out.target_ang_vel = ffm::Vec3(s.target_ang_vel[0], s.target_ang_vel[1], s.target_ang_vel[2]);
  out.obstacle_pos = ffm::Vec3(s.obstacle_pos[0], s.obstacle_pos[1], s.obstacle_pos[2]);
  out.target_radius = s.target_radius;
  out.obstacle_radius = s.obstacle_radius;
  return out;
}

extern "C" {

int ffsim_abi_version(void) { return FFSIM_ABI_VERSION; }
double ffsim_default_substep(void) { return ffm::SimConfig{}.max_substep; }

void ffsim_default_config(ffsim_config* out) {
  if (!out) return;
  const ffm::SimConfig d;
  out->control_dt = d.control_dt;
  out->max_substep = d.max_substep;
  out->noise_on = d.sensor.noise_on;
  out->noise_amplitude = d.sensor.noise_amplitude;
  out->noise_ee_relative = d.sensor.ee_relative;
  const ffm::VerdictThresholds t;
  out->capture_d0 = t.capture_d0_m;
  out->capture_theta0_deg = t.capture_theta0_deg;
}

void ffsim_default_verdict_config(ffsim_verdict_config* out) {
  if (!out) return;
  const ffm::VerdictThresholds t;
  out->capture_d0_m = t.capture_d0_m;
  out->capture_theta0_deg = t.capture_theta0_deg;
  out->strict_d_m = t.strict_d_m;
  out->strict_theta_deg = t.strict_theta_deg;
  out->strict_hold_s = t.strict_hold_s;
}

const char* ffsim_verdict_name(int verdict) {
  switch (verdict) {
    case FFSIM_VERDICT_NO_CAPTURE: return "NO_CAPTURE";
    case FFSIM_VERDICT_LEFT_REGION: return "LEFT_REGION";
    case FFSIM_VERDICT_COLLISION: return "COLLISION";
    case FFSIM_VERDICT_CAPTURED: return "CAPTURED";
    case FFSIM_VERDICT_DOCKED: return "DOCKED";
    default: return nullptr;
  }
}

void ffsim_default_scenario(ffsim_scenario* out) {
  if (out) from_scenario(ffm::Scenario{}, out);
}

ffsim* ffsim_create(const char* urdf_path, const ffsim_config* config, char* err, size_t err_len) {
  try {
    ffsim_config c;
    ffsim_default_config(&c);
    if (config) c = *config;
    const std::string path = urdf_path ? urdf_path : default_urdf_path();
    auto sim = std::make_unique<ffsim>();
    sim->model = ffm::load_urdf(path);
    if (!(c.capture_d0 > 0.0) || !(c.capture_d0 <= 10.0) || !(c.capture_theta0_deg > 0.0) || !(c.capture_theta0_deg <= 180.0)) {
      throw std::invalid_argument("config capture_d0 must be in (0, 10] m and capture_theta0_deg in (0, 180]");
    }
    sim->sim = std::make_unique<ffm::Simulator>(sim->model, ffsim_to_config(c));
    ffm::VerdictThresholds t;
    t.capture_d0_m = c.capture_d0;
    t.capture_theta0_deg = c.capture_theta0_deg;
    sim->metrics = ffm::EpisodeMetrics(t);
    sim->metrics.observe(*sim->sim);
    return sim.release();
  } catch (const std::exception& e) {
    write_err(err, err_len, e.what());
    return nullptr;
  }
}

void ffsim_destroy(ffsim* sim) { delete sim; }
const char* ffsim_last_error(const ffsim* sim) { return sim ? sim->error.c_str() : "null simulator handle"; }

int ffsim_reset(ffsim* sim, const ffsim_scenario* scenario, uint64_t seed) {
  return guarded(sim, [&] {
    ffsim_scenario s;
    ffsim_default_scenario(&s);
    if (scenario) s = *scenario;
    sim->sim->reset(ffsim_to_scenario(s), seed);
    sim->metrics.reset();
    sim->metrics.observe(*sim->sim);
  });
}

int ffsim_load_scenario_file(const char* path, ffsim_scenario* out, char* err, size_t err_len) {
  if (!path || !out) return FFSIM_EINVAL;
  try {
    ffm::Scenario s;
    ffm::apply_scenario_file(path, &s);
    from_scenario(s, out);
    return FFSIM_OK;
  } catch (const std::exception& e) {
    write_err(err, err_len, e.what());
    return FFSIM_EINVAL;
  }
}

int ffsim_step(ffsim* sim, const double torque[FFSIM_NUM_JOINTS]) { return ffsim_step_delayed(sim, torque, 0.0); }

int ffsim_step_delayed(ffsim* sim, const double torque[FFSIM_NUM_JOINTS], double delay_s) {
  if (!torque) return FFSIM_EINVAL;
  return guarded(sim, [&] {
    Joints u;
    for (int j = 0; j < FFSIM_NUM_JOINTS; ++j) u[j] = torque[j];
    sim->sim->step_delayed(u, delay_s);
    sim->metrics.observe(*sim->sim);
  });
}

int ffsim_step_many(ffsim* const* sims, int n, const double* torques, int n_threads) {
  if (!sims || !torques || n < 0) return FFSIM_EINVAL;
  for (int i = 0; i < n; ++i) if (!sims[i]) return FFSIM_EINVAL;
  std::vector<int> rc(n, FFSIM_OK);
  auto work = [&](int first, int stride) {
    // ODE keeps per-thread working memory; a thread must allocate it before its first dWorldStep.
    if (first != 0) dAllocateODEDataForThread(dAllocateMaskAll);
    for (int i = first; i < n; i += stride) rc[i] = ffsim_step(sims[i], torques + 6 * i);
    if (first != 0) dCleanupODEAllDataForThread();
  };
  const int threads = std::max(1, std::min(n_threads, n));
  if (threads == 1) {
    work(0, 1);
  } else {
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(work, t, threads);
    work(0, threads);
    for (auto& th : pool) th.join();
  }
  for (int r : rc) if (r != FFSIM_OK) return r;
  return FFSIM_OK;
}

int ffsim_get_state(const ffsim* sim, ffsim_state* out) {
  if (!sim || !out) return FFSIM_EINVAL;
  const ffm::Simulator& s = *sim->sim;
  out->sim_time[0] = s.time();
  out->step[0] = static_cast<double>(s.steps());
  put3(out->base_pos, s.base_pos());
  put4(out->base_quat, s.base_quat());
  put3(out->base_lin_vel, s.base_lin_vel());
  put3(out->base_ang_vel, s.base_ang_vel());
  const Joints q = s.joint_pos(), qd = s.joint_vel();
  for (int j = 0; j < FFSIM_NUM_JOINTS; ++j) {
    out->joint_pos[j] = q[j];
    out->joint_vel[j] = qd[j];
    out->applied_torque[j] = s.applied_torque()[j];
  }
  put3(out->ee_pos, s.ee_pos());
  put4(out->ee_quat, s.ee_quat());
  put3(out->ee_lin_vel, s.ee_lin_vel());
  put3(out->ee_ang_vel, s.ee_ang_vel());
  put3(out->target_pos, s.target_pos());
  put4(out->target_quat, s.target_quat());
  put3(out->target_lin_vel, s.scenario().target_lin_vel);
  put3(out->target_ang_vel, s.scenario().target_ang_vel);
  put3(out->obstacle_pos, s.obstacle_pos());
  return FFSIM_OK;
}

int ffsim_get_measured(const ffsim* sim, ffsim_state* out) {
  const int rc = ffsim_get_state(sim, out);
  if (rc != FFSIM_OK) return rc;
  put3(out->target_pos, sim->sim->measured_target_pos());
  put4(out->target_quat, sim->sim->measured_target_quat());
  put3(out->obstacle_pos, sim->sim->measured_obstacle_pos());
  return FFSIM_OK;
}

int ffsim_get_clearances(const ffsim* sim, ffsim_clearances* out) {
  if (!sim || !out) return FFSIM_EINVAL;
  const ffm::Clearances c = sim->sim->clearances();
  out->self_min = c.self_min;
  out->self_pair_a = c.self_pair_a;
  out->self_pair_b = c.self_pair_b;
  out->obstacle_min = c.obstacle_min;
  out->obstacle_link = c.obstacle_link;
  out->target_min = c.target_min;
  out->target_link = c.target_link;
  for (int i = 0; i < FFSIM_NUM_SELF_PAIRS; ++i) out->self_pairs[i] = c.self_pairs[i];
  for (int i = 0; i < FFSIM_NUM_LINKS; ++i) {
    out->obstacle_per_link[i] = c.obstacle_per_link[i];
    out->target_per_link[i] = c.target_per_link[i];
  }
  return FFSIM_OK;
}

int ffsim_get_episode_result(const ffsim* sim, ffsim_episode_result* out) {
  if (!sim || !out) return FFSIM_EINVAL;
  const ffm::EpisodeResult& r = sim->metrics.result();
  out->steps = r.steps;
  out->min_distance_m = r.min_distance_m;
  out->min_orientation_error_deg = r.min_orientation_error_deg;
  out->time_to_capture_s = r.time_to_capture_s;
  out->ticks_after_entry = r.ticks_after_entry;
  out->ticks_in_region_after_entry = r.ticks_in_region_after_entry;
  out->capture_hold_fraction = r.capture_hold_fraction;
  out->min_obstacle_clearance_m = r.min_obstacle_clearance_m;
  out->min_target_clearance_m = r.min_target_clearance_m;
  out->min_self_clearance_m = r.min_self_clearance_m;
  out->self_collisions = r.self_collisions;
  out->obstacle_collisions = r.obstacle_collisions;
  out->peak_joint_speed_sq = r.peak_joint_speed_sq;
  out->final_distance_m = r.final_distance_m;
  out->final_orientation_error_deg = r.final_orientation_error_deg;
  out->collision = r.collision;
  out->paper_captured = r.captured();
  out->paper_held = r.paper_held;
  out->paper_success = r.paper_success;
  out->paper_longest_hold_s = r.paper.longest_s;
  out->strict_time_to_capture_s = r.strict.first_entry_s;
  out->strict_longest_hold_s = r.strict.longest_s;
  out->strict_success = r.strict_success;
  out->verdict = static_cast<int32_t>(r.verdict);
  const ffm::VerdictThresholds& t = sim->metrics.thresholds();
  out->thresholds = ffsim_verdict_config{t.capture_d0_m, t.capture_theta0_deg, t.strict_d_m, t.strict_theta_deg, t.strict_hold_s};
  return FFSIM_OK;
}

size_t ffsim_sizeof(const char* name) {
  if (!name) return 0;
  const std::string n = name;
  if (n == "config") return sizeof(ffsim_config);
  if (n == "scenario") return sizeof(ffsim_scenario);
  if (n == "state") return sizeof(ffsim_state);
  if (n == "clearances") return sizeof(ffsim_clearances);
  if (n == "episode_result") return sizeof(ffsim_episode_result);
  if (n == "capsule") return sizeof(ffsim_capsule);
  if (n == "verdict_config") return sizeof(ffsim_verdict_config);
  return 0;
}

int ffsim_get_capsule(const ffsim* sim, int link, ffsim_capsule* out) {
  if (!sim || !out || link < 1 || link >= FFSIM_NUM_LINKS) return FFSIM_EINVAL;
  const ffm::Capsule_world c = sim->sim->link_capsule(link);
  put3(out->p0, c.p0);
  put3(out->p1, c.p1);
  out->radius = c.radius;
  return FFSIM_OK;
}

int ffsim_get_link_com(const ffsim* sim, int link, double out[3]) {
  if (!sim || !out || link < 0 || link >= FFSIM_NUM_LINKS) return FFSIM_EINVAL;
  put3(out, sim->sim->link_com(link));
  return FFSIM_OK;
}

int ffsim_get_momentum(const ffsim* sim, double linear[3], double angular[3]) {
  if (!sim || !linear || !angular) return FFSIM_EINVAL;
  put3(linear, sim->sim->linear_momentum());
  put3(angular, sim->sim->angular_momentum());
  return FFSIM_OK;
}

double ffsim_kinetic_energy(const ffsim* sim) { return sim ? sim->sim->kinetic_energy() : 0.0; }
int ffsim_substeps_per_step(const ffsim* sim) { return sim ? sim->sim->substeps_per_step() : FFSIM_EINVAL; }
int64_t ffsim_nonfinite_torques(const ffsim* sim) { return sim ? sim->sim->nonfinite_torques() : int64_t{FFSIM_EINVAL}; }
double ffsim_effort_limit(const ffsim* sim, int joint) {
  if (!sim || joint < 0 || joint >= FFSIM_NUM_JOINTS) return 0.0;
  return sim->model.joints[joint].effort_limit;
}

#define FFSIM_FIELD_ENTRY(name, n) {#name, n},
static const struct { const char* name; int count; } kStateFields[] = {FFSIM_STATE_FIELDS(FFSIM_FIELD_ENTRY)};
#undef FFSIM_FIELD_ENTRY

int ffsim_state_num_fields(void) { return static_cast<int>(sizeof kStateFields / sizeof kStateFields[0]); }

int ffsim_state_field(int index, const char** name, int* offset_doubles, int* count) {
  if (index < 0 || index >= ffsim_state_num_fields() || !name || !offset_doubles || !count) return FFSIM_EINVAL;
  int offset = 0;
  for (int i = 0; i < index; ++i) offset += kStateFields[i].count;
  *name = kStateFields[index].name;
  *offset_doubles = offset;
  *count = kStateFields[index].count;
  return FFSIM_OK;
}

int ffsim_self_pair_count(void) { return ffm::kNumSelfPairs; }

int ffsim_self_pair(int index, int* a, int* b) {
  if (!a || !b || index < 0 || index >= ffm::kNumSelfPairs) return FFSIM_EINVAL;
  const auto& pair = ffm::self_collision_pairs()[static_cast<size_t>(index)];
  *a = pair[0];
  *b = pair[1];
  return FFSIM_OK;
}

}  // extern "C"
