#include "episode_metrics.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "geometry.hpp"

namespace ffm {

namespace {
// Steps are multiples of control_dt: a 1 s hold at 0.025 s is 40 intervals, whose float sum may fall a
// hair short of 1.0.
constexpr double kTimeEps = 1e-9;
}  // namespace

void validate(const VerdictThresholds& t) {
  auto check = [](double v, double lo, bool lo_open, double hi, const char* name) {
    if (!std::isfinite(v) || !(lo_open ? v > lo : v >= lo) || !(v <= hi)) {
      throw std::invalid_argument(std::string("verdict ") + name + " out of range: " + std::to_string(v));
    }
  };
  check(t.capture_d0_m, 0.0, true, 10.0, "capture_d0_m");
  check(t.capture_theta0_deg, 0.0, true, 180.0, "capture_theta0_deg");
  check(t.strict_d_m, 0.0, true, 10.0, "strict_d_m");
  check(t.strict_theta_deg, 0.0, true, 180.0, "strict_theta_deg");
  check(t.strict_hold_s, 0.0, false, 3600.0, "strict_hold_s");
}

void HoldTracker::observe(bool inside, double t) {
  if (inside) {
    if (first_entry_s < 0.0) first_entry_s = t;
    if (!inside_now) run_start_s = t;
    longest_s = std::max(longest_s, t - run_start_s);
  } else {
    run_start_s = -1.0;
  }
  inside_now = inside;
}

void EpisodeMetrics::observe(const Simulator& sim) {
  const double d = (sim.target_pos() - sim.ee_pos()).norm();
  const double theta_deg = orientation_error(sim.target_quat(), sim.ee_quat()) * 180.0 / M_PI;
  const Clearances c = sim.clearances();
  double qd2 = 0.0;
  for (double v : sim.joint_vel()) qd2 += v * v;
  observe(sim.time(), sim.steps(), d, theta_deg, c.self_min, c.obstacle_min, c.target_min, qd2);
}

void EpisodeMetrics::observe(double t, int64_t steps, double d, double theta_deg, double self_min, double obstacle_min,
                             double target_min, double qd2) {
  EpisodeResult& r = result_;
  // NaN compares false everywhere: a non-finite pose is outside, a non-finite clearance a collision.
  const bool inside = d < t_.capture_d0_m && theta_deg < t_.capture_theta0_deg;
  const bool inside_strict = d <= t_.strict_d_m && theta_deg <= t_.strict_theta_deg;
  r.min_distance_m = std::min(r.min_distance_m, d);
  r.min_orientation_error_deg = std::min(r.min_orientation_error_deg, theta_deg);
  r.final_distance_m = d;
  r.final_orientation_error_deg = theta_deg;
  if (inside && !r.captured()) r.time_to_capture_s = t;
  if (r.captured()) {
    ++r.ticks_after_entry;
    if (inside) ++r.ticks_in_region_after_entry;
    r.capture_hold_fraction = static_cast<double>(r.ticks_in_region_after_entry) / static_cast<double>(r.ticks_after_entry);
  }
  r.paper.observe(inside, t);
  r.strict.observe(inside_strict, t);
  r.min_obstacle_clearance_m = std::min(r.min_obstacle_clearance_m, obstacle_min);
  r.min_target_clearance_m = std::min(r.min_target_clearance_m, target_min);
  r.min_self_clearance_m = std::min(r.min_self_clearance_m, self_min);
  if (!(self_min >= 0.0)) ++r.self_collisions;
  if (!(obstacle_min >= 0.0)) ++r.obstacle_collisions;
  r.peak_joint_speed_sq = std::max(r.peak_joint_speed_sq, qd2);
  if (!std::isfinite(qd2)) r.peak_joint_speed_sq = qd2;  // a non-finite speed is reported, not hidden by max
  r.steps = steps;

  r.collision = r.self_collisions > 0 || r.obstacle_collisions > 0;
  r.paper_held = r.captured() && r.ticks_in_region_after_entry == r.ticks_after_entry;
  r.paper_success = r.paper_held && !r.collision;
  r.strict_success = r.strict.first_entry_s >= 0.0 && r.strict.longest_s >= t_.strict_hold_s - kTimeEps && !r.collision;
  if (r.collision) r.verdict = Verdict::kCollision;
  else if (!r.captured()) r.verdict = Verdict::kNoCapture;
  else if (!r.paper_held) r.verdict = Verdict::kLeftRegion;
  else r.verdict = r.strict_success ? Verdict::kDocked : Verdict::kCaptured;
}

}  // namespace ffm
