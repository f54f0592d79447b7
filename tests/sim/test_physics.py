"""Physics of the free-floating simulator: conservation laws, the generalized Jacobian, clamping,
determinism, fidelity against the RK4 reference. Each test fails when the physics breaks."""
import sys
from pathlib import Path

import numpy as np
import pytest

from ffm import sim as ffsim  # noqa: E402
from ffm.sim.studies.profiles import BOUNDS, random_bounded, sinusoids  # noqa: E402


def rollout(sim, torques, record=("ee_pos", "joint_pos")):
    out = {k: [] for k in record}
    for u in torques:
        sim.step(u)
        s = sim.state()
        for k in record:
            out[k].append(np.array(getattr(s, k)))
    return {k: np.array(v) for k, v in out.items()}


def test_default_substep_is_the_studied_one():
    # docs/physics.md chose 0.025 ms from the convergence study; the fidelity test below holds it.
    assert ffsim.Simulator().substeps_per_step == 1000


def test_linear_momentum_stays_zero_under_random_torques():
    sim = ffsim.Simulator()
    sim.reset()
    worst = 0.0
    for u in random_bounded(400, seed=7):
        sim.step(u)
        worst = max(worst, float(np.linalg.norm(sim.momentum()[0])))
    assert worst < 1e-9, f"linear momentum reached {worst:.3e} kg m/s"
    # and the motion was not trivial: the arm moved the base
    assert np.linalg.norm(sim.state().base_pos) > 1e-4


def angular_momentum_drift(substep, torques):
    sim = ffsim.Simulator(max_substep=substep)
    sim.reset()
    worst = 0.0
    for u in torques:
        sim.step(u)
        worst = max(worst, float(np.linalg.norm(sim.momentum()[1])))
    return worst


def test_angular_momentum_drift_is_bounded_and_falls_with_the_substep():
    torques = sinusoids(400)
    drifts = [angular_momentum_drift(h, torques) for h in (1e-3, 2e-4, 5e-5)]
    # first-order integrator: the drift scales with the substep (ratio 5 and 4 expected)
    assert drifts[0] > 3.0 * drifts[1] > 0, drifts
    assert drifts[1] > 2.5 * drifts[2] > 0, drifts
    # the flight default, measured at 1.8e-3 kg m^2/s (docs/physics.md); the exchanged momentum is ~30
    default = angular_momentum_drift(ffsim.default_config().max_substep, torques)
    assert default < 3e-3, f"angular momentum drift {default:.3e} kg m^2/s at the default substep"


def test_base_velocity_agrees_with_the_generalized_jacobian():
    sim = ffsim.Simulator()
    sc = ffsim.default_scenario(initial_joint_pos=[0.3, -0.5, 0.4, 0.8, -0.6, 0.2])
    sim.reset(sc)
    for _ in range(4):  # small joint motions: 0.1 s of 5% torques
        sim.step(0.05 * BOUNDS * np.array([1, -1, 1, 1, -1, 1]))
    s = sim.state()
    qd = np.array(s.joint_vel)
    assert 0.002 < np.abs(qd).max() < 0.3, qd
    base_twist = sim.reference_base_twist(qd)        # Eq. 8 from the URDF with Eigen
    measured = np.concatenate([s.base_lin_vel, s.base_ang_vel])
    err = np.abs(measured - base_twist).max() / np.abs(base_twist).max()
    assert err < 1e-3, f"base twist relative error {err:.2e}: ODE {measured}, Eq. 8 {base_twist}"
    ee_twist = sim.reference_jacobian() @ qd          # Eq. 9
    measured_ee = np.concatenate([s.ee_lin_vel, s.ee_ang_vel])
    err_ee = np.abs(measured_ee - ee_twist).max() / np.abs(ee_twist).max()
    assert err_ee < 1e-3, f"EE twist relative error {err_ee:.2e}"


def test_torques_beyond_the_bounds_are_clamped():
    big = np.array([100.0, -100.0, 50.0, 40.0, -30.0, 1e6])
    a, b = ffsim.Simulator(max_substep=1e-3), ffsim.Simulator(max_substep=1e-3)
    a.reset(); b.reset()
    for _ in range(20):
        a.step(big)
        b.step(np.clip(big, -BOUNDS, BOUNDS))
    np.testing.assert_array_equal(a.state().applied_torque, [6, -6, 6, 3, -3, 3])
    np.testing.assert_array_equal(a.state().data, b.state().data)


