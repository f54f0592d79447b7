"""Real time is lockstep when no deadline is missed (issue 16).

In real time the node publishes state k at its period's release and waits for the command answering k until
its compute budget; the runtime's tick is released by the state's arrival. With no missed deadline every
step integrates the answer to its own state, as in lockstep, so the states are the lockstep episode's, bit
for bit (every field but the publish time), noise on and off.

These tests must pass on a fully loaded machine (make test-loaded) and assert no timing: the budget is
generous (20 ms of the 25 ms period) and, if deadlines are missed anyway, the states are asserted equal only
up to the first miss (state k is published before step k holds the previous command), and every step that
did not apply the answer to its own state must be one of the node's counted misses.
"""
import json
import time

import lcm
import numpy as np
import pytest
from conftest import BIN, URL

STEPS = 200          # 5 s of real time per flight
BUDGET_MS = "20"
LIMITS = np.array([6.0, 6.0, 6.0, 3.0, 3.0, 3.0])   # the joints' effort bounds (the node clamps to them)


def content(s):
    return {k: getattr(s, k) for k in s.__slots__ if k != "utime"}


def flight(procs, tmp_path, mode, noise, seed, *node_args, tag=""):
    name = f"{mode}-{noise}-{seed}{tag}"
    log_path = tmp_path / f"{name}.lcmlog"
    result = tmp_path / f"{name}.json"
    logger = procs.logger(log_path)
    lc = lcm.LCM(URL)   # subscribed before the runtime starts: its start event is not missed
    started = []
    sub = lc.subscribe("FFM_RUNTIME_EVENT", lambda ch, data: started.append(data))
    runtime = procs.start(f"runtime-{name}", BIN / "ffm-flight", "--mode", mode, "--episodes", "1",
                          "--compute-budget-ms", BUDGET_MS)
    deadline = time.monotonic() + 20
    while not started and time.monotonic() < deadline:
        lc.handle_timeout(50)
    lc.unsubscribe(sub)
    assert started, "the runtime never published its start event"
    log = procs.fly_node(logger, log_path, runtime, "--mode", mode, "--steps", str(STEPS), "--noise", str(noise),
                         "--seed", str(seed), "--compute-budget-ms", BUDGET_MS, "--result-json", result, *node_args,
                         timeout=300, runtime_timeout=30)
    return log, json.loads(result.read_text())[0]


def states_by_seq(log):
    """Each state once (a lockstep node re-sends a state it waits on: the same state but utime)."""
    by_seq = {}
    for s in log.messages("FFM_STATE"):
        prev = by_seq.setdefault(s.seq, s)
        assert content(prev) == content(s), f"two different states with seq {s.seq}"
    return by_seq


@pytest.mark.parametrize("noise,seed", [(0, 0), (1, 7)])
def test_realtime_episode_without_a_deadline_miss_is_the_lockstep_episode(procs, tmp_path, noise, seed):
    lock_log, lock_end = flight(procs, tmp_path, "lockstep", noise, seed)
    rt_log, rt_end = flight(procs, tmp_path, "realtime", noise, seed)
    lock, rt = states_by_seq(lock_log), states_by_seq(rt_log)
    assert sorted(lock) == list(range(STEPS + 1)) and lock_end["command_timeouts"] == 0
    assert sorted(rt) == list(range(STEPS + 1)), "the real-time node lost or skipped a state"
    assert len(rt_log.messages("FFM_STATE")) == STEPS + 1, "a real-time state published twice"

    misses, first = rt_end["deadline_misses"], rt_end["first_deadline_miss_seq"]
    assert rt_end["compute_budget_us"] == 20000.0 and lock_end["deadline_misses"] == 0
    assert (misses == 0) == (first == -1), (misses, first)
    # up to the first miss (all of them when there is none) the states are the lockstep ones, bit for bit
    equal_through = STEPS if misses == 0 else first
    for k in range(equal_through + 1):
        assert content(rt[k]) == content(lock[k]), f"state {k} differs from lockstep ({misses} deadline misses, first at {first})"

    # every miss is counted: a step k that did not apply the runtime's answer to state k is one of the misses
    answer = {}
    for c in rt_log.messages("FFM_COMMAND"):
        if c.episode == 0:
            answer.setdefault(c.state_seq, np.clip(np.array(c.torque), -LIMITS, LIMITS))
    not_applied = [k for k in range(STEPS) if k not in answer or not np.array_equal(rt[k + 1].applied_torque, answer[k])]
    assert len(not_applied) <= misses, f"steps {not_applied[:10]} did not apply their answer; node counted {misses} misses"
    if not_applied:                        # (a miss can hold a torque equal to the answer: saturated joints)
        assert not_applied[0] >= first >= 0, (not_applied[:10], first)
    # the runtime's side counts too, and answered every state it got
    h = rt_log.messages("FFM_HEALTH")[-1]
    assert h.compute_budget_us == 20000.0 and h.state_to_command_max_us >= h.state_to_command_p99_us > 0
    assert rt_end["state_to_command_max_us"] >= rt_end["state_to_command_p50_us"] > 0


def test_a_modelled_actuation_delay_is_deterministic_and_costs_what_it_holds(procs, tmp_path):
    """--actuation-delay-ms: each command acts 12.5 ms into its step, the previous torque on until then. In
    lockstep that is deterministic (two flights, the same states) and it is not the undelayed flight: from the
    first step whose command changed the torque, the states differ; the node's record says what was modelled."""
    base_log, base_end = flight(procs, tmp_path, "lockstep", 0, 0)
    runs = [flight(procs, tmp_path, "lockstep", 0, 0, "--actuation-delay-ms", "12.5", tag=f"-delay{i}") for i in (1, 2)]
    (a_log, a_end), (b_log, _) = runs
    base, a, b = states_by_seq(base_log), states_by_seq(a_log), states_by_seq(b_log)
    assert sorted(a) == sorted(b) == sorted(base) == list(range(STEPS + 1))
    for k in range(STEPS + 1):
        assert content(a[k]) == content(b[k]), f"state {k}: the same delayed flight twice differs"
    assert base_end["actuation_delay_mean_us"] == 0.0 and a_end["actuation_delay_mean_us"] == 12500.0
    # state 1 follows step 0, whose previous torque was zero: it differs unless the first command was zero too
    first_change = next(k for k in range(STEPS) if np.any(np.array(base[k + 1].applied_torque) != np.array(base[k].applied_torque)))
    assert content(a[first_change]) == content(base[first_change])
    assert content(a[first_change + 1]) != content(base[first_change + 1])
