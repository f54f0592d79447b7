// ffsim-node: the simulator as an LCM node. Publishes the robot state every control step (target and
// obstacle as the sensor model measured them), applies the joint command answering its state as a
// zero-order hold, holds zero torque when commands stop, and publishes one start and one end event per
// episode with the result and verdict (computed once, by the simulator, from the truth). Commands are
// judged against what this node published (sim_ode/command_inbox.hpp): the bus is not an authority.
// Lockstep: waits for the command answering each state (deterministic, as fast as possible).
// Real time: 40 Hz on the wall clock from absolute deadlines. State k is published at its period's release;
// the node waits for the command answering k until the compute budget (--compute-budget-ms), then steps with
// it: with no missed deadline the episode is the lockstep episode, bit for bit. A command not there by the
// budget is a counted deadline miss and the step holds the previous command (the inbox's hold rules).
// --actuation-delay-ms models what a plant would see of the computer's latency: each command takes effect
// that far into its step (fixed, or each step's measured latency), the previous torque on until then.
// Timing (CLOCK_MONOTONIC, latency_histogram.hpp): state -> command latency, step compute, release jitter,
// deadline misses and slips, per episode in the END event and in total on the end lines.
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/signalfd.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "checked_write.hpp"
#include "cli_parse.hpp"
#include "command_inbox.hpp"
#include "latency_histogram.hpp"
#include "ffm/episode_event_t.hpp"
#include "ffm_episode_event_t_fields.h"
#include "ffm_lcm_url.h"
#include "ffm_robot_state_t_fields.h"
#include "ffm/joint_command_t.hpp"
#include "ffm/robot_state_t.hpp"
#include "ffsim.h"

