// The episode verdict (sim_ode/episode_metrics.hpp, ffsim.h): the paper capture (entered, then stayed in
// to the end), the strict docking capture (held >= strict_hold_s without a break), collisions, and
// non-finite inputs, on hand-made trajectories; then the C ABI over a real simulator, and its self pairs.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "episode_metrics.hpp"
#include "ffsim.h"
#include "robot_model.hpp"
#include "check.hpp"

namespace {

constexpr double kDt = 0.025;

struct Sample { double d, theta, self_min = 1.0, obstacle_min = 1.0; };

ffm::EpisodeResult fly(const std::vector<Sample>& xs) {
  ffm::EpisodeMetrics m;
  for (size_t k = 0; k < xs.size(); ++k) {
    const double t = static_cast<double>(k) * kDt;
    m.observe(t, static_cast<int64_t>(k), xs[k].d, xs[k].theta, xs[k].self_min, xs[k].obstacle_min, 1.0, 0.5);
  }
  return m.result();
}

std::vector<Sample> approach(int far, int strict_steps, int paper_steps_after) {
  std::vector<Sample> xs;
  for (int k = 0; k < far; ++k) xs.push_back({1.0, 90.0});
  for (int k = 0; k < strict_steps; ++k) xs.push_back({0.01, 1.0});
  for (int k = 0; k < paper_steps_after; ++k) xs.push_back({0.1, 10.0});
  return xs;
}

void thresholds_come_from_verdict_conf() {
  ffsim_verdict_config v;
  ffsim_default_verdict_config(&v);
  CHECK(v.capture_d0_m == 0.20 && v.capture_theta0_deg == 30.0);
  CHECK(v.strict_d_m == 0.05 && v.strict_theta_deg == 5.0 && v.strict_hold_s == 1.0);
  ffsim_config c;
  ffsim_default_config(&c);
  CHECK(c.capture_d0 == v.capture_d0_m && c.capture_theta0_deg == v.capture_theta0_deg);
  CHECK(ffsim_sizeof("verdict_config") == sizeof(ffsim_verdict_config));
  CHECK(ffsim_sizeof("episode_result") == sizeof(ffsim_episode_result));
  CHECK(ffsim_abi_version() == 4);
  CHECK(std::strcmp(ffsim_verdict_name(FFSIM_VERDICT_DOCKED), "DOCKED") == 0);
  CHECK(std::strcmp(ffsim_verdict_name(FFSIM_VERDICT_NO_CAPTURE), "NO_CAPTURE") == 0);
  CHECK(ffsim_verdict_name(5) == nullptr && ffsim_verdict_name(-1) == nullptr);
}

void enter_and_stay_is_captured_and_docked() {
  // 41 strict steps: 40 intervals of 0.025 s = 1.0 s (within float rounding), then paper-only to the end
  const ffm::EpisodeResult r = fly(approach(100, 41, 50));
  CHECK(r.captured() && std::fabs(r.time_to_capture_s - 100 * kDt) < 1e-12);
  CHECK(r.paper_held && r.paper_success && !r.collision);
  CHECK(std::fabs(r.paper.longest_s - 90 * kDt) < 1e-9);
  CHECK(std::fabs(r.strict.first_entry_s - 100 * kDt) < 1e-12);
  CHECK(std::fabs(r.strict.longest_s - 1.0) < 1e-9);
  CHECK(r.strict_success && r.verdict == ffm::Verdict::kDocked);
}

void a_strict_hold_one_step_short_is_not_docked() {
  const ffm::EpisodeResult r = fly(approach(100, 40, 50));   // 39 intervals: 0.975 s
  CHECK(r.paper_success && !r.strict_success && r.verdict == ffm::Verdict::kCaptured);
  CHECK(std::fabs(r.strict.longest_s - 0.975) < 1e-9);
}

void strict_hold_needs_no_break() {
  std::vector<Sample> xs = approach(10, 30, 0);
  xs.push_back({0.06, 1.0});                                 // one step out of the strict region
  for (int k = 0; k < 30; ++k) xs.push_back({0.01, 1.0});
  const ffm::EpisodeResult r = fly(xs);
  CHECK(!r.strict_success && r.paper_success && std::fabs(r.strict.longest_s - 29 * kDt) < 1e-9);
  // the strict bounds are inclusive: d == 0.05, theta == 5 is inside
  const ffm::EpisodeResult edge = fly(std::vector<Sample>(41, Sample{0.05, 5.0}));
  CHECK(edge.strict_success && edge.verdict == ffm::Verdict::kDocked);
}

void enter_and_leave_is_not_captured() {
  // what pd-ik does: in, out again before the end. Held 2 s in the strict region along the way.
  std::vector<Sample> xs = approach(50, 81, 0);
  for (int k = 0; k < 40; ++k) xs.push_back({0.5, 40.0});
  const ffm::EpisodeResult r = fly(xs);
  CHECK(r.captured() && !r.paper_held && !r.paper_success);
  CHECK(r.strict_success);                                   // the strict rule does not need the end
  CHECK(r.verdict == ffm::Verdict::kLeftRegion);
  CHECK(r.capture_hold_fraction < 1.0);
  // the paper bounds are strict: d == d0 is outside
  const ffm::EpisodeResult edge = fly(std::vector<Sample>(10, Sample{0.2, 10.0}));
  CHECK(!edge.captured() && edge.verdict == ffm::Verdict::kNoCapture);
}

void a_collision_fails_both_rules() {
  std::vector<Sample> xs = approach(10, 60, 10);
  xs[5].self_min = -0.001;
  ffm::EpisodeResult r = fly(xs);
  CHECK(r.collision && r.self_collisions == 1 && !r.paper_success && !r.strict_success);
  CHECK(r.verdict == ffm::Verdict::kCollision && r.paper_held);
  xs[5].self_min = 1.0;
  xs[70].obstacle_min = -1e-9;
  r = fly(xs);
  CHECK(r.collision && r.obstacle_collisions == 1 && r.verdict == ffm::Verdict::kCollision);
}

void non_finite_never_reads_as_success() {
  std::vector<Sample> xs = approach(10, 60, 10);
  xs.back().d = NAN;                                         // a NaN pose at the end: outside
  ffm::EpisodeResult r = fly(xs);
  CHECK(!r.paper_held && r.verdict == ffm::Verdict::kLeftRegion);
  xs.back().d = 0.1;
  xs[20].self_min = NAN;                                     // a NaN clearance: a collision
  r = fly(xs);
  CHECK(r.collision && r.verdict == ffm::Verdict::kCollision);
  CHECK(fly({}).verdict == ffm::Verdict::kNoCapture);        // nothing observed: a failure
  ffsim_episode_result zero;
  std::memset(&zero, 0, sizeof zero);
  CHECK(zero.verdict == FFSIM_VERDICT_NO_CAPTURE && !zero.paper_success && !zero.strict_success);
}

void the_c_abi_reports_the_same_verdict() {
  char err[256] = "";
  ffsim* sim = ffsim_create(nullptr, nullptr, err, sizeof err);
  if (!sim) { std::fprintf(stderr, "ffsim_create: %s\n", err); ++failures; return; }
  // target at the EE's start pose: inside both regions from step 0; zero torque keeps it there
  ffsim_scenario sc;
  ffsim_default_scenario(&sc);
  ffsim_state s;
  CHECK(ffsim_reset(sim, &sc, 0) == FFSIM_OK);
  CHECK(ffsim_get_state(sim, &s) == FFSIM_OK);
  std::memcpy(sc.target_pos, s.ee_pos, sizeof sc.target_pos);
  std::memcpy(sc.target_quat, s.ee_quat, sizeof sc.target_quat);
  CHECK(ffsim_reset(sim, &sc, 0) == FFSIM_OK);
  const double zero[6] = {0, 0, 0, 0, 0, 0};
  ffsim_episode_result r;
  for (int k = 0; k < 39; ++k) CHECK(ffsim_step(sim, zero) == FFSIM_OK);
  CHECK(ffsim_get_episode_result(sim, &r) == FFSIM_OK);
  CHECK(r.paper_captured && r.paper_held && r.paper_success && !r.collision && r.time_to_capture_s == 0.0);
  CHECK(r.strict_time_to_capture_s == 0.0 && !r.strict_success && r.verdict == FFSIM_VERDICT_CAPTURED);
  CHECK(ffsim_step(sim, zero) == FFSIM_OK);
  CHECK(ffsim_get_episode_result(sim, &r) == FFSIM_OK);
  CHECK(std::fabs(r.strict_longest_hold_s - 1.0) < 1e-9 && r.strict_success && r.verdict == FFSIM_VERDICT_DOCKED);
  CHECK(r.thresholds.strict_hold_s == 1.0 && r.thresholds.capture_d0_m == 0.2);
  // the paper scenario at rest never gets there
  ffsim_default_scenario(&sc);
  CHECK(ffsim_reset(sim, &sc, 0) == FFSIM_OK);
  for (int k = 0; k < 10; ++k) CHECK(ffsim_step(sim, zero) == FFSIM_OK);
  CHECK(ffsim_get_episode_result(sim, &r) == FFSIM_OK);
  CHECK(!r.paper_captured && r.verdict == FFSIM_VERDICT_NO_CAPTURE && r.strict_time_to_capture_s == -1.0);
  ffsim_destroy(sim);
}

// ffsim_self_pair hands out the simulator's own pairs (ffm::self_collision_pairs()), in the order of
// ffsim_clearances.self_pairs, and refuses a bad index or a NULL without writing anything.
void the_c_abi_hands_out_the_self_pairs() {
  CHECK(ffsim_self_pair_count() == FFSIM_NUM_SELF_PAIRS);
  CHECK(ffsim_self_pair_count() == static_cast<int>(ffm::self_collision_pairs().size()));
  int prev_a = -1, prev_b = -1;
  for (int k = 0; k < ffsim_self_pair_count(); ++k) {
    int a = -7, b = -7;
    CHECK(ffsim_self_pair(k, &a, &b) == FFSIM_OK);
    CHECK(a == ffm::self_collision_pairs()[static_cast<size_t>(k)][0]);
    CHECK(b == ffm::self_collision_pairs()[static_cast<size_t>(k)][1]);
    CHECK(0 <= a && a + 2 <= b && b < FFSIM_NUM_LINKS);
    CHECK(a > prev_a || (a == prev_a && b > prev_b));   // a = 0..6, then b: each pair once
    prev_a = a;
    prev_b = b;
  }
  int a = -7, b = -7;
  CHECK(ffsim_self_pair(0, &a, &b) == FFSIM_OK && a == 0 && b == 2);
  CHECK(ffsim_self_pair(FFSIM_NUM_SELF_PAIRS - 1, &a, &b) == FFSIM_OK && a == 4 && b == 6);
  a = b = -7;
  CHECK(ffsim_self_pair(-1, &a, &b) == FFSIM_EINVAL);
  CHECK(ffsim_self_pair(FFSIM_NUM_SELF_PAIRS, &a, &b) == FFSIM_EINVAL);
  CHECK(ffsim_self_pair(1 << 30, &a, &b) == FFSIM_EINVAL);
  CHECK(ffsim_self_pair(0, nullptr, &b) == FFSIM_EINVAL);
  CHECK(ffsim_self_pair(0, &a, nullptr) == FFSIM_EINVAL);
  CHECK(ffsim_self_pair(0, nullptr, nullptr) == FFSIM_EINVAL);
  CHECK(a == -7 && b == -7);
  // the closest pair the clearances name is the list's entry at the smallest self_pairs value
  char err[256] = "";
  ffsim* sim = ffsim_create(nullptr, nullptr, err, sizeof err);
  if (!sim) { std::fprintf(stderr, "ffsim_create: %s\n", err); ++failures; return; }
  ffsim_scenario sc;
  ffsim_default_scenario(&sc);
  const double poses[3][FFSIM_NUM_JOINTS] = {{0, 0, 0, 0, 0, 0}, {0.3, 2.6, 0, 0, 0, 0}, {0, 0.4, 0, 2.5, 0, 0}};
  for (const auto& q : poses) {
    std::memcpy(sc.initial_joint_pos, q, sizeof sc.initial_joint_pos);
    ffsim_clearances c;
    CHECK(ffsim_reset(sim, &sc, 0) == FFSIM_OK);
    CHECK(ffsim_get_clearances(sim, &c) == FFSIM_OK);
    int k_min = 0;
    for (int k = 1; k < FFSIM_NUM_SELF_PAIRS; ++k)
      if (c.self_pairs[k] < c.self_pairs[k_min]) k_min = k;
    CHECK(ffsim_self_pair(k_min, &a, &b) == FFSIM_OK && a == c.self_pair_a && b == c.self_pair_b);
    CHECK(c.self_pairs[k_min] == c.self_min);
  }
  ffsim_destroy(sim);
}

}  // namespace

int main() {
  thresholds_come_from_verdict_conf();
  enter_and_stay_is_captured_and_docked();
  a_strict_hold_one_step_short_is_not_docked();
  strict_hold_needs_no_break();
  enter_and_leave_is_not_captured();
  a_collision_fails_both_rules();
  non_finite_never_reads_as_success();
  the_c_abi_reports_the_same_verdict();
  the_c_abi_hands_out_the_self_pairs();
  return check_summary("test-verdict");
}
