"""Python binding of the free-floating simulator's C ABI (sim_ode/ffsim.h), over ctypes.

The state record's layout is read from the library itself (ffsim_state_field), so there is no second
hand-written copy of it here. Arrays come back as numpy views of the record.

    sim = Simulator()                 # the paper's scenario, flight-default substep
    sim.reset(seed=1)
    sim.step([6, 0, 0, 0, 0, 0])
    s = sim.state()                   # s.ee_pos, s.joint_pos, ... (numpy arrays)
"""
from __future__ import annotations

import ctypes as C
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

NUM_JOINTS = 6
NUM_LINKS = 7
NUM_SELF_PAIRS = 15
REPO = Path(__file__).resolve().parents[2]


def _find_library() -> Path:
    env = os.environ.get("FFSIM_LIB")
    candidates = [Path(env)] if env else []
    candidates += [REPO / "build" / "lib" / "libffsim.so", REPO / "build-san" / "lib" / "libffsim.so"]
    for c in candidates:
        if c.exists():
            return c
    raise FileNotFoundError(f"libffsim.so not found (looked in {', '.join(map(str, candidates))}); run `make` first")


class Config(C.Structure):
    _fields_ = [("control_dt", C.c_double), ("max_substep", C.c_double), ("noise_on", C.c_int32),
                ("noise_amplitude", C.c_double), ("noise_ee_relative", C.c_int32),
                ("capture_d0", C.c_double), ("capture_theta0_deg", C.c_double)]


class Scenario(C.Structure):
    _fields_ = [("initial_joint_pos", C.c_double * 6), ("target_pos", C.c_double * 3), ("target_quat", C.c_double * 4),
                ("target_lin_vel", C.c_double * 3), ("target_ang_vel", C.c_double * 3), ("obstacle_pos", C.c_double * 3),
                ("target_radius", C.c_double), ("obstacle_radius", C.c_double)]

    def set(self, **values) -> "Scenario":
        for k, v in values.items():
            cur = getattr(self, k)
            if isinstance(cur, float):
                setattr(self, k, float(v))
            else:
                arr = np.asarray(v, dtype=float).ravel()
                if arr.size != len(cur):
                    raise ValueError(f"scenario {k} needs {len(cur)} values, got {arr.size}")
                cur[:] = arr.tolist()
        return self


class Clearances(C.Structure):
    _fields_ = [("self_min", C.c_double), ("self_pair_a", C.c_int32), ("self_pair_b", C.c_int32),
                ("obstacle_min", C.c_double), ("obstacle_link", C.c_int32),
                ("target_min", C.c_double), ("target_link", C.c_int32),
                ("self_pairs", C.c_double * NUM_SELF_PAIRS), ("obstacle_per_link", C.c_double * NUM_LINKS),
                ("target_per_link", C.c_double * NUM_LINKS)]


class VerdictConfig(C.Structure):
    """The verdict's thresholds (their one home: sim_ode/verdict.conf, compiled into the library)."""
    _fields_ = [("capture_d0_m", C.c_double), ("capture_theta0_deg", C.c_double), ("strict_d_m", C.c_double),
                ("strict_theta_deg", C.c_double), ("strict_hold_s", C.c_double)]

    def as_dict(self) -> dict:
        return {name: getattr(self, name) for name, _ in self._fields_}


class EpisodeResult(C.Structure):
    _fields_ = [("steps", C.c_int64), ("min_distance_m", C.c_double), ("min_orientation_error_deg", C.c_double),
                ("time_to_capture_s", C.c_double), ("ticks_after_entry", C.c_int64),
                ("ticks_in_region_after_entry", C.c_int64), ("capture_hold_fraction", C.c_double),
                ("min_obstacle_clearance_m", C.c_double), ("min_target_clearance_m", C.c_double),
                ("min_self_clearance_m", C.c_double), ("self_collisions", C.c_int64),
                ("obstacle_collisions", C.c_int64), ("peak_joint_speed_sq", C.c_double),
                ("final_distance_m", C.c_double), ("final_orientation_error_deg", C.c_double),
                # the verdict (ABI 2), computed by the simulator from the truth: read, never recomputed
                ("collision", C.c_int32), ("paper_captured", C.c_int32), ("paper_held", C.c_int32),
                ("paper_success", C.c_int32), ("paper_longest_hold_s", C.c_double),
                ("strict_time_to_capture_s", C.c_double), ("strict_longest_hold_s", C.c_double),
                ("strict_success", C.c_int32), ("verdict", C.c_int32), ("thresholds", VerdictConfig)]

    def as_dict(self) -> dict:
        d = {name: getattr(self, name) for name, _ in self._fields_ if name != "thresholds"}
        for k in ("time_to_capture_s", "strict_time_to_capture_s"):
            d[k] = None if d[k] < 0 else d[k]
        for k in ("collision", "paper_captured", "paper_held", "paper_success", "strict_success"):
            d[k] = bool(d[k])
        d["verdict_name"] = verdict_name(self.verdict)
        d["thresholds"] = self.thresholds.as_dict()
        return d


