"""The flight loop over LCM: determinism against an in-process rollout, metrics, faults."""
import os
import subprocess
import time

import lcm
import numpy as np
import pytest
from conftest import BIN, URL, collect, commanded_runtime, lockstep_flight, publish_state

from ffm.logtools import summary
from ffm.lcmtypes import robot_state_t


def unique_states(log):
    """The node's states, each once, in seq order. Under load the lockstep node re-sends a state it has no
    answer to after 100 ms, so the log can hold a state twice: a resend is the same state (every field but
    the publish time utime), not a fault of the flight; two different states with one seq would be."""
    by_seq = {}

    def content(s):
        return {k: getattr(s, k) for k in s.__slots__ if k != "utime"}
    for s in log.messages("FFM_STATE"):
        prev = by_seq.setdefault(s.seq, s)
        assert content(prev) == content(s), f"two different states with seq {s.seq}"
    return [by_seq[k] for k in sorted(by_seq)]


def test_lockstep_log_has_no_sequence_gap_in_states_or_commands(procs, tmp_path):
    """The flight log is complete, whatever the load: every state 0..400 once (resends aside), and every one
    of them answered by a command carrying its seq (the runtime answers each state it accepts)."""
    log = lockstep_flight(procs, tmp_path)
    states = unique_states(log)
    assert [s.seq for s in states] == list(range(401)), "a gap in the states"
    answered = sorted({c.state_seq for c in log.messages("FFM_COMMAND") if c.episode == 0})
    # the node's last state (seq 400) ends the episode and needs no answer; every other one has one
    assert answered[:400] == list(range(400)), "a gap in the commands"
    assert set(answered) <= set(range(401)), "a command answering a state the node never sent"
    h = log.messages("FFM_HEALTH")[-1]
    assert h.sequence_gaps == 0 and h.rejected_states == 0
    assert summary.metrics(log)["command_timeouts"] == 0


@pytest.mark.parametrize("noise,seed", [(0, 0), (1, 7)])
def test_lockstep_flight_matches_in_process_rollout_exactly(procs, tmp_path, noise, seed):
    log = lockstep_flight(procs, tmp_path, noise, seed)
    states = unique_states(log)
    assert [s.seq for s in states] == list(range(401)), "lost states"
    ref = subprocess.run([BIN / "tests" / "inproc_rollout", "--seed", str(seed), "--noise", str(noise)],
                         capture_output=True, text=True, check=True).stdout
    ref = np.array([[float(x) for x in line.split(",")] for line in ref.strip().splitlines()])
    got = np.array([[s.seq, *s.joint_pos, *s.joint_vel, *s.ee_pos, *s.applied_torque] for s in states])
    # Same code, same inputs, doubles carried bit for bit by LCM: the tolerance is zero.
    assert got.shape == ref.shape
    np.testing.assert_array_equal(got, ref)
    assert summary.metrics(log)["command_timeouts"] == 0


def test_summary_metrics_equal_those_recomputed_from_the_log(procs, tmp_path):
    log = lockstep_flight(procs, tmp_path)
    m = summary.metrics(log)
    states = unique_states(log)                   # noise off: the measured target is the truth
    d = np.array([np.linalg.norm(np.subtract(s.target_pos, s.ee_pos)) for s in states])
    th = np.array([summary.quat_angle_deg(s.target_quat, s.ee_quat) for s in states])
    qd2 = np.array([np.sum(np.square(s.joint_vel)) for s in states])
    assert m["min_distance_m"] == pytest.approx(d.min(), abs=1e-12)
    assert m["min_orientation_error_deg"] == pytest.approx(th.min(), abs=1e-9)
    assert m["peak_joint_speed_sq"] == pytest.approx(qd2.max(), rel=1e-12)
    inside = (d < 0.2) & (th < 30)
    if inside.any():
        first = int(np.argmax(inside))
        assert m["time_to_capture_s"] == pytest.approx(states[first].sim_time)
        assert m["capture_hold_fraction"] == pytest.approx(inside[first:].mean())
    else:
        assert m["time_to_capture_s"] is None
    assert m["ticks"] >= 401 and m["policy_hash"].startswith("0x")


def events(log):
    return [(e.tick, e.from_mode, e.to_mode, e.reason) for e in log.messages("FFM_RUNTIME_EVENT")]