def test_nonfinite_torque_is_zeroed_and_counted():
    sim = ffsim.Simulator(max_substep=1e-3)
    sim.reset()
    sim.step([np.nan, np.inf, 0, 0, 0, -np.inf])
    assert sim.nonfinite_torques == 3
    assert np.all(np.isfinite(sim.state().data))
    np.testing.assert_array_equal(sim.state().applied_torque, 0.0)


def test_same_seed_gives_identical_trajectory_and_noise():
    torques = random_bounded(60, seed=3)

    def run(seed):
        sim = ffsim.Simulator(max_substep=2e-4, noise_on=1)
        sim.reset(seed=seed)
        rows = []
        for u in torques:
            sim.step(u)
            rows.append(np.concatenate([sim.state().data, sim.measured().data]))
        return np.array(rows)

    np.testing.assert_array_equal(run(11), run(11))
    assert not np.array_equal(run(11), run(12))  # the seed drives the sensor noise


def test_sensor_noise_is_off_by_default_and_multiplicative_when_on():
    sim = ffsim.Simulator(max_substep=1e-3)
    sim.reset()
    np.testing.assert_array_equal(sim.measured().data, sim.state().data)
    noisy = ffsim.Simulator(max_substep=1e-3, noise_on=1)
    noisy.reset(seed=5)
    ratios = []
    for _ in range(200):
        noisy.step(np.zeros(6))
        t, m = noisy.state(), noisy.measured()
        rel_true = np.array(t.target_pos) - np.array(t.ee_pos)
        rel_meas = np.array(m.target_pos) - np.array(t.ee_pos)
        ratios.append(rel_meas[[0, 2]] / rel_true[[0, 2]] - 1.0)  # y of the target is 0 in the paper's scenario
        assert abs(np.linalg.norm(m.target_quat) - 1.0) < 1e-12
    ratios = np.array(ratios)
    assert np.abs(ratios).max() <= 0.1 + 1e-12      # R in [-0.1, 0.1] on EE-relative vectors
    assert np.abs(ratios).max() > 0.09              # and the whole range is used
    assert abs(ratios.mean()) < 0.01


def test_fidelity_of_the_default_substep_against_the_reference():
    # The convergence study's bar (issue 2): EE error < 10 mm, every joint < 2 % of its motion, 10 s.
    torques = sinusoids(400)
    sim = ffsim.Simulator()
    sim.reset()
    ref = sim.reference_rollout(torques, rk4_dt=1e-3)
    got = rollout(sim, torques)
    ee_err = np.linalg.norm(got["ee_pos"] - ref[1:, ffsim.field_slice("ee_pos")], axis=1).max()
    qref = ref[1:, ffsim.field_slice("joint_pos")]
    joint_err = (np.abs(got["joint_pos"] - qref).max(axis=0) / (qref.max(axis=0) - qref.min(axis=0))).max()
    assert ee_err < 0.010, f"EE error {1e3 * ee_err:.2f} mm"
    assert joint_err < 0.02, f"joint error {100 * joint_err:.2f} % of motion"
    # and a 1 ms substep must fail the bar, or this test could not tell a good substep from a bad one
    coarse = ffsim.Simulator(max_substep=1e-3)
    coarse.reset()
    bad = rollout(coarse, torques)
    assert np.linalg.norm(bad["ee_pos"] - ref[1:, ffsim.field_slice("ee_pos")], axis=1).max() > 0.05


def test_initial_pose_and_target_of_the_paper():
    sim = ffsim.Simulator()
    sim.reset()
    s = sim.state()
    np.testing.assert_allclose(s.ee_pos, [0, 0, 2.675], atol=1e-12)
    np.testing.assert_allclose(s.target_pos, [0.8, 0, 1.6])
    np.testing.assert_allclose(s.target_quat, np.array([0.707, 0, 0.707, 0]) / np.hypot(0.707, 0.707))
    lin, ang = sim.momentum()
    assert np.linalg.norm(lin) == 0 and np.linalg.norm(ang) == 0


