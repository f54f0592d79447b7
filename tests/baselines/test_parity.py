"""Parity of the C baselines (libffm_baselines.so, the same sources ffm-flight links) with the simulator's
reference model (sim_ode/reference_dynamics.cpp, through ffsim) and with training/baselines.py::ResolvedRate,
on states the simulator produced under random bounded torques and under the Python controller itself.

Tolerances, and what was measured when they were set:
  J_g (entries of order 1)         1e-9 absolute      measured 2e-16
  H* and H_mm                      1e-9 relative      measured 9e-16 relative
  TCP pose, against the reference  1e-12              measured 1e-16 (the same model through another code path)
  TCP pose, against ODE's bodies   1e-4 m             measured 5e-6 m: ODE's joint constraint error, not kinematics
  resolved-rate torque             1e-9 Nm            measured 5e-12 Nm (of 6)
  clearances, against the simulator 1e-9 m            (the same geometry; the base box's golden-section search)
  base twist per joint rate        1e-9               against the reference model
  hold-avoid torque                1e-8 Nm            measured 7e-10 Nm: the dampers' finite differences (step 1e-4) amplify rounding
"""
import ctypes as C
import os
from pathlib import Path

import numpy as np
import pytest

from ffm import sim as ffsim
from ffm.training import scenarios
from ffm.training.baselines import TORQUE_BOUNDS, HoldAvoid, ResolvedRate

REPO = Path(__file__).resolve().parents[2]
LIB_PATH = Path(os.environ.get("FFM_BASELINES_LIB") or REPO / "build" / "lib" / "libffm_baselines.so")
# ffm_baseline_input, in its order: 36 doubles, no padding (runtime/baselines/ffm_baselines.h)
INPUT_FIELDS = ("base_pos", "base_quat", "joint_pos", "joint_vel", "ee_pos", "ee_quat", "target_pos", "target_quat",
                "obstacle_pos")
PD_IK, RESOLVED_RATE, HOLD_AVOID = 1, 2, 3


def _load():
    if not LIB_PATH.exists():
        pytest.skip(f"{LIB_PATH} not built (make)")
    lib = C.CDLL(str(LIB_PATH))
    d = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    sig = {
        "ffm_robot_model_urdf": (C.c_void_p, []),
        "ffm_kin_tcp_pose": (C.c_int, [d, d, C.c_void_p, d, d, d]),
        "ffm_kin_free_floating": (C.c_int, [d, d, d, C.c_void_p, d, d, d]),
        "ffm_baseline_size": (C.c_size_t, []),
        "ffm_baseline_init": (C.c_uint32, [C.c_void_p, C.c_int, C.c_void_p]),
        "ffm_baseline_act": (C.c_uint32, [d, C.c_void_p, d]),
        "ffm_hold_avoid_set_obstacle_radius": (C.c_uint32, [C.c_void_p, C.c_double]),
        "ffm_kin_base_twist": (C.c_int, [d, C.c_void_p, d, d, d]),
        "ffm_clearance_at": (C.c_int, [d, d, C.c_void_p, d, d, d, d, C.c_double]),
        "ffm_robot_model_self_pair": (C.c_int, [C.c_void_p, C.c_int, C.POINTER(C.c_int), C.POINTER(C.c_int)]),
        "ffm_ik_solve": (C.c_double, [d, C.POINTER(C.c_int), C.c_void_p, d, d, d, d, d, C.c_int, C.c_double]),
    }
    for name, (res, args) in sig.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib


LIB = _load()
MODEL = LIB.ffm_robot_model_urdf()


def baseline_input(s: ffsim.State) -> np.ndarray:
    return np.concatenate([np.asarray(getattr(s, f), dtype=float) for f in INPUT_FIELDS])


