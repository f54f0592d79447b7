"""Hindsight relabelling of targets (Andrychowicz et al. 2017, HER, the "future" strategy) over the replay buffer.

The paper's capture bonuses (r1, r2: d < 0.2 m) are what a policy has to find, and the diagnosis found that
they almost never reach the critic (docs/training.md "Why it plateaus": 0 of 50,000 replay transitions at
800,000 steps; TD3 at 1M, 0). HER makes every episode pay them: a fraction of each sampled batch is replayed
as if the target had been a pose the end effector actually reached later in the same episode, so the critic
sees captures in every batch and learns how the pose error moves with the torques, for any target.

What is relabelled, and how (one row of a batch, target g = the EE pose (position, quaternion) of the
next state of a transition k >= 0 steps later in the same episode, k uniform over what the episode has):
- the observation and the next observation: target_pos, target_quat <- g, and their d and theta fields
  recomputed from the observed EE pose and g (as the runtime's builder does: docs/observation.md);
- the reward: r - goal_terms(d, theta at the original target) + goal_terms(d', theta' at g), where the goal
  terms are the ones of Eq. 20-28 that depend on the target (training/reward.py goal_terms: distance,
  orientation, r_d, r_theta); every other term (collisions, obstacle, velocity, fault) is the stored one.
  One approximation, stated: p_l's target-contact part (base or links 1-4 within 0.02 m of the target
  sphere) stays that of the real target (the geometry of the relabelled sphere is not stored).
- the target's velocities and everything else are the stored ones.

Rows of one environment are n_envs apart in the ring (train.py and train_stacked add one row per simulator
per step, in order) and episodes have a fixed length, so a transition's future rows are found by index,
never across an episode's end; rows of the episode still being collected offer only what is written.

The EE pose in the observation is the simulator's truth (the sensor model perturbs the target and the
obstacle only), so a relabelled target is exact; with sensor noise on, relabelled rows carry no target
noise. The observation normalization is fixed from stored rows with the same fraction relabelled
(normalization_data), so the target fields are scaled for the targets the critic will see.

Not the paper's algorithm: `[agent] her_fraction = 0` (the default) is the paper's replay, bit for bit.
"""
from __future__ import annotations

import numpy as np

from ffm.training.ddpg import ReplayBuffer
from ffm.training.reward import RewardConfig, goal_terms, pose_error