class Capsule(C.Structure):
    _fields_ = [("p0", C.c_double * 3), ("p1", C.c_double * 3), ("radius", C.c_double)]


def _load():
    lib = C.CDLL(str(_find_library()))
    P, D, I, I64 = C.c_void_p, C.c_double, C.c_int, C.c_int64
    dp = C.POINTER(C.c_double)
    sigs = {
        "ffsim_abi_version": (I, []), "ffsim_default_substep": (D, []),
        "ffsim_default_config": (None, [C.POINTER(Config)]), "ffsim_default_scenario": (None, [C.POINTER(Scenario)]),
        "ffsim_load_scenario_file": (I, [C.c_char_p, C.POINTER(Scenario), C.c_char_p, C.c_size_t]),
        "ffsim_create": (P, [C.c_char_p, C.POINTER(Config), C.c_char_p, C.c_size_t]),
        "ffsim_destroy": (None, [P]), "ffsim_last_error": (C.c_char_p, [P]),
        "ffsim_reset": (I, [P, C.POINTER(Scenario), C.c_uint64]), "ffsim_step": (I, [P, dp]), "ffsim_step_delayed": (I, [P, dp, D]),
        "ffsim_step_many": (I, [C.POINTER(P), I, dp, I]),
        "ffsim_get_state": (I, [P, dp]), "ffsim_get_measured": (I, [P, dp]),
        "ffsim_get_clearances": (I, [P, C.POINTER(Clearances)]),
        "ffsim_get_episode_result": (I, [P, C.POINTER(EpisodeResult)]), "ffsim_sizeof": (C.c_size_t, [C.c_char_p]), "ffsim_get_capsule": (I, [P, I, C.POINTER(Capsule)]),
        "ffsim_get_link_com": (I, [P, I, dp]), "ffsim_get_momentum": (I, [P, dp, dp]),
        "ffsim_kinetic_energy": (D, [P]), "ffsim_substeps_per_step": (I, [P]), "ffsim_nonfinite_torques": (I64, [P]),
        "ffsim_effort_limit": (D, [P, I]),
        "ffsim_default_verdict_config": (None, [C.POINTER(VerdictConfig)]), "ffsim_verdict_name": (C.c_char_p, [I]),
        "ffsim_state_num_fields": (I, []),
        "ffsim_state_field": (I, [I, C.POINTER(C.c_char_p), C.POINTER(I), C.POINTER(I)]),
        "ffsim_self_pair_count": (I, []), "ffsim_self_pair": (I, [I, C.POINTER(I), C.POINTER(I)]),
        "ffsim_reference_rollout": (I, [P, dp, I, D, dp]), "ffsim_reference_jacobian": (I, [P, dp]),
        "ffsim_reference_base_twist": (I, [P, dp, dp]), "ffsim_reference_joint_inertia": (I, [P, dp, dp]),
    }
    for name, (res, args) in sigs.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib


_lib = _load()

# The structs above mirror ffsim.h by hand; refuse to run if the library disagrees on any size.
for _name, _cls in {"config": Config, "scenario": Scenario, "clearances": Clearances,
                    "episode_result": EpisodeResult, "capsule": Capsule, "verdict_config": VerdictConfig}.items():
    if _lib.ffsim_sizeof(_name.encode()) != C.sizeof(_cls):
        raise ImportError(f"ffsim binding out of date: struct {_name} is {C.sizeof(_cls)} bytes here, "
                          f"{_lib.ffsim_sizeof(_name.encode())} in the library")


ABI_VERSION = 4
if _lib.ffsim_abi_version() != ABI_VERSION:
    raise ImportError(f"ffsim binding speaks ABI {ABI_VERSION}, the library {_lib.ffsim_abi_version()}: rebuild (make)")


def default_verdict_config() -> VerdictConfig:
    """The thresholds every verdict is judged by (sim_ode/verdict.conf, as built into the library)."""
    v = VerdictConfig()
    _lib.ffsim_default_verdict_config(C.byref(v))
    return v


def verdict_name(verdict: int) -> str:
    """NO_CAPTURE, LEFT_REGION, COLLISION, CAPTURED or DOCKED (ffsim.h FFSIM_VERDICT_*)."""
    name = _lib.ffsim_verdict_name(int(verdict))
    return name.decode() if name else f"UNKNOWN({verdict})"


