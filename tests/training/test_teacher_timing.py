"""HoldAvoid's pacing (issue 15): the coordinated twist puts position and orientation on one line in pose
space, and the coupled brake keeps the joint rates stoppable within the joint motion left under the coupled
torque bounds; the in-process evaluator's command line checks its input."""
import numpy as np
import pytest

from ffm import sim as ffsim
from ffm.training import baselines
from ffm.training.baselines import TORQUE_BOUNDS, HoldAvoid


def _inertia():
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset(ffsim.default_scenario(initial_joint_pos=[0.3, 0.2, -0.2, 0.4, 0.5, 0.1]))
    return sim.reference_joint_inertia()[0]


def test_the_coupled_brake_keeps_the_stopping_distance_within_the_motion_left():
    m = _inertia()
    rng = np.random.default_rng(0)
    t = HoldAvoid(brake_coupled=0.8)
    limited = 0
    for _ in range(200):
        qd = rng.normal(size=6) * rng.uniform(0.01, 0.5)
        dq = rng.normal(size=6) * rng.uniform(0.001, 1.0)
        f = t._coupled_brake_factor(qd, dq, m)
        assert 0.0 <= f <= 1.0
        v = qd * f
        n = np.linalg.norm(v)
        s = v / n
        # the largest deceleration along v that the bounds allow, with the full (coupled) inertia
        alpha = np.min(TORQUE_BOUNDS / np.abs(m @ s))
        assert np.all(np.abs(m @ (alpha * s)) <= TORQUE_BOUNDS * (1 + 1e-9))
        stop = n * n / (2 * alpha)                    # distance to stop from |v| at alpha
        assert stop <= 0.8 * np.linalg.norm(dq) * (1 + 1e-9), (stop, np.linalg.norm(dq))
        limited += f < 1.0
    assert 20 < limited < 200          # both regimes seen: the brake can bind and can leave qd alone


def test_the_coupled_brake_is_the_stopping_speed_along_the_rates():
    """Near the goal the rate vector is cut to sqrt(2 share alpha |dq|), alpha the deceleration along it at
    which the first joint reaches its bound with the full inertia (joint 2's motion loads the wrist's 3 Nm
    through H*_42, H*_52); far from the goal it is left alone."""
    m = _inertia()
    qd = np.array([0.0, 0.2, 0.0, 0.05, 0.0, 0.0])
    s = qd / np.linalg.norm(qd)
    alpha = np.min(TORQUE_BOUNDS / np.abs(m @ s))
    assert np.max(np.abs(m @ (alpha * s)) / TORQUE_BOUNDS) == pytest.approx(1.0)
    t = HoldAvoid(brake_coupled=1.0)
    near = np.full(6, 0.004)
    f = t._coupled_brake_factor(qd, near, m)
    assert f < 1.0
    assert f * np.linalg.norm(qd) == pytest.approx(np.sqrt(2 * alpha * np.linalg.norm(near)))
    assert t._coupled_brake_factor(qd, np.full(6, 10.0), m) == 1.0
    assert t._coupled_brake_factor(np.zeros(6), near, m) == 1.0


def test_the_coordinated_twist_puts_position_and_orientation_on_one_line():
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset()
    meas = sim.measured()
    e_p = np.asarray(meas.target_pos) - np.asarray(meas.ee_pos)
    e_r = ffsim.rotation_error(np.asarray(meas.target_quat), np.asarray(meas.ee_quat))
    t = HoldAvoid(coordinate=1.0)
    tw = t._twist(e_p, e_r)
    pace = tw[:3] @ e_p / (e_p @ e_p)
    np.testing.assert_allclose(tw, pace * np.concatenate([e_p, e_r]), rtol=1e-12)
    assert np.linalg.norm(tw[:3]) <= t.v_max * (1 + 1e-12) and np.linalg.norm(tw[3:]) <= t.w_max * (1 + 1e-12)
    assert pace <= min(t.kp_lin, t.kp_ang)
    # the uncoordinated twist limits each on its own: a different direction in pose space
    tw0 = HoldAvoid(coordinate=0.0)._twist(e_p, e_r)
    assert not np.allclose(tw0 / np.linalg.norm(tw0), tw / np.linalg.norm(tw))


@pytest.mark.parametrize("argv, field", [(["--only", "99"], "--only"), (["--only", "a"], "--only"),
                                         (["--set", "nope"], "--set"), (["--substep", "0"], "--substep"),
                                         (["--set-param", "k_vel=x"], "--set-param"),
                                         (["--set-param", "bogus=1"], "--set-param")])
def test_the_evaluator_names_the_bad_option(argv, field, capsys):
    assert baselines._main(argv + ["--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {field}")


def test_the_evaluator_flies_a_scenario_and_writes_its_rows(tmp_path, capsys):
    out = tmp_path / "rows.csv"
    assert baselines._main(["--only", "0", "--quiet", "--csv", str(out)]) == 0
    text = out.read_text().splitlines()
    assert text[0].startswith("scenario,") and text[1].startswith("000,")
    assert "strict 100.0 %" in capsys.readouterr().out
