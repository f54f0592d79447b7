// ffsim-node: the simulator as an LCM node. Publishes the robot state every control step (target and
// obstacle as the sensor model measured them), applies the newest joint command as a zero-order hold,
// holds zero torque when commands stop, and publishes episode start/end events with the result.
// Lockstep: waits for the command answering each state (deterministic, as fast as possible).
// Real time: 40 Hz on the wall clock from absolute deadlines; the newest command is used.
#include <errno.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <time.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include <lcm/lcm-cpp.hpp>

#include "ffm/episode_event_t.hpp"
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
    "  --command-timeout-ms MS    lockstep: wait this long for an answer, then step with zero torque (default 500)\n"
    "  --startup-timeout-s S      lockstep: wait this long for the first command of an episode (default 20)\n"
    "  --lcm-url URL              (default udpm://239.255.76.67:7667?ttl=0: never leaves the host)\n"
    "  --state-channel NAME       channel of robot states out (default FFM_STATE)\n"
    "  --command-channel NAME     channel of joint commands in (default FFM_COMMAND)\n"
    "  --quiet                    no progress line (the per-episode result line stays)\n"
    "  -h, --help                 this text\n";

[[noreturn]] void die(const std::string& msg) {
  std::fprintf(stderr, "ffsim-node: %s\n", msg.c_str());
  std::exit(2);
}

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
  int command_timeout_ms = 500;
  double startup_timeout_s = 20.0;
  std::string url = "udpm://239.255.76.67:7667?ttl=0";
  std::string state_channel = "FFM_STATE", command_channel = "FFM_COMMAND";
  bool quiet = false;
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
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) die("option " + a + " needs a value (see --help)");
      return argv[++i];
    };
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
    else if (a == "--substep") o.substep = parse_double(a, value());
    else if (a == "--steps") o.steps = static_cast<int>(parse_long(a, value(), 1, 1000000));
    else if (a == "--hold-steps") o.hold_steps = static_cast<int>(parse_long(a, value(), 0, 1000));
    else if (a == "--command-timeout-ms") o.command_timeout_ms = static_cast<int>(parse_long(a, value(), 1, 600000));
    else if (a == "--startup-timeout-s") o.startup_timeout_s = parse_double(a, value());
    else if (a == "--lcm-url") o.url = value();
    else if (a == "--state-channel") o.state_channel = value();
    else if (a == "--command-channel") o.command_channel = value();
    else if (a == "--quiet") o.quiet = true;
    else die("unknown option '" + a + "' (see --help)");
  }
  if (o.url.find("ttl=0") == std::string::npos && o.url.rfind("udpm://", 0) == 0) {
    die("--lcm-url must keep ttl=0 so that no datagram leaves this host");
  }
  return o;
}

// Newest command for the current episode, and how commands arrived.
struct CommandInbox {
  int32_t episode = -1;
  bool have = false;
  ffm::joint_command_t newest{};
  int64_t received = 0;
  int64_t rejected = 0;        // wrong episode, from the future, non-finite

  void on_command(const lcm::ReceiveBuffer*, const std::string&, const ffm::joint_command_t* msg) {
    ++received;
    bool finite = true;
    for (double u : msg->torque) finite = finite && std::isfinite(u);
    if (msg->episode != episode || !finite) { ++rejected; return; }
    // the same seq may be answered again (a safe-mode zero after a nominal command): the later one wins
    if (!have || msg->state_seq >= newest.state_seq) { newest = *msg; have = true; }
  }
};

void fill_state(const ffsim_state& m, int32_t episode, int64_t seq, ffm::robot_state_t* out) {
  out->utime = wall_us();
  out->seq = seq;
  out->episode = episode;
  out->sim_time = m.sim_time[0];
  auto copy = [](double* dst, const double* src, int n) { std::memcpy(dst, src, sizeof(double) * n); };
  copy(out->base_pos, m.base_pos, 3); copy(out->base_quat, m.base_quat, 4);
  copy(out->base_lin_vel, m.base_lin_vel, 3); copy(out->base_ang_vel, m.base_ang_vel, 3);
  copy(out->joint_pos, m.joint_pos, 6); copy(out->joint_vel, m.joint_vel, 6);
  copy(out->ee_pos, m.ee_pos, 3); copy(out->ee_quat, m.ee_quat, 4);
  copy(out->ee_lin_vel, m.ee_lin_vel, 3); copy(out->ee_ang_vel, m.ee_ang_vel, 3);
  copy(out->target_pos, m.target_pos, 3); copy(out->target_quat, m.target_quat, 4);
  copy(out->target_lin_vel, m.target_lin_vel, 3); copy(out->target_ang_vel, m.target_ang_vel, 3);
  copy(out->obstacle_pos, m.obstacle_pos, 3);
  copy(out->applied_torque, m.applied_torque, 6);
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

}  // namespace