namespace {

const char* kUsage =
    "usage: ffsim-node [options]\n"
    "\n"
    "The free-floating simulator as an LCM node (channels FFM_STATE out, FFM_COMMAND in, FFM_EPISODE out).\n"
    "\n"
    "options:\n"
    "  --mode lockstep|realtime   lockstep waits for the command answering each state (default);\n"
    "                             realtime steps at 40 Hz on the wall clock with the newest command\n"
    "  --episodes N               episodes back to back, 0 = until stopped (default 1)\n"
    "  --seed N                   seed of the first episode's sensor noise; episode k uses seed + k (default 0)\n"
    "  --noise 0|1                sensor noise on target and obstacle (paper case 3) (default 0)\n"
    "  --noise-frame ee|inertial  noise on the EE-relative vectors, as a camera on the EE sees it (default),\n"
    "                             or on the inertial values (harsher: it does not shrink near the target)\n"
    "  --noise-amplitude A        R ~ U[-A, A] in Signal * (1 + R), 0 <= A < 1 (default 0.1)\n"
    "  --scenario FILE            scenario file (default: the paper's, sim_ode/scenarios/paper.scenario)\n"
    "  --substep S                ODE substep bound, s (default: the flight default)\n"
    "  --steps N                  control steps per episode (default 400 = 10 s)\n"
    "  --hold-steps N             realtime: hold the newest command at most N steps, then zero torque (default 3)\n"
    "  --compute-budget-ms MS     realtime: after publishing state k, wait this long (at most to the next release)\n"
    "                             for the command answering k, then step with it; not there by then: a counted\n"
    "                             deadline miss, and the step holds the previous command (default 5)\n"
    "  --actuation-delay-ms MS|measured\n"
    "                             model the plant's actuation delay: each step's command takes effect MS into the\n"
    "                             step (the previous torque stays on until then), 0 <= MS < 25; 'measured' (real\n"
    "                             time only): each step's own measured state->command latency. Shows what latency\n"
    "                             costs; with it a real-time episode is no longer the lockstep one (default 0: off)\n"
    "  --rt-priority N            run at SCHED_FIFO priority N (1-99) with memory locked (mlockall); needs root\n"
    "                             or CAP_SYS_NICE (refused -> a warning, normal scheduling)\n"
    "  --command-timeout-ms MS    lockstep: wait this long for an answer, then step with zero torque (default 500)\n"
    "  --startup-timeout-s S      lockstep: wait this long for the first command of an episode (default 20)\n"
    "  --lcm-url URL              (default udpm://239.255.76.67:7667?ttl=0: never leaves the host); parsed by\n"
    "                             lcmtypes/ffm_lcm_url.h: udpm:// only with a multicast group and exactly\n"
    "                             ?ttl=0 (ttl=05 is refused), or memq:// or file://\n"
    "  --state-channel NAME       channel of robot states out (default FFM_STATE)\n"
    "  --command-channel NAME     channel of joint commands in (default FFM_COMMAND)\n"
    "  --result-json PATH         after each episode, write every episode's END fields so far as a JSON list\n"
    "                             of objects (one per episode) to PATH, atomically (PATH.partial, fsync,\n"
    "                             rename); '[]' is written at start-up. PATH must be absent or a regular\n"
    "                             file. A launcher should trust this file, not the bus, for the verdict\n"
    "  --ready-fd N               write the line 'ready' to file descriptor N >= 3 (then close it) once the node\n"
    "                             has subscribed and is about to publish its first state: wait on this\n"
    "                             instead of sleeping\n"
    "  --quiet                    no progress line (the per-episode result line stays)\n"
    "  -h, --help                 this text\n"
    "\n"
    "A command is applied only when it answers a state this node published in the current episode and has\n"
    "not stepped past (lockstep: exactly the state it waits on; real time: within --hold-steps, never older\n"
    "than the newest taken), with finite torques within the joint bounds; every other command is counted\n"
    "by reason (from_future, stale, wrong_episode, non_finite, out_of_range) in the END event and the end line.\n"
    "Exit status: 0 when every episode ran (whatever its verdict), 2 on a bad option or a failure.\n";

using ffm_cli::die;

int64_t wall_us() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

int64_t mono_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

struct Options {
  bool realtime = false;
  int episodes = 1;
  uint64_t seed = 0;
  bool noise = false;
  bool noise_inertial = false;
  double noise_amplitude = 0.1;
  std::string scenario;
  double substep = 0.0;
  int steps = 400;
  int hold_steps = 3;
  double compute_budget_ms = 5.0;
  double actuation_delay_ms = 0.0;   // fixed modelled delay; ignored when actuation_delay_measured
  bool actuation_delay_measured = false;
  int rt_priority = 0;
  int command_timeout_ms = 500;
  double startup_timeout_s = 20.0;
  std::string url = "udpm://239.255.76.67:7667?ttl=0";
  std::string state_channel = "FFM_STATE", command_channel = "FFM_COMMAND";
  bool quiet = false;
  std::string result_json;
  int ready_fd = -1;
};

long parse_long(const std::string& opt, const std::string& v, long lo, long hi) {
  char* end = nullptr;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (end == v.c_str() || *end || x < lo || x > hi) die(opt + " needs an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + v + "'");
  return x;
}

double parse_double(const std::string& opt, const std::string& v) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (end == v.c_str() || *end || !std::isfinite(x)) die(opt + " needs a number, got '" + v + "'");
  return x;
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&] { return ffm_cli::option_value(argc, argv, &i); };
    if (a == "-h" || a == "--help") { std::fputs(kUsage, stdout); std::exit(0); }
    else if (a == "--mode") {
      const std::string m = value();
      if (m != "lockstep" && m != "realtime") die("--mode must be lockstep or realtime, got '" + m + "'");
      o.realtime = m == "realtime";
    }
    else if (a == "--episodes") o.episodes = static_cast<int>(parse_long(a, value(), 0, 1000000));
    else if (a == "--seed") o.seed = static_cast<uint64_t>(parse_long(a, value(), 0, 1L << 62));
    else if (a == "--noise") o.noise = parse_long(a, value(), 0, 1) == 1;
    else if (a == "--noise-frame") {
      const std::string f = value();
      if (f != "ee" && f != "inertial") die("--noise-frame must be ee or inertial, got '" + f + "'");
      o.noise_inertial = f == "inertial";
    }
    else if (a == "--noise-amplitude") {
      o.noise_amplitude = parse_double(a, value());
      if (!(o.noise_amplitude >= 0.0 && o.noise_amplitude < 1.0)) die("--noise-amplitude must be in [0, 1)");
    }
    else if (a == "--scenario") o.scenario = value();
    else if (a == "--substep") {
      o.substep = parse_double(a, value());
      if (!(o.substep > 0.0)) die("--substep must be > 0 s");
    }
    else if (a == "--steps") o.steps = static_cast<int>(parse_long(a, value(), 1, 1000000));
    else if (a == "--hold-steps") o.hold_steps = static_cast<int>(parse_long(a, value(), 0, 1000));
    else if (a == "--compute-budget-ms") {
      o.compute_budget_ms = parse_double(a, value());
      if (!(o.compute_budget_ms > 0.0 && o.compute_budget_ms <= 1000.0)) die("--compute-budget-ms must be in (0, 1000]");
    }
    else if (a == "--actuation-delay-ms") {
      const std::string v = value();
      if (v == "measured") {
        o.actuation_delay_measured = true;
      } else {
        o.actuation_delay_ms = parse_double(a, v);
        if (!(o.actuation_delay_ms >= 0.0 && o.actuation_delay_ms < 25.0)) die("--actuation-delay-ms must be 'measured' or in [0, 25), got '" + v + "'");
      }
    }
    else if (a == "--rt-priority") o.rt_priority = static_cast<int>(parse_long(a, value(), 1, 99));
    else if (a == "--command-timeout-ms") o.command_timeout_ms = static_cast<int>(parse_long(a, value(), 1, 600000));
    else if (a == "--startup-timeout-s") {
      o.startup_timeout_s = parse_double(a, value());
      if (!(o.startup_timeout_s > 0.0 && o.startup_timeout_s <= 3600.0)) die("--startup-timeout-s must be in (0, 3600]");
    }
    else if (a == "--lcm-url") o.url = value();
    else if (a == "--state-channel") o.state_channel = value();
    else if (a == "--command-channel") o.command_channel = value();
    else if (a == "--quiet") o.quiet = true;
    else if (a == "--result-json") {
      o.result_json = value();
      if (o.result_json.empty()) die("--result-json needs a path");
      const std::string why = ffm_io::refuse_target(o.result_json);
      if (!why.empty()) die("--result-json: " + why);
    }
    else if (a == "--ready-fd") {
      o.ready_fd = static_cast<int>(parse_long(a, value(), 3, 1 << 20));  // not stdin/stdout/stderr: it is closed
      if (fcntl(o.ready_fd, F_GETFD) == -1) die("--ready-fd " + std::to_string(o.ready_fd) + " is not an open file descriptor");
    }
    else die("unknown option '" + a + "' (see --help)");
  }
  if (o.actuation_delay_measured && !o.realtime) die("--actuation-delay-ms measured needs --mode realtime (lockstep has no latency to measure)");
  char why[256] = "";
  if (ffm_lcm_url_check(o.url.c_str(), nullptr, why, sizeof why) != 0) die(std::string("--lcm-url: ") + why);
  return o;
}

