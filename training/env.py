"""The environment: n simulators over the ffsim C ABI, observations from the runtime's C builder.

FFMBatchEnv steps n independent simulators in one ffsim.step_many call and builds all n observations in
one ffm_obs build_batch call (the flight runtime's code); training uses it directly. FFMEnv is the
gymnasium.Env (one simulator) for check_env and other RL libraries; it is a batch of one, so there is one
implementation of the step, the reward and the episode statistics.

Per step: the observation comes from the simulator's sensor model (ffsim measured(): noisy target and
obstacle when noise is on), the reward from the truth (ffsim state(), clearances(), link_com()).
Episodes never terminate early: they are truncated after episode_steps (a time limit, not a terminal
state). Collisions are penalized (reward) and counted (info), not simulated: the simulator has no
contact dynamics.
"""
from __future__ import annotations

import math
import time

import gymnasium as gym
import numpy as np

from ffm import obs as ffm_obs
from ffm import sim as ffsim
from ffm.training.config import Config, EnvConfig, RandomScenarioConfig
from ffm.training.reward import RewardConfig, pose_error, reward_terms, shaping_potential, target_contact_clearance

_LAYOUT = None


def obs_layout() -> ffm_obs.ObsLayout:
    """The runtime's observation layout (loaded once per process)."""
    global _LAYOUT
    if _LAYOUT is None:
        _LAYOUT = ffm_obs.ObsLayout()
    return _LAYOUT


def _state_index(lay: ffm_obs.ObsLayout):
    """Index arrays copying an ffsim state record into an ffm_state record, field by field, by name."""
    if lay.state_dtype.itemsize % 8:
        raise RuntimeError("ffm_state is not a packed record of doubles")
    dst, src = [], []
    for name in lay.state_dtype.names:
        off = lay.state_dtype.fields[name][1] // 8
        sl = ffsim.field_slice(name)  # KeyError: the two tables disagree on a name
        n = sl.stop - sl.start
        if n != lay.state_dtype.fields[name][0].shape[0]:
            raise RuntimeError(f"field {name}: ffsim has {n} values, ffm_state {lay.state_dtype.fields[name][0].shape}")
        dst += range(off, off + n)
        src += range(sl.start, sl.stop)
    return np.array(dst), np.array(src)


class ScenarioSampler:
    """Random scenarios inside the reachable workspace (see RandomScenarioConfig). Uses its own
    kinematics-only simulator: reset() with initial joint angles gives forward kinematics and clearances."""

    def __init__(self, cfg: RandomScenarioConfig):
        self.cfg = cfg
        self.kin = ffsim.Simulator(max_substep=1e-3)
        self.base = ffsim.default_scenario()
        self.kin.reset(self.base, 0)
        self.start_ee = np.array(self.kin.state().ee_pos)

    def sample(self, rng: np.random.Generator, tries: int = 200) -> ffsim.Scenario:
        c = self.cfg
        for _ in range(tries):
            q = np.array(c.goal_joint_centre) + rng.uniform(-1, 1, 6) * np.array(c.goal_joint_spread)
            goal = ffsim.default_scenario(initial_joint_pos=q)
            goal.set(obstacle_pos=[50.0, 50.0, 50.0], target_pos=[-50.0, 50.0, 50.0])  # out of the way
            self.kin.reset(goal, 0)
            s, cl = self.kin.state(), self.kin.clearances()
            p_t, q_t = np.array(s.ee_pos), np.array(s.ee_quat)
            if cl.self_min < c.min_self_clearance or np.linalg.norm(p_t - self.start_ee) < c.min_target_distance:
                continue
            yaw = q[0]
            rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
            offset = np.array(c.obstacle_offset) + rng.uniform(-1, 1, 3) * c.obstacle_jitter
            p_ob = p_t + rz @ offset
            ok = True
            for joints in (q, self.base.initial_joint_pos):  # clear of the arm at the goal and at the start
                trial = ffsim.default_scenario(initial_joint_pos=list(joints), obstacle_pos=p_ob,
                                               target_pos=[-50.0, 50.0, 50.0])
                self.kin.reset(trial, 0)
                if self.kin.clearances().obstacle_min < c.min_obstacle_clearance:
                    ok = False
            if ok:
                return ffsim.default_scenario(target_pos=p_t, target_quat=q_t, obstacle_pos=p_ob)
        raise RuntimeError(f"no valid random scenario in {tries} tries: loosen [random_scenario]")


