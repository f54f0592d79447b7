"""Bad input to the simulator gets a clear error naming what is wrong."""
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ffm import sim as ffsim

REPO = Path(__file__).resolve().parents[2]
URDF = REPO / "sim_ode" / "robot" / "ffm_arm.urdf"
ROLLOUT = Path(os.environ.get("FFSIM_ROLLOUT", REPO / "build" / "bin" / "ffsim-rollout"))


def broken_urdf(tmp_path, old, new):
    text = URDF.read_text()
    assert old in text
    p = tmp_path / "broken.urdf"
    p.write_text(text.replace(old, new, 1))
    return str(p)


@pytest.mark.parametrize("old,new,message", [
    ('<mass value="50"/>', '<mass value="-50"/>', "link 'link3': mass must be positive"),
    ('<mass value="5"/>', '<mass value="five"/>', "link 'link1' mass: attribute 'value' is not a finite number"),
    ('izz="1735"', 'izz="-1"', "link 'base': inertia is not positive definite"),
    ('<joint name="joint3" type="continuous">', '<joint name="joint3" type="prismatic">', "joint 'joint3': type 'prismatic' is not supported"),
    ('<child link="link4"/>', '<child link="link9"/>', "child link 'link9' is not defined"),
    ('<limit effort="3"', '<limit effort="0"', "effort limit must be positive"),
    ("</robot>", "", "cannot read or parse XML"),
])
def test_malformed_urdf_is_named(tmp_path, old, new, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ffsim.Simulator(urdf=broken_urdf(tmp_path, old, new))


def test_missing_urdf_is_named(tmp_path):
    with pytest.raises(ValueError, match="nothere.urdf"):
        ffsim.Simulator(urdf=str(tmp_path / "nothere.urdf"))


@pytest.mark.parametrize("field,value,message", [
    ("target_pos", [np.nan, 0, 0], r"target_pos\[0\] is not finite"),
    ("target_quat", [0, 0, 0, 0], "target_quat must be finite and non-zero"),
    ("target_quat", [2, 0, 0, 0], "target_quat must be a unit quaternion"),
    ("initial_joint_pos", [0, 0, 99, 0, 0, 0], r"initial_joint_pos\[2\] must be finite"),
    ("obstacle_radius", -1.0, "obstacle_radius must be in"),
])
def test_bad_scenario_value_is_named(field, value, message):
    sim = ffsim.Simulator(max_substep=1e-3)
    with pytest.raises(ValueError, match=message):
        sim.reset(ffsim.default_scenario(**{field: value}))


@pytest.mark.parametrize("substep", [0.0, -1e-4, 2e-3, float("nan")])
def test_bad_substep_is_named(substep):
    with pytest.raises(ValueError, match="substep must be in"):
        ffsim.Simulator(max_substep=substep)


def test_scenario_file_errors_name_the_line(tmp_path):
    p = tmp_path / "bad.scenario"
    p.write_text("target_pos = 0.8 0 1.6\nobstacle_pos = 1.5 0\n")
    with pytest.raises(ValueError, match=r"bad.scenario:2: obstacle_pos needs 3 numbers, got 2"):
        ffsim.load_scenario_file(p)
    p.write_text("target_pos = 0.8 0 1.6\nspeed = 3\n")
    with pytest.raises(ValueError, match=r"bad.scenario:2: unknown scenario key 'speed'"):
        ffsim.load_scenario_file(p)


def test_shipped_scenario_file_is_the_default():
    a = ffsim.load_scenario_file(REPO / "sim_ode" / "scenarios" / "paper.scenario")
    b = ffsim.default_scenario()
    assert bytes(a) == bytes(b)


def run_rollout(args, stdin):
    return subprocess.run([str(ROLLOUT), *args], input=stdin, capture_output=True, text=True)


def test_rollout_cli_writes_the_documented_csv(tmp_path):
    torques = "u1,u2,u3,u4,u5,u6\n" + "1,0,0,0,0,0.5\n" * 5
    r = run_rollout(["--substep", "1e-3"], torques)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert lines[0] == ("t,base_x,base_y,base_z,base_qw,base_qx,base_qy,base_qz,q1,q2,q3,q4,q5,q6,"
                        "qd1,qd2,qd3,qd4,qd5,qd6,ee_x,ee_y,ee_z,ee_qw,ee_qx,ee_qy,ee_qz")
    assert len(lines) == 1 + 6  # the initial state and one row per control step
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    np.testing.assert_allclose(rows[:, 0], np.arange(6) * 0.025)
    np.testing.assert_allclose(rows[0, 20:23], [0, 0, 2.675])
    assert rows[-1, 14] > 0  # joint 1 accelerated positively under +torque (URDF convention)
    out = tmp_path / "traj.csv"
    r2 = run_rollout(["--substep", "1e-3", "--out", str(out)], torques)
    assert r2.returncode == 0 and out.read_text() == r.stdout


def test_rollout_cli_names_a_bad_line():
    r = run_rollout([], "u1,u2,u3,u4,u5,u6\n1,2,3,4,5,6\n1,2,x,4,5,6\n")
    assert r.returncode != 0 and "stdin:3: 'x' is not a finite number" in r.stderr
    r = run_rollout([], "a,b,c\n")
    assert r.returncode != 0 and "expected the header u1,u2,u3,u4,u5,u6" in r.stderr
    r = run_rollout(["--help"], "")
    assert r.returncode == 0 and "--substep" in r.stdout


def test_rollout_cli_reference_mode_agrees_with_ode_for_gentle_torques():
    torques = "u1,u2,u3,u4,u5,u6\n" + "0.5,0.5,0.5,0.2,0.2,0.2\n" * 40
    ode = run_rollout([], torques)
    ref = run_rollout(["--reference", "1e-3"], torques)
    a = np.array([[float(x) for x in l.split(",")] for l in ode.stdout.strip().splitlines()[1:]])
    b = np.array([[float(x) for x in l.split(",")] for l in ref.stdout.strip().splitlines()[1:]])
    assert np.abs(a[:, 20:23] - b[:, 20:23]).max() < 1e-4
