"""The task distribution: random reachable targets and obstacles, every draw validated, and the held-out sets.

    python -m ffm.training.scenarios generate --set benchmark --count 200 --out sim_ode/scenarios/benchmark
    python -m ffm.training.scenarios generate --set validation --count 50 --out sim_ode/scenarios/validation
    python -m ffm.training.scenarios check FILE.scenario [...]       # the same validation on any file
    python -m ffm.training.scenarios sample --seed 3 [--count 5]     # training draws, printed
    python -m ffm.training.scenarios sample --seed 0 --count 400 --out DIR   # ... as DIR/train-<seed>.scenario

A draw (TaskSampler.draw, parameters in TaskConfig = the config's [task] section):

 1. a goal joint configuration q_goal uniform in the box [goal_joint_low, goal_joint_high] (joint 1 is
    the azimuth); the target pose is the EE pose there (forward kinematics of the simulator itself, base
    at its initial pose), so the target is reachable by construction and q_goal is an IK solution;
 2. the start: the paper's straight-up arm plus a uniform joint jitter of +-start_joint_jitter rad;
 3. the obstacle: a sphere of radius uniform in obstacle_radius_range, centred beside the straight EE path
    from the start to the target: at a fraction uniform in obstacle_path_fraction along it, displaced
    perpendicular to it (random direction) so that its surface is obstacle_path_clearance (uniform in the
    range) from the path: the arm must pass it, a straight-line planner grazes it;
 4. validate (validate_draw): the C side's checks (finite, unit quaternion, target and obstacle clear of
    the base and of each other, ffsim_reset) and the ones only Python does: the target sphere clear of
    every arm body at the start (min_target_clearance_start), the obstacle clear of the arm at the start
    (min_obstacle_clearance_start) and at the goal (min_obstacle_clearance_goal), the goal pose free of
    self-collision and of target contact (base, links 1-4), a static target, the target at least
    min_target_distance from the start EE, and the torque-limited time estimate at the IK solution
    (capture_time_estimate: per-joint bang-bang 2 sqrt(|dq_j| M_jj / u_max_j), M_jj the larger of the
    free-floating joint inertia's diagonal at the start and at the goal, SPEC section 4 and
    sim_ode/studies/reachability.py) at most max_capture_time_s (7 s: reaching and a 1 s hold fit in the
    10 s episode, with margin). A draw that fails any check is redrawn (max_tries).

Seed domains (numpy SeedSequence spawn keys): the training sampler draws episode seed s from
SeedSequence(s, spawn_key=(TRAINING,)); the held-out sets draw scenario i from
SeedSequence(set_seed, spawn_key=(BENCHMARK or VALIDATION, i)). Different spawn keys are different
streams whatever the entropy, so no training seed reproduces a benchmark or validation scenario; the
training API has no way to ask for another domain (tests/training/test_scenarios.py holds both).

A scenario file is the simulator's format (sim_ode/scenarios/paper.scenario). A generated one also carries
its IK solution as a comment, `# ffm-goal-joint-pos = ...`, which the check verifies (forward kinematics
back to the target pose) instead of searching; a file without it gets an IK search from several starts.
"""
from __future__ import annotations

import argparse
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ffm.fileio import WriteError, atomic_write_text, ensure_dir
from ffm.training.reward import pose_error, target_contact_clearance


class _Sim:
    """ffm.sim, imported on first use: training.config imports TaskConfig from here without loading libffsim."""

    def __getattr__(self, name):
        from ffm import sim
        return getattr(sim, name)


ffsim = _Sim()

TRAINING, BENCHMARK, VALIDATION = 0, 1, 2
DOMAINS = {"benchmark": BENCHMARK, "validation": VALIDATION}
# The committed held-out sets' seeds (their READMEs repeat them).
SET_SEEDS = {"benchmark": 20251216, "validation": 20251217}
REPO = Path(__file__).resolve().parents[1]
SET_DIRS = {"benchmark": REPO / "sim_ode" / "scenarios" / "benchmark",
            "validation": REPO / "sim_ode" / "scenarios" / "validation"}