class FFMBatchEnv:
    """n simulators in lockstep. step(actions (n, 6) in [-1, 1]) -> obs (n, 43) float32, reward (n,),
    info dict of (n,) arrays. Episode statistics accumulate in self.stats until the next reset."""

    def __init__(self, env_cfg: EnvConfig, reward_cfg: RewardConfig, random_cfg: RandomScenarioConfig | None = None,
                 n: int = 1, max_substep: float | None = None, noise_on: bool | None = None, sim_threads: int = 2,
                 task_cfg=None):
        self.cfg, self.reward_cfg, self.n, self.sim_threads = env_cfg, reward_cfg, n, sim_threads
        self.max_substep = env_cfg.max_substep if max_substep is None else max_substep
        self.noise_on = env_cfg.noise_on if noise_on is None else noise_on
        sim_cfg = ffsim.default_config(max_substep=self.max_substep, noise_on=int(self.noise_on),
                                       noise_amplitude=env_cfg.noise_amplitude,
                                       noise_ee_relative=int(env_cfg.noise_ee_relative))
        self.sims = [ffsim.Simulator(config=sim_cfg) for _ in range(n)]
        self.torque_bounds = self.sims[0].effort_limits()
        self.lay = obs_layout()
        self._dst, self._src = _state_index(self.lay)
        self._states = self.lay.new_states(n)
        self._flat = self._states.view(np.float64).reshape(n, -1)
        self.sampler = ScenarioSampler(random_cfg or RandomScenarioConfig()) if env_cfg.scenario == "random" else None
        self.task_sampler = None
        if env_cfg.scenario == "distribution":   # the task distribution (training/scenarios.py, [task])
            if task_cfg is None:
                raise ValueError('[env].scenario = "distribution" needs the config\'s [task]: build the env with '
                                 'FFMBatchEnv.from_config(cfg, ...) or pass task_cfg=cfg.task')
            from ffm.training.scenarios import TaskSampler
            self.task_sampler = TaskSampler(task_cfg)
        self.fixed_scenario = (ffsim.load_scenario_file(env_cfg.scenario_file) if env_cfg.scenario == "file"
                               else ffsim.default_scenario())
        self.scenarios = [self.fixed_scenario] * n
        self.t = 0
        self.truth = np.zeros((n, ffsim.STATE_SIZE))
        self.timers = None  # bench: set to a dict to accumulate seconds per phase of step()
        self.measured = np.zeros((n, ffsim.STATE_SIZE))
        self.rate = None    # [env].action = "joint_rate[_residual]": mlp-rate's C execution and hand-over, per simulator
        if env_cfg.action != "torque":
            from ffm.training.rate_loop import actuator_for
            self.rate = actuator_for(env_cfg, n)

    @classmethod
    def from_config(cls, cfg: Config, n: int = 1, **kw) -> "FFMBatchEnv":
        """The env of a whole Config: [env], [reward], [random_scenario] and [task]."""
        return cls(cfg.env, cfg.reward, cfg.random_scenario, n=n, task_cfg=getattr(cfg, "task", None), **kw)

    # --- reading the simulators -------------------------------------------------------------------
    def _read(self):
        for i, s in enumerate(self.sims):
            self.truth[i] = s.state().data
            self.measured[i] = s.measured().data

    def _observe(self) -> np.ndarray:
        self._flat[:, self._dst] = self.measured[:, self._src]
        obs, self.faults = self.lay.build_batch(self._states)
        return obs

    def _safety(self):
        """Per sim: self, target-contact, obstacle geometric clearances and the min link-CoM obstacle distance.
        The target clearance is the contact bodies' (base, links 1-4: reward.target_contact_clearance):
        links 5-6 reach into the target sphere at the goal pose, which is the task, not a contact."""
        n = self.n
        self_c, targ_c, obst_c, obst_com = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        p_ob = self.truth[:, ffsim.field_slice("obstacle_pos")]
        for i, s in enumerate(self.sims):
            c = s.clearances()
            self_c[i], targ_c[i], obst_c[i] = c.self_min, target_contact_clearance(c.target_per_link[:]), c.obstacle_min
            obst_com[i] = min(np.linalg.norm(s.link_com(k) - p_ob[i]) for k in range(1, 7))
        return self_c, targ_c, obst_c, obst_com

    # --- episode interface ------------------------------------------------------------------------
    def reset(self, seeds) -> np.ndarray:
        """Reset every simulator; seeds (n ints) fix the sensor noise and the random scenario."""
        seeds = [int(x) % (2**63) for x in seeds]
        for i, (s, seed) in enumerate(zip(self.sims, seeds)):
            if self.sampler is not None:
                self.scenarios[i] = self.sampler.sample(np.random.default_rng(seed))
            elif self.task_sampler is not None:   # seed domain TRAINING only (scenarios.training_rng)
                self.scenarios[i] = self.task_sampler.sample(seed).scenario
            s.reset(self.scenarios[i], seed)
        if self.rate is not None:
            self.rate.reset()
        self.t = 0
        self._read()
        d, th = self._pose_error()
        self.potential = shaping_potential(self.reward_cfg, d, np.degrees(th))   # the progress shaping's Phi(s_0)
        self.stats = {
            "min_d": d.copy(), "min_theta_deg": np.degrees(th), "steps_in_capture": np.zeros(self.n, int),
            "first_capture_step": np.full(self.n, -1), "steps_in_capture_after_entry": np.zeros(self.n, int),
            "collision_steps": np.zeros(self.n, int), "self_collision_steps": np.zeros(self.n, int),
            "obstacle_collision_steps": np.zeros(self.n, int), "penalty_steps": np.zeros(self.n, int),
            "min_obstacle_clearance": np.full(self.n, np.inf), "min_self_clearance": np.full(self.n, np.inf),
            "peak_qdot_sq": np.zeros(self.n), "return": np.zeros(self.n),
            "in_capture_at_end": np.zeros(self.n, bool), "safe_action_steps": np.zeros(self.n, int),
        }
        return self._observe()

    def _pose_error(self):
        T = self.truth
        return pose_error(T[:, ffsim.field_slice("target_pos")], T[:, ffsim.field_slice("target_quat")],
                          T[:, ffsim.field_slice("ee_pos")], T[:, ffsim.field_slice("ee_quat")])

    def step(self, actions):
        tm = self.timers
        t0 = time.perf_counter() if tm is not None else 0.0
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.n, 6), -1.0, 1.0)
        safe = (self.faults != 0) if self.cfg.safe_action_on_fault else np.zeros(self.n, bool)
        a[safe] = 0.0  # the runtime's safe action on an observation fault (ffm_faults.h)
        if self.rate is None:
            torque = a * self.torque_bounds
        else:              # the rates through C, as mlp-rate flies them (a faulted observation: zero torque)
            torque = self.rate.torques([ffsim.State(m) for m in self.measured], a,
                                       safe.astype(np.uint32) if self.cfg.safe_action_on_fault else np.zeros(self.n))
        ffsim.step_many(self.sims, torque, self.sim_threads)
        self.t += 1
        if tm is not None:
            t1 = time.perf_counter()
            tm["sim_step"] = tm.get("sim_step", 0.0) + t1 - t0
        self._read()
        if tm is not None:
            t1b = time.perf_counter()
            tm["state_read"] = tm.get("state_read", 0.0) + t1b - t1
        obs = self._observe()
        if tm is not None:
            t2 = time.perf_counter()
            tm["obs_build"] = tm.get("obs_build", 0.0) + t2 - t1b
        d, theta = self._pose_error()
        theta_deg = np.degrees(theta)
        self_c, targ_c, obst_c, obst_com = self._safety()
        qdot_sq = np.sum(self.truth[:, ffsim.field_slice("joint_vel")] ** 2, axis=1)
        terms = reward_terms(self.reward_cfg, d, theta_deg, self_c, targ_c, obst_com, obst_c, qdot_sq,
                             obs_fault=self.faults != 0, prev_potential=self.potential)
        self.potential = shaping_potential(self.reward_cfg, d, theta_deg)
        self._update_stats(terms, d, theta_deg, self_c, targ_c, obst_c, qdot_sq)
        self.stats["safe_action_steps"] += safe
        if tm is not None:
            tm["reward_and_stats"] = tm.get("reward_and_stats", 0.0) + time.perf_counter() - t2
        info = {"d": d, "theta_deg": theta_deg, "self_clearance": self_c, "target_clearance": targ_c,
                "obstacle_clearance": obst_c, "obstacle_com_distance": obst_com, "qdot_sq": qdot_sq,
                "torque": torque, "executed_action": a.astype(np.float32), "safe_action": safe,
                "obs_faults": self.faults.copy(), "t": self.t, **{k: v for k, v in terms.items() if k != "reward"}}
        return obs, terms["reward"], self.t >= self.cfg.episode_steps, info

    def _update_stats(self, terms, d, theta_deg, self_c, targ_c, obst_c, qdot_sq):
        st, cap = self.stats, terms["in_capture"]
        st["return"] += terms["reward"]
        st["min_d"] = np.minimum(st["min_d"], d)
        st["min_theta_deg"] = np.minimum(st["min_theta_deg"], theta_deg)
        st["steps_in_capture"] += cap
        newly = cap & (st["first_capture_step"] < 0)
        st["first_capture_step"][newly] = self.t
        st["steps_in_capture_after_entry"] += cap & (st["first_capture_step"] >= 0)
        self_hit, obst_hit = self_c < 0, obst_c < 0
        st["self_collision_steps"] += self_hit
        st["obstacle_collision_steps"] += obst_hit
        st["collision_steps"] += self_hit | obst_hit | (targ_c < 0)
        st["penalty_steps"] += (terms["p_l"] < 0) | (terms["p_Ob"] < 0)
        st["min_obstacle_clearance"] = np.minimum(st["min_obstacle_clearance"], obst_c)
        st["min_self_clearance"] = np.minimum(st["min_self_clearance"], self_c)
        st["peak_qdot_sq"] = np.maximum(st["peak_qdot_sq"], qdot_sq)
        st["in_capture_at_end"] = cap

    def episode_summary(self, i: int) -> dict:
        """Per-episode metrics of simulator i (after its episode ran)."""
        st, dt = self.stats, self.sims[i].state().sim_time / max(self.t, 1)
        first = int(st["first_capture_step"][i])
        after = self.t - first + 1 if first >= 0 else 0
        return {
            "return": float(st["return"][i]), "min_d": float(st["min_d"][i]),
            "min_theta_deg": float(st["min_theta_deg"][i]),
            "time_in_capture_s": float(st["steps_in_capture"][i] * dt),
            "time_to_capture_s": float(first * dt) if first >= 0 else float("nan"),
            "capture_fraction_after_entry": float(st["steps_in_capture_after_entry"][i] / after) if after else 0.0,
            "in_capture_at_end": bool(st["in_capture_at_end"][i]),
            "collision_steps": int(st["collision_steps"][i]), "self_collision_steps": int(st["self_collision_steps"][i]),
            "obstacle_collision_steps": int(st["obstacle_collision_steps"][i]),
            "penalty_steps": int(st["penalty_steps"][i]),
            "min_obstacle_clearance": float(st["min_obstacle_clearance"][i]),
            "min_self_clearance": float(st["min_self_clearance"][i]),
            "peak_qdot_sq": float(st["peak_qdot_sq"][i]), "steps": int(self.t),
            "safe_action_steps": int(st["safe_action_steps"][i]),
            **self.verdict(i),
        }

    def verdict(self, i: int) -> dict:
        """The episode's verdict as simulator i computed it from the truth (sim_ode/episode_metrics.hpp,
        thresholds from sim_ode/verdict.conf): the one rule that the END event, flight_eval and logtools
        report too. Read, never recomputed here."""
        r = self.sims[i].episode_result()
        return {"verdict": ffsim.verdict_name(r.verdict), "paper_success": bool(r.paper_success),
                "paper_captured": bool(r.paper_captured), "paper_held": bool(r.paper_held),
                "paper_longest_hold_s": float(r.paper_longest_hold_s),
                "paper_time_to_capture_s": float(r.time_to_capture_s) if r.time_to_capture_s >= 0 else float("nan"),
                "strict_success": bool(r.strict_success),
                "strict_time_to_capture_s": float(r.strict_time_to_capture_s) if r.strict_time_to_capture_s >= 0
                else float("nan"), "strict_longest_hold_s": float(r.strict_longest_hold_s),
                "collision": bool(r.collision)}


