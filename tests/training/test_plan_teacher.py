"""training/plan_teacher.py: the C plan tracker's law as a DAgger teacher.

Parity: a committed plan flown in-process by the C tracker (libffm_baselines.so, the sources ffm-flight links);
at every step the teacher's torque equals the C tracker's to 1e-8 Nm, through the plan (the tracking law) and
after it (hold-avoid, which the Python HoldAvoid matches to 1e-8: tests/baselines/test_parity.py)."""
import ctypes as C
import shutil

import numpy as np
import pytest

from ffm import sim as ffsim
from ffm.export import ffm_checkpoint
from ffm.training import imitation
from ffm.training import plan_teacher as P
from ffm.training.baselines import TORQUE_BOUNDS

REPO = P.REPO
PLAN = REPO / "docs" / "data" / "plans" / "benchmark" / "000.plan"
SCENARIO = REPO / "sim_ode" / "scenarios" / "benchmark" / "000.scenario"
INPUT_FIELDS = ("base_pos", "base_quat", "joint_pos", "joint_vel", "ee_pos", "ee_quat", "target_pos", "target_quat",
                "obstacle_pos")   # ffm_baseline_input's order


@pytest.fixture(scope="module")
def lib():
    try:
        lib = P.baselines_lib()
    except P.PlanTeacherError as e:
        pytest.skip(str(e))
    d = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    lib.ffm_robot_model_urdf.restype = C.c_void_p
    lib.ffm_plan_tracker_size.restype = C.c_size_t
    lib.ffm_plan_tracker_init.restype = C.c_uint32
    lib.ffm_plan_tracker_init.argtypes = [C.c_void_p, C.c_void_p, C.c_void_p]
    lib.ffm_plan_tracker_act.restype = C.c_uint32
    lib.ffm_plan_tracker_act.argtypes = [d, C.c_void_p, d, C.c_int64]
    return lib


