#include "episode_metrics.hpp"

#include <algorithm>

#include "geometry.hpp"

namespace ffm {

void EpisodeMetrics::observe(const Simulator& sim) {
  EpisodeResult& r = result_;
  const double d = (sim.target_pos() - sim.ee_pos()).norm();
  const double theta_deg = orientation_error(sim.target_quat(), sim.ee_quat()) * 180.0 / M_PI;
  const bool inside = d < region_.d0 && theta_deg < region_.theta0_deg;
  r.min_distance_m = std::min(r.min_distance_m, d);
  r.min_orientation_error_deg = std::min(r.min_orientation_error_deg, theta_deg);
  r.final_distance_m = d;
  r.final_orientation_error_deg = theta_deg;
  if (inside && !r.captured()) r.time_to_capture_s = sim.time();
  if (r.captured()) {
    ++r.ticks_after_entry;
    if (inside) ++r.ticks_in_region_after_entry;
    r.capture_hold_fraction = static_cast<double>(r.ticks_in_region_after_entry) / static_cast<double>(r.ticks_after_entry);
  }
  const Clearances c = sim.clearances();
  r.min_obstacle_clearance_m = std::min(r.min_obstacle_clearance_m, c.obstacle_min);
  r.min_target_clearance_m = std::min(r.min_target_clearance_m, c.target_min);
  r.min_self_clearance_m = std::min(r.min_self_clearance_m, c.self_min);
  if (c.self_min < 0.0) ++r.self_collisions;
  if (c.obstacle_min < 0.0) ++r.obstacle_collisions;
  double qd2 = 0.0;
  for (double v : sim.joint_vel()) qd2 += v * v;
  r.peak_joint_speed_sq = std::max(r.peak_joint_speed_sq, qd2);
  r.steps = sim.steps();
}

}  // namespace ffm