GOAL_COMMENT = "ffm-goal-joint-pos"
_FAR = [40.0, 40.0, 40.0]   # a sphere out of the way, for kinematics-only resets


class ScenarioError(ValueError):
    """A draw or a scenario file that fails validation; the message names the field."""

    def __init__(self, field_name: str, why: str, source: str = ""):
        self.field = field_name
        super().__init__(f"{source + ': ' if source else ''}{field_name}: {why}")


@dataclass
class TaskConfig:
    """The task distribution (config section [task]; used when [env].scenario = "distribution")."""
    goal_joint_low: list[float] = field(default_factory=lambda: [-1.0, -0.45, -0.45, -1.0, -1.2, -1.5])
    """Lower corner (rad) of the box the goal joint configuration is drawn from (joint 1: the azimuth)."""
    goal_joint_high: list[float] = field(default_factory=lambda: [1.0, 0.45, 0.45, 1.0, 1.2, 1.5])
    """Upper corner (rad) of that box."""
    start_joint_jitter: float = 0.05
    """Half-width (rad) of the uniform jitter on each initial joint angle (the paper's start is all zero)."""
    min_target_distance: float = 0.3
    """Minimum distance (m) from the start EE to the target (no trivial scenarios)."""
    max_capture_time_s: float = 7.0
    """Torque-limited time estimate (s) a draw must not exceed (capture_time_estimate)."""
    target_radius: float = 0.1
    """Radius (m) of the target sphere (the paper's)."""
    obstacle_radius_range: list[float] = field(default_factory=lambda: [0.08, 0.2])
    """Obstacle radius (m), uniform in [low, high] (the paper's is 0.1)."""
    obstacle_path_fraction: list[float] = field(default_factory=lambda: [0.3, 0.7])
    """Where along the straight start-EE -> target segment the obstacle sits, uniform in [low, high]."""
    obstacle_path_clearance: list[float] = field(default_factory=lambda: [0.05, 0.35])
    """Obstacle surface to the straight EE path (m), uniform in [low, high]."""
    min_obstacle_clearance_start: float = 0.1
    """Minimum geometric clearance (m) of the obstacle from every body of the arm at the start."""
    min_obstacle_clearance_goal: float = 0.05
    """Minimum geometric clearance (m) of the obstacle from every body of the arm at the goal pose."""
    min_target_clearance_start: float = 0.1
    """Minimum clearance (m) of the target sphere from every body of the arm (base included) at the start."""
    min_target_obstacle_gap: float = 0.05
    """Minimum gap (m) between the target and obstacle spheres."""
    min_self_clearance_goal: float = 0.02
    """Minimum self clearance (m) of the goal configuration."""
    max_tries: int = 2000
    """Draws before the sampler gives up (the distribution is too tight)."""

    def check(self):
        def bad(k, why):
            raise ScenarioError(k, why)
        for k in ("goal_joint_low", "goal_joint_high"):
            v = getattr(self, k)
            if len(v) != 6 or not all(math.isfinite(x) and abs(x) <= 2 * math.pi for x in v):
                bad(k, f"needs 6 finite values within +-2 pi rad, got {v}")
        if any(lo > hi for lo, hi in zip(self.goal_joint_low, self.goal_joint_high)):
            bad("goal_joint_high", "every value must be >= goal_joint_low's")
        for k, lo, hi in (("obstacle_radius_range", 1e-3, 1.0), ("obstacle_path_fraction", 0.0, 1.0),
                          ("obstacle_path_clearance", 0.0, 2.0)):
            v = getattr(self, k)
            if len(v) != 2 or not all(math.isfinite(x) for x in v) or not lo <= v[0] <= v[1] <= hi:
                bad(k, f"needs [low, high] with {lo} <= low <= high <= {hi}, got {v}")
        for k in ("start_joint_jitter", "min_target_distance", "min_obstacle_clearance_start",
                  "min_obstacle_clearance_goal", "min_target_clearance_start", "min_target_obstacle_gap",
                  "min_self_clearance_goal"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                bad(k, f"must be finite and >= 0, got {v}")
        if not (math.isfinite(self.max_capture_time_s) and 0 < self.max_capture_time_s <= 1000):
            bad("max_capture_time_s", f"must be in (0, 1000] s, got {self.max_capture_time_s}")
        if not (math.isfinite(self.target_radius) and 0 < self.target_radius < 1):
            bad("target_radius", f"must be in (0, 1) m, got {self.target_radius}")
        if self.max_tries < 1:
            bad("max_tries", f"must be >= 1, got {self.max_tries}")
        return self


@dataclass
class Draw:
    """A validated scenario and what its validation found."""
    scenario: ffsim.Scenario
    goal_joint_pos: np.ndarray
    time_estimate_s: float
    time_per_joint_s: np.ndarray
    start_obstacle_clearance: float
    goal_obstacle_clearance: float
    target_distance: float


def scenario_key(sc: ffsim.Scenario, decimals: int = 9) -> tuple:
    """The scenario's values, rounded: equal keys are the same scenario."""
    vals = []
    for name, _ in ffsim.Scenario._fields_:
        v = getattr(sc, name)
        vals += [v] if isinstance(v, float) else list(v)
    return tuple(round(float(x), decimals) for x in vals)


def rng_for(domain: int, seed: int, index: int | None = None) -> np.random.Generator:
    """The generator of one seed domain (TRAINING: index None; held-out sets: one per scenario index)."""
    key = (int(domain),) if index is None else (int(domain), int(index))
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=key))