int main(int argc, char** argv) {
  const Options opt = parse(argc, argv);
  const int sfd = open_signal_fd();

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

  lcm::LCM lcm(opt.url);
  if (!lcm.good()) die("cannot open LCM at " + opt.url + " (is there a multicast route on lo? see README)");
  CommandInbox inbox;
  lcm.subscribe(opt.command_channel, &CommandInbox::on_command, &inbox);

  const double dt = cfg.control_dt;
  const int64_t period_ns = static_cast<int64_t>(std::llround(dt * 1e9));
  int64_t total_timeouts = 0, total_slips = 0;
  bool stopped = false;
  for (int ep = 0; (opt.episodes == 0 || ep < opt.episodes) && !stopped; ++ep) {
    const uint64_t seed = opt.seed + static_cast<uint64_t>(ep);
    if (ffsim_reset(sim, &scenario, seed) != FFSIM_OK) die(ffsim_last_error(sim));
    inbox.episode = ep;
    inbox.have = false;
    ffm::episode_event_t ev{};
    ev.utime = wall_us(); ev.episode = ep; ev.kind = ffm::episode_event_t::START; ev.seed = static_cast<int64_t>(seed);
    ev.noise_on = opt.noise;
    lcm.publish("FFM_EPISODE", &ev);

    ffsim_state meas;
    ffm::robot_state_t msg{};
    int64_t timeouts = 0, slips = 0, last_answered = -1;
    int64_t next_release = mono_ns();
    for (int64_t seq = 0;; ++seq) {
      ffsim_get_measured(sim, &meas);
      fill_state(meas, ep, seq, &msg);
      lcm.publish(opt.state_channel, &msg);
      if (seq >= opt.steps) break;  // the final state is published, then the episode ends

      double torque[6] = {0, 0, 0, 0, 0, 0};
      if (opt.realtime) {
        next_release += period_ns;
        for (;;) {  // take commands until this step's release time
          const int64_t left_ms = (next_release - mono_ns()) / 1000000;
          if (left_ms <= 0) break;
          lcm.handleTimeout(static_cast<int>(left_ms));
        }
        while (lcm.handleTimeout(0) > 0) {}
        timespec ts{static_cast<time_t>(next_release / 1000000000), static_cast<long>(next_release % 1000000000)};
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {}
        if (mono_ns() - next_release > period_ns) {  // fell behind by a whole step: count it, resynchronize
          ++slips;
          next_release = mono_ns();
        }
        if (inbox.have && seq - inbox.newest.state_seq <= opt.hold_steps) {
          std::memcpy(torque, inbox.newest.torque, sizeof torque);
        } else {
          ++timeouts;  // no command fresh enough: hold zero torque
        }
      } else {
        // Lockstep: wait for the answer to this seq; re-send the state while waiting (a runtime that
        // started late, or a lost datagram), and give up after the timeout with zero torque.
        const double limit_s = (last_answered < 0) ? opt.startup_timeout_s : opt.command_timeout_ms / 1000.0;
        const int64_t give_up = mono_ns() + static_cast<int64_t>(limit_s * 1e9);
        int64_t resend_at = mono_ns() + 100000000;
        bool answered = false;
        while (!answered && mono_ns() < give_up) {
          lcm.handleTimeout(20);
          answered = inbox.have && inbox.newest.state_seq == seq;
          if (stop_requested(sfd)) { stopped = true; break; }
          if (!answered && mono_ns() > resend_at) {
            msg.utime = wall_us();
            lcm.publish(opt.state_channel, &msg);
            resend_at = mono_ns() + 100000000;
          }
        }
        if (stopped) break;
        if (answered) {
          std::memcpy(torque, inbox.newest.torque, sizeof torque);
          last_answered = seq;
        } else {
          ++timeouts;
        }
      }
      if (ffsim_step(sim, torque) != FFSIM_OK) die(ffsim_last_error(sim));
      if (stop_requested(sfd)) { stopped = true; break; }
      if (!opt.quiet && seq % 40 == 0) {
        std::fprintf(stderr, "\rffsim-node: episode %d  t = %5.2f s  command timeouts %lld ", ep, meas.sim_time[0], static_cast<long long>(timeouts));
      }
    }
    ffsim_episode_result r;
    ffsim_get_episode_result(sim, &r);
    ev = ffm::episode_event_t{};
    ev.utime = wall_us(); ev.episode = ep; ev.kind = ffm::episode_event_t::END;
    ev.seed = static_cast<int64_t>(seed); ev.noise_on = opt.noise;
    ev.sim_time = r.steps * dt; ev.steps = r.steps;
    ev.min_distance_m = r.min_distance_m;
    ev.min_orientation_error_deg = r.min_orientation_error_deg;
    ev.time_to_capture_s = r.time_to_capture_s;
    ev.capture_hold_fraction = r.capture_hold_fraction;
    ev.min_obstacle_clearance_m = r.min_obstacle_clearance_m;
    ev.self_collisions = static_cast<int32_t>(r.self_collisions);
    ev.command_timeouts = timeouts;
    ev.peak_joint_speed_sq = r.peak_joint_speed_sq;
    lcm.publish("FFM_EPISODE", &ev);
    total_timeouts += timeouts;
    total_slips += slips;
    {
      std::fprintf(stderr, "\rffsim-node: episode %d done: min d %.3f m, min theta %.2f deg, capture %s, %lld command timeouts%s\n",
                   ep, r.min_distance_m, r.min_orientation_error_deg,
                   r.time_to_capture_s >= 0 ? (std::to_string(r.time_to_capture_s) + " s").c_str() : "never",
                   static_cast<long long>(timeouts), stopped ? " (stopped)" : "");
    }
  }
  std::fprintf(stderr, "ffsim-node: %lld commands received, %lld rejected, %lld command timeouts, %lld slips\n",
               static_cast<long long>(inbox.received), static_cast<long long>(inbox.rejected),
               static_cast<long long>(total_timeouts), static_cast<long long>(total_slips));
  ffsim_destroy(sim);
  return 0;
}
