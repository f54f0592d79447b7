// The episode's result, accumulated step by step from the simulator's truth. One definition, used by
// the simulator node (episode END events, hence summary.json) and, through the C ABI, by evaluation.
#pragma once
#include <cmath>

#include "sim.hpp"

namespace ffm {

struct CaptureRegion {          // the paper's capture range (d0, theta0), Eq. 25
  double d0 = 0.2;              // m
  double theta0_deg = 30.0;     // deg
};

struct EpisodeResult {
  int64_t steps = 0;
  double min_distance_m = INFINITY;
  double min_orientation_error_deg = INFINITY;
  double time_to_capture_s = -1.0;       // first time inside the region; -1 when never
  int64_t ticks_after_entry = 0;         // steps from the first entry on, the entry included
  int64_t ticks_in_region_after_entry = 0;
  double capture_hold_fraction = 0.0;    // ticks_in_region_after_entry / ticks_after_entry (0 when never)
  double min_obstacle_clearance_m = INFINITY;
  double min_target_clearance_m = INFINITY;   // bodies other than link 6
  double min_self_clearance_m = INFINITY;
  int64_t self_collisions = 0;           // steps with a non-adjacent pair clearance < 0
  int64_t obstacle_collisions = 0;       // steps with obstacle clearance < 0
  double peak_joint_speed_sq = 0.0;      // max over steps of sum(qdot^2), rad^2/s^2
  double final_distance_m = INFINITY;
  double final_orientation_error_deg = INFINITY;
  bool captured() const { return time_to_capture_s >= 0.0; }
};

class EpisodeMetrics {
 public:
  explicit EpisodeMetrics(CaptureRegion region = {}) : region_(region) {}
  void reset() { result_ = EpisodeResult{}; }
  // Call after reset() of the simulator and after every step (the initial state counts as step 0).
  void observe(const Simulator& sim);
  const EpisodeResult& result() const { return result_; }
  const CaptureRegion& region() const { return region_; }

 private:
  CaptureRegion region_;
  EpisodeResult result_;
};

}  // namespace ffm