def training_rng(seed: int) -> np.random.Generator:
    """The only generator the training sampler uses: domain TRAINING, whatever the seed."""
    return rng_for(TRAINING, seed)


class Kinematics:
    """Forward kinematics, clearances and joint inertia through the simulator itself (fixed base at its
    initial pose: a reset with the joint angles)."""

    def __init__(self):
        self.sim = ffsim.Simulator(max_substep=1e-3)
        self.bounds = self.sim.effort_limits()

    def reset(self, q, target_pos=_FAR, obstacle_pos=None, obstacle_radius=0.1, target_radius=0.1,
              target_quat=(1.0, 0.0, 0.0, 0.0)):
        ob = obstacle_pos if obstacle_pos is not None else [-_FAR[0], _FAR[1], _FAR[2]]
        sc = ffsim.default_scenario(initial_joint_pos=list(q), target_pos=list(target_pos),
                                    target_quat=list(target_quat), obstacle_pos=list(ob),
                                    obstacle_radius=obstacle_radius, target_radius=target_radius)
        self.sim.reset(sc, 0)
        return self.sim

    def fk(self, q):
        s = self.reset(q).state()
        return np.array(s.ee_pos), np.array(s.ee_quat)

    def inertia_diag(self, q):
        self.reset(q)
        return np.diag(self.sim.reference_joint_inertia()[0]).copy()   # free-floating joint inertia

    def _err(self, q, p_t, q_t):
        p, qe = self.fk(q)
        return np.concatenate([p_t - p, ffsim.rotation_error(q_t, qe)])

    def ik(self, q_init, p_t, q_t, iters=100, tol=1e-9):
        """Levenberg-Marquardt on the pose error (position, rotation vector), numerical Jacobian, a step
        accepted only when it lowers the error; (q, residual norm)."""
        q = np.array(q_init, dtype=float)
        e = self._err(q, p_t, q_t)
        err, lam = float(np.linalg.norm(e)), 1e-3
        for _ in range(iters):
            if err < tol:
                break
            J = np.zeros((6, 6))
            for j in range(6):
                dq = np.zeros(6)
                dq[j] = 1e-6
                J[:, j] = -(self._err(q + dq, p_t, q_t) - e) / 1e-6
            while lam < 1e6:
                step = np.linalg.solve(J.T @ J + lam * np.eye(6), J.T @ e)
                n = np.linalg.norm(step)
                if n > 0.5:
                    step *= 0.5 / n
                q2 = (q + step + np.pi) % (2 * np.pi) - np.pi
                e2 = self._err(q2, p_t, q_t)
                if np.linalg.norm(e2) < err:
                    q, e, err, lam = q2, e2, float(np.linalg.norm(e2)), max(lam / 10, 1e-12)
                    break
                lam *= 10
            else:
                break
        return q, err


