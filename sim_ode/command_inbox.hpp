// The node's command inbox: which joint commands the simulator may apply. The bus is not an authority
// (issue 13): any process on the host can publish, so a command is taken only when it answers a state
// this node published in the current episode and has not stepped past:
//   - episode == the current episode                       else wrong_episode
//   - every torque finite                                  else non_finite
//   - |torque| within the joint's bound (+1e-6 relative)   else out_of_range (the runtime never sends
//     one: its core faults to zero torque first, so such a command is a forgery or a bug; it is not
//     clamped into a full-bound torque)
//   - state_seq <= the seq just published                  else from_future (a forged 2^62 lands here)
//   - lockstep: state_seq == the seq the node waits for;
//     real time: published - hold_steps <= state_seq, and not older than the newest accepted
//                                                          else stale (stepped past, or a replay)
// The same seq may be answered twice (a safe-mode zero after a nominal command): the later one wins.
// Rejections are counted by reason and never change what is held. Header-only, no LCM I/O, so that
// tests/sim/test_command_inbox.cpp drives it directly.
#pragma once
#include <cmath>
#include <cstdint>

#include <lcm/lcm-cpp.hpp>
#include <string>

#include "ffm/joint_command_t.hpp"

namespace ffm_node {

struct InboxCounts {
  int64_t received = 0, accepted = 0;
  int64_t from_future = 0, stale = 0, wrong_episode = 0, non_finite = 0, out_of_range = 0;
  int64_t rejected() const { return from_future + stale + wrong_episode + non_finite + out_of_range; }
  void add(const InboxCounts& o) {
    received += o.received; accepted += o.accepted; from_future += o.from_future; stale += o.stale;
    wrong_episode += o.wrong_episode; non_finite += o.non_finite; out_of_range += o.out_of_range;
  }
};

class CommandInbox {
 public:
  enum class Verdict { kAccepted, kFromFuture, kStale, kWrongEpisode, kNonFinite, kOutOfRange };

  CommandInbox(bool lockstep, int hold_steps, const double (&limits)[6]) : lockstep_(lockstep), hold_steps_(hold_steps) {
    for (int j = 0; j < 6; ++j) limit_[j] = limits[j];
  }

  // A new episode: nothing published yet, nothing held, counts of this episode start from zero.
  void start_episode(int32_t episode) {
    episode_ = episode;
    published_ = -1;
    have_ = false;
    counts_ = InboxCounts{};
  }
  // Call right after publishing the state with this seq (a re-send of the same seq changes nothing).
  void published(int64_t seq) { published_ = seq; }

  Verdict offer(const ffm::joint_command_t& c) {
    ++counts_.received;
    const Verdict v = judge(c);
    switch (v) {
      case Verdict::kAccepted: ++counts_.accepted; newest_ = c; have_ = true; break;
      case Verdict::kFromFuture: ++counts_.from_future; break;
      case Verdict::kStale: ++counts_.stale; break;
      case Verdict::kWrongEpisode: ++counts_.wrong_episode; break;
      case Verdict::kNonFinite: ++counts_.non_finite; break;
      case Verdict::kOutOfRange: ++counts_.out_of_range; break;
    }
    return v;
  }

  // The torque to hold for the step from the state just published, if any: lockstep takes only the
  // answer to that very state; real time the newest accepted one within hold_steps.
  bool torque_for_step(double out[6]) const {
    if (!have_ || published_ < 0) return false;
    const bool ok = lockstep_ ? newest_.state_seq == published_ : published_ - newest_.state_seq <= hold_steps_;
    if (ok) for (int j = 0; j < 6; ++j) out[j] = newest_.torque[j];
    return ok;
  }
  bool answered() const { return have_ && newest_.state_seq == published_; }
  const InboxCounts& counts() const { return counts_; }

  void on_command(const lcm::ReceiveBuffer*, const std::string&, const ffm::joint_command_t* msg) { offer(*msg); }

 private:
  Verdict judge(const ffm::joint_command_t& c) const {
    if (c.episode != episode_) return Verdict::kWrongEpisode;
    for (double u : c.torque) if (!std::isfinite(u)) return Verdict::kNonFinite;
    for (int j = 0; j < 6; ++j) if (std::fabs(c.torque[j]) > limit_[j] * (1.0 + 1e-6)) return Verdict::kOutOfRange;
    if (published_ < 0 || c.state_seq > published_) return Verdict::kFromFuture;
    if (lockstep_) return c.state_seq == published_ ? Verdict::kAccepted : Verdict::kStale;
    if (c.state_seq < published_ - hold_steps_) return Verdict::kStale;
    if (have_ && c.state_seq < newest_.state_seq) return Verdict::kStale;
    return Verdict::kAccepted;
  }

  bool lockstep_;
  int hold_steps_;
  double limit_[6];
  int32_t episode_ = -1;
  int64_t published_ = -1;
  bool have_ = false;
  ffm::joint_command_t newest_{};
  InboxCounts counts_;
};

}  // namespace ffm_node
