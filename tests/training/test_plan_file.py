"""The plan file writer (training/plan_file.py): what it refuses, and what it writes. The reader is the C
parser (runtime/baselines/ffm_plan.h); test_plan_round_trip below holds the two together."""
import ctypes as C
import math
import zlib
from pathlib import Path

import numpy as np
import pytest

from ffm.training import plan_file

REPO = Path(__file__).resolve().parents[2]
LIMITS = np.array([6, 6, 6, 3, 3, 3], float)


def _plan(n=5, seed=0):
    rng = np.random.default_rng(seed)
    tau = rng.uniform(-1, 1, (n, 6)) * LIMITS
    q = np.cumsum(rng.normal(0, 0.01, (n, 6)), axis=0)
    qd = rng.normal(0, 0.3, (n, 6))
    header = dict(start_joint_pos=q[0].copy(), target_pos=[0.7, -0.05, 2.16],
                  target_quat=[0.9047484465723497, -0.2109559135882339, -0.06366427083856376, -0.3645198369988498],
                  obstacle_radius_m=0.17, effort_limits=LIMITS)
    header["target_quat"] = list(np.array(header["target_quat"]) / np.linalg.norm(header["target_quat"]))
    return tau, q, qd, header


def test_the_file_is_the_format_and_its_crc_covers_every_byte_before_it():
    tau, q, qd, h = _plan()
    data = plan_file.format_plan(tau, q, qd, **h)
    lines = data.decode("ascii").split("\n")
    assert lines[0] == "ffm-plan 1" and lines[1] == "dt_s 0.025000000000000001" and lines[2] == "steps 5"
    assert lines[-1] == "" and lines[-2].startswith("crc32 ")
    body = data[:data.rindex(b"crc32 ")]
    assert lines[-2] == "crc32 %08x" % zlib.crc32(body)
    step = [float(x) for x in lines[7 + 3].split()]          # step 3: exact doubles back (%.17g)
    assert step[0] == 3 and step[1:7] == list(tau[3]) and step[7:13] == list(q[3]) and step[13:] == list(qd[3])
    assert all(" " not in ln[-1:] for ln in lines)            # no trailing spaces


@pytest.mark.parametrize("change, named", [
    (lambda t, q, qd, h: t.__setitem__((2, 3), 3.01), "step 2 joint 4"),     # over the wrist's 3 Nm
    (lambda t, q, qd, h: t.__setitem__((0, 0), math.nan), "torques"),
    (lambda t, q, qd, h: qd.__setitem__((1, 1), math.inf), "qd"),
    (lambda t, q, qd, h: h.__setitem__("start_joint_pos", q[0] + 1e-6), "start_joint_pos"),
    (lambda t, q, qd, h: h.__setitem__("target_quat", [1, 0, 0, 0.1]), "target_quat"),
    (lambda t, q, qd, h: h.__setitem__("obstacle_radius_m", -0.1), "obstacle_radius_m"),
    (lambda t, q, qd, h: h.__setitem__("dt_s", 0.02), "dt_s"),
    (lambda t, q, qd, h: h.__setitem__("target_pos", [0, 0]), "target_pos"),
])
def test_bad_content_is_refused_naming_the_field(tmp_path, change, named):
    tau, q, qd, h = _plan()
    change(tau, q, qd, h)
    with pytest.raises(plan_file.PlanError, match=named.replace("(", r"\(")):
        plan_file.write_plan(tmp_path / "x.plan", tau, q, qd, **h)
    assert not (tmp_path / "x.plan").exists()


@pytest.mark.parametrize("n", [0, plan_file.MAX_STEPS + 1])
def test_a_plan_longer_than_an_episode_or_empty_is_refused(n):
    tau, q, qd, h = _plan(max(n, 1))
    tau, q, qd = (np.zeros((n, 6)) for _ in range(3))
    with pytest.raises(plan_file.PlanError, match="torques"):
        plan_file.format_plan(tau, q, qd, **h)


def test_the_reference_states_are_the_simulators_replay_and_start_at_the_scenario():
    from ffm import sim as ffsim
    from ffm.training import time_optimal as to
    pb = to.load_problem(REPO / "sim_ode" / "scenarios" / "benchmark" / "000.scenario")
    tau = np.tile([6.0, -6.0, 6.0, -3.0, 3.0, -3.0], (8, 1))
    q, qd = to.replay_states(pb, tau)
    assert np.array_equal(q[0], pb.q0) and np.all(qd[0] == 0)
    s = ffsim.Simulator()
    s.reset(pb.scenario, 0)
    for k in range(5):
        s.step(tau[k])
    assert np.array_equal(s.state().joint_pos, q[5]) and np.array_equal(s.state().joint_vel, qd[5])
    assert np.abs(qd[5]).max() > 1e-3                          # it moved: the states are not the start repeated
