"""Strict configuration: one TOML file per case, mapped onto documented dataclasses.

A config file has the sections [run], [env], [random_scenario], [reward] and [agent]. Every key must be
a field of the section's dataclass and have its type (an int is accepted where a float is expected; a
bool is never accepted as a number); anything else is refused with a ConfigError that names the file, the
section and the key. Missing keys take the dataclass defaults, so a config only says what it changes;
the shipped case configs nevertheless spell out every reward coefficient.
"""
from __future__ import annotations

import dataclasses
import itertools
import json
import math
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path

from ffm.training.reward import RewardConfig
from ffm.training.scenarios import TaskConfig


class ConfigError(ValueError):
    """A config that does not match the schema; the message names the key."""


@dataclass
class RunConfig:
    """What to run and for how long."""
    algo: str = "ddpg"
    """"ddpg" (paper-faithful, training/ddpg.py) or "td3" (training/td3.py)."""
    seed: int = 0
    """Seeds torch, numpy, the exploration noise, the scenarios and the sensor noise."""
    total_steps: int = 400_000
    """Environment steps (summed over the parallel environments) to train for."""
    n_envs: int = 4
    """Simulators stepped together by ffsim.step_many; episodes stay in lockstep (no early termination)."""
    sim_threads: int = 2
    """Threads ffsim.step_many may use (this machine has 2 cores)."""
    torch_threads: int = 1
    """torch.set_num_threads: on 2 shared cores one thread is fastest (docs/training.md, measured)."""
    checkpoint_every_episodes: int = 20
    """Write the checkpoint and the resume file after every this many episodes (per environment: one
    "round" of n_envs episodes counts n_envs)."""
    eval_every_episodes: int = 40
    """Greedy (noise-free actor) evaluation episode at the flight-default substep every this many
    episodes; 0 disables. Its rows go to eval.csv."""
    eval_noise_on: bool = False
    """Sensor noise in those periodic greedy evaluations (the case's own noise setting if the case
    trains with noise is usually what you want: set it to true for case 3)."""
    validation_every_episodes: int = 0
    """Fly the greedy actor over the held-out validation set (sim_ode/scenarios/validation/, never trained
    on) every this many episodes, in-process at the training substep (eval_noise_on; noise seed of scenario i
    = i), judged by the simulator's verdict; one row per pass in validation.csv (strict success, capture,
    collisions, median capture time) and the curve validation.png; the best pass's actor (strict success,
    then capture, then fewer collisions) in best_validation.pt. 0 disables. train.py only."""


@dataclass
class EnvConfig:
    """The environment: simulator settings and scenario choice."""
    max_substep: float = 5e-4
    """ODE substep bound (s) used for TRAINING. Evaluation always runs at ffsim.default_substep()
    (0.025 ms); docs/physics.md lists the error of each substep, docs/training.md what it costs here."""
    noise_on: bool = False
    """The simulator's sensor model (paper case 3): multiplicative noise on target/obstacle observations."""
    noise_amplitude: float = 0.1
    """R ~ U[-a, a] in Signal_out = Signal_in (1 + R); the paper's SNR 10/1 is 0.1."""
    noise_ee_relative: bool = True
    """Noise on EE-relative vectors (shrinks as the EE closes in, like an EE camera); false: inertial."""
    episode_steps: int = 400
    """Control steps per episode (0.025 s each: 10 s)."""
    safe_action_on_fault: bool = True
    """Do what the flight runtime does: when the observation builder flags a fault (a component outside
    its plausible range, e.g. a joint faster than 20 rad/s or wound up past 2 turns), the torque of that
    step is zero (ffm_runtime's safe action), whatever the policy asked. The executed action is what is
    stored in the replay buffer. false: the policy's action is applied on the clamped observation."""
    scenario: str = "paper"
    """"paper" (Table 5, the simulator's default), "file" (scenario_file) or "random" ([random_scenario])."""
    scenario_file: str = ""
    """A sim_ode scenario file (key = values), used when scenario = "file"."""
    action: str = "torque"
    """What the actor commands: "torque" (the paper's: action * the effort limits, flown by ffm-flight --controller
    mlp) or "joint_rate" (training/rate_loop.py: action * RATE_SCALE rad/s, executed by C's hold-avoid execution with
    its obstacle and self dampers, hold-avoid holding within 0.2 m and 30 deg; flown by --controller mlp-rate) or
    "joint_rate_residual" (the same, the actor's rates, action * residual_scale, added to hold-avoid's own task rates:
    an actor that outputs zero flies hold-avoid)."""
    residual_scale: float = 0.5
    """rad/s per unit action of a "joint_rate_residual" actor (the checkpoint's action_scale). Hold-avoid's reach is
    precise to a few hundredths of a rad/s (docs/training.md, "A residual on hold-avoid")."""


