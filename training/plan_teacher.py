"""Plans as a teacher (issue 15): the tracking law of ffm-flight's plan controller, as a DAgger teacher.

A plan (training/plan_file.py, made by time_optimal --plans on training draws: `scenarios sample --out`) flies
its scenario strictly through the C loop; a learned policy that did what the plans do on every target would
meet issue 15's bar. This teacher labels any state of an episode of a planned scenario with what the C tracker
(runtime/baselines/ffm_plan.h) would command there:

    step k < N of the plan:  tau = clamp(tau_k + H*(q) (Kp wrap(q_k - q) + Kd (qd_k - qd)), +-effort)
                             Kp = wn^2, Kd = 2 zeta wn (the C tracker's wn 4 rad/s, zeta 1)
    after the plan:          hold-avoid at the plan's obstacle radius (training/baselines.py HoldAvoid, which
                             the C hold-avoid matches to 1e-8 Nm)

k is the simulator's step counter (the C tracker indexes its plan by time the same way). One difference from
the flight, on purpose: the teacher never aborts. The C tracker hands over to hold-avoid beyond 0.1 rad of
tracking error, which is right in flight and wrong for labels: a DAgger student that strays must learn the way
back to the plan, not a switch to another controller. tests/training/test_plan_teacher.py holds this law to the
C tracker's torque to 1e-9 Nm while the C tracker tracks.

index="nearest" (imitation --plan-index nearest, session 19): the flight observation has no clock, so a label indexed
by the step counter is not a function of what the student sees (the same state, reached early or late, gets two
labels). Nearest indexing takes k as the plan state closest to the measured one (joint angles, wrapped, and rates x
NEAREST_QD_WEIGHT s), and hands to hold-avoid once that is the plan's last state (the plan ends there at rest). Flown
as its own torques it docks the 75 training-draw plans of seeds 0-74 as the step-indexed law does (100 %;
docs/time_optimal.md "Which interface a plan student can learn"). wn may be one value or one per joint: softer gains
on the heavy joints 2-3 (wn 1 rad/s) keep the off-plan labels inside the bounds (with H*_jj 130-165 kg m^2, wn 4
asks for more than 6 Nm at 0.003 rad of error), which a student fits better.

Plans are read by the C parser (ffm_plan_parse through libffm_baselines.so), the format's one reader.
"""
from __future__ import annotations

import ctypes as C
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ffm import sim as ffsim
from ffm.training.baselines import TORQUE_BOUNDS, HoldAvoid

REPO = Path(__file__).resolve().parents[1]
PLAN_WN = 4.0      # rad/s: ffm_plan.h's default tracking bandwidth
PLAN_ZETA = 1.0
NEAREST_QD_WEIGHT = 0.5   # s: the weight of joint rates against joint angles in the nearest-state metric
PLAN_INDEX = ("step", "nearest")


class PlanTeacherError(ValueError):
    """A plan or a scenario the teacher cannot use: the message names the file."""


def baselines_lib(path=None):
    """libffm_baselines.so (the sources ffm-flight links), with the plan parser's signatures."""
    p = Path(path or os.environ.get("FFM_BASELINES_LIB") or REPO / "build" / "lib" / "libffm_baselines.so")
    if not p.exists():
        raise PlanTeacherError(f"{p}: not built (make)")
    lib = C.CDLL(str(p))
    d = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    lib.ffm_plan_size.restype = C.c_size_t
    lib.ffm_plan_parse.restype = C.c_uint32
    lib.ffm_plan_parse.argtypes = [C.c_void_p, C.c_char_p, C.c_size_t, C.c_char_p, C.c_size_t]
    lib.ffm_plan_steps.restype = C.c_int
    lib.ffm_plan_steps.argtypes = [C.c_void_p]
    lib.ffm_plan_step.restype = C.c_uint32
    lib.ffm_plan_step.argtypes = [C.c_void_p, C.c_int, d, d, d]
    return lib


@dataclass
class Plan:
    """One parsed plan: (N, 6) torques held during step k and the reference state at its start."""
    tau: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    obstacle_radius: float
    target_pos: np.ndarray
    name: str = ""

    @property
    def steps(self) -> int:
        return len(self.tau)


def read_plan(path, lib=None) -> Plan:
    lib = lib or baselines_lib()
    data = Path(path).read_bytes()
    buf = C.create_string_buffer(lib.ffm_plan_size())
    err = C.create_string_buffer(256)
    if lib.ffm_plan_parse(buf, data, len(data), err, len(err)) != 0:
        raise PlanTeacherError(f"{path}: {err.value.decode()}")
    n = lib.ffm_plan_steps(buf)
    tau, q, qd = np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6))
    row = [np.zeros(6) for _ in range(3)]
    for k in range(n):
        lib.ffm_plan_step(buf, k, *row)
        tau[k], q[k], qd[k] = row
    # the header's doubles by their documented offsets (ffm_plan.h: obstacle_radius 16, target_pos 72)
    head = np.frombuffer(buf.raw[:128], dtype=np.float64)
    return Plan(tau, q, qd, float(head[2]), head[9:12].copy(), Path(path).stem)