def self_pairs() -> list[tuple[int, int]]:
    """The self-collision pairs (a, b) of bodies (0 the base's box, 1..6 the links' capsules) in the order of
    Clearances.self_pairs, as the simulator's clearances and verdict measure them: read from the library
    (ffsim_self_pair), whose one definition is sim_ode/robot_model.hpp ffm::self_collision_pairs()."""
    out = []
    for i in range(_lib.ffsim_self_pair_count()):
        a, b = C.c_int(), C.c_int()
        if _lib.ffsim_self_pair(i, C.byref(a), C.byref(b)) != 0:
            raise RuntimeError(f"ffsim_self_pair({i}) failed")
        out.append((a.value, b.value))
    return out


def _state_fields() -> list[tuple[str, int, int]]:
    out = []
    for i in range(_lib.ffsim_state_num_fields()):
        name, off, cnt = C.c_char_p(), C.c_int(), C.c_int()
        if _lib.ffsim_state_field(i, C.byref(name), C.byref(off), C.byref(cnt)) != 0:
            raise RuntimeError(f"ffsim_state_field({i}) failed")
        out.append((name.value.decode(), off.value, cnt.value))
    return out


STATE_FIELDS = _state_fields()
STATE_SIZE = sum(c for _, _, c in STATE_FIELDS)  # doubles per state record


class State:
    """One state record; fields are numpy views (scalars for sim_time and step)."""

    __slots__ = ("data",)

    def __init__(self, data: np.ndarray):
        self.data = data

    def __getattr__(self, name):
        for n, off, cnt in STATE_FIELDS:
            if n == name:
                v = self.data[off:off + cnt]
                return float(v[0]) if cnt == 1 else v
        raise AttributeError(name)


def _dptr(a: np.ndarray):
    return a.ctypes.data_as(C.POINTER(C.c_double))


def default_substep() -> float:
    return _lib.ffsim_default_substep()


def default_config(**overrides) -> Config:
    c = Config()
    _lib.ffsim_default_config(C.byref(c))
    for k, v in overrides.items():
        if not hasattr(c, k):
            raise ValueError(f"unknown simulator config field {k!r}")
        setattr(c, k, type(getattr(c, k))(v))
    return c


def default_scenario(**overrides) -> Scenario:
    s = Scenario()
    _lib.ffsim_default_scenario(C.byref(s))
    return s.set(**overrides)


def load_scenario_file(path: str | os.PathLike) -> Scenario:
    s, err = Scenario(), C.create_string_buffer(512)
    if _lib.ffsim_load_scenario_file(str(path).encode(), C.byref(s), err, len(err)) != 0:
        raise ValueError(err.value.decode())
    return s