@dataclass
class RandomScenarioConfig:
    """Randomized scenarios: the target pose is the EE pose of a sampled collision-free joint
    configuration near the paper's solution (so it is reachable by construction), and the obstacle is
    placed like the paper's (beyond and below the target) with jitter, away from the arm."""
    goal_joint_centre: list[float] = field(default_factory=lambda: [0.0, -0.24, 0.0, 0.98, 0.96, -0.13])
    """Joint angles (rad) of the paper target's IK solution (docs/physics.md, reachability)."""
    goal_joint_spread: list[float] = field(default_factory=lambda: [0.6, 0.25, 0.25, 0.3, 0.3, 0.3])
    """Half-width (rad) of the uniform box around goal_joint_centre the goal configuration is drawn from."""
    obstacle_offset: list[float] = field(default_factory=lambda: [0.7, 0.0, -0.6])
    """Obstacle centre relative to the target, in the frame yawed by the goal's joint-1 angle (paper: 0.7, 0, -0.6)."""
    obstacle_jitter: float = 0.2
    """Half-width (m) of the uniform jitter added to each obstacle offset component."""
    min_target_distance: float = 0.5
    """Minimum distance (m) from the initial EE to the target (no trivial scenarios)."""
    min_obstacle_clearance: float = 0.15
    """Minimum geometric clearance (m) of the obstacle from the arm at the start and at the goal."""
    min_self_clearance: float = 0.02
    """Minimum self clearance (m) of the goal configuration."""


