"""The hold-and-avoid teacher (training/baselines.py HoldAvoid, issue 15): it reaches, holds and goes around
the obstacle where the resolved-rate teacher hits it; its torques are always within the bounds."""
import numpy as np
import pytest

from ffm import sim as ffsim
from ffm.training import scenarios
from ffm.training.baselines import TEACHERS, TORQUE_BOUNDS, HoldAvoid, ResolvedRate, _scale_into_bounds


def fly(teacher, scenario, seed=0, noise=0):
    sim = ffsim.Simulator(max_substep=5e-4, noise_on=noise)
    sim.reset(scenario, seed=seed)
    for _ in range(400):
        u = teacher.torque(sim, sim.measured())
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= TORQUE_BOUNDS + 1e-12), u
        sim.step(u)
    return sim.episode_result().as_dict()


def test_scaling_into_the_bounds_keeps_the_direction():
    u = np.array([12.0, -3.0, 0.0, 1.5, 0.0, -6.0])
    s = _scale_into_bounds(u)
    assert np.max(np.abs(s) / TORQUE_BOUNDS) == pytest.approx(1.0)
    np.testing.assert_allclose(s / np.linalg.norm(s), u / np.linalg.norm(u))
    small = np.array([1.0, 0, 0, 0, 0, 0])
    assert _scale_into_bounds(small) is small


def test_hold_avoid_holds_the_paper_target_strictly():
    r = fly(HoldAvoid(), None, seed=1)
    assert r["strict_success"] and not r["collision"], r
    assert r["min_distance_m"] <= 0.058 and r["min_orientation_error_deg"] <= 4.85
    assert r["final_distance_m"] <= 0.05, r     # held: still there at the end, not passing through


def test_hold_avoid_goes_around_the_obstacle_that_resolved_rate_hits():
    sc = ffsim.load_scenario_file(scenarios.set_files("validation")[0])
    rr = fly(ResolvedRate(), sc)
    assert rr["obstacle_collisions"] > 0, rr                    # the scenario does test avoidance
    ha = fly(HoldAvoid(), sc)
    assert ha["obstacle_collisions"] == 0 and ha["min_obstacle_clearance_m"] > 0, ha
    assert ha["strict_success"], ha


def test_the_teachers_by_name():
    assert set(TEACHERS) == {"resolved-rate", "hold-avoid"}


def test_a_wound_up_wrist_is_a_configuration_like_any_other():
    """A student spun joint 6 past 2 pi during DAgger (the joints are continuous): the teacher labels it."""
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset()
    for _ in range(60):
        sim.step([0, 0, 0, 0, 0, 3.0])           # the light wrist winds up
    assert abs(sim.state().joint_pos[5]) > 2 * np.pi
    u = HoldAvoid().torque(sim, sim.measured())
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= TORQUE_BOUNDS + 1e-12)
