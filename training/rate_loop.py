"""Joint-rate actions (issue 15): a policy that commands joint rates, and C that flies them.

Why: a 43-400-300-6 actor imitating torques did not learn the task off the paper's scenario (0 % strict on
validation, half its flights self-collide: REPRODUCTION.md section 8); the torque-level dynamics of the
free-floating arm are what it fails to learn. Here the actor's six outputs a in [-1, 1] are a joint-rate
reference, qd_ref = a * RATE_SCALE (rad/s), and C does the rest, the same code ffm-flight --controller mlp-rate
flies (libffm_baselines.so):

    ffm_hold_avoid_execute   qd_ref through hold-avoid's velocity dampers (obstacle at the assumed radius, self
                             clearance) and its joint-rate loop through H*, scaled into the torque bounds
    ffm_handover_update      once within 0.2 m and 30 deg of the target (the paper's capture region), hold-avoid
                             itself approaches and holds (sticky)

The teacher's label is what hold-avoid's own task asks for at the true state (ffm_hold_avoid_rates: the
coordinated twist through J_g, braking-limited), so a student that learned it exactly would fly hold-avoid.
The actor is an ordinary checkpoint whose action_scale is RATE_SCALE and whose config says
action = "joint_rate" (export/ffm_checkpoint.py); flying it as torques would be wrong, and the exporter and
ffm-flight refuse that mix-up (docs/checkpoint_format.md).
"""
from __future__ import annotations

import ctypes as C

import numpy as np

from ffm import sim as ffsim
from ffm.training.plan_teacher import baselines_lib

RATE_SCALE = np.full(6, 1.0)    # rad/s per unit action: the plans' joint-rate bound (time_optimal --joint-rate-scale 0.1)
RESIDUAL_SCALE = np.full(6, 0.5)   # rad/s per unit action of a residual on hold-avoid's task rates: the default of
                                   # [env].residual_scale (about the rates' own size; a 0.05 rad/s bias halves hold-avoid)
HOLD_AVOID = 3                  # FFM_CONTROLLER_HOLD_AVOID
HANDOVER_HOLD = 1               # FFM_HANDOVER_HOLD
# ffm_baseline_input, in its order: 36 doubles, no padding (runtime/baselines/ffm_baselines.h)
INPUT_FIELDS = ("base_pos", "base_quat", "joint_pos", "joint_vel", "ee_pos", "ee_quat", "target_pos", "target_quat",
                "obstacle_pos")


def rate_lib(path=None):
    """libffm_baselines.so with the signatures of hold-avoid's halves and of the hand-over."""
    lib = baselines_lib(path)
    d = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    sig = {
        "ffm_robot_model_urdf": (C.c_void_p, []),
        "ffm_baseline_size": (C.c_size_t, []),
        "ffm_baseline_init": (C.c_uint32, [C.c_void_p, C.c_int, C.c_void_p]),
        "ffm_baseline_act": (C.c_uint32, [d, C.c_void_p, d]),
        "ffm_hold_avoid_set_obstacle_radius": (C.c_uint32, [C.c_void_p, C.c_double]),
        "ffm_hold_avoid_rates": (C.c_uint32, [d, C.c_void_p, d]),
        "ffm_hold_avoid_execute": (C.c_uint32, [d, C.c_void_p, d, d]),
        "ffm_handover_size": (C.c_size_t, []),
        "ffm_handover_init_rate": (C.c_uint32, [C.c_void_p]),
        "ffm_handover_reset": (None, [C.c_void_p]),
        "ffm_handover_update": (C.c_int, [C.c_void_p, d]),
    }
    for name, (res, args) in sig.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib


def baseline_input(s: ffsim.State) -> np.ndarray:
    """A state (true or measured) as the 36 doubles of ffm_baseline_input."""
    return np.ascontiguousarray(np.concatenate([np.asarray(getattr(s, f), dtype=float) for f in INPUT_FIELDS]))