def captured_and_held(summary: dict) -> bool:
    """Success by the paper's capture rule (entered the region d0 = 0.2 m, theta0 = 30 deg and then stayed
    in it to the end, no collision): the simulator's verdict carried in the summary (FFMBatchEnv.verdict)."""
    return bool(summary["paper_success"])


class FFMEnv(gym.Env):
    """gymnasium.Env over one simulator: obs float32 (43,) as the runtime builds it, action float32 (6,) in
    [-1, 1] (scaled by the torque bounds 6, 6, 6, 3, 3, 3 Nm; replaced by zero torque, as the runtime
    does, while the observation has a fault bit: info["safe_action"], info["executed_action"]). terminated is always False; truncated after
    episode_steps. info carries d, theta_deg, clearances and each reward term; at truncation also
    info["episode_summary"]."""

    metadata = {"render_modes": []}

    def __init__(self, config: Config | None = None, max_substep: float | None = None, noise_on: bool | None = None):
        super().__init__()
        cfg = config or Config(agent=None)
        self.config = cfg
        self.batch = FFMBatchEnv.from_config(cfg, n=1, max_substep=max_substep, noise_on=noise_on, sim_threads=1)
        lay = self.batch.lay
        lo = np.zeros(lay.dim, np.float32)
        hi = np.zeros(lay.dim, np.float32)
        for name, off, size, _, is_quat, f_lo, f_hi in lay.fields:
            lo[off:off + size], hi[off:off + size] = (-1.0, 1.0) if is_quat else (f_lo, f_hi)
        self.observation_space = gym.spaces.Box(lo, hi, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (6,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(0, 2**63 - 1))
        obs = self.batch.reset([episode_seed])[0]
        return obs, {"episode_seed": episode_seed}

    def step(self, action):
        obs, reward, truncated, info = self.batch.step(np.asarray(action).reshape(1, 6))
        out = {k: (v[0] if np.ndim(v) else v) for k, v in info.items()}
        if truncated:
            out["episode_summary"] = self.batch.episode_summary(0)
        return obs[0], float(reward[0]), False, bool(truncated), out
