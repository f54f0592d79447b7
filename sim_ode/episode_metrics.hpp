// The episode's result and its verdict, accumulated step by step from the simulator's truth. One
// definition, used by the simulator node (episode END events and --result-json) and, through the C ABI,
// by the Gymnasium env, evaluation and every report. Thresholds: sim_ode/verdict.conf, compiled in
// (ffsim_verdict_config.h is generated from it at build time by verdict-gen).
#pragma once
#include <cmath>
#include <cstdint>

#include "ffsim_verdict_config.h"
#include "sim.hpp"

namespace ffm {

struct VerdictThresholds {
  double capture_d0_m = FFSIM_VERDICT_CAPTURE_D0_M;              // paper region: d < d0 ...
  double capture_theta0_deg = FFSIM_VERDICT_CAPTURE_THETA0_DEG;  // ... and theta < theta0 (Eq. 25)
  double strict_d_m = FFSIM_VERDICT_STRICT_D_M;                  // strict: d <= strict_d ...
  double strict_theta_deg = FFSIM_VERDICT_STRICT_THETA_DEG;      // ... and theta <= strict_theta
  double strict_hold_s = FFSIM_VERDICT_STRICT_HOLD_S;            // held without a break this long
};
// Throws std::invalid_argument naming the field.
void validate(const VerdictThresholds& t);

// The named verdict; the numbers are those of ffsim.h's FFSIM_VERDICT_* (checked there at compile time).
// verdict >= kCaptured <=> paper_success; verdict == kDocked <=> paper_success && strict_success.
enum class Verdict : int32_t { kNoCapture = 0, kLeftRegion = 1, kCollision = 2, kCaptured = 3, kDocked = 4 };

// A hold is the time from the first to the last of consecutive steps inside (one step alone: 0 s).
struct HoldTracker {
  double first_entry_s = -1.0;   // first step inside; -1 when never
  double run_start_s = -1.0;     // start of the current run inside; -1 when outside now
  double longest_s = 0.0;        // longest run so far
  bool inside_now = false;
  void observe(bool inside, double t);
};

struct EpisodeResult {
  int64_t steps = 0;
  double min_distance_m = INFINITY;
  double min_orientation_error_deg = INFINITY;
  double time_to_capture_s = -1.0;       // first time inside the paper region; -1 when never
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
  // the verdict (updated at every step: read it at the episode's end)
  HoldTracker paper, strict;
  bool collision = false;                // self_collisions > 0 || obstacle_collisions > 0
  bool paper_held = false;               // entered the paper region and inside at every step since
  bool paper_success = false;            // paper_held && !collision
  bool strict_success = false;           // strict.longest_s >= strict_hold_s && !collision
  Verdict verdict = Verdict::kNoCapture;
  bool captured() const { return time_to_capture_s >= 0.0; }
};

class EpisodeMetrics {
 public:
  explicit EpisodeMetrics(VerdictThresholds t = {}) : t_(t) { validate(t_); }
  void reset() { result_ = EpisodeResult{}; }
  // Call after reset() of the simulator and after every step (the initial state counts as step 0).
  void observe(const Simulator& sim);
  // The same rules on plain numbers: d (m), theta (deg), clearances (m), sum(qdot^2), at time t.
  void observe(double t, int64_t steps, double d, double theta_deg, double self_min, double obstacle_min,
               double target_min, double qd2);
  const EpisodeResult& result() const { return result_; }
  const VerdictThresholds& thresholds() const { return t_; }

 private:
  VerdictThresholds t_;
  EpisodeResult result_;
};

}  // namespace ffm