def test_drifting_tumbling_target_moves_kinematically():
    sim = ffsim.Simulator(max_substep=1e-3)
    sim.reset(ffsim.default_scenario(target_lin_vel=[0.01, 0, 0], target_ang_vel=[0, 0, 0.1]))
    for _ in range(40):
        sim.step(np.zeros(6))
    s = sim.state()
    np.testing.assert_allclose(s.target_pos, [0.81, 0, 1.6], atol=1e-12)
    q0 = np.array([0.707, 0, 0.707, 0]) / np.hypot(0.707, 0.707)
    angle = 2 * np.arccos(min(1.0, abs(np.dot(q0, s.target_quat))))
    assert abs(angle - 0.1) < 1e-9


def test_clearances_of_the_straight_arm():
    sim = ffsim.Simulator()
    sim.reset()
    c = sim.clearances()
    # links 1-3 and 3-5 are 0.2 m apart end to end with 0.06 m capsules: 0.08 m
    assert abs(c.self_min - 0.08) < 1e-12
    # the base cube (half 0.375 m) is nearer the obstacle (1.5, 0, 1) than link 3 (x = 0, r = 0.06)
    assert abs(c.obstacle_min - (np.hypot(1.5 - 0.375, 1.0 - 0.375) - 0.1)) < 1e-9
    assert c.obstacle_link == 0
    assert abs(c.obstacle_per_link[3] - (1.5 - 0.06 - 0.1)) < 1e-12


def _min_to_segment(points, a, b):
    """The smallest distance from points (n x 3) to the segment a-b."""
    ab = b - a
    t = np.clip((points - a) @ ab / (ab @ ab), 0.0, 1.0)
    return float(np.min(np.linalg.norm(points - (a + t[:, None] * ab), axis=1)))


def test_self_pairs_are_the_simulators_in_the_clearances_order():
    """ffm.sim.self_pairs() (ffsim_self_pair): the 15 pairs of bodies (a, b), b >= a + 2, a = 0..6, 0 the base's
    box; and the k-th is the pair Clearances.self_pairs[k] measures, recomputed here at random configurations
    from the capsules and the base's 0.75 m cube (one segment sampled at 2001 points: within 2e-4 m)."""
    pairs = ffsim.self_pairs()
    assert pairs == [(0, 2), (0, 3), (0, 4), (0, 5), (0, 6), (1, 3), (1, 4), (1, 5), (1, 6), (2, 4), (2, 5), (2, 6),
                     (3, 5), (3, 6), (4, 6)]
    assert len(pairs) == ffsim.NUM_SELF_PAIRS
    rng = np.random.default_rng(7)
    sim = ffsim.Simulator(max_substep=1e-3)
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    for _ in range(8):
        sim.reset(ffsim.default_scenario(initial_joint_pos=rng.uniform(-np.pi, np.pi, 6)))
        c, s = sim.clearances(), sim.state()
        caps = {i: sim.capsule(i) for i in range(1, 7)}
        rot = ffsim.quat_to_matrix(s.base_quat)
        for k, (a, b) in enumerate(pairs):
            cb = caps[b]
            pts = np.array(cb.p0[:]) + t * (np.array(cb.p1[:]) - np.array(cb.p0[:]))
            if a == 0:
                local = (pts - np.asarray(s.base_pos)) @ rot   # the box frame: the cube centred on the base frame
                want = float(np.min(np.linalg.norm(np.maximum(np.abs(local) - 0.375, 0.0), axis=1))) - cb.radius
            else:
                ca = caps[a]
                want = _min_to_segment(pts, np.array(ca.p0[:]), np.array(ca.p1[:])) - ca.radius - cb.radius
            assert abs(c.self_pairs[k] - want) < 2e-4, (k, (a, b), c.self_pairs[k], want)
        assert pairs[int(np.argmin(c.self_pairs[:]))] == (c.self_pair_a, c.self_pair_b)