def capture_time_estimate(kin: Kinematics, q_start, q_goal) -> tuple[float, np.ndarray]:
    """SPEC section 4's torque-limited estimate: per joint, bang-bang over |dq| with the larger of the
    free-floating joint inertia's diagonal at the start and at the goal; (max over joints, per joint)."""
    dq = np.asarray(q_goal, float) - np.asarray(q_start, float)
    m = np.maximum(kin.inertia_diag(q_start), kin.inertia_diag(q_goal))
    t = 2.0 * np.sqrt(np.abs(dq) * m / kin.bounds)
    return float(t.max()), t


def _vec(sc, name):
    return np.array(getattr(sc, name)[:], float)


def validate_draw(kin: Kinematics, cfg: TaskConfig, sc: ffsim.Scenario, q_goal, source: str = "") -> Draw:
    """Every check of the distribution on scenario sc whose IK solution is q_goal; ScenarioError naming
    the field that fails, else the Draw."""
    def bad(k, why):
        raise ScenarioError(k, why, source)
    q_start = _vec(sc, "initial_joint_pos")
    p_t, q_t, p_ob = _vec(sc, "target_pos"), _vec(sc, "target_quat"), _vec(sc, "obstacle_pos")
    r_t, r_ob = float(sc.target_radius), float(sc.obstacle_radius)
    for name, _ in ffsim.Scenario._fields_:
        v = np.atleast_1d(np.asarray(getattr(sc, name)[:] if not isinstance(getattr(sc, name), float)
                                     else getattr(sc, name), float))
        if not np.all(np.isfinite(v)):
            bad(name, f"not finite: {v.tolist()}")
    if np.any(_vec(sc, "target_lin_vel") != 0):
        bad("target_lin_vel", "the reachability and time checks cover a target at rest only")
    if np.any(_vec(sc, "target_ang_vel") != 0):
        bad("target_ang_vel", "the reachability and time checks cover a target at rest only")
    gap = float(np.linalg.norm(p_t - p_ob)) - r_t - r_ob
    if gap < cfg.min_target_obstacle_gap:
        bad("obstacle_pos", f"the obstacle sphere is {gap:.3f} m from the target sphere "
                            f"(at least {cfg.min_target_obstacle_gap} m)")
    # the start: the C side's own checks (base overlap, finite, unit quaternion) run in the reset
    try:
        sim = kin.reset(q_start, p_t, p_ob, r_ob, r_t, q_t)
    except ValueError as e:
        text = str(e)
        m = re.search(r"scenario (\w+)", text)
        bad(m.group(1) if m else "scenario", text)
    c, st = sim.clearances(), sim.state()
    if c.self_min < 0:
        bad("initial_joint_pos", f"the start pose collides with itself (self clearance {c.self_min:.3f} m)")
    tpl = np.array(c.target_per_link[:])
    if tpl.min() < cfg.min_target_clearance_start:
        bad("target_pos", f"the target sphere is {tpl.min():.3f} m from body {int(tpl.argmin())} of the arm "
                          f"at the start (at least {cfg.min_target_clearance_start} m; 0 is the base)")
    if c.obstacle_min < cfg.min_obstacle_clearance_start:
        bad("obstacle_pos", f"the obstacle is {c.obstacle_min:.3f} m from body {c.obstacle_link} of the arm at "
                            f"the start (at least {cfg.min_obstacle_clearance_start} m)")
    start_ee = np.array(st.ee_pos)
    dist = float(np.linalg.norm(p_t - start_ee))
    if dist < cfg.min_target_distance:
        bad("target_pos", f"{dist:.3f} m from the start EE (at least {cfg.min_target_distance} m)")
    # the goal: q_goal must put the EE on the target pose, free of the obstacle, itself and target contact
    q_goal = np.asarray(q_goal, float)
    sim = kin.reset(q_goal, p_t, p_ob, r_ob, r_t, q_t)
    g = sim.state()
    d, th = pose_error(p_t, q_t, np.array(g.ee_pos), np.array(g.ee_quat))
    if d > 1e-5 or th > 1e-4:
        bad("target_pos", f"not reachable: the IK solution leaves d = {float(d):.4f} m, theta = "
                          f"{math.degrees(float(th)):.3f} deg")
    gc = sim.clearances()
    if gc.self_min < cfg.min_self_clearance_goal:
        bad("target_pos", f"reachable only in self-collision (self clearance {gc.self_min:.3f} m at the goal)")
    if gc.obstacle_min < cfg.min_obstacle_clearance_goal:
        bad("obstacle_pos", f"the obstacle is {gc.obstacle_min:.3f} m from body {gc.obstacle_link} of the arm at "
                            f"the goal pose (at least {cfg.min_obstacle_clearance_goal} m)")
    tc = float(target_contact_clearance(gc.target_per_link[:]))
    if tc < 0:
        bad("target_pos", f"reachable only with the base or links 1-4 in the target sphere ({tc:.3f} m)")
    t, per = capture_time_estimate(kin, q_start, q_goal)
    if t > cfg.max_capture_time_s:
        bad("target_pos", f"torque-limited time estimate {t:.2f} s (joint {int(per.argmax()) + 1}) exceeds "
                          f"max_capture_time_s = {cfg.max_capture_time_s} s")
    return Draw(sc, q_goal, t, per, float(c.obstacle_min), float(gc.obstacle_min), dist)


