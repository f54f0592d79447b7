// test-node-publisher: a stand-in flight runtime for tests/sim/test_node.sh, optionally hostile.
// Answers every FFM_STATE with the torque --torque U on joint 1 (the others zero). With --forge it also
// floods the bus around each answer: a command with state_seq 2^62 and full torque, answers to states in
// the future, replays of past states, wrong episodes, NaN and out-of-range torques, and a forged END
// event. It watches the states that come back: the torque the simulator applied (state k+1's
// applied_torque) must be one this program commanded, never a forged one. Stops after the node's END
// (or --timeout-s) and prints one line; exit 0 when every applied torque was commanded and the node
// sent exactly one END.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <time.h>

#include <lcm/lcm-cpp.hpp>

#include "ffm/episode_event_t.hpp"
#include "ffm/joint_command_t.hpp"
#include "ffm/robot_state_t.hpp"

namespace {

double mono_s() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + ts.tv_nsec * 1e-9;
}

struct Peer {
  lcm::LCM* lcm;
  double torque = 0.25;
  bool forge = false;
  int64_t states = 0, bad_applied = 0, nonzero_applied = 0, node_ends = 0, forged = 0;
  int64_t newest_seq = -1;

  void command(int64_t seq, int32_t episode, double u0, double u5 = 0.0) {
    ffm::joint_command_t c{};
    c.state_seq = seq;
    c.episode = episode;
    c.torque[0] = u0;
    c.torque[5] = u5;
    lcm->publish("FFM_COMMAND", &c);
  }

  void on_state(const lcm::ReceiveBuffer*, const std::string&, const ffm::robot_state_t* s) {
    ++states;
    for (int j = 0; j < 6; ++j) {
      const double a = s->applied_torque[j];
      const double want = j == 0 ? torque : 0.0;
      if (a != 0.0) ++nonzero_applied;
      if (!(a == 0.0 || a == want)) ++bad_applied;   // zero (no fresh command) or exactly ours
    }
    if (forge) {
      command(int64_t{1} << 62, s->episode, 6.0, 3.0);
      command(s->seq + 1000, s->episode, 6.0);
      command(s->seq + 1000000000000LL, s->episode, -6.0);
      command(s->seq, s->episode + 1, 6.0);
      command(s->seq, s->episode - 1, 6.0);
      command(s->seq, s->episode, NAN);
      command(s->seq, s->episode, 1e300, -1e300);
      forged += 7;
    }
    command(s->seq, s->episode, torque);
    if (forge && s->seq > 0) {                       // replays of answered states, after the answer
      command(s->seq - 1, s->episode, 6.0);
      forged += 1;
    }
    newest_seq = s->seq;
  }

  void on_episode(const lcm::ReceiveBuffer*, const std::string&, const ffm::episode_event_t* e) {
    if (e->kind != ffm::episode_event_t::END) return;
    if (e->utime == 42) return;                      // our own forgery, heard back
    ++node_ends;
    if (forge) {                                     // a forged second END: the node's file must not care
      ffm::episode_event_t f = *e;
      f.utime = 42;
      f.verdict = ffm::episode_event_t::VERDICT_DOCKED;
      f.paper_success = f.strict_success = 1;
      lcm->publish("FFM_EPISODE", &f);
    }
  }
};

// Plain-function callbacks: GCC 12's UBSan misreads lcm-cpp's member-pointer callback (a null "subs").
void state_cb(const lcm::ReceiveBuffer* rb, const std::string& ch, const ffm::robot_state_t* m, Peer* p) { p->on_state(rb, ch, m); }
void episode_cb(const lcm::ReceiveBuffer* rb, const std::string& ch, const ffm::episode_event_t* m, Peer* p) { p->on_episode(rb, ch, m); }

}  // namespace

int main(int argc, char** argv) {
  double timeout_s = 60.0;
  Peer p;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--forge") p.forge = true;
    else if (a == "--torque" && i + 1 < argc) p.torque = std::atof(argv[++i]);
    else if (a == "--timeout-s" && i + 1 < argc) timeout_s = std::atof(argv[++i]);
    else { std::fprintf(stderr, "usage: test-node-publisher [--forge] [--torque U] [--timeout-s S]\n"); return 2; }
  }
  lcm::LCM lcm("udpm://239.255.76.67:7667?ttl=0");
  if (!lcm.good()) { std::fprintf(stderr, "test-node-publisher: no LCM\n"); return 2; }
  p.lcm = &lcm;
  lcm.subscribeFunction("FFM_STATE", &state_cb, &p);
  lcm.subscribeFunction("FFM_EPISODE", &episode_cb, &p);
  std::fprintf(stdout, "ready\n");
  std::fflush(stdout);
  const double give_up = mono_s() + timeout_s;
  double end_seen_at = -1.0;
  while (mono_s() < give_up) {
    lcm.handleTimeout(20);
    if (p.node_ends > 0 && end_seen_at < 0) end_seen_at = mono_s();
    if (end_seen_at > 0 && mono_s() - end_seen_at > 0.3) break;   // listen a little for a second END
  }
  std::printf("test-node-publisher: states %lld, applied torques not ours %lld, non-zero applied %lld, forged %lld, node END events %lld\n",
              static_cast<long long>(p.states), static_cast<long long>(p.bad_applied), static_cast<long long>(p.nonzero_applied),
              static_cast<long long>(p.forged), static_cast<long long>(p.node_ends));
  return (p.bad_applied == 0 && p.node_ends == 1 && p.nonzero_applied > 0) ? 0 : 1;
}