def test_killed_node_puts_runtime_in_safe_mode_within_two_ticks_and_a_new_node_clears_it(procs, tmp_path):
    log_path = tmp_path / "flight.lcmlog"
    logger = procs.logger(log_path)
    runtime = procs.start("runtime", BIN / "ffm-flight", "--mode", "realtime")
    time.sleep(0.3)
    node = procs.start("node1", BIN / "ffsim-node", "--mode", "realtime", "--quiet", "--substep", "2e-4")
    time.sleep(2.0)
    node.kill()                                     # mid-episode, no goodbye
    node.wait()
    time.sleep(1.0)
    node2 = procs.start("node2", BIN / "ffsim-node", "--mode", "realtime", "--quiet", "--substep", "2e-4", "--steps", "40")
    node2.wait(30)
    time.sleep(0.3)
    log = procs.finish(logger, log_path, runtime)
    ev = log.messages("FFM_RUNTIME_EVENT")
    stale = [e for e in ev if e.reason == 1]                     # REASON_STALE
    assert stale, [e.text for e in ev]              # the kill; a second one follows when node 2 ends
    # "nothing fresh for more than 2 ticks": safe on the third tick without a state, not later
    assert stale[0].to_mode == 1 and stale[0].ticks_since_fresh == 3, stale[0].text
    # ticks_since_fresh == 3 is the runtime's own count, whatever the load; in wall time it is 75 ms on an idle
    # machine and longer on a busy one, so only a gross bound (a runtime that never noticed) is checked here.
    last_state_before = max(r.timestamp_us for r in log.records["FFM_STATE"] if r.timestamp_us < stale[0].utime)
    assert stale[0].utime - last_state_before < 1_000_000
    recovered = [e for e in ev if e.reason == 8 and stale[0].tick < e.tick < (stale[1].tick if len(stale) > 1 else 1e18)]
    assert recovered, "the runtime did not leave safe mode when the new node started"
    assert "restarts 1" in procs.output("runtime")              # the new node's seq 0 was taken as a new stream
    assert log.messages("FFM_HEALTH")[-1].safe_mode_entries >= 1


def test_stopped_runtime_makes_the_node_hold_zero_torque(procs, tmp_path):
    log_path = tmp_path / "flight.lcmlog"
    logger = procs.logger(log_path)
    runtime = procs.start("runtime", BIN / "ffm-flight", "--mode", "realtime", "--quiet")
    time.sleep(0.3)
    node = procs.start("node", BIN / "ffsim-node", "--mode", "realtime", "--quiet", "--substep", "2e-4", "--steps", "120")
    time.sleep(1.5)
    runtime.send_signal(15)
    runtime.wait(5)
    node.wait(30)                           # the node finishes its episode alone
    log = procs.finish(logger, log_path)
    states = log.messages("FFM_STATE")
    applied = np.array([s.applied_torque for s in states])
    assert np.abs(applied[:40]).max() > 0, "the runtime never commanded anything"
    assert np.all(applied[-20:] == 0.0), "the node kept a torque after the runtime stopped"
    end = [e for e in log.messages("FFM_EPISODE") if e.kind == 1][-1]
    assert end.command_timeouts >= 20


def test_nan_state_gives_safe_mode_and_never_a_nonfinite_command(procs, tmp_path):
    _, lc, cmds = commanded_runtime(procs, "--mode", "lockstep")
    plan = [dict(), dict(), dict(joint_vel=[float("nan")] * 6), dict(ee_pos=[float("inf"), 0.0, 2.675]), dict(), dict()]
    for seq, override in enumerate(plan):
        publish_state(lc, seq, **override)
        collect(lc, cmds, seq + 1)
    assert [c.state_seq for c in cmds] == list(range(len(plan)))
    modes = [c.mode for c in cmds]
    assert modes == [0, 0, 1, 1, 0, 0], modes
    for c in cmds:
        assert np.all(np.isfinite(c.torque))
    assert all(v == 0.0 for c in cmds[2:4] for v in c.torque)
    assert cmds[2].fault_flags & 0x2, hex(cmds[2].fault_flags)   # FFM_FAULT_INPUT_NONFINITE


def test_truncated_and_garbled_states_are_rejected_and_counted(procs, tmp_path):
    runtime = procs.start("runtime", BIN / "ffm-flight", "--mode", "lockstep")
    time.sleep(0.3)
    lc = lcm.LCM(URL)
    good = robot_state_t()
    good.ee_quat = good.base_quat = [1.0, 0.0, 0.0, 0.0]
    good.target_quat = [1.0, 0.0, 0.0, 0.0]
    data = good.encode()
    lc.publish("FFM_STATE", data[: len(data) // 2])          # truncated
    lc.publish("FFM_STATE", b"\x00" * len(data))             # wrong fingerprint
    lc.publish("FFM_STATE", bytes(reversed(data)))           # garbled
    publish_state(lc, 0)
    time.sleep(0.5)
    assert runtime.poll() is None, "the runtime died on bad input"
    runtime.send_signal(15)
    runtime.wait(5)
    out = procs.output("runtime")
    assert "rejected states       3 (of which undecodable 3)" in out, out
    assert "accepted 1" in out, out


def test_a_parallel_worker_flies_in_a_namespace_of_its_own():
    """Under pytest-xdist every worker has left the namespace that make test-e2e made (conftest.py), and
    the processes it starts are in its own: no two workers' flights share a multicast group."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        pytest.skip("one process (PYTEST_PAR empty): the whole run shares make's private namespace")
    mine = os.readlink("/proc/thread-self/ns/net")
    assert mine != os.environ["FFM_E2E_SHARED_NETNS"]
    child = subprocess.run(["readlink", "/proc/self/ns/net"], capture_output=True, text=True, check=True)
    assert child.stdout.strip() == mine