class Controller:
    def __init__(self, kind, obstacle_radius=None):
        self.mem = (C.c_double * ((LIB.ffm_baseline_size() + 7) // 8))()   # 8-byte aligned, caller-owned
        assert LIB.ffm_baseline_init(self.mem, kind, MODEL) == 0
        if obstacle_radius is not None:
            assert LIB.ffm_hold_avoid_set_obstacle_radius(self.mem, obstacle_radius) == 0

    def torque(self, s: ffsim.State) -> np.ndarray:
        u = np.zeros(6)
        faults = LIB.ffm_baseline_act(u, self.mem, baseline_input(s))
        assert faults == 0, hex(faults)
        return u


def c_free_floating(s):
    jg, hf, hx = np.zeros(36), np.zeros(36), np.zeros(36)
    assert LIB.ffm_kin_free_floating(jg, hf, hx, MODEL, np.array(s.base_pos), np.array(s.base_quat), np.array(s.joint_pos)) == 0
    return jg.reshape(6, 6), hf.reshape(6, 6), hx.reshape(6, 6)


def c_tcp_pose(base_pos, base_quat, q):
    p, quat = np.zeros(3), np.zeros(4)
    assert LIB.ffm_kin_tcp_pose(p, quat, MODEL, np.asarray(base_pos, float), np.asarray(base_quat, float), np.asarray(q, float)) == 0
    return p, quat


@pytest.fixture(scope="module")
def samples():
    """100 (state, reference J_g, reference H*, H_mm, Python torque) records: two episodes of random bounded
    torques from random initial joint angles, then one flown by the Python ResolvedRate (its own, mostly
    unsaturated, states); sensor noise on in the second and third, so the measured target is not the truth.
    The 0.5 ms substep: parity is about the state, not about how accurately it was integrated."""
    rng = np.random.default_rng(20261214)
    teacher = ResolvedRate()
    out = []
    for episode in range(3):
        flown = episode == 2
        sim = ffsim.Simulator(max_substep=5e-4, noise_on=int(episode >= 1))
        init = np.zeros(6) if flown else rng.uniform(-2.0, 2.0, 6)
        sim.reset(ffsim.default_scenario(initial_joint_pos=init), seed=episode)
        u = np.zeros(6)
        for k in range(400 if flown else 100):
            m = sim.measured()
            if flown:
                u = teacher.torque(sim, m)
            elif k % 4 == 0:
                u = rng.uniform(-1, 1, 6) * TORQUE_BOUNDS
            if (flown and k % 8 == 0) or (not flown and k % 4 == 3):
                free, fixed = sim.reference_joint_inertia()
                out.append(dict(measured=m, truth=sim.state(), jg=sim.reference_jacobian(), h_free=free, h_fixed=fixed,
                                torque=teacher.torque(sim, m)))
            sim.step(u)
    assert len(out) == 100
    return out


def test_generalized_jacobian_and_joint_inertias_match_the_reference_model(samples):
    worst = np.zeros(3)
    for r in samples:
        jg, hf, hx = c_free_floating(r["measured"])
        np.testing.assert_allclose(jg, r["jg"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(hf, r["h_free"], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(np.diag(hf), np.diag(r["h_free"]), rtol=1e-9, atol=0)
        np.testing.assert_allclose(hx, r["h_fixed"], rtol=1e-9, atol=1e-12)
        worst = np.maximum(worst, [np.abs(jg - r["jg"]).max(), np.abs(hf - r["h_free"]).max() / np.abs(r["h_free"]).max(),
                                   np.abs(hx - r["h_fixed"]).max() / np.abs(r["h_fixed"]).max()])
    print(f"worst: J_g {worst[0]:.1e}, H* {worst[1]:.1e} (rel), H_mm {worst[2]:.1e} (rel)")
    # the base's reaction is in there: J_g is not the fixed-base Jacobian on these states
    assert max(np.abs(r["jg"] - r["jg"].T).max() for r in samples) > 0


def test_tcp_pose_matches_the_reference_model_and_the_simulator(samples):
    sim = ffsim.Simulator(max_substep=1e-3)
    for r in samples[::3]:
        q = (np.array(r["truth"].joint_pos) + np.pi) % (2 * np.pi) - np.pi   # the scenario takes +-2 pi
        # the reference's TCP at these joint angles, base at rest at the origin (its initial state)
        sim.reset(ffsim.default_scenario(initial_joint_pos=q))
        ref = ffsim.State(sim.reference_rollout(np.zeros((0, 6)))[0])
        p, quat = c_tcp_pose([0, 0, 0], [1, 0, 0, 0], ref.joint_pos)
        np.testing.assert_allclose(p, ref.ee_pos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(quat, ref.ee_quat, rtol=0, atol=1e-12)
    for r in samples:
        # and ODE's own TCP, with the base where the simulator has it
        s = r["truth"]
        p, quat = c_tcp_pose(s.base_pos, s.base_quat, s.joint_pos)
        np.testing.assert_allclose(p, s.ee_pos, rtol=0, atol=1e-4)
        assert abs(abs(np.dot(quat, s.ee_quat)) - 1.0) < 1e-8


def test_resolved_rate_torque_matches_training_baselines(samples):
    c = Controller(RESOLVED_RATE)
    got = np.array([c.torque(r["measured"]) for r in samples])
    want = np.array([r["torque"] for r in samples])
    unsaturated = np.abs(want) < TORQUE_BOUNDS - 1e-9
    assert unsaturated.mean() > 0.3, "too few unsaturated components: the comparison would only test the clamp"
    err = np.abs(got - want).max()
    assert err < 1e-9, (f"C and Python ResolvedRate differ by {err:.3g} Nm: are ffm_baseline_init's gains still "
                        f"{ResolvedRate()}?")
    assert np.all(np.abs(got) <= TORQUE_BOUNDS)


def test_pd_ik_goal_puts_the_reference_models_tcp_on_the_target():
    """The IK works on the C model; the reference model, another code path, agrees that the goal it found
    reaches the paper's target from the paper's start."""
    sc = ffsim.default_scenario()
    q, its = np.zeros(6), C.c_int(0)
    res = LIB.ffm_ik_solve(q, C.byref(its), MODEL, np.zeros(3), np.array([1.0, 0, 0, 0]), np.array(sc.target_pos[:]),
                           np.array(sc.target_quat[:]), np.zeros(6), 200, 1e-10)
    assert res < 1e-10 and its.value < 200
    sim = ffsim.Simulator(max_substep=1e-3)
    sim.reset(ffsim.default_scenario(initial_joint_pos=q))
    ref = ffsim.State(sim.reference_rollout(np.zeros((0, 6)))[0])
    np.testing.assert_allclose(ref.ee_pos, sc.target_pos[:], atol=1e-9)
    assert abs(abs(np.dot(ref.ee_quat, sc.target_quat[:])) - 1.0) < 1e-12
    # and the C controller flies toward exactly that goal from the paper's start
    pd = Controller(PD_IK)
    sim.reset()
    u = pd.torque(sim.measured())
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= TORQUE_BOUNDS) and np.abs(u).max() > 0


@pytest.fixture(scope="module")
def avoiding():
    """States of HoldAvoid's own flight around an obstacle (the first validation scenario, which resolved-rate
    hits: tests/training/test_teacher.py), noise off, with the Python teacher's torque at each and the truth.
    The teacher is told the true radius through assumed_radius, as the C controller is."""
    sc = ffsim.load_scenario_file(scenarios.set_files("validation")[0])
    radius = float(sc.obstacle_radius)
    teacher = HoldAvoid(assumed_radius=radius)
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset(sc, seed=0)
    out = []
    for k in range(400):
        m = sim.measured()
        u = teacher.torque(sim, m)
        if k % 5 == 0:
            out.append(dict(measured=m, truth=sim.state(), clearances=sim.clearances(), torque=u, radius=radius,
                            base_twist=np.stack([sim.reference_base_twist(e) for e in np.eye(6)], axis=1)))
        sim.step(u)
    return out


def test_clearances_match_the_simulators(avoiding):
    worst = 0.0
    for r in avoiding:
        s = r["truth"]
        ob, sp = np.zeros(7), np.zeros(15)
        assert LIB.ffm_clearance_at(ob, sp, MODEL, np.array(s.base_pos), np.array(s.base_quat), np.array(s.joint_pos),
                                    np.array(s.obstacle_pos), r["radius"]) == 0
        # the simulator measures on ODE's bodies, whose joints drift by its constraint error (5e-6 m above)
        np.testing.assert_allclose(ob, r["clearances"].obstacle_per_link[:], atol=1e-4)
        np.testing.assert_allclose(sp, r["clearances"].self_pairs[:], atol=1e-4)
        worst = max(worst, np.abs(ob - r["clearances"].obstacle_per_link[:]).max())
    print(f"worst obstacle clearance difference {worst:.1e} m")
    # the flight does go near the obstacle, so the dampers below were exercised
    assert min(np.min(r["clearances"].obstacle_per_link[1:]) for r in avoiding) < 0.25


def test_the_generated_self_pairs_are_the_simulators():
    """The runtime's model carries the simulator's pair list (generated from ffm::self_collision_pairs()), read
    here through both libraries' C ABIs; the accessor refuses a bad index or a NULL and writes nothing."""
    sim_pairs = ffsim.self_pairs()
    assert len(sim_pairs) == 15
    got = []
    for k in range(len(sim_pairs)):
        a, b = C.c_int(-7), C.c_int(-7)
        assert LIB.ffm_robot_model_self_pair(MODEL, k, C.byref(a), C.byref(b)) == 0
        got.append((a.value, b.value))
    assert got == sim_pairs
    a, b = C.c_int(-7), C.c_int(-7)
    for k in (-1, len(sim_pairs), 1 << 30):
        assert LIB.ffm_robot_model_self_pair(MODEL, k, C.byref(a), C.byref(b)) == -1
    assert LIB.ffm_robot_model_self_pair(None, 0, C.byref(a), C.byref(b)) == -1
    assert LIB.ffm_robot_model_self_pair(MODEL, 0, None, C.byref(b)) == -1
    assert LIB.ffm_robot_model_self_pair(MODEL, 0, C.byref(a), None) == -1
    assert (a.value, b.value) == (-7, -7)


def test_self_clearances_match_the_simulators_at_random_poses():
    """ffm_clearance's self_pairs, pair by pair, against the simulator's Clearances.self_pairs at random joint
    angles (the simulator just reset there: no joint drift, so the same geometry to 1e-9 m)."""
    rng = np.random.default_rng(20260301)
    sim = ffsim.Simulator(max_substep=1e-3)
    n = len(ffsim.self_pairs())
    worst = 0.0
    for _ in range(40):
        sc = ffsim.default_scenario(initial_joint_pos=rng.uniform(-np.pi, np.pi, 6))
        sim.reset(sc)
        s, c = sim.state(), sim.clearances()
        ob, sp = np.zeros(7), np.zeros(n)
        assert LIB.ffm_clearance_at(ob, sp, MODEL, np.array(s.base_pos), np.array(s.base_quat), np.array(s.joint_pos),
                                    np.array(s.obstacle_pos), sc.obstacle_radius) == 0
        np.testing.assert_allclose(sp, c.self_pairs[:], rtol=0, atol=1e-9)
        worst = max(worst, np.abs(sp - c.self_pairs[:]).max())
    print(f"worst self clearance difference {worst:.1e} m")


def test_base_twist_matches_the_reference_model(avoiding):
    for r in avoiding:
        s = r["measured"]
        bt = np.zeros(36)
        assert LIB.ffm_kin_base_twist(bt, MODEL, np.array(s.base_pos), np.array(s.base_quat), np.array(s.joint_pos)) == 0
        np.testing.assert_allclose(bt.reshape(6, 6), r["base_twist"], rtol=0, atol=1e-9)


def test_hold_avoid_torque_matches_training_baselines(avoiding):
    c = Controller(HOLD_AVOID, obstacle_radius=avoiding[0]["radius"])
    got = np.array([c.torque(r["measured"]) for r in avoiding])
    want = np.array([r["torque"] for r in avoiding])
    err = np.abs(got - want).max()
    assert err < 1e-8, f"C and Python HoldAvoid differ by {err:.3g} Nm: are ffm_baseline_init's gains still {HoldAvoid()}?"
    assert np.all(np.abs(got) <= TORQUE_BOUNDS)
    # not only the clamp: most torques are inside the bounds
    assert (np.abs(want) < TORQUE_BOUNDS - 1e-9).mean() > 0.3


def test_hold_avoid_assumes_the_largest_radius_unless_told():
    """The bus carries the obstacle's centre, not its size: without a mission parameter the C controller keeps
    the distribution's largest radius (0.2 m) away, as HoldAvoid(assumed_radius=0.2) does."""
    sc = ffsim.load_scenario_file(scenarios.set_files("validation")[0])
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset(sc, seed=0)
    teacher = HoldAvoid(assumed_radius=0.2)
    c = Controller(HOLD_AVOID)
    for _ in range(120):
        m = sim.measured()
        u = teacher.torque(sim, m)
        np.testing.assert_allclose(c.torque(m), u, atol=1e-8)
        sim.step(u)
    mem = Controller(HOLD_AVOID).mem
    for bad in (float("nan"), -0.1, 11.0):
        assert LIB.ffm_hold_avoid_set_obstacle_radius(mem, bad) != 0