def _perpendicular(u, rng):
    a = rng.normal(size=3)
    a -= a.dot(u) * u
    n = np.linalg.norm(a)
    return a / n if n > 1e-9 else _perpendicular(u, rng)


class TaskSampler:
    """Draws validated scenarios of the distribution. sample(seed) is the training sampler (domain
    TRAINING); draw(rng) takes any generator (the held-out sets pass theirs)."""

    def __init__(self, cfg: TaskConfig | None = None):
        self.cfg = (cfg or TaskConfig()).check()
        self.kin = Kinematics()
        self.rejections: dict[str, int] = {}

    def sample(self, seed: int) -> Draw:
        return self.draw(training_rng(seed))

    def draw(self, rng: np.random.Generator) -> Draw:
        c = self.cfg
        lo, hi = np.array(c.goal_joint_low), np.array(c.goal_joint_high)
        for _ in range(c.max_tries):
            q_goal = rng.uniform(lo, hi)
            q_start = rng.uniform(-1, 1, 6) * c.start_joint_jitter
            r_ob = rng.uniform(*c.obstacle_radius_range)
            s_frac = rng.uniform(*c.obstacle_path_fraction)
            clear = rng.uniform(*c.obstacle_path_clearance)
            p_t, q_t = self.kin.fk(q_goal)
            p0, _ = self.kin.fk(q_start)
            seg = p_t - p0
            if np.linalg.norm(seg) < 1e-6:
                continue
            u = seg / np.linalg.norm(seg)
            p_ob = p0 + s_frac * seg + (r_ob + clear) * _perpendicular(u, rng)
            sc = ffsim.default_scenario(initial_joint_pos=q_start, target_pos=p_t, target_quat=q_t,
                                        obstacle_pos=p_ob, obstacle_radius=r_ob, target_radius=c.target_radius)
            try:
                return validate_draw(self.kin, c, sc, q_goal)
            except ScenarioError as e:
                key = f"{e.field}: " + re.sub(r"-?[0-9][0-9.]*", "#", str(e).split(": ", 1)[1])[:48]
                self.rejections[key] = self.rejections.get(key, 0) + 1
        raise RuntimeError(f"no valid scenario in {c.max_tries} draws: loosen [task] (rejections: {self.rejections})")


# ------------------------------------------------------------------------------------------ files


def format_scenario(sc: ffsim.Scenario, header: list[str] = (), goal_joint_pos=None) -> str:
    def fmt(v):
        return " ".join(repr(float(x)) for x in (v if not isinstance(v, float) else [v]))
    lines = [f"# {h}" for h in header]
    if goal_joint_pos is not None:
        lines.append(f"# {GOAL_COMMENT} = {fmt(list(goal_joint_pos))}")
    for name, _ in ffsim.Scenario._fields_:
        v = getattr(sc, name)
        lines.append(f"{name:<17} = {fmt(v if isinstance(v, float) else list(v))}")
    return "\n".join(lines) + "\n"


