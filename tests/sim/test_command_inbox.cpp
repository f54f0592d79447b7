// The node's command inbox (sim_ode/command_inbox.hpp): a command is taken only when it answers a state
// the node published this episode and has not stepped past; every other one is counted by reason and
// changes nothing. Issue 13's example first: one forged command with state_seq 2^62.
#include <cmath>
#include <cstdio>

#include "command_inbox.hpp"
#include "check.hpp"

namespace {

using ffm_node::CommandInbox;
using V = CommandInbox::Verdict;
const double kLimits[6] = {6, 6, 6, 3, 3, 3};

ffm::joint_command_t cmd(int64_t seq, int32_t episode, double u0) {
  ffm::joint_command_t c{};
  c.state_seq = seq;
  c.episode = episode;
  c.torque[0] = u0;
  return c;
}

void a_forged_future_seq_is_refused_in_real_time() {
  CommandInbox in(false, 3, kLimits);
  in.start_episode(0);
  in.published(0);
  CHECK(in.offer(cmd(int64_t{1} << 62, 0, 6.0)) == V::kFromFuture);
  double u[6] = {};
  CHECK(!in.torque_for_step(u));
  // the real runtime's answers are still taken at every later step
  for (int64_t seq = 0; seq < 300; ++seq) {
    in.published(seq);
    CHECK(in.offer(cmd(seq, 0, 1.0)) == V::kAccepted);
    CHECK(in.torque_for_step(u) && u[0] == 1.0);
  }
  // and the forgery, replayed later, is still from the future
  CHECK(in.offer(cmd(int64_t{1} << 62, 0, 6.0)) == V::kFromFuture);
  CHECK(in.counts().from_future == 2 && in.counts().accepted == 300 && in.counts().rejected() == 2);
}

void a_forged_future_seq_does_not_shut_out_lockstep() {
  CommandInbox in(true, 3, kLimits);
  in.start_episode(0);
  in.published(0);
  CHECK(in.offer(cmd(int64_t{1} << 62, 0, 6.0)) == V::kFromFuture);
  CHECK(!in.answered());
  CHECK(in.offer(cmd(0, 0, 2.0)) == V::kAccepted);
  double u[6] = {};
  CHECK(in.answered() && in.torque_for_step(u) && u[0] == 2.0);
  in.published(1);
  CHECK(!in.answered() && !in.torque_for_step(u));      // stepped past seq 0: its answer no longer counts
  CHECK(in.offer(cmd(0, 0, 3.0)) == V::kStale);          // a late or replayed answer to a past state
  CHECK(in.offer(cmd(2, 0, 3.0)) == V::kFromFuture);     // an answer to a state not yet published
  CHECK(in.offer(cmd(1, 0, 0.5)) == V::kAccepted && in.answered());
  CHECK(in.offer(cmd(1, 0, 0.0)) == V::kAccepted);       // the same seq again: the later one wins
  CHECK(in.torque_for_step(u) && u[0] == 0.0);
}

void real_time_hold_rule_and_replays() {
  CommandInbox in(false, 3, kLimits);
  in.start_episode(0);
  in.published(10);
  CHECK(in.offer(cmd(6, 0, 1.0)) == V::kStale);          // older than the hold allows
  CHECK(in.offer(cmd(7, 0, 1.0)) == V::kAccepted);       // 3 steps back: within the hold
  CHECK(in.offer(cmd(9, 0, 2.0)) == V::kAccepted);
  CHECK(in.offer(cmd(8, 0, 5.0)) == V::kStale);          // older than the newest taken: a replay
  double u[6] = {};
  CHECK(in.torque_for_step(u) && u[0] == 2.0);
  in.published(13);
  CHECK(!in.torque_for_step(u));                         // held 4 steps: zero torque
}

void episode_finite_and_bounds() {
  CommandInbox in(false, 3, kLimits);
  in.start_episode(1);
  in.published(0);
  CHECK(in.offer(cmd(0, 0, 1.0)) == V::kWrongEpisode);
  CHECK(in.offer(cmd(0, 2, 1.0)) == V::kWrongEpisode);
  CHECK(in.offer(cmd(0, 1, NAN)) == V::kNonFinite);
  CHECK(in.offer(cmd(0, 1, INFINITY)) == V::kNonFinite);
  CHECK(in.offer(cmd(0, 1, 6.5)) == V::kOutOfRange);
  ffm::joint_command_t c = cmd(0, 1, 0.0);
  c.torque[5] = -3.01;
  CHECK(in.offer(c) == V::kOutOfRange);
  c.torque[5] = -3.0;
  CHECK(in.offer(c) == V::kAccepted);                    // the bound itself is fine
  CHECK(in.offer(cmd(-5, 1, 1.0)) == V::kStale);
  const ffm_node::InboxCounts& n = in.counts();
  CHECK(n.wrong_episode == 2 && n.non_finite == 2 && n.out_of_range == 2 && n.stale == 1 && n.accepted == 1);
  CHECK(n.received == 8 && n.rejected() == 7);
  // a new episode: nothing held, nothing published, counts from zero
  in.start_episode(2);
  double u[6] = {};
  CHECK(!in.torque_for_step(u) && in.counts().received == 0);
  CHECK(in.offer(cmd(0, 2, 1.0)) == V::kFromFuture);     // before the episode's first state
}

}  // namespace

int main() {
  a_forged_future_seq_is_refused_in_real_time();
  a_forged_future_seq_does_not_shut_out_lockstep();
  real_time_hold_rule_and_replays();
  episode_finite_and_bounds();
  return check_summary("test-command-inbox");
}