class HindsightReplayBuffer(ReplayBuffer):
    """ReplayBuffer whose samples have a fraction of their targets relabelled (module docstring).

    Per row beyond the ReplayBuffer's: goal_free (the reward without its target terms, float32) and step
    (the transition's index in its episode, 0 .. episode_steps - 1)."""

    def __init__(self, capacity, lay, act_dim, seed, *, fraction: float, reward_cfg: RewardConfig, n_envs: int,
                 episode_steps: int):
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"her_fraction = {fraction}: must be in (0, 1]")
        if n_envs < 1 or episode_steps < 1:
            raise ValueError(f"HER needs n_envs >= 1 and episode_steps >= 1 (got {n_envs}, {episode_steps})")
        super().__init__(capacity, lay.dim, act_dim, seed)
        self.fraction, self.reward_cfg, self.n_envs, self.episode_steps = fraction, reward_cfg, n_envs, episode_steps
        sl = lay.slices
        self.ee_pos, self.ee_quat = sl["ee_pos"], sl["ee_quat"]
        self.target_pos, self.target_quat = sl["target_pos"], sl["target_quat"]
        self.d_at, self.theta_at = sl["d"].start, sl["theta"].start
        self.goal_free = np.zeros(capacity, np.float32)
        self.step = np.zeros(capacity, np.int32)

    def add(self, obs, act, rew, next_obs, done, info=None):
        """info: the environment's step info (its goal terms and "t", the step count after this step)."""
        if info is None:
            raise ValueError("HindsightReplayBuffer.add needs the step's info (goal terms and t)")
        n = len(rew)
        if n != self.n_envs:
            raise ValueError(f"HER buffer built for {self.n_envs} environments, got {n} rows")
        t = int(info["t"]) - 1
        if not 0 <= t < self.episode_steps:
            raise ValueError(f"step index {t} outside the episode's 0..{self.episode_steps - 1}")
        free = np.asarray(rew, np.float64) - (np.asarray(info["distance"]) + np.asarray(info["orientation"])
                                              + np.asarray(info["r_d"]) + np.asarray(info["r_theta"]))
        for i in range(n):
            p = (self.pos + i) % self.capacity
            self.goal_free[p], self.step[p] = free[i], t
        super().add(obs, act, rew, next_obs, done)

    def _relabel(self, idx, obs, next_obs, rew):
        """Relabel rows idx (in place on the copies obs, next_obs, rew) with future achieved poses."""
        cap, n = self.capacity, self.n_envs
        age = (self.pos - 1 - idx) % cap                          # rows written after idx
        k_max = np.minimum(self.episode_steps - 1 - self.step[idx], age // n)
        k = np.floor(self.rng.random(len(idx)) * (k_max + 1)).astype(np.int64)
        j = (idx + n * k) % cap
        g_pos, g_quat = self.next_obs[j, self.ee_pos], self.next_obs[j, self.ee_quat]
        errors = []
        for o in (obs, next_obs):       # in double from the float32 values, as the runtime's builder
            o[:, self.target_pos], o[:, self.target_quat] = g_pos, g_quat
            d, theta = pose_error(g_pos.astype(np.float64), g_quat.astype(np.float64),
                                  o[:, self.ee_pos].astype(np.float64), o[:, self.ee_quat].astype(np.float64))
            o[:, self.d_at], o[:, self.theta_at] = d, theta
            errors.append((d, theta))
        d, theta = errors[1]            # the reward is the next state's, as the env's
        terms = goal_terms(self.reward_cfg, d, np.degrees(theta))
        rew[:] = self.goal_free[idx] + sum(terms.values())
        return j

    def sample(self, batch_size):
        import torch
        idx = self.rng.integers(0, self.size, batch_size)
        obs, next_obs, rew = self.obs[idx], self.next_obs[idx], self.rew[idx]    # copies (fancy indexing)
        her = np.flatnonzero(self.rng.random(batch_size) < self.fraction)
        if her.size:
            o, no, r = obs[her], next_obs[her], rew[her]
            self._relabel(idx[her], o, no, r)
            obs[her], next_obs[her], rew[her] = o, no, r
        return (torch.from_numpy(obs), torch.from_numpy(self.act[idx]), torch.from_numpy(rew),
                torch.from_numpy(next_obs), torch.from_numpy(self.done[idx]))

    def normalization_data(self):
        """The stored observations with `fraction` of them relabelled: the statistics of what sample returns."""
        obs = self.obs[:self.size].copy()
        her = np.flatnonzero(self.rng.random(self.size) < self.fraction)
        if her.size:
            o = obs[her]
            self._relabel(her, o, self.next_obs[her].copy(), self.rew[her].copy())
            obs[her] = o
        return obs

    def state_dict(self):
        s = super().state_dict()
        s["goal_free"], s["step"] = self.goal_free[:self.size].copy(), self.step[:self.size].copy()
        return s

    def load_state_dict(self, s):
        if "goal_free" not in s:
            raise ValueError("the resume file's replay buffer has no hindsight fields (a run without "
                             "agent.her_fraction cannot be resumed with it)")
        super().load_state_dict(s)
        self.goal_free[:s["size"]], self.step[:s["size"]] = s["goal_free"], s["step"]


def make_buffer(cfg, lay, act_dim, seed):
    """The run's replay buffer: plain (the paper's) unless cfg.agent.her_fraction > 0."""
    acfg = cfg.agent
    if acfg.her_fraction <= 0.0:
        return ReplayBuffer(acfg.buffer_size, lay.dim, act_dim, seed=seed)
    return HindsightReplayBuffer(acfg.buffer_size, lay, act_dim, seed, fraction=acfg.her_fraction,
                                 reward_cfg=cfg.reward, n_envs=cfg.run.n_envs, episode_steps=cfg.env.episode_steps)
