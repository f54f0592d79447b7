"""The classical baselines flown by ffm-flight itself (--controller pd-ik | resolved-rate | hold-avoid): the same LCM loop,
supervisor and logs as the policy, lockstep. docs/baselines.md has what they are and how they fly."""
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import collect, commanded_runtime, lockstep_flight, publish_state

from ffm.logtools import summary

BOUNDS = np.array([6.0, 6.0, 6.0, 3.0, 3.0, 3.0])
# the CRC of the weights compiled into ffm-flight, read from the shipped header (it changes with the policy)
SHIPPED_POLICY_CRC = re.search(r"#define FFM_POLICY_CRC32 (0x[0-9a-f]+)u",
                               Path(os.environ.get("FFM_POLICY_HEADER", Path(__file__).resolve().parents[2] / "build/gen/default_policy.h")).read_text()).group(1)


def baseline_flight(procs, tmp_path, controller, noise=0, seed=0):
    # --stale-ticks 40: on a loaded machine the node can take longer than the default 75 ms for a step, and
    # that (correct) STALE safe mode is not what these tests are about; tests/e2e/test_faults.py is
    return lockstep_flight(procs, tmp_path, noise, seed,
                           runtime_args=("--controller", controller, "--episodes", "1", "--stale-ticks", "40"))


def check_clean_flight(log, controller):
    """The node got an answer to every state, none of them a fault; every command finite and within the
    bounds; the log says who flew. (The node's and the runtime's own counters, not the log's completeness:
    a loaded machine can make lcm-logger drop a datagram.)"""
    m = summary.metrics(log)
    assert m["command_timeouts"] == 0 and m["core_faults"] == 0 and m["safe_mode_entries"] == 0, m
    cmds = log.messages("FFM_COMMAND")
    assert len(cmds) > 300 and all(c.mode == 0 and c.fault_flags == 0 for c in cmds)
    torque = np.array([c.torque for c in cmds])
    assert np.all(np.isfinite(torque)) and np.all(np.abs(torque) <= BOUNDS) and np.abs(torque).max() > 0
    applied = np.array([s.applied_torque for s in log.messages("FFM_STATE")])
    assert np.all(np.abs(applied) <= BOUNDS)
    assert f"start, controller {controller} (" in m["mode_transitions"][0], m["mode_transitions"]
    assert m["controller"] == controller                # logtools' summary reads it from that event
    assert m["policy_hash"] != SHIPPED_POLICY_CRC      # health carries the controller's identity, not the policy's
    return m


def test_resolved_rate_flight_enters_the_capture_region_and_holds_it(procs, tmp_path):
    m = check_clean_flight(baseline_flight(procs, tmp_path, "resolved-rate"), "resolved-rate")
    assert m["time_to_capture_s"] is not None, m
    assert m["capture_hold_fraction"] > 0.9 and m["min_distance_m"] < 0.05, m
    assert m["self_collisions"] == 0 and m["min_obstacle_clearance_m"] > 0.3, m


def test_hold_avoid_flight_docks_strictly_on_the_paper_scenario(procs, tmp_path):
    """HoldAvoid in C (runtime/baselines/): where resolved-rate reaches and drifts out, it holds the strict region
    (0.05 m, 5 deg) for the 1 s the strict rule asks (tests/training/test_teacher.py, the same in Python)."""
    m = check_clean_flight(baseline_flight(procs, tmp_path, "hold-avoid"), "hold-avoid")
    assert m["self_collisions"] == 0 and m["min_obstacle_clearance_m"] > 0, m
    assert m["min_distance_m"] <= 0.058 and m["min_orientation_error_deg"] <= 4.85, m
    assert m["final_distance_m"] <= 0.05, m       # held: still there at the end, not passing through


def test_pd_ik_flies_without_faults(procs, tmp_path):
    log = baseline_flight(procs, tmp_path, "pd-ik")
    m = check_clean_flight(log, "pd-ik")
    assert m["self_collisions"] == 0 and m["min_obstacle_clearance_m"] > 0, m
    assert m["min_distance_m"] < 0.5, m                # it flew toward the target (from 1.5 m)
    # The paper's target lies in the arm's plane: the goal has no yaw or roll, and a stable loop leaves
    # joints 1 and 3 alone. Gains tuned on the bent arm's inertia made joint 1 chatter between +-6 Nm.
    torque = np.array([c.torque for c in log.messages("FFM_COMMAND")])
    assert np.abs(torque[:, [0, 2]]).max() < 1e-3, np.abs(torque[:, [0, 2]]).max()
    out = procs.output("runtime")
    assert out.count("pd-ik goal q*") == 1, out        # one IK per episode
    assert "IK residual" in out


@pytest.mark.parametrize("controller", ["pd-ik", "resolved-rate", "hold-avoid"])
def test_bad_base_attitude_gives_safe_mode_and_a_restart_solves_the_goal_again(procs, tmp_path, controller):
    """The policy never reads the base attitude; the baselines do, so they check it: a non-unit base quaternion
    is SAFE with the quaternion fault bit (0x8), and so is a NaN anywhere in the state. pd-ik solves its goal on
    the first valid state of each stream, and only then."""
    _, lc, cmds = commanded_runtime(procs, "--controller", controller, "--mode", "lockstep", "--stale-ticks", "40")
    plan = [(0, dict(base_quat=[0.5, 0.0, 0.0, 0.0])), (0, dict(obstacle_pos=[float("nan")] * 3)), (0, dict()), (0, dict()),
            (0, dict(base_quat=[1.0, 0.0, 0.0, 2.0])), (0, dict()), (1, dict())]   # the last: a new episode, seq 0
    for i, (episode, override) in enumerate(plan):
        publish_state(lc, 0 if i == 6 else i, episode, **override)
        collect(lc, cmds, i + 1)
    assert [c.mode for c in cmds] == [1, 1, 0, 0, 1, 0, 0], [(c.state_seq, c.mode, c.fault_flags) for c in cmds]
    assert cmds[0].fault_flags & 0x8 and cmds[4].fault_flags & 0x8, [hex(c.fault_flags) for c in cmds]
    assert cmds[1].fault_flags & 0x2
    for c in cmds:
        assert np.all(np.isfinite(c.torque)) and np.all(np.abs(c.torque) <= BOUNDS)
    assert all(v == 0.0 for i in (0, 1, 4) for v in cmds[i].torque)
    assert np.abs(cmds[2].torque).max() > 0          # at the paper's start, off target: it pushes
    if controller == "pd-ik":
        time.sleep(0.2)
        out = procs.output("runtime")
        goals = [line for line in out.splitlines() if "pd-ik goal" in line]
        assert len(goals) == 2, out                  # seq 2 of episode 0, then seq 0 of episode 1
        assert "(episode 0, seq 2)" in goals[0] and "(episode 1, seq 0)" in goals[1], goals