def _target_key(p) -> tuple:
    return tuple(np.round(np.asarray(p, float), 6))


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@dataclass
class PlanTeacher:
    """Labels states of planned scenarios (see the module doc). Which plan: the one whose target the
    simulator's true target is (each training draw has its own). wn: rad/s, one value or six (per joint); index:
    "step" (the C tracker's: the simulator's step counter) or "nearest" (the plan state nearest the measured one)."""
    plans: list = field(default_factory=list)
    wn: object = PLAN_WN
    zeta: float = PLAN_ZETA
    index: str = "step"

    def __post_init__(self):
        self._by_target = {_target_key(p.target_pos): p for p in self.plans}
        if len(self._by_target) != len(self.plans):
            raise PlanTeacherError("two plans for one target: a plan set is one plan per scenario")
        if self.index not in PLAN_INDEX:
            raise PlanTeacherError(f"index {self.index!r}: one of {', '.join(PLAN_INDEX)}")
        wn = np.broadcast_to(np.asarray(self.wn, dtype=float), (6,)).copy() if np.size(self.wn) in (1, 6) else None
        if wn is None or not np.all(np.isfinite(wn) & (wn > 0) & (wn <= 100)):
            raise PlanTeacherError(f"wn {self.wn!r}: one value or six, each finite in (0, 100] rad/s")
        if not (math.isfinite(self.zeta) and 0 < self.zeta <= 10):
            raise PlanTeacherError(f"zeta {self.zeta!r}: finite in (0, 10]")
        self._kp, self._kd = wn ** 2, 2 * self.zeta * wn
        self._hold = {}

    def step_index(self, plan: Plan, truth: ffsim.State, measured: ffsim.State) -> int:
        """The plan step whose law labels this state; plan.steps or more: the plan is over (hold-avoid)."""
        if self.index == "step":
            return int(truth.step)
        dist = (np.sum(wrap(plan.q - np.asarray(measured.joint_pos)) ** 2, axis=1)
                + NEAREST_QD_WEIGHT ** 2 * np.sum((plan.qd - np.asarray(measured.joint_vel)) ** 2, axis=1))
        k = int(np.argmin(dist))
        return plan.steps if k == plan.steps - 1 else k

    def torque(self, sim: ffsim.Simulator, measured: ffsim.State) -> np.ndarray:
        truth = sim.state()
        plan = self._by_target.get(_target_key(truth.target_pos))
        if plan is None:
            raise PlanTeacherError(f"no plan for the target at {np.asarray(truth.target_pos).round(4).tolist()}: "
                                   "the teacher labels planned scenarios only")
        k = self.step_index(plan, truth, measured)
        if k >= plan.steps:
            hold = self._hold.setdefault(plan.name, HoldAvoid(assumed_radius=plan.obstacle_radius))
            return hold.torque(sim, measured)
        m_free, _ = sim.reference_joint_inertia()
        e = wrap(plan.q[k] - np.asarray(measured.joint_pos))
        ed = plan.qd[k] - np.asarray(measured.joint_vel)
        u = plan.tau[k] + m_free @ (self._kp * e + self._kd * ed)
        return np.clip(u, -TORQUE_BOUNDS, TORQUE_BOUNDS)


def load_planned(scenarios_dir, plans_dir, lib=None) -> tuple[list, list]:
    """The scenario files of scenarios_dir that have a plan in plans_dir (time_optimal.plan_path's rule:
    <stem>.plan), as (scenarios, plans) in file order; a scenario without a plan is skipped (its planning failed)."""
    from ffm.training.time_optimal import plan_path
    lib = lib or baselines_lib()
    scs, plans = [], []
    files = sorted(Path(scenarios_dir).glob("*.scenario"))
    if not files:
        raise PlanTeacherError(f"{scenarios_dir}: no .scenario files")
    for f in files:
        pf = plan_path(Path(plans_dir), f.name)
        if not pf.exists():
            continue
        sc = ffsim.load_scenario_file(f)
        plan = read_plan(pf, lib)
        if _target_key(plan.target_pos) != _target_key(sc.target_pos):
            raise PlanTeacherError(f"{pf}: its target is not {f.name}'s: a plan of another scenario")
        scs.append(sc)
        plans.append(plan)
    if not plans:
        raise PlanTeacherError(f"{plans_dir}: no plan for any scenario of {scenarios_dir}")
    return scs, plans