def test_teacher_is_the_c_trackers_law_through_the_plan_and_after_it(lib):
    data = PLAN.read_bytes()
    plan_mem = C.create_string_buffer(lib.ffm_plan_size())
    assert lib.ffm_plan_parse(plan_mem, data, len(data), None, 0) == 0
    tracker = (C.c_double * ((lib.ffm_plan_tracker_size() + 7) // 8))()
    assert lib.ffm_plan_tracker_init(tracker, plan_mem, lib.ffm_robot_model_urdf()) == 0
    plan = P.read_plan(PLAN, lib)
    teacher = P.PlanTeacher([plan])
    # At the flight substep with the plan's torques the state IS the plan's replay (zero feedback). So: the
    # training substep and a disturbance torque, which the C tracker must correct (and stays within its 0.1 rad)
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset(ffsim.load_scenario_file(SCENARIO), seed=0)
    rng = np.random.default_rng(3)
    worst, feedback = 0.0, 0.0
    for k in range(plan.steps + 60):
        m = sim.measured()
        u_c = np.zeros(6)
        assert lib.ffm_plan_tracker_act(u_c, tracker, np.concatenate([np.asarray(getattr(m, f), float)
                                                                      for f in INPUT_FIELDS]), k) == 0
        u_py = teacher.torque(sim, m)
        worst = max(worst, float(np.max(np.abs(u_py - u_c))))
        if k < plan.steps:
            feedback = max(feedback, float(np.max(np.abs(u_c - plan.tau[k]))))
        assert np.all(np.abs(u_py) <= TORQUE_BOUNDS)
        sim.step(np.clip(u_c + rng.normal(0, 0.1, 6) * TORQUE_BOUNDS, -TORQUE_BOUNDS, TORQUE_BOUNDS))
    assert worst <= 1e-8, worst
    assert feedback > 0.05, feedback               # the law's feedback term was exercised, not just tau_k


def test_teacher_does_not_abort_it_steers_back_to_the_plan(lib):
    """0.3 rad off the plan (the C tracker would have handed over at 0.1): the label pulls toward the plan."""
    plan = P.read_plan(PLAN, lib)
    sc = ffsim.load_scenario_file(SCENARIO)
    sc.initial_joint_pos[1] += 0.3
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset(sc, seed=0)
    u = P.PlanTeacher([plan]).torque(sim, sim.measured())
    m_free, _ = sim.reference_joint_inertia()
    expected = np.clip(plan.tau[0] + m_free @ (P.PLAN_WN ** 2 * np.array([0, -0.3, 0, 0, 0, 0])), -TORQUE_BOUNDS,
                       TORQUE_BOUNDS)
    np.testing.assert_allclose(u, expected, atol=1e-9)


def test_refusals_name_the_file(tmp_path, lib):
    bad = tmp_path / "bad.plan"
    bad.write_bytes(PLAN.read_bytes()[:-20])
    with pytest.raises(P.PlanTeacherError, match="bad.plan"):
        P.read_plan(bad, lib)
    (tmp_path / "s").mkdir()
    (tmp_path / "p").mkdir()
    with pytest.raises(P.PlanTeacherError, match="no .scenario files"):
        P.load_planned(tmp_path / "s", tmp_path / "p", lib)
    shutil.copy(SCENARIO, tmp_path / "s" / "a.scenario")
    with pytest.raises(P.PlanTeacherError, match="no plan for any scenario"):
        P.load_planned(tmp_path / "s", tmp_path / "p", lib)
    shutil.copy(REPO / "docs" / "data" / "plans" / "benchmark" / "001.plan", tmp_path / "p" / "a.plan")
    with pytest.raises(P.PlanTeacherError, match="a plan of another scenario"):
        P.load_planned(tmp_path / "s", tmp_path / "p", lib)
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset(ffsim.load_scenario_file(SCENARIO), seed=0)
    with pytest.raises(P.PlanTeacherError, match="no plan for the target"):
        P.PlanTeacher([P.read_plan(tmp_path / "p" / "a.plan", lib)]).torque(sim, sim.measured())


def test_dagger_with_the_plan_teacher_labels_the_plans_torque(tmp_path, lib):
    """Planned scenarios only (a scenario without a plan is skipped); the first label of a teacher episode is
    the plan's first torque (at its start the state is the plan's: zero feedback)."""
    (tmp_path / "s").mkdir()
    (tmp_path / "p").mkdir()
    shutil.copy(SCENARIO, tmp_path / "s" / "t0.scenario")
    shutil.copy(REPO / "sim_ode" / "scenarios" / "benchmark" / "001.scenario", tmp_path / "s" / "t1.scenario")
    shutil.copy(PLAN, tmp_path / "p" / "t0.plan")
    scs, plans = P.load_planned(tmp_path / "s", tmp_path / "p", lib)
    assert len(scs) == 1 and plans[0].name == "t0"
    obs, act = imitation.collect(None, imitation.TorqueActuator(P.PlanTeacher(plans)), 1, np.random.default_rng(0), 1.0, 0.0, 5e-4, 0.0,
                                 steps=3, batch=1, scenario_fn=lambda seed: scs[0])
    np.testing.assert_allclose(act[0], plans[0].tau[0] / TORQUE_BOUNDS, atol=1e-12)
    assert imitation.main(["--out", str(tmp_path / "run"), "--teacher", "plan", "--plans", str(tmp_path / "p"),
                           "--scenarios", str(tmp_path / "s"), "--iterations", "0", "--episodes", "1",
                           "--fit-steps", "5"]) == 0
    ck = ffm_checkpoint.load(tmp_path / "run" / "checkpoint.pt")
    assert ck["config"]["teacher"] == {"name": "plan", "plans": 1, "wn": P.PLAN_WN, "zeta": P.PLAN_ZETA, "index": "step"}
    assert imitation.main(["--out", str(tmp_path / "run2"), "--teacher", "plan", "--plans", str(tmp_path / "p"),
                           "--scenarios", str(tmp_path / "s"), "--iterations", "0", "--episodes", "1",
                           "--fit-steps", "5", "--plan-index", "nearest", "--plan-wn", "2,1,1,2,2,2"]) == 0
    ck = ffm_checkpoint.load(tmp_path / "run2" / "checkpoint.pt")
    assert ck["config"]["teacher"]["index"] == "nearest" and ck["config"]["teacher"]["wn"] == [2, 1, 1, 2, 2, 2]


@pytest.mark.parametrize("argv", [["--teacher", "plan"], ["--teacher", "plan", "--plans", "p"],
                                  ["--plans", "p", "--scenarios", "s"],
                                  ["--teacher", "hold-avoid", "--plan-index", "nearest"],
                                  ["--teacher", "hold-avoid", "--plan-wn", "2"],
                                  ["--teacher", "plan", "--plans", "p", "--scenarios", "s", "--plan-wn", "2,1"],
                                  ["--teacher", "plan", "--plans", "p", "--scenarios", "s", "--plan-wn", "nan"],
                                  ["--teacher", "plan", "--plans", "p", "--scenarios", "s", "--plan-wn", "x"],
                                  ["--teacher", "plan", "--plans", "p", "--scenarios", "s", "--config", "c.toml"]])
def test_plan_teacher_arguments_go_together(tmp_path, argv):
    with pytest.raises(SystemExit) as e:
        imitation.main(["--out", str(tmp_path / "run")] + argv)
    assert e.value.code == 2 and not (tmp_path / "run").exists()


class _Joints:
    """A measured state as the teacher reads it: joint angles and rates."""

    def __init__(self, q, qd):
        self.joint_pos, self.joint_vel = q, qd


def test_nearest_index_is_the_plan_step_on_the_plan_and_ignores_the_clock(lib):
    """On each of the plan's own states the nearest index is that state's step, whatever the simulator's step
    counter says; its last state (at rest, docked) is the end of the plan: hold-avoid."""
    plan = P.read_plan(PLAN, lib)
    nearest, step = P.PlanTeacher([plan], index="nearest"), P.PlanTeacher([plan])
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset(ffsim.load_scenario_file(SCENARIO), seed=0)
    truth = sim.state()
    for k in range(plan.steps):
        m = _Joints(plan.q[k] + 2 * np.pi * (k % 2), plan.qd[k])    # a whole turn away: the same configuration
        assert nearest.step_index(plan, truth, m) == (k if k < plan.steps - 1 else plan.steps)
    assert step.step_index(plan, truth, _Joints(plan.q[50], plan.qd[50])) == truth.step == 0


def test_nearest_teacher_flown_as_its_own_torques_docks_its_plan(lib):
    """The time-free law (and hold-avoid after the plan's last state) still flies the plan: strict success."""
    plan = P.read_plan(PLAN, lib)
    teacher = P.PlanTeacher([plan], index="nearest", wn=[2, 1, 1, 2, 2, 2])
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset(ffsim.load_scenario_file(SCENARIO), seed=0)
    for _ in range(400):
        sim.step(teacher.torque(sim, sim.measured()))
    r = sim.episode_result().as_dict()
    assert r["strict_success"] and not r["collision"], r


def test_per_joint_gains_and_refusals(lib):
    plan = P.read_plan(PLAN, lib)
    sc = ffsim.load_scenario_file(SCENARIO)
    sc.initial_joint_pos[1] += 0.01
    sc.initial_joint_pos[3] += 0.01
    sim = ffsim.Simulator(max_substep=5e-4)
    sim.reset(sc, seed=0)
    wn = np.array([4.0, 1.0, 1.0, 2.0, 2.0, 4.0])
    u = P.PlanTeacher([plan], wn=wn).torque(sim, sim.measured())
    m_free, _ = sim.reference_joint_inertia()
    e = np.array([0, -0.01, 0, -0.01, 0, 0])
    np.testing.assert_allclose(u, np.clip(plan.tau[0] + m_free @ (wn ** 2 * e), -TORQUE_BOUNDS, TORQUE_BOUNDS),
                               atol=1e-9)
    for kw, msg in (({"wn": [1, 2, 3]}, "one value or six"), ({"wn": -1.0}, "one value or six"),
                    ({"wn": float("nan")}, "one value or six"), ({"zeta": 0.0}, "zeta"),
                    ({"index": "clock"}, "index 'clock'")):
        with pytest.raises(P.PlanTeacherError, match=msg):
            P.PlanTeacher([plan], **kw)