@dataclass
class Config:
    run: RunConfig = field(default_factory=RunConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    random_scenario: RandomScenarioConfig = field(default_factory=RandomScenarioConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    """The task distribution (training/scenarios.py), used when env.scenario = "distribution"."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    agent: typing.Any = None
    """DDPGConfig or TD3Config, by run.algo."""
    source: str = ""

    def to_dict(self) -> dict:
        d = {f.name: dataclasses.asdict(getattr(self, f.name)) for f in dataclasses.fields(self)
             if f.name not in ("source",)}
        d["source"] = self.source
        return json.loads(json.dumps(d))


def agent_class(algo: str):
    if algo == "ddpg":
        from ffm.training.ddpg import DDPGConfig
        return DDPGConfig
    if algo == "td3":
        from ffm.training.td3 import TD3Config
        return TD3Config
    raise ConfigError(f"[run] algo = {algo!r}: must be \"ddpg\" or \"td3\"")


def _type_ok(value, tp) -> bool:
    origin = typing.get_origin(tp)
    if origin is list:
        (inner,) = typing.get_args(tp)
        return isinstance(value, list) and all(_type_ok(v, inner) for v in value)
    if tp is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is bool:
        return isinstance(value, bool)
    if tp is str:
        return isinstance(value, str)
    raise TypeError(f"unsupported config field type {tp}")


def _type_name(tp) -> str:
    origin = typing.get_origin(tp)
    if origin is list:
        return f"list of {_type_name(typing.get_args(tp)[0])}"
    return tp.__name__


def build_section(cls, values: dict, where: str):
    """values (a dict from TOML) -> cls instance; refuses unknown keys and wrong types, naming them."""
    if not isinstance(values, dict):
        raise ConfigError(f"{where}: must be a table, got {type(values).__name__}")
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                          f"allowed: {', '.join(sorted(known))}")
    kwargs = {}
    for k, v in values.items():
        tp = hints[k]
        if not _type_ok(v, tp):
            raise ConfigError(f"{where}.{k} = {v!r}: expected {_type_name(tp)}, got {type(v).__name__}")
        if tp in (float, list[float]) and not all(math.isfinite(x) for x in (v if isinstance(v, list) else [v])):
            raise ConfigError(f"{where}.{k} = {v!r}: must be a finite number (NaN and inf are refused)")
        if k in RANGES:
            lo, hi, lo_open = RANGES[k]
            for x in (v if isinstance(v, list) else [v]):
                if (x <= lo if lo_open else x < lo) or (hi is not None and x > hi):
                    rng = ("(" if lo_open else "[") + f"{lo}, " + (f"{hi}]" if hi is not None else "inf)")
                    raise ConfigError(f"{where}.{k} = {v!r}: must be in {rng}")
        kwargs[k] = float(v) if tp is float else ([float(x) for x in v] if tp == list[float] else v)
    obj = cls(**kwargs)
    check = getattr(obj, "check", None)
    if check is not None:
        try:
            check()
        except ValueError as e:
            raise ConfigError(f"{where}: {e}") from None
    return obj


# Numeric ranges, by key (the names are unique across the sections): (low, high or None, low excluded).
# Every float is also checked finite. A value outside its range is refused, naming the key, before any work.
RANGES = {
    # [run]; np.random.seed takes 32 bits
    "seed": (0, 2**32 - 1, False), "total_steps": (1, None, False), "n_envs": (1, 1024, False),
    "sim_threads": (1, 1024, False), "torch_threads": (1, 1024, False),
    "checkpoint_every_episodes": (1, None, False), "eval_every_episodes": (0, None, False),
    # [env]
    "max_substep": (0, 1e-3, True), "residual_scale": (0, 20.0, True), "noise_amplitude": (0, 1, False), "episode_steps": (1, None, False),
    # [random_scenario]
    "goal_joint_spread": (0, None, False), "obstacle_jitter": (0, None, False),
    "min_target_distance": (0, None, False), "min_obstacle_clearance": (0, None, False),
    "min_self_clearance": (0, None, False),
    # [reward] (its check() holds the coefficients >= 0)
    "d0": (0, None, True), "theta0_deg": (0, 180, True), "self_safety_distance": (0, None, False),
    "target_safety_distance": (0, None, False), "shaping_gamma": (0, 1, False),
    # [agent] (DDPG and TD3)
    "actor_lr": (0, 1, True), "critic_lr": (0, 1, True), "buffer_size": (1, None, False),
    "batch_size": (1, None, False), "exploration_sigma": (0, None, False),
    "exploration_sigma_final": (0, None, False), "exploration_decay_steps": (0, None, False),
    "ou_theta": (0, 1, False), "learning_starts": (0, None, False), "obs_std_floor": (0, None, True),
    "init_final_layer": (0, None, False), "critic_warmup_updates": (0, None, False),
    "anchor_weight": (0, None, False), "policy_noise": (0, None, False), "noise_clip": (0, None, False),
    "policy_delay": (1, None, False),
}

SECTIONS = {"run": RunConfig, "env": EnvConfig, "random_scenario": RandomScenarioConfig, "task": TaskConfig,
            "reward": RewardConfig}


def from_dict(raw: dict, source: str = "<dict>") -> Config:
    unknown = sorted(set(raw) - set(SECTIONS) - {"agent"})
    if unknown:
        raise ConfigError(f"{source}: unknown section(s) {', '.join(map(repr, unknown))}; "
                          f"allowed: {', '.join(sorted(list(SECTIONS) + ['agent']))}")
    parts = {name: build_section(cls, raw.get(name, {}), f"{source} [{name}]") for name, cls in SECTIONS.items()}
    run = parts["run"]
    if run.algo not in ("ddpg", "td3"):
        raise ConfigError(f"{source} [run].algo = {run.algo!r}: must be \"ddpg\" or \"td3\"")
    if run.n_envs < 1 or run.total_steps < 1 or run.checkpoint_every_episodes < 1:
        raise ConfigError(f"{source} [run]: n_envs, total_steps and checkpoint_every_episodes must be >= 1")
    env = parts["env"]
    if env.action not in ("torque", "joint_rate", "joint_rate_residual"):
        raise ConfigError(f"{source} [env].action = {env.action!r}: must be \"torque\", \"joint_rate\" or "
                          f"\"joint_rate_residual\"")
    if env.scenario not in ("paper", "file", "random", "distribution"):
        raise ConfigError(f"{source} [env].scenario = {env.scenario!r}: must be \"paper\", \"file\", \"random\" "
                          f"or \"distribution\"")
    if env.scenario == "file" and not env.scenario_file:
        raise ConfigError(f"{source} [env].scenario_file: needed when scenario = \"file\"")
    if not 0 < env.max_substep <= 1e-3:
        raise ConfigError(f"{source} [env].max_substep = {env.max_substep}: must be in (0, 1e-3] s")
    if env.episode_steps < 1:
        raise ConfigError(f"{source} [env].episode_steps must be >= 1")
    rs = parts["random_scenario"]
    for k in ("goal_joint_centre", "goal_joint_spread"):
        if len(getattr(rs, k)) != 6:
            raise ConfigError(f"{source} [random_scenario].{k}: needs 6 values, got {len(getattr(rs, k))}")
    if len(rs.obstacle_offset) != 3:
        raise ConfigError(f"{source} [random_scenario].obstacle_offset: needs 3 values")
    agent = build_section(agent_class(run.algo), raw.get("agent", {}), f"{source} [agent]")
    rw = parts["reward"]
    if (rw.progress_d > 0 or rw.progress_theta > 0) and rw.shaping_gamma != agent.gamma:
        raise ConfigError(f"{source} [reward].shaping_gamma = {rw.shaping_gamma} differs from [agent].gamma = "
                          f"{agent.gamma}: the progress shaping leaves the optimal policy unchanged only with equal ones")
    if (rw.progress_d > 0 or rw.progress_theta > 0) and getattr(agent, "her_fraction", 0) > 0:
        raise ConfigError(f"{source} [reward].progress_d/progress_theta with [agent].her_fraction: hindsight "
                          f"relabelling does not recompute the progress term (training/her.py)")
    return Config(run=run, env=env, random_scenario=rs, task=parts["task"], reward=parts["reward"], agent=agent,
                  source=source)


def load(path: str | Path, overrides: list[str] | None = None) -> Config:
    """Read a TOML config; overrides are "section.key=value" strings (value parsed as TOML)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"config file {path} not found") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    apply_overrides(raw, overrides)
    return from_dict(raw, str(path))


def apply_overrides(raw: dict, overrides: list[str] | None) -> dict:
    """Apply "section.key=value" strings (value parsed as TOML, else a bare string) to raw, in place."""
    for o in overrides or []:
        if "=" not in o or "." not in o.split("=", 1)[0]:
            raise ConfigError(f"override {o!r}: expected section.key=value")
        key, value = o.split("=", 1)
        section, name = key.strip().split(".", 1)
        try:
            parsed = tomllib.loads(f"v = {value.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            parsed = value.strip()  # bare strings: --set run.algo=td3
        raw.setdefault(section, {})
        if not isinstance(raw[section], dict):
            raise ConfigError(f"override {o!r}: {section} is not a section")
        raw[section][name] = parsed
    return raw


def from_checkpoint_dict(d: dict, overrides: list[str] | None = None) -> Config:
    """Rebuild a Config from the dict a checkpoint carries (to_dict output), plus overrides."""
    if not isinstance(d, dict):
        raise ConfigError(f"the stored config is a {type(d).__name__}, not a table")
    raw = {k: dict(v) if isinstance(v, dict) else v for k, v in d.items() if k != "source"}
    apply_overrides(raw, overrides)
    return from_dict(raw, str(d.get("source", "<checkpoint>")))


# ------------------------------------------------------------------------------------ sweep grids
# The grid files of training/sweep.py (training/sweeps/*.toml): read and validated here, with the configs
# every ddpg/td3 grid point must make. The format is in training/sweep.py's docstring.

CONFIGS = Path(__file__).resolve().parent / "configs"
ALGOS = ("dagger", "ddpg", "td3")
TOP_KEYS = ("description", "algo", "cases", "seeds", "train", "grid", "evaluation")
BUDGET = {"ddpg": {"total_steps": 1}, "td3": {"total_steps": 1},
          "dagger": {"iterations": 0, "episodes": 1, "fit_steps": 1}}      # key -> minimum (all ints)
# imitation options a dagger grid may vary ([grid.set]), with their types; ranges are imitation's to check
DAGGER_SET = {"iterations": int, "episodes": int, "fit_steps": int, "noise_fraction": float,
              "action_noise": float, "delay_fraction": float, "substep": float}
# train.py overrides the grid sets elsewhere
RESERVED_SET = {"run.seed": "the seeds list", "run.total_steps": "[train] total_steps", "run.algo": "algo"}
EVAL_KEYS = ("noise", "seeds", "mode", "checkpoint")


class GridError(ValueError):
    """A grid file that does not match the format; the message names the file and the key."""


def _value_type_name(v) -> str:
    return type(v).__name__


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _nonempty_list(src, where, v) -> list:
    if not isinstance(v, list):
        raise GridError(f"{src}: {where}: expected a list, got {_value_type_name(v)} {v!r}")
    if not v:
        raise GridError(f"{src}: {where}: empty list (give at least one value)")
    return v


def _int_list(src, where, v, minimum=0) -> list[int]:
    out = []
    for i, x in enumerate(_nonempty_list(src, where, v)):
        if not _is_int(x):
            raise GridError(f"{src}: {where}[{i}] = {x!r}: expected int, got {_value_type_name(x)}")
        if x < minimum:
            raise GridError(f"{src}: {where}[{i}] = {x}: must be >= {minimum}")
        if x in out:
            raise GridError(f"{src}: {where}[{i}] = {x}: listed twice")
        out.append(x)
    return out


def _table(src, where, v) -> dict:
    if not isinstance(v, dict):
        raise GridError(f"{src}: {where}: expected a table, got {_value_type_name(v)} {v!r}")
    return v


def _unknown(src, where, d, allowed):
    for k in d:
        if k not in allowed:
            raise GridError(f"{src}: {where}unknown key {k!r} (expected one of: {', '.join(allowed)})")


def toml_value(v) -> str:
    """A value as a TOML literal (what train.py --set parses)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if not isinstance(v, float) or math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as a TOML value")


def load_grid(path) -> dict:
    """Read and validate a grid file. Returns the normalized grid (a plain dict, JSON-able)."""
    src = str(path)
    try:
        raw = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise GridError(f"grid file {src} not found") from None
    except tomllib.TOMLDecodeError as e:
        raise GridError(f"{src}: not valid TOML ({e})") from None
    _unknown(src, "", raw, TOP_KEYS)
    for k in ("algo", "cases", "seeds", "evaluation"):
        if k not in raw:
            raise GridError(f"{src}: missing key {k!r}")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise GridError(f"{src}: description: expected str, got {_value_type_name(description)}")
    algo = raw["algo"]
    if not isinstance(algo, str) or algo not in ALGOS:
        raise GridError(f"{src}: algo = {algo!r}: expected one of {', '.join(ALGOS)}")
    cases = _int_list(src, "cases", raw["cases"], minimum=0)
    for i, c in enumerate(cases):
        if not (CONFIGS / f"case{c}.toml").is_file():
            known = sorted(int(p.stem[4:]) for p in CONFIGS.glob("case*.toml") if p.stem[4:].isdigit())
            raise GridError(f"{src}: cases[{i}] = {c}: unknown case (no training/configs/case{c}.toml; "
                            f"known: {', '.join(map(str, known))})")
    seeds = _int_list(src, "seeds", raw["seeds"], minimum=0)

    train = dict(_table(src, "[train]", raw.get("train", {})))
    for k, v in train.items():
        if k not in BUDGET[algo]:
            raise GridError(f"{src}: [train].{k}: not a {algo} budget key (expected one of: {', '.join(BUDGET[algo])})")
        if not _is_int(v):
            raise GridError(f"{src}: [train].{k} = {v!r}: expected int, got {_value_type_name(v)}")
        if v < BUDGET[algo][k]:
            raise GridError(f"{src}: [train].{k} = {v}: must be >= {BUDGET[algo][k]}")

    grid = _table(src, "[grid]", raw.get("grid", {}))
    _unknown(src, "[grid]: ", grid, ("set",))
    gset = _table(src, "[grid.set]", grid.get("set", {}))
    overrides: dict[str, list] = {}
    for k, values in gset.items():
        where = f"[grid.set].{k!r}" if "." in k else f"[grid.set].{k}"
        if isinstance(values, dict):
            raise GridError(f"{src}: {where}: expected a list of values, got a table (quote dotted keys: "
                            f"\"reward.p_j\" = [...])")
        values = _nonempty_list(src, where, values)
        if k in train:
            raise GridError(f"{src}: {where}: also set in [train]; give it in one place")
        if algo == "dagger":
            if k not in DAGGER_SET:
                raise GridError(f"{src}: {where}: not an imitation option (expected one of: {', '.join(DAGGER_SET)})")
            want = DAGGER_SET[k]
            for i, v in enumerate(values):
                ok = _is_int(v) if want is int else (isinstance(v, (int, float)) and not isinstance(v, bool))
                if not ok:
                    raise GridError(f"{src}: {where}[{i}] = {v!r}: expected {want.__name__}, got {_value_type_name(v)}")
        else:
            if k.count(".") != 1 or not all(k.split(".")):
                raise GridError(f"{src}: {where}: expected a config key section.key (e.g. \"reward.p_j\")")
            if k in RESERVED_SET:
                raise GridError(f"{src}: {where}: set by {RESERVED_SET[k]}, not by [grid.set]")
        for i, v in enumerate(values):
            if values.index(v) != i:
                raise GridError(f"{src}: {where}[{i}] = {v!r}: listed twice")
        overrides[k] = values

    ev = _table(src, "[evaluation]", raw["evaluation"])
    _unknown(src, "[evaluation]: ", ev, EVAL_KEYS)
    for k in ("noise", "seeds"):
        if k not in ev:
            raise GridError(f"{src}: [evaluation]: missing key {k!r}")
    noise = []
    for i, n in enumerate(_nonempty_list(src, "[evaluation].noise", ev["noise"])):
        if n not in ("off", "on") or not isinstance(n, str):
            raise GridError(f"{src}: [evaluation].noise[{i}] = {n!r}: expected \"off\" or \"on\"")
        if (n == "on") in noise:
            raise GridError(f"{src}: [evaluation].noise[{i}] = {n!r}: listed twice")
        noise.append(n == "on")
    eval_seeds = _int_list(src, "[evaluation].seeds", ev["seeds"], minimum=0)
    mode = ev.get("mode", "lockstep")
    if mode not in ("lockstep", "realtime"):
        raise GridError(f"{src}: [evaluation].mode = {mode!r}: expected \"lockstep\" or \"realtime\"")
    checkpoint = ev.get("checkpoint", "best")
    if checkpoint not in ("best", "last"):
        raise GridError(f"{src}: [evaluation].checkpoint = {checkpoint!r}: expected \"best\" or \"last\"")

    g = {"source": src, "description": description, "algo": algo, "cases": cases, "seeds": seeds, "train": train,
         "set": overrides, "evaluation": {"noise": noise, "seeds": eval_seeds, "mode": mode, "checkpoint": checkpoint}}
    if algo != "dagger":
        # Every combination must make a valid config: the config's own checks name the section and key.
        for p in points(g):
            try:
                load(CONFIGS / f"case{p['case']}.toml", train_overrides(p))
            except ConfigError as e:
                raise GridError(f"{src}: [grid.set] {p['name']}: {e}") from None
    return g


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "._=-" else "_" for c in text)


def points(g: dict) -> list[dict]:
    """The grid points, case-major: case x seed x every combination of [grid.set]. A point's name carries
    the [grid.set] keys that take more than one value (a single value is the same for every point)."""
    keys = list(g["set"])
    varied = [k for k in keys if len(g["set"][k]) > 1]
    out = []
    for case in g["cases"]:
        for seed in g["seeds"]:
            for combo in itertools.product(*(g["set"][k] for k in keys)):
                i = len(out)
                sets = dict(zip(keys, combo))
                name = f"p{i:03d}-case{case}-seed{seed}" + "".join(f"-{_slug(k)}={_slug(str(sets[k]))}" for k in varied)
                out.append({"index": i, "name": name, "algo": g["algo"], "case": case, "seed": seed, "set": sets,
                            "train": dict(g["train"])})
    return out


def train_overrides(p: dict) -> list[str]:
    """train.py --set values of a ddpg/td3 point (the seed and budget go through their own flags)."""
    return [f"run.algo={toml_value(p['algo'])}"] + [f"{k}={toml_value(v)}" for k, v in p["set"].items()]