def goal_from_file(path: Path) -> np.ndarray | None:
    for line in Path(path).read_text().splitlines():
        m = re.match(rf"\s*#\s*{GOAL_COMMENT}\s*=\s*(.*)$", line)
        if m:
            v = np.array([float(x) for x in m.group(1).split()])
            if v.size != 6 or not np.all(np.isfinite(v)):
                raise ScenarioError(GOAL_COMMENT, f"needs 6 finite joint angles, got {m.group(1)!r}", str(path))
            return v
    return None


def _keys_given(text: str) -> set[str]:
    """The keys a scenario file sets (the simulator's loader has parsed and accepted it already; it fills a
    key the file leaves out with the paper's value, which a checked file must not rely on)."""
    return {line.split("#", 1)[0].split("=", 1)[0].strip() for line in text.splitlines()
            if "=" in line.split("#", 1)[0]}


def check_file(path, cfg: TaskConfig | None = None, kin: Kinematics | None = None, ik_starts: int = 12,
               allow_default: bool = False) -> Draw | None:
    """Load a scenario file (the simulator's loader names a malformed field), require every key, and
    validate it against the distribution's rules; the IK solution is the file's `# ffm-goal-joint-pos` when
    it has one (verified), else the fastest collision-free one an IK search from ik_starts starts finds.
    allow_default: a file that is the simulator's built-in default (the paper's scenario) passes as it is,
    None (the flight launcher flies it without a file anyway)."""
    cfg = (cfg or TaskConfig()).check()
    src = str(path)
    try:
        sc = ffsim.load_scenario_file(path)
    except ValueError as e:
        raise ScenarioError("file", str(e), src) from None
    given = _keys_given(Path(path).read_text(errors="replace"))
    for name, _ in ffsim.Scenario._fields_:
        if name not in given:
            raise ScenarioError(name, "missing: a checked scenario file sets every key (the simulator would "
                                      "take the paper's value)", src)
    if allow_default and scenario_key(sc) == scenario_key(ffsim.default_scenario()):
        return None
    kin = kin or Kinematics()
    goal = goal_from_file(Path(path))
    if goal is not None:
        return validate_draw(kin, cfg, sc, goal, src)
    p_t, q_t = _vec(sc, "target_pos"), _vec(sc, "target_quat")
    rng = np.random.default_rng(0)
    best, first_err = None, None
    starts = [_vec(sc, "initial_joint_pos"), (np.array(cfg.goal_joint_low) + cfg.goal_joint_high) / 2]
    starts += [rng.uniform(cfg.goal_joint_low, cfg.goal_joint_high) for _ in range(max(0, ik_starts - 2))]
    for q0 in starts:
        q, err = kin.ik(q0, p_t, q_t)
        if err > 1e-7:
            continue
        try:
            dr = validate_draw(kin, cfg, sc, q, src)
        except ScenarioError as e:
            first_err = first_err or e
            continue
        if best is None or dr.time_estimate_s < best.time_estimate_s:
            best = dr
    if best is not None:
        return best
    if first_err is not None:
        raise first_err
    raise ScenarioError("target_pos", f"not reachable: no IK solution from {len(starts)} starts", src)


def set_files(name: str) -> list[Path]:
    return sorted(SET_DIRS[name].glob("*.scenario"))