def test_step_many_matches_sequential_stepping():
    torques = random_bounded(30, seed=9)
    sims = [ffsim.Simulator(max_substep=2e-4) for _ in range(3)]
    solo = [ffsim.Simulator(max_substep=2e-4) for _ in range(3)]
    for s in sims + solo:
        s.reset()
    for k in range(30):
        u = np.stack([torques[k] * f for f in (1.0, -0.5, 0.25)])
        ffsim.step_many(sims, u, n_threads=2)
        for s, row in zip(solo, u):
            s.step(row)
    for a, b in zip(sims, solo):
        np.testing.assert_array_equal(a.state().data, b.state().data)


def test_episode_result_tracks_capture_and_hold():
    # a target sitting on the EE's start pose: captured at t = 0, then pushed out of the region by torque
    sim = ffsim.Simulator(max_substep=1e-3)
    sim.reset(ffsim.default_scenario(target_pos=[0, 0, 2.675], target_quat=[1, 0, 0, 0]))
    for _ in range(10):
        sim.step(np.zeros(6))
    r = sim.episode_result()
    assert r.time_to_capture_s == 0.0 and r.capture_hold_fraction == 1.0 and r.min_distance_m < 1e-12
    outside = 0
    for _ in range(120):  # shoulder pitch at its bound swings the EE out of the region
        sim.step(BOUNDS * np.array([0, 1, 0, 0, 0, 0]))
        s = sim.state()
        d = np.linalg.norm(np.array(s.target_pos) - s.ee_pos)
        th = np.degrees(2 * np.arccos(min(1.0, abs(np.dot(s.target_quat, s.ee_quat)))))
        outside += not (d < 0.2 and th < 30)
    r = sim.episode_result()
    assert outside > 0
    assert r.ticks_after_entry == 131 and r.ticks_in_region_after_entry == 131 - outside
    assert r.capture_hold_fraction == (131 - outside) / 131
    assert r.peak_joint_speed_sq > 0 and r.steps == 130


def test_episode_result_never_captured_reports_none():
    sim = ffsim.Simulator(max_substep=1e-3)
    sim.reset()
    sim.step(np.zeros(6))
    d = sim.episode_result().as_dict()
    assert d["time_to_capture_s"] is None and d["capture_hold_fraction"] == 0.0
    assert abs(d["min_distance_m"] - np.linalg.norm([0.8, 0, 1.6 - 2.675])) < 1e-12


def _after(first, second, delay_s, substep=5e-4):
    """State vector after one step of `first`, then one of `second` taking effect delay_s into the step."""
    sim = ffsim.Simulator(max_substep=substep)
    sim.reset()
    sim.step(first)
    sim.step_delayed(second, delay_s)
    return np.array(sim.state().joint_vel), sim


def test_a_delayed_command_holds_the_previous_torque_for_the_delay():
    # issue 16's plant model: a command that reaches the plant delay_s after its state was sampled
    u0 = np.array([6.0, 0.0, 0.0, 3.0, 0.0, 0.0])
    u1 = -u0
    qd_now, sim = _after(u0, u1, 0.0)
    ref = ffsim.Simulator(max_substep=5e-4)
    ref.reset()
    ref.step(u0)
    ref.step(u1)
    assert np.array_equal(ref.state().joint_vel, qd_now), "delay 0 must be ffsim_step, bit for bit"
    same, _ = _after(u0, u0, 0.0125)
    ref.reset()
    ref.step(u0)
    ref.step(u0)
    assert np.array_equal(ref.state().joint_vel, same), "holding what is already applied changes nothing"
    # the longer the old +torque stays on, the faster joints 1 and 4 end up; the applied torque is the new one
    qd = [_after(u0, u1, d)[0] for d in (0.0, 0.005, 0.0125, 0.02)]
    for j in (0, 3):
        assert all(a[j] < b[j] for a, b in zip(qd, qd[1:])), [v[j] for v in qd]
    assert np.array_equal(sim.state().applied_torque, u1)


@pytest.mark.parametrize("delay", [-1e-6, 0.025, 0.03, float("nan"), float("inf")])
def test_a_delay_outside_the_step_is_refused(delay):
    sim = ffsim.Simulator()
    sim.reset()
    with pytest.raises(ValueError, match="step delay"):
        sim.step_delayed(np.zeros(6), delay)