class Simulator:
    def __init__(self, urdf: str | None = None, config: Config | None = None, **config_overrides):
        cfg = config if config is not None else default_config(**config_overrides)
        err = C.create_string_buffer(1024)
        self._h = _lib.ffsim_create(urdf.encode() if urdf else None, C.byref(cfg), err, len(err))
        if not self._h:
            raise ValueError(err.value.decode())
        self._buf = np.zeros(STATE_SIZE)

    def close(self):
        if getattr(self, "_h", None):
            _lib.ffsim_destroy(self._h)
            self._h = None

    __del__ = close

    def _check(self, rc: int):
        if rc != 0:
            raise ValueError(_lib.ffsim_last_error(self._h).decode())

    def reset(self, scenario: Scenario | None = None, seed: int = 0):
        self._check(_lib.ffsim_reset(self._h, C.byref(scenario) if scenario is not None else None, int(seed)))

    def step(self, torque):
        u = np.ascontiguousarray(torque, dtype=float)
        if u.shape != (NUM_JOINTS,):
            raise ValueError(f"torque must have shape (6,), got {u.shape}")
        self._check(_lib.ffsim_step(self._h, _dptr(u)))

    def step_delayed(self, torque, delay_s: float):
        """step() with the command taking effect delay_s into the step (whole substeps); the previous step's
        torque stays on until then. 0 <= delay_s < control_dt."""
        u = np.ascontiguousarray(torque, dtype=float)
        if u.shape != (NUM_JOINTS,):
            raise ValueError(f"torque must have shape (6,), got {u.shape}")
        self._check(_lib.ffsim_step_delayed(self._h, _dptr(u), float(delay_s)))

    def state(self) -> State:
        out = np.zeros(STATE_SIZE)
        self._check(_lib.ffsim_get_state(self._h, _dptr(out)))
        return State(out)

    def measured(self) -> State:
        out = np.zeros(STATE_SIZE)
        self._check(_lib.ffsim_get_measured(self._h, _dptr(out)))
        return State(out)

    def clearances(self) -> Clearances:
        c = Clearances()
        self._check(_lib.ffsim_get_clearances(self._h, C.byref(c)))
        return c

    def episode_result(self) -> EpisodeResult:
        """The episode's metrics so far (from the truth, since the last reset)."""
        r = EpisodeResult()
        self._check(_lib.ffsim_get_episode_result(self._h, C.byref(r)))
        return r

    def capsule(self, link: int) -> Capsule:
        c = Capsule()
        self._check(_lib.ffsim_get_capsule(self._h, link, C.byref(c)))
        return c

    def link_com(self, link: int) -> np.ndarray:
        out = np.zeros(3)
        self._check(_lib.ffsim_get_link_com(self._h, link, _dptr(out)))
        return out

    def momentum(self) -> tuple[np.ndarray, np.ndarray]:
        lin, ang = np.zeros(3), np.zeros(3)
        self._check(_lib.ffsim_get_momentum(self._h, _dptr(lin), _dptr(ang)))
        return lin, ang

    def kinetic_energy(self) -> float:
        return _lib.ffsim_kinetic_energy(self._h)

    @property
    def substeps_per_step(self) -> int:
        return _lib.ffsim_substeps_per_step(self._h)

    @property
    def nonfinite_torques(self) -> int:
        return _lib.ffsim_nonfinite_torques(self._h)

    def effort_limits(self) -> np.ndarray:
        return np.array([_lib.ffsim_effort_limit(self._h, j) for j in range(NUM_JOINTS)])

    def reference_rollout(self, torques: np.ndarray, rk4_dt: float = 1e-3) -> np.ndarray:
        """RK4 reference trajectory from the scenario's initial state: (n+1, STATE_SIZE) records."""
        u = np.ascontiguousarray(torques, dtype=float)
        if u.ndim != 2 or u.shape[1] != NUM_JOINTS:
            raise ValueError(f"torques must have shape (n, 6), got {u.shape}")
        out = np.zeros((u.shape[0] + 1, STATE_SIZE))
        self._check(_lib.ffsim_reference_rollout(self._h, _dptr(u), u.shape[0], float(rk4_dt), _dptr(out)))
        return out

    def reference_jacobian(self) -> np.ndarray:
        out = np.zeros(36)
        self._check(_lib.ffsim_reference_jacobian(self._h, _dptr(out)))
        return out.reshape(6, 6)

    def reference_base_twist(self, qd) -> np.ndarray:
        q = np.ascontiguousarray(qd, dtype=float)
        out = np.zeros(6)
        self._check(_lib.ffsim_reference_base_twist(self._h, _dptr(q), _dptr(out)))
        return out

    def reference_joint_inertia(self) -> tuple[np.ndarray, np.ndarray]:
        f, x = np.zeros(36), np.zeros(36)
        self._check(_lib.ffsim_reference_joint_inertia(self._h, _dptr(f), _dptr(x)))
        return f.reshape(6, 6), x.reshape(6, 6)


def field_slice(name: str) -> slice:
    """Column slice of a field in a (n, STATE_SIZE) array of records."""
    for n, off, cnt in STATE_FIELDS:
        if n == name:
            return slice(off, off + cnt)
    raise KeyError(name)


def step_many(sims: list[Simulator], torques: np.ndarray, n_threads: int = 2):
    """Steps independent simulators in one call (torques (n, 6)), on up to n_threads threads."""
    u = np.ascontiguousarray(torques, dtype=float)
    if u.shape != (len(sims), NUM_JOINTS):
        raise ValueError(f"torques must have shape ({len(sims)}, 6), got {u.shape}")
    handles = (C.c_void_p * len(sims))(*[s._h for s in sims])
    rc = _lib.ffsim_step_many(handles, len(sims), _dptr(u), n_threads)
    if rc != 0:
        raise ValueError("ffsim_step_many: " + "; ".join(_lib.ffsim_last_error(s._h).decode() for s in sims))


# --- quaternion helpers, (w, x, y, z), for controllers and studies written against this binding ---------
def quat_mul(a, b) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def quat_conj(q) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_to_matrix(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def rotation_error(q_target, q) -> np.ndarray:
    """Rotation vector (world frame) that takes orientation q to q_target."""
    qe = quat_mul(q_target, quat_conj(q))
    if qe[0] < 0:
        qe = -qe
    s = np.linalg.norm(qe[1:])
    return np.zeros(3) if s < 1e-12 else 2.0 * np.arctan2(s, qe[0]) * qe[1:] / s