class RateLoop:
    """C's hold-avoid, in halves, at an assumed obstacle radius (the bus carries the centre only: 0.2 m, the
    distribution's largest, as ffm-flight's default --obstacle-radius). Stateless per call."""

    def __init__(self, obstacle_radius: float = 0.2, lib=None):
        self.lib = lib or rate_lib()
        self.mem = (C.c_double * ((self.lib.ffm_baseline_size() + 7) // 8))()   # 8-byte aligned, caller-owned
        if self.lib.ffm_baseline_init(self.mem, HOLD_AVOID, self.lib.ffm_robot_model_urdf()) != 0:
            raise RuntimeError("ffm_baseline_init(hold-avoid) refused")
        if self.lib.ffm_hold_avoid_set_obstacle_radius(self.mem, float(obstacle_radius)) != 0:
            raise ValueError(f"obstacle radius {obstacle_radius}: refused (finite, 0-10 m)")

    def _call(self, fn, *args):
        out = np.zeros(6)
        faults = fn(out, self.mem, *args)
        return out, int(faults)

    def rates(self, s: ffsim.State):
        """(hold-avoid's task rates at s, rad/s; fault bits)."""
        return self._call(self.lib.ffm_hold_avoid_rates, baseline_input(s))

    def execute(self, s: ffsim.State, qd_ref):
        """(the torque that flies qd_ref at s, Nm; fault bits: zero torque on any)."""
        return self._call(self.lib.ffm_hold_avoid_execute, baseline_input(s),
                          np.ascontiguousarray(qd_ref, dtype=np.float64))

    def hold(self, s: ffsim.State):
        return self._call(self.lib.ffm_baseline_act, baseline_input(s))


class Handover:
    """ffm_handover.h's rule (C) at mlp-rate's thresholds: REACH until the measured EE is within the paper's capture
    region (0.2 m, 30 deg: FFM_HANDOVER_RATE_*), then HOLD to the end."""

    def __init__(self, lib=None):
        self.lib = lib or rate_lib()
        self.mem = (C.c_double * ((self.lib.ffm_handover_size() + 7) // 8))()
        if self.lib.ffm_handover_init_rate(self.mem) != 0:
            raise RuntimeError("ffm_handover_init_rate refused")

    def reset(self):
        self.lib.ffm_handover_reset(self.mem)

    def holding(self, s: ffsim.State) -> bool:
        return self.lib.ffm_handover_update(self.mem, baseline_input(s)) == HANDOVER_HOLD


class RateActuator:
    """What mlp-rate does with an action, for n simulators in lockstep (training and in-process evaluation)."""
    kind = "joint_rate"
    scale = RATE_SCALE

    def __init__(self, n: int, obstacle_radius: float = 0.2, handover: bool = True):
        self.loop = RateLoop(obstacle_radius)
        self.handovers = [Handover(self.loop.lib) for _ in range(n)] if handover else None

    def reset(self):
        for h in self.handovers or ():
            h.reset()

    def label(self, sim: ffsim.Simulator, measured: ffsim.State) -> np.ndarray:
        """The teacher's normalized action at the true state: hold-avoid's task rates / RATE_SCALE, in [-1, 1]
        (a faulted state: 0)."""
        qd, faults = self.loop.rates(sim.state())
        return np.clip(qd / RATE_SCALE, -1.0, 1.0) if faults == 0 else np.zeros(6)

    def torques(self, measured: list, actions: np.ndarray, faults: np.ndarray) -> np.ndarray:
        """(n, 6) torques, Nm, for normalized actions: the hand-over's hold-avoid, else the rates executed;
        a state the core refused (faults != 0) or the C loop refused: zero, the runtime's safe action."""
        out = np.zeros((len(measured), 6))
        for i, m in enumerate(measured):
            if faults[i] != 0:
                continue
            if self.handovers is not None and self.handovers[i].holding(m):
                out[i], _ = self.loop.hold(m)
            else:
                out[i], _ = self.loop.execute(m, self.reference(m, actions[i]))
        return out

    def reference(self, measured: ffsim.State, action) -> np.ndarray:
        """The joint-rate reference (rad/s) a normalized action commands at the measured state."""
        return np.asarray(action, float) * RATE_SCALE


class ResidualRateActuator(RateActuator):
    """A residual policy (EfficientLPT's prior-plus-policy; Silver et al. 2018, Johannink et al. 2019): the actor's
    outputs add to hold-avoid's own task rates at the measured state, qd_ref = rates(s) + a * RESIDUAL_SCALE, then
    the same execution and hand-over. An actor that outputs zero flies hold-avoid; RL then only has to learn what
    to change, starting from a policy that already reaches (the untrained actor's outputs are ~3e-3). A state
    where hold-avoid's task refuses (a numeric fault): zero torque."""
    kind = "joint_rate_residual"
    scale = RESIDUAL_SCALE

    def __init__(self, n: int, obstacle_radius: float = 0.2, handover: bool = True, scale=RESIDUAL_SCALE):
        super().__init__(n, obstacle_radius, handover)
        self.scale = np.broadcast_to(np.asarray(scale, float), (6,)).copy()

    def label(self, sim, measured):
        return np.zeros(6)      # the teacher of a residual is itself: nothing to add

    def reference(self, measured, action):
        qd, faults = self.loop.rates(measured)
        if faults != 0:
            return np.full(6, np.nan)   # ffm_hold_avoid_execute refuses a non-finite reference: zero torque
        return qd + np.asarray(action, float) * self.scale


ACTUATORS = {a.kind: a for a in (RateActuator, ResidualRateActuator)}
"""The joint-rate kinds of [env].action, by name (export/ffm_checkpoint.py ACTIONS holds their header codes)."""


def command_scale(env_cfg) -> np.ndarray:
    """rad/s per unit output of [env].action's actor: the checkpoint's action_scale, what C multiplies the outputs by."""
    if env_cfg.action == "joint_rate_residual":
        return np.full(6, float(env_cfg.residual_scale))
    return ACTUATORS[env_cfg.action].scale


def actuator_for(env_cfg, n: int):
    """[env].action's actuator for n simulators, at command_scale(env_cfg)."""
    if env_cfg.action == "joint_rate_residual":
        return ResidualRateActuator(n, scale=command_scale(env_cfg))
    return ACTUATORS[env_cfg.action](n)