// The state copy is derived from the two field lists (ffsim.h's FFSIM_STATE_FIELDS and the message's,
// generated from robot_state_t.lcm): every array field of the message is copied from the ffsim_state
// field of the same name, sizes checked at compile time, and both lists must cover the same doubles.
#define FFSIM_NODE_COUNT(type, name, n) +n
#define FFSIM_NODE_STATE_COUNT(name, n) +n
static_assert(0 FFM_ROBOT_STATE_T_ARRAYS(FFSIM_NODE_COUNT) == 0 FFSIM_STATE_FIELDS(FFSIM_NODE_STATE_COUNT) - 2,
              "robot_state_t's arrays must be ffsim_state's fields but sim_time and step");
#undef FFSIM_NODE_COUNT
#undef FFSIM_NODE_STATE_COUNT

void fill_state(const ffsim_state& m, int32_t episode, int64_t seq, ffm::robot_state_t* out) {
  out->utime = wall_us();
  out->seq = seq;
  out->episode = episode;
  out->sim_time = m.sim_time[0];
#define FFSIM_NODE_COPY(type, name, n)                                                               \
  static_assert(sizeof(out->name) == sizeof(m.name) && sizeof(out->name) == (n) * sizeof(type),      \
                "robot_state_t." #name " and ffsim_state." #name " differ");                          \
  std::memcpy(out->name, m.name, sizeof out->name);
  FFM_ROBOT_STATE_T_ARRAYS(FFSIM_NODE_COPY)
#undef FFSIM_NODE_COPY
}

// SIGINT/SIGTERM arrive on a file descriptor: no handler, no global flag.
int open_signal_fd() {
  sigset_t mask;
  sigemptyset(&mask);
  sigaddset(&mask, SIGINT);
  sigaddset(&mask, SIGTERM);
  if (sigprocmask(SIG_BLOCK, &mask, nullptr) != 0) die("sigprocmask failed");
  const int fd = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
  if (fd < 0) die("signalfd failed");
  return fd;
}

bool stop_requested(int sfd) {
  signalfd_siginfo info;
  return read(sfd, &info, sizeof info) == static_cast<ssize_t>(sizeof info);
}

void json_value(std::string* out, double v) {
  if (!std::isfinite(v)) { *out += "null"; return; }  // JSON has no inf/nan: a reader sees a missing number
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  *out += buf;
}
void json_value(std::string* out, int64_t v) { *out += std::to_string(v); }
void json_value(std::string* out, int32_t v) { *out += std::to_string(v); }
void json_value(std::string* out, int8_t v) { *out += std::to_string(static_cast<int>(v)); }

// actuation_delay_mean_us (--actuation-delay-ms) is a study setting of this node, not a message field: the
// wire format (and every log flown before it) stays as it is.
std::string episode_json(const ffm::episode_event_t& e, double actuation_delay_mean_us) {
  std::string out = "  {";
  const char* sep = "";
  // every field of the event, from the list generated from episode_event_t.lcm
#define FFSIM_NODE_JSON_FIELD(type, name, n) \
  static_assert((n) == 1, "episode_event_t." #name ": arrays need a JSON list");  \
  out += sep;                                \
  out += "\"" #name "\": ";                 \
  json_value(&out, static_cast<type>(e.name)); \
  sep = ", ";
  FFM_EPISODE_EVENT_T_FIELDS(FFSIM_NODE_JSON_FIELD)
#undef FFSIM_NODE_JSON_FIELD
  out += ", \"verdict_name\": \"";
  const char* name = ffsim_verdict_name(e.verdict);
  out += name ? name : "UNKNOWN";
  out += "\", \"actuation_delay_mean_us\": ";
  json_value(&out, actuation_delay_mean_us);
  out += "}";
  return out;
}

// --result-json is a JSON array of one record per episode: "[]\n" before the first, then
// "[\n" + records joined by ",\n" + "\n]\n". The records live in the file, not in the node's memory (held
// in memory they grew the node by their 1.7 kB each: 0.7 MB of RSS over a 360-episode soak): each END
// rewrites the file atomically as the records it holds plus the new one, copied through a fixed buffer.
void start_results(const std::string& path) {
  if (path.empty()) return;
  std::string why;
  if (!ffm_io::write_file_atomic(path, "[]\n", &why)) die("--result-json: " + why);
}

void append_result(const std::string& path, const std::string& record) {
  if (path.empty()) return;
  const int in = ::open(path.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
  if (in < 0) die("--result-json: cannot reopen " + path + ": " + std::strerror(errno));
  struct stat st;
  char head[3] = {0, 0, 0}, tail[3] = {0, 0, 0};
  const bool read_ok = ::fstat(in, &st) == 0 && S_ISREG(st.st_mode) && st.st_size >= 3 &&
                       ::pread(in, head, 3, 0) == 3 && ::pread(in, tail, 3, st.st_size - 3) == 3;
  const bool none_yet = read_ok && st.st_size == 3 && std::memcmp(head, "[]\n", 3) == 0;
  if (!none_yet && !(read_ok && head[0] == '[' && head[1] == '\n' && std::memcmp(tail, "\n]\n", 3) == 0)) {
    ::close(in);
    die("--result-json: " + path + " is not the array this node wrote (changed by another process?)");
  }
  const off_t keep = none_yet ? 1 : st.st_size - 3;  // "[" or "[\n" + the records so far
  const std::string rest = (none_yet ? "\n" : ",\n") + record + "\n]\n";
  std::string why;
  const bool ok = ffm_io::write_file_atomic_with(path, [in, keep, &rest](int fd) {
    char buf[16384];
    for (off_t at = 0; at < keep;) {
      const ssize_t k = ::pread(in, buf, static_cast<size_t>(std::min<off_t>(keep - at, sizeof buf)), at);
      if (k < 0 && errno == EINTR) continue;
      if (k <= 0) { if (k == 0) errno = EIO; return false; }
      if (!ffm_io::write_all(fd, buf, static_cast<size_t>(k))) return false;
      at += k;
    }
    return ffm_io::write_all(fd, rest.data(), rest.size());
  }, &why);
  ::close(in);
  if (!ok) die("--result-json: " + why);
}

void fill_end(const ffsim_episode_result& r, const ffm_node::InboxCounts& c, ffm::episode_event_t* ev) {
  ev->steps = r.steps;
  ev->min_distance_m = r.min_distance_m;
  ev->min_orientation_error_deg = r.min_orientation_error_deg;
  ev->time_to_capture_s = r.time_to_capture_s;
  ev->capture_hold_fraction = r.capture_hold_fraction;
  ev->min_obstacle_clearance_m = r.min_obstacle_clearance_m;
  ev->self_collisions = static_cast<int32_t>(r.self_collisions);
  ev->peak_joint_speed_sq = r.peak_joint_speed_sq;
  ev->obstacle_collisions = r.obstacle_collisions;
  ev->min_self_clearance_m = r.min_self_clearance_m;
  ev->min_target_clearance_m = r.min_target_clearance_m;
  ev->final_distance_m = r.final_distance_m;
  ev->final_orientation_error_deg = r.final_orientation_error_deg;
  ev->collision = static_cast<int8_t>(r.collision != 0);
  ev->paper_captured = static_cast<int8_t>(r.paper_captured != 0);
  ev->paper_held = static_cast<int8_t>(r.paper_held != 0);
  ev->paper_success = static_cast<int8_t>(r.paper_success != 0);
  ev->paper_longest_hold_s = r.paper_longest_hold_s;
  ev->strict_time_to_capture_s = r.strict_time_to_capture_s;
  ev->strict_longest_hold_s = r.strict_longest_hold_s;
  ev->strict_success = static_cast<int8_t>(r.strict_success != 0);
  ev->verdict = static_cast<int8_t>(r.verdict);
  ev->capture_d0_m = r.thresholds.capture_d0_m;
  ev->capture_theta0_deg = r.thresholds.capture_theta0_deg;
  ev->strict_d_m = r.thresholds.strict_d_m;
  ev->strict_theta_deg = r.thresholds.strict_theta_deg;
  ev->strict_hold_s = r.thresholds.strict_hold_s;
  ev->commands_received = c.received;
  ev->commands_rejected_from_future = c.from_future;
  ev->commands_rejected_stale = c.stale;
  ev->commands_rejected_wrong_episode = c.wrong_episode;
  ev->commands_rejected_non_finite = c.non_finite;
  ev->commands_rejected_out_of_range = c.out_of_range;
}

// One episode's timing (or the run's, summed).
struct Timing {
  ffm_node::LatencyHistogram latency;   // state published -> the command answering it received
  ffm_node::StepHistogram compute;      // one ffsim_step
  ffm_node::LatencyHistogram jitter;    // real time: publish time - scheduled release
  int64_t misses = 0, first_miss = -1, slips = 0;
  int64_t delay_sum_ns = 0;             // --actuation-delay-ms: the modelled delays, summed over the steps
  int64_t delay_steps = 0;
  void clear() { latency.clear(); compute.clear(); jitter.clear(); misses = 0; first_miss = -1; slips = 0; delay_sum_ns = 0; delay_steps = 0; }
  double mean_delay_us() const {
    return delay_steps > 0 ? static_cast<double>(delay_sum_ns) / static_cast<double>(delay_steps) / 1000.0 : 0.0;
  }
  void add(const Timing& o) {
    latency.add(o.latency); compute.add(o.compute); jitter.add(o.jitter);
    misses += o.misses; slips += o.slips; delay_sum_ns += o.delay_sum_ns; delay_steps += o.delay_steps;
    if (first_miss < 0) first_miss = o.first_miss;
  }
};

void fill_timing(const Timing& t, double budget_us, ffm::episode_event_t* ev) {
  ev->compute_budget_us = budget_us;
  ev->deadline_misses = t.misses;
  ev->first_deadline_miss_seq = t.first_miss;
  ev->cycle_slips = t.slips;
  ev->state_to_command_p50_us = t.latency.percentile_us(0.50);
  ev->state_to_command_p99_us = t.latency.percentile_us(0.99);
  ev->state_to_command_p999_us = t.latency.percentile_us(0.999);
  ev->state_to_command_max_us = t.latency.max_us();
  ev->step_compute_p50_us = t.compute.percentile_us(0.50);
  ev->step_compute_p99_us = t.compute.percentile_us(0.99);
  ev->step_compute_p999_us = t.compute.percentile_us(0.999);
  ev->step_compute_max_us = t.compute.max_us();
  ev->release_jitter_p99_us = t.jitter.percentile_us(0.99);
  ev->release_jitter_max_us = t.jitter.max_us();
}

std::string timing_line(const Timing& t) {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "state->command p50 %.0f us, p99 %.0f us, p99.9 %.0f us, max %.0f us over %lld; step compute p50 %.0f us, "
                "p99 %.0f us, p99.9 %.0f us, max %.0f us; release jitter p99 %.0f us, max %.0f us; %lld deadline misses, %lld slips; modelled actuation delay mean %.0f us",
                t.latency.percentile_us(0.5), t.latency.percentile_us(0.99), t.latency.percentile_us(0.999), t.latency.max_us(),
                static_cast<long long>(t.latency.count()), t.compute.percentile_us(0.5), t.compute.percentile_us(0.99),
                t.compute.percentile_us(0.999), t.compute.max_us(), t.jitter.percentile_us(0.99), t.jitter.max_us(),
                static_cast<long long>(t.misses), static_cast<long long>(t.slips), t.mean_delay_us());
  return buf;
}

// A flight computer runs above everything else and never pages: ask for both.
void request_realtime(int priority) {
  if (priority <= 0) return;
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
    std::fprintf(stderr, "ffsim-node: warning: mlockall failed (%s); memory may page\n", std::strerror(errno));
  sched_param sp{};
  sp.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
    std::fprintf(stderr, "ffsim-node: warning: SCHED_FIFO %d refused (%s); normal scheduling\n", priority, std::strerror(errno));
}

void sleep_until(int64_t t_ns) {
  timespec ts{static_cast<time_t>(t_ns / 1000000000), static_cast<long>(t_ns % 1000000000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {}
}

// Handle commands until the inbox holds the answer to the state just published or the deadline passes;
// the time the answer was taken in *answered_ns. ppoll: nanosecond timeouts, not LCM's milliseconds.
bool wait_for_answer(lcm::LCM& lcm, const ffm_node::CommandInbox& inbox, int64_t deadline_ns, int64_t* answered_ns) {
  pollfd pfd{lcm.getFileno(), POLLIN, 0};
  for (;;) {
    while (lcm.handleTimeout(0) > 0) {}
    if (inbox.answered()) { *answered_ns = mono_ns(); return true; }
    const int64_t left = deadline_ns - mono_ns();
    if (left <= 0) return false;
    timespec ts{static_cast<time_t>(left / 1000000000), static_cast<long>(left % 1000000000)};
    if (ppoll(&pfd, 1, &ts, nullptr) < 0 && errno != EINTR) die(std::string("ppoll failed: ") + std::strerror(errno));
  }
}

static_assert(ffm::episode_event_t::VERDICT_NO_CAPTURE == FFSIM_VERDICT_NO_CAPTURE &&
                  ffm::episode_event_t::VERDICT_LEFT_REGION == FFSIM_VERDICT_LEFT_REGION &&
                  ffm::episode_event_t::VERDICT_COLLISION == FFSIM_VERDICT_COLLISION &&
                  ffm::episode_event_t::VERDICT_CAPTURED == FFSIM_VERDICT_CAPTURED &&
                  ffm::episode_event_t::VERDICT_DOCKED == FFSIM_VERDICT_DOCKED,
              "episode_event_t.lcm's VERDICT_* must be ffsim.h's FFSIM_VERDICT_*");

}  // namespace

int main(int argc, char** argv) {
  ffm_cli::program = "ffsim-node";
  const Options opt = parse(argc, argv);
  const int sfd = open_signal_fd();
  signal(SIGPIPE, SIG_IGN);  // a launcher that closed the ready pipe gets EPIPE, checked, not a silent death

  ffsim_config cfg;
  ffsim_default_config(&cfg);
  if (opt.substep > 0.0) cfg.max_substep = opt.substep;
  cfg.noise_on = opt.noise;
  cfg.noise_ee_relative = opt.noise_inertial ? 0 : 1;
  cfg.noise_amplitude = opt.noise_amplitude;
  char err[512] = "";
  ffsim* sim = ffsim_create(nullptr, &cfg, err, sizeof err);
  if (!sim) die(err);
  ffsim_scenario scenario;
  ffsim_default_scenario(&scenario);
  if (!opt.scenario.empty() && ffsim_load_scenario_file(opt.scenario.c_str(), &scenario, err, sizeof err) != FFSIM_OK) die(err);
  double limits[6];
  for (int j = 0; j < 6; ++j) limits[j] = ffsim_effort_limit(sim, j);

  start_results(opt.result_json);  // fail fast: the path is writable before any flight

  // before LCM is opened: its receive thread inherits the policy (one left at normal priority would put the
  // machine's load back between the runtime's command and this node)
  request_realtime(opt.rt_priority);
  lcm::LCM lcm(opt.url);
  if (!lcm.good()) die("cannot open LCM at " + opt.url + " (is there a multicast route on lo? see README)");
  ffm_node::CommandInbox inbox(!opt.realtime, opt.hold_steps, limits);
  lcm.subscribe(opt.command_channel, &ffm_node::CommandInbox::on_command, &inbox);
  if (opt.ready_fd >= 0) {
    static const char kReady[] = "ready\n";
    if (!ffm_io::write_all(opt.ready_fd, kReady, sizeof kReady - 1)) die(std::string("--ready-fd: cannot write: ") + std::strerror(errno));
    if (close(opt.ready_fd) != 0) die(std::string("--ready-fd: cannot close: ") + std::strerror(errno));
  }

  const double dt = cfg.control_dt;
  const int64_t period_ns = static_cast<int64_t>(std::llround(dt * 1e9));
  const int64_t budget_ns = static_cast<int64_t>(std::llround(opt.compute_budget_ms * 1e6));
  if (opt.realtime && budget_ns >= period_ns) die("--compute-budget-ms must be less than the control period");
  int64_t total_timeouts = 0;
  ffm_node::InboxCounts total;
  static Timing timing, total_timing;  // 440 kB each: not on the stack
  bool stopped = false;
  for (int ep = 0; (opt.episodes == 0 || ep < opt.episodes) && !stopped; ++ep) {
    const uint64_t seed = opt.seed + static_cast<uint64_t>(ep);
    if (ffsim_reset(sim, &scenario, seed) != FFSIM_OK) die(ffsim_last_error(sim));
    inbox.start_episode(ep);
    ffm::episode_event_t ev{};
    ev.utime = wall_us(); ev.episode = ep; ev.kind = ffm::episode_event_t::START; ev.seed = static_cast<int64_t>(seed);
    ev.noise_on = opt.noise;
    lcm.publish("FFM_EPISODE", &ev);

    ffsim_state meas;
    ffm::robot_state_t msg{};
    int64_t timeouts = 0, last_answered = -1;
    timing.clear();
    int64_t next_release = mono_ns();  // real time: the release of the period of the state about to be published
    for (int64_t seq = 0;; ++seq) {
      if (opt.realtime) {
        sleep_until(next_release);
        int64_t late = mono_ns() - next_release;
        if (late > period_ns) {  // fell behind by a whole period: count it, resynchronize
          ++timing.slips;
          next_release = mono_ns();
          late = 0;
        }
        timing.jitter.add(static_cast<double>(late) / 1000.0);
      }
      ffsim_get_measured(sim, &meas);
      fill_state(meas, ep, seq, &msg);
      lcm.publish(opt.state_channel, &msg);
      const int64_t published_ns = mono_ns();
      inbox.published(seq);
      if (seq >= opt.steps) break;  // the final state is published, then the episode ends

      double torque[6] = {0, 0, 0, 0, 0, 0};
      double delay_s = opt.actuation_delay_ms / 1000.0;  // when the command reaches the plant, into the step
      if (opt.realtime) {
        // the answer to this state, until the budget (never past the next release)
        const int64_t deadline = std::min(published_ns + budget_ns, next_release + period_ns);
        int64_t answered_ns = 0;
        if (wait_for_answer(lcm, inbox, deadline, &answered_ns)) {
          timing.latency.add(static_cast<double>(answered_ns - published_ns) / 1000.0);
          // the plant sees this command when it arrived (bounded by the budget, itself below the period)
          if (opt.actuation_delay_measured) delay_s = std::min(static_cast<double>(answered_ns - published_ns) * 1e-9, dt * (1.0 - 1e-9));
        } else {  // a deadline miss: the step holds the previous command (within --hold-steps), or zero
          ++timing.misses;
          if (timing.first_miss < 0) timing.first_miss = seq;
          if (opt.actuation_delay_measured) delay_s = 0.0;  // the held command is the one already on
        }
        next_release += period_ns;
        if (!inbox.torque_for_step(torque)) ++timeouts;  // no command fresh enough: hold zero torque
      } else {
        // Lockstep: wait for the answer to this seq; re-send the state while waiting (a runtime that
        // started late, or a lost datagram), and give up after the timeout with zero torque.
        const double limit_s = (last_answered < 0) ? opt.startup_timeout_s : opt.command_timeout_ms / 1000.0;
        const int64_t give_up = mono_ns() + static_cast<int64_t>(limit_s * 1e9);
        int64_t resend_at = mono_ns() + 100000000;
        bool answered = false;
        while (!answered && mono_ns() < give_up) {
          lcm.handleTimeout(20);
          answered = inbox.answered();
          if (stop_requested(sfd)) { stopped = true; break; }
          if (!answered && mono_ns() > resend_at) {
            msg.utime = wall_us();
            lcm.publish(opt.state_channel, &msg);
            resend_at = mono_ns() + 100000000;
          }
        }
        if (stopped) break;
        if (answered && inbox.torque_for_step(torque)) {
          last_answered = seq;
          timing.latency.add(static_cast<double>(mono_ns() - published_ns) / 1000.0);  // to within the 20 ms poll
        } else {
          ++timeouts;
        }
      }
      const int64_t step_t0 = mono_ns();
      if (ffsim_step_delayed(sim, torque, delay_s) != FFSIM_OK) die(ffsim_last_error(sim));
      timing.delay_sum_ns += std::llround(delay_s * 1e9);
      ++timing.delay_steps;
      timing.compute.add(static_cast<double>(mono_ns() - step_t0) / 1000.0);
      if (stop_requested(sfd)) { stopped = true; break; }
      if (!opt.quiet && seq % 40 == 0) {
        std::fprintf(stderr, "\rffsim-node: episode %d  t = %5.2f s  command timeouts %lld ", ep, meas.sim_time[0], static_cast<long long>(timeouts));
      }
    }
    ffsim_episode_result r;
    if (ffsim_get_episode_result(sim, &r) != FFSIM_OK) die(ffsim_last_error(sim));
    const ffm_node::InboxCounts& c = inbox.counts();
    ev = ffm::episode_event_t{};
    ev.utime = wall_us(); ev.episode = ep; ev.kind = ffm::episode_event_t::END;
    ev.seed = static_cast<int64_t>(seed); ev.noise_on = opt.noise;
    ev.sim_time = r.steps * dt;
    ev.command_timeouts = timeouts;
    ev.stopped = stopped;
    fill_end(r, c, &ev);
    fill_timing(timing, opt.realtime ? static_cast<double>(budget_ns) / 1000.0 : 0.0, &ev);
    // the verdict file first: a launcher that trusts it never sees a verdict the bus has not been told
    append_result(opt.result_json, episode_json(ev, timing.mean_delay_us()));
    lcm.publish("FFM_EPISODE", &ev);  // exactly one END per episode
    total_timeouts += timeouts;
    total_timing.add(timing);
    total.add(c);
    const char* vname = ffsim_verdict_name(r.verdict);
    std::fprintf(stderr, "\rffsim-node: episode %d done: %s, min d %.3f m, min theta %.2f deg, capture %s, strict hold %.2f s, %lld command timeouts%s\n",
                 ep, vname ? vname : "UNKNOWN", r.min_distance_m, r.min_orientation_error_deg,
                 r.time_to_capture_s >= 0 ? (std::to_string(r.time_to_capture_s) + " s").c_str() : "never",
                 r.strict_longest_hold_s, static_cast<long long>(timeouts), stopped ? " (stopped)" : "");
    if (!opt.quiet) std::fprintf(stderr, "ffsim-node: episode %d timing: %s\n", ep, timing_line(timing).c_str());
  }
  // the timing line, then the counts line last (tests and tools read the last line)
  std::fprintf(stderr, "ffsim-node: timing (%s): %s\n", opt.realtime ? "real time" : "lockstep", timing_line(total_timing).c_str());
  std::fprintf(stderr,
               "ffsim-node: %lld commands received, %lld accepted, %lld rejected (from_future %lld, stale %lld, wrong_episode %lld, "
               "non_finite %lld, out_of_range %lld), %lld command timeouts, %lld slips\n",
               static_cast<long long>(total.received), static_cast<long long>(total.accepted), static_cast<long long>(total.rejected()),
               static_cast<long long>(total.from_future), static_cast<long long>(total.stale), static_cast<long long>(total.wrong_episode),
               static_cast<long long>(total.non_finite), static_cast<long long>(total.out_of_range),
               static_cast<long long>(total_timeouts), static_cast<long long>(total_timing.slips));
  ffsim_destroy(sim);
  return 0;
}