def generate(set_name: str, count: int, out: Path, seed: int | None = None, cfg: TaskConfig | None = None,
             progress: bool = True) -> list[Path]:
    """Draw a held-out set (scenario i from SeedSequence(seed, spawn_key=(domain, i))) into out/NNN.scenario."""
    domain = DOMAINS[set_name]
    seed = SET_SEEDS[set_name] if seed is None else seed
    cfg = (cfg or TaskConfig()).check()
    sampler = TaskSampler(cfg)
    out = ensure_dir(Path(out))
    paths = []
    for i in range(count):
        d = sampler.draw(rng_for(domain, seed, i))
        hdr = [f"{set_name} scenario {i:03d}: python -m ffm.training.scenarios generate --set {set_name} "
               f"--count {count} --seed {seed} (SeedSequence({seed}, spawn_key=({domain}, {i})))",
               f"torque-limited time estimate {d.time_estimate_s:.2f} s, target {d.target_distance:.2f} m from the "
               f"start EE, obstacle radius {float(d.scenario.obstacle_radius):.3f} m"]
        paths.append(atomic_write_text(out / f"{i:03d}.scenario", format_scenario(d.scenario, hdr, d.goal_joint_pos)))
        if progress:
            print(f"\r{set_name}: {i + 1}/{count}", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return paths


def write_training_draws(seed: int, count: int, out: Path, cfg: TaskConfig | None = None,
                         progress: bool = True) -> list[Path]:
    """Training draws (the sampler's own stream: seed, seed + 1, ...) as files out/train-<seed>.scenario: the
    scenarios a teacher is run on (plans, time_optimal --scenarios) are training draws, never held-out ones."""
    sampler = TaskSampler(cfg)
    out = ensure_dir(Path(out))
    paths = []
    for k in range(count):
        d = sampler.sample(seed + k)
        hdr = [f"training draw, seed {seed + k}: python -m ffm.training.scenarios sample --seed {seed} --count {count} "
               f"--out DIR (SeedSequence({seed + k}, spawn_key=({TRAINING},)))",
               f"torque-limited time estimate {d.time_estimate_s:.2f} s, target {d.target_distance:.2f} m from the "
               f"start EE, obstacle radius {float(d.scenario.obstacle_radius):.3f} m"]
        paths.append(atomic_write_text(out / f"train-{seed + k}.scenario",
                                       format_scenario(d.scenario, hdr, d.goal_joint_pos)))
        if progress:
            print(f"\rtraining draws: {k + 1}/{count}", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return paths


def task_config_from(path: str | None, overrides: list[str] | None = None) -> TaskConfig:
    """[task] of a training config (training/configs/*.toml), or the defaults."""
    if not path:
        return TaskConfig()
    from ffm.training import config
    cfg = config.load(path, overrides)
    task = getattr(cfg, "task", None)
    return task if task is not None else TaskConfig()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ffm.training.scenarios", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="draw a held-out set into scenario files")
    g.add_argument("--set", required=True, choices=sorted(DOMAINS))
    g.add_argument("--count", type=int, required=True)
    g.add_argument("--out", type=Path, required=True)
    g.add_argument("--seed", type=int, default=None, help="default: the committed set's seed")
    g.add_argument("--config", default=None, help="a training config whose [task] to draw from (default: defaults)")
    c = sub.add_parser("check", help="validate scenario files against the distribution's rules")
    c.add_argument("files", nargs="+")
    c.add_argument("--config", default=None)
    s = sub.add_parser("sample", help="print training draws")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--count", type=int, default=1)
    s.add_argument("--config", default=None)
    s.add_argument("--out", type=Path, default=None, help="write them as DIR/train-<seed>.scenario instead of printing")
    a = ap.parse_args(argv)
    try:
        cfg = task_config_from(a.config)
        if a.cmd == "generate":
            if a.count < 1:
                raise ScenarioError("--count", f"must be >= 1, got {a.count}")
            paths = generate(a.set, a.count, a.out, a.seed, cfg)
            print(f"{len(paths)} scenarios in {a.out}")
        elif a.cmd == "check":
            kin, bad = Kinematics(), 0
            for f in a.files:
                try:
                    d = check_file(f, cfg, kin)
                    print(f"{f}: ok, time estimate {d.time_estimate_s:.2f} s")
                except ScenarioError as e:
                    bad += 1
                    print(f"error: {e}", file=sys.stderr)
            return 1 if bad else 0
        elif a.out is not None:
            if a.count < 1:
                raise ScenarioError("--count", f"must be >= 1, got {a.count}")
            paths = write_training_draws(a.seed, a.count, a.out, cfg)
            print(f"{len(paths)} training draws in {a.out}")
        else:
            sampler = TaskSampler(cfg)
            for k in range(a.count):
                d = sampler.sample(a.seed + k)
                print(format_scenario(d.scenario, [f"training draw, seed {a.seed + k}, estimate "
                                                   f"{d.time_estimate_s:.2f} s"], d.goal_joint_pos))
    except (ScenarioError, WriteError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
