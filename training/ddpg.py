"""DDPG, faithful to the paper's Table 3 and Table 5, readable top to bottom.

    actor  mu(s):   43 -> 400 -> 300 -> 6, ReLU, tanh output   (ffm_checkpoint.Actor: what the C runtime flies)
    critic Q(s, a): 43 + 6 -> 400 -> 300 -> 1, ReLU
    y = r + gamma (1 - done) Q'(s', mu'(s'))          critic: minimize (Q(s, a) - y)^2 over a batch of 128
    actor: maximize Q(s, mu(s))                        targets: theta' <- tau theta + (1 - tau) theta'

Table 5: learning rate 1e-3 (both networks), replay 50,000, gamma 0.99, batch 128. The paper does not
give tau or the exploration noise; both are documented below (DDPGConfig) and in docs/training.md.

Observation normalization lives in the actor (obs_mean, obs_std buffers, saved in the checkpoint and
applied by the runtime), fixed once from the warm-up data and never changed afterwards, so the networks
never see their input distribution move under them. The critic holds the same constants.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from ffm.export import ffm_checkpoint


@dataclass
class DDPGConfig:
    """Hyperparameters ([agent] section of a config). Paper values where the paper has one."""
    hidden_sizes: list[int] = field(default_factory=lambda: [400, 300])
    """Hidden layers of actor and critic (paper 4.2: 400, 300). The runtime is built for 400-300."""
    actor_lr: float = 1e-3
    """Adam learning rate of the actor (Table 5: 0.001)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic (Table 5: 0.001)."""
    buffer_size: int = 50_000
    """Replay buffer capacity in transitions (Table 5: 50,000); the oldest are overwritten."""
    gamma: float = 0.99
    """Discount factor (Table 5)."""
    batch_size: int = 128
    """Mini-batch size (Table 5)."""
    tau: float = 0.005
    """Soft target update factor (paper: "tau << 1", no value; 0.005 as in TD3/CleanRL: the 1e-3 of
    Lillicrap et al. makes the targets lag 1000 updates, too slow for a budget of 10^5 steps)."""
    exploration: str = "ou"
    """"ou": Ornstein-Uhlenbeck noise added to the actor's action (Lillicrap et al.; MATLAB's DDPG agent
    default, which the paper used): temporally correlated, so a torque push lasts long enough to move the
    heavy links. "gaussian": independent N(0, sigma) per step."""
    exploration_sigma: float = 0.15
    """Noise scale in normalized action units (1 = full torque bound). OU: per-step innovation sigma;
    its stationary std is sigma / sqrt(2 theta - theta^2) (0.15 -> 0.28 with theta 0.15). Not more: the
    wrist links are light (about 0.08 kg m^2 about joint 6), so correlated noise alone random-walks them
    towards the runtime's 20 rad/s envelope within an episode (0.2 got there in some warm-up episodes)."""
    exploration_sigma_final: float = 0.05
    """Sigma decays linearly from exploration_sigma to this over exploration_decay_steps."""
    exploration_decay_steps: int = 300_000
    """Environment steps over which sigma decays (0: no decay)."""
    ou_theta: float = 0.15
    """OU mean attraction per step (0.15: MATLAB's and Lillicrap's value; correlation time ~7 steps)."""
    learning_starts: int = 4_000
    """Environment steps collected with the (untrained) actor + noise before the first update; the
    observation normalization is fixed from them."""
    updates_per_step: float = 1.0
    """Gradient updates per environment step (paper/Table 3: one per step). < 1 trades sample efficiency
    for wall time (docs/training.md measures it)."""
    timeout_is_terminal: bool = False
    """Table 3 sets y = r at the episode's last step. The episode end is a time limit, not a terminal
    state of the task (time is not in the observation), so by default the last step bootstraps like any
    other; true reproduces Table 3 literally."""
    obs_std_floor: float = 0.1
    """Lower bound of the normalization std per component: a component constant over the warm-up (the
    fixed target without noise) gets std = floor instead of 0."""
    init_final_layer: float = 3e-3
    critic_warmup_updates: int = 0
    """Updates at the start during which only the critic learns (the actor and its target are held).
    0 for the paper's DDPG; with an actor warm-started from imitation (train --init-actor) the first
    critic is noise, and its gradient would unlearn the actor before the critic means anything."""
    """Final layers start uniform in +-this (Lillicrap et al.), so the untrained actor's torques are ~0."""
    anchor_weight: float = 0.0
    """Not the paper's (0 = paper): with an actor warm-started from imitation (train --init-actor), the
    actor loss becomes -Q(s, mu(s)) / mean|Q| + anchor_weight * mean (mu(s) - mu_0(s))^2, mu_0 the frozen
    initial actor (without --init-actor: mu_0 = 0, for a residual actor its prior) (TD3+BC's normalized form, Fujimoto & Gu 2021, with the starting policy in place of the
    data's actions). It keeps the actor where the critic's action gradient means something: without it
    the first actor updates unlearned the imitation policy (training/RESULTS.md)."""

    awr_beta: float = 0.0
    """Not the paper's (0 = the paper's actor loss, ascend Q(s, mu(s))): > 0 fits the actor by advantage-weighted
    regression onto the replayed actions instead (AWAC, Nair et al. 2020): loss = mean_i w_i |mu(s_i) - a_i|^2,
    w_i = exp(A_i / (awr_beta std(A))) over the batch (exponent at most 5), A_i = Q(s_i, a_i) - Q(s_i, mu(s_i)).
    The actor then only moves towards actions that were tried and did better, never along the critic's action
    gradient, which is what undid the imitation and the residual's prior (docs/training.md, "Joint-rate actions").
    update = "autograd" only."""

    her_fraction: float = 0.0
    """Not the paper's (0 = the paper's replay): the fraction of every sampled batch whose target is relabelled
    to a pose the end effector reached later in the same episode (hindsight experience replay, "future"
    strategy; 0.8 is Andrychowicz et al.'s k = 4), with the observation's target fields and the reward's target
    terms recomputed (training/her.py). Any update and algorithm; the episodes must have a fixed length."""

    pre_tanh_l2: float = 0.0
    """Not the paper's (0 = paper): adds pre_tanh_l2 * mean over the batch and the joints of the actor's
    pre-tanh output squared to the actor loss, against the saturation the diagnosis measured (95 % of the
    replay states' actions at the bound at 2M steps, the tanh passing 2.4 % of the critic's gradient;
    docs/training.md "Why it plateaus"). OpenAI's HER DDPG penalises the post-tanh action the same way
    (action_l2 = 1); on the pre-tanh value the penalty still pulls where tanh' is ~0. update = "graph" only."""

    update: str = "autograd"
    """How an update is computed (the same algorithm either way): "autograd" (DDPG.update below: nn.Modules,
    autograd, torch's Adam per tensor), "fused" (training/fused.py: flat parameter buffers, the backward by
    hand, one fused Adam and one lerp per network; equal to "autograd" in fp32, tests/training/test_fused.py)
    or "graph" (training/stacked.py: the whole update, both Adam steps and both target lerps included, as one
    function, torch.compile'd into one graph with compile = true; near "autograd" in fp32,
    tests/training/test_stacked.py), or "native" (the graph's function computed by libffm_update.so, C++ over
    oneDNN primitives created once: training/native_update.py, tests/training/test_native_update.py; the
    fastest, compile is not used). DDPG only (not TD3), and not with anchor_weight > 0."""
    gemm_dtype: str = "fp32"
    """"fp32", or "bf16" (fused only): the update's GEMMs in bfloat16 (AMX on this CPU), fp32 master weights,
    gradients and Adam state. A numeric change, measured in docs/training.md "Training speed"."""
    compile: bool = False
    """fused: torch.compile the critic and actor gradient computations; graph: the whole update (one graph).
    Compile time 30 s to a few minutes here, once per process (inductor caches in /tmp/torchinductor_*)."""
    overlap_updates: bool = False
    """Run each environment step's updates in a second thread while the simulators step (train.py): the
    learner and the simulators each get a core. Deterministic: the batches of step t are drawn before the
    transitions of step t are added (a one-step lag in what the batch can contain, the only change), so
    --resume stays exact. run.sim_threads = 1 suits it (the update holds the other core)."""
    update_threads: int = 1
    """update = "native" only: 1, or 2 to split the K stacked learners' rows over two threads (each with its own
    library object). Each row's updates run in the same order on one thread either way, so the result is bit
    for bit that of one thread (tests/training/test_native_update.py); it pays where the GEMMs are the cost
    and K >= 2 (fp32 on a CPU without bf16 GEMMs: 1.34x for K = 4 on a 2-core Zen 3, docs/training.md)."""

    def check(self):
        if self.update not in ("autograd", "fused", "graph", "native"):
            raise ValueError(f"update = {self.update!r}: must be \"autograd\", \"fused\", \"graph\" or \"native\"")
        if self.gemm_dtype not in ("fp32", "bf16"):
            raise ValueError(f"gemm_dtype = {self.gemm_dtype!r}: must be \"fp32\" or \"bf16\"")
        if self.update == "autograd" and (self.gemm_dtype != "fp32" or self.compile):
            raise ValueError("gemm_dtype = \"bf16\" and compile = true need update = \"fused\" or \"graph\"")
        if self.awr_beta < 0 or self.awr_beta != self.awr_beta:
            raise ValueError("awr_beta must be >= 0")
        if self.update != "autograd" and self.awr_beta > 0:
            raise ValueError(f"update = \"{self.update}\" has no advantage-weighted actor: use update = \"autograd\" "
                             "with awr_beta")
        if self.update != "autograd" and self.anchor_weight > 0:
            raise ValueError(f"update = \"{self.update}\" has no anchor term: use update = \"autograd\" with "
                             "anchor_weight")
        if self.update_threads not in (1, 2):
            raise ValueError(f"update_threads = {self.update_threads!r}: must be 1 or 2")
        if self.update_threads == 2 and self.update != "native":
            raise ValueError(f"update_threads = 2 needs update = \"native\", not {self.update!r}")
        if self.pre_tanh_l2 < 0 or self.pre_tanh_l2 != self.pre_tanh_l2:
            raise ValueError("pre_tanh_l2 must be >= 0")
        if self.pre_tanh_l2 > 0 and self.update not in ("graph", "native"):
            raise ValueError(f"pre_tanh_l2 > 0 needs update = \"graph\" or \"native\" (they have the term), not "
                             f"{self.update!r}")
        if len(self.hidden_sizes) != 2:
            raise ValueError(f"hidden_sizes needs 2 values, got {self.hidden_sizes}")
        if self.exploration not in ("ou", "gaussian"):
            raise ValueError(f"exploration = {self.exploration!r}: must be \"ou\" or \"gaussian\"")
        if not 0.0 <= self.her_fraction <= 1.0:
            raise ValueError(f"her_fraction = {self.her_fraction}: must be in [0, 1]")
        if self.batch_size < 1 or self.buffer_size < self.batch_size:
            raise ValueError("need 1 <= batch_size <= buffer_size")
        if not 0 < self.tau <= 1 or not 0 <= self.gamma <= 1:
            raise ValueError("need 0 < tau <= 1 and 0 <= gamma <= 1")
        if self.updates_per_step <= 0:
            raise ValueError("updates_per_step must be > 0")
        if self.anchor_weight < 0:
            raise ValueError("anchor_weight must be >= 0")


class Critic(nn.Module):
    """Q(s, a): normalized observation and action in, one value out."""

    def __init__(self, obs_dim, act_dim, hidden):
        super().__init__()
        self.l1 = nn.Linear(obs_dim + act_dim, hidden[0])
        self.l2 = nn.Linear(hidden[0], hidden[1])
        self.l3 = nn.Linear(hidden[1], 1)
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_std", torch.ones(obs_dim))

    def forward(self, obs, act):
        x = torch.cat([(obs - self.obs_mean) / self.obs_std, act], dim=1)
        return self.l3(torch.relu(self.l2(torch.relu(self.l1(x))))).squeeze(1)


def init_final_layer(layer: nn.Linear, bound: float):
    nn.init.uniform_(layer.weight, -bound, bound)
    nn.init.uniform_(layer.bias, -bound, bound)


class ExplorationNoise:
    """OU or Gaussian noise for n parallel environments, seeded, with a linearly decaying sigma."""

    def __init__(self, cfg: DDPGConfig, n: int, act_dim: int, seed: int):
        self.cfg, self.n, self.act_dim = cfg, n, act_dim
        self.rng = np.random.default_rng(seed)
        self.x = np.zeros((n, act_dim))

    def sigma(self, step: int) -> float:
        c = self.cfg
        if c.exploration_decay_steps <= 0:
            return c.exploration_sigma
        frac = min(1.0, step / c.exploration_decay_steps)
        return c.exploration_sigma + frac * (c.exploration_sigma_final - c.exploration_sigma)

    def reset(self):
        self.x[:] = 0.0  # each episode starts from rest: no carried-over push

    def sample(self, step: int) -> np.ndarray:
        sigma = self.sigma(step)
        eps = self.rng.standard_normal((self.n, self.act_dim))
        if self.cfg.exploration == "gaussian":
            return sigma * eps
        self.x += self.cfg.ou_theta * (0.0 - self.x) + sigma * eps
        return self.x.copy()

    def state_dict(self):
        return {"rng": self.rng.bit_generator.state, "x": self.x.copy()}

    def load_state_dict(self, s):
        self.rng.bit_generator.state = s["rng"]
        self.x[:] = s["x"]


class ReplayBuffer:
    """Ring buffer of (s, a, r, s', done) in numpy (float32); uniform sampling with its own seeded RNG."""

    def __init__(self, capacity, obs_dim, act_dim, seed):
        self.capacity, self.size, self.pos = capacity, 0, 0
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.act = np.zeros((capacity, act_dim), np.float32)
        self.rew = np.zeros(capacity, np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.rng = np.random.default_rng(seed)

    def add(self, obs, act, rew, next_obs, done, info=None):
        """Add a batch of n transitions (arrays with a leading n). info (the step's) is for subclasses
        (training/her.py); this buffer stores none of it."""
        for i in range(len(rew)):
            p = self.pos
            self.obs[p], self.act[p], self.rew[p], self.next_obs[p], self.done[p] = obs[i], act[i], rew[i], next_obs[i], done[i]
            self.pos = (p + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size):
        idx = self.rng.integers(0, self.size, batch_size)
        return (torch.from_numpy(self.obs[idx]), torch.from_numpy(self.act[idx]), torch.from_numpy(self.rew[idx]),
                torch.from_numpy(self.next_obs[idx]), torch.from_numpy(self.done[idx]))

    def normalization_data(self):
        """The observations the normalization statistics are taken from (all stored ones)."""
        return self.obs[:self.size]

    def state_dict(self):
        n = self.size
        return {"size": n, "pos": self.pos, "rng": self.rng.bit_generator.state, "obs": self.obs[:n].copy(),
                "next_obs": self.next_obs[:n].copy(), "act": self.act[:n].copy(), "rew": self.rew[:n].copy(),
                "done": self.done[:n].copy()}

    def load_state_dict(self, s):
        n = s["size"]
        if s["obs"].shape[1] != self.obs.shape[1] or n > self.capacity:
            raise ValueError(f"replay buffer in the resume file has shape {s['obs'].shape}, this run needs "
                             f"capacity {self.capacity} x {self.obs.shape[1]}")
        self.size, self.pos = n, s["pos"]
        self.rng.bit_generator.state = s["rng"]
        for k in ("obs", "next_obs", "act", "rew", "done"):
            getattr(self, k)[:n] = s[k]


class DDPG:
    """The agent: networks, optimizers and the update of Table 3."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: DDPGConfig):
        self.cfg = cfg
        hidden = tuple(cfg.hidden_sizes)
        self.actor = ffm_checkpoint.Actor(obs_dim, hidden, act_dim)
        self.critic = Critic(obs_dim, act_dim, hidden)
        init_final_layer(self.actor.l3, cfg.init_final_layer)
        init_final_layer(self.critic.l3, cfg.init_final_layer)
        self.actor_target = copy.deepcopy(self.actor)
        self.critic_target = copy.deepcopy(self.critic)
        self.actor_opt = adam(self.actor.parameters(), cfg.actor_lr)
        self.critic_opt = adam(self.critic.parameters(), cfg.critic_lr)
        self.updates = 0
        self.anchor = None      # the frozen starting actor of anchor_weight (set_anchor)

    def set_anchor(self):
        """Freeze a copy of the current actor as mu_0 (after --init-actor); used when anchor_weight > 0."""
        self.anchor = copy.deepcopy(self.actor).requires_grad_(False)

    def awr_loss(self, obs, act):
        """Advantage-weighted regression onto the batch's actions (DDPGConfig.awr_beta)."""
        a = self.actor(obs)
        with torch.no_grad():
            adv = self.critic(obs, act) - self.critic(obs, a)
            w = torch.exp(torch.clamp(adv / (self.cfg.awr_beta * adv.std().clamp_min(1e-6)), max=5.0))
            w = w / w.mean()
        return (w * ((a - act) ** 2).sum(dim=1, keepdim=True)).mean()

    def actor_loss(self, obs):
        """Eq. 14's -Q(s, mu(s)), or with the anchor the normalized Q plus the distance to mu_0 (no --init-actor:
        mu_0 = 0, which for a residual actor, [env].action = "joint_rate_residual", is its prior)."""
        a = self.actor(obs)
        q = self.critic(obs, a)
        if self.cfg.anchor_weight == 0.0:
            return -q.mean()
        with torch.no_grad():
            a0 = self.anchor(obs) if self.anchor is not None else torch.zeros_like(a)
        return -q.mean() / q.abs().mean().detach().clamp_min(1e-6) + self.cfg.anchor_weight * ((a - a0) ** 2).mean()

    def networks(self) -> dict:
        return {"actor": self.actor, "critic": self.critic, "actor_target": self.actor_target,
                "critic_target": self.critic_target}

    def set_normalization(self, mean: np.ndarray, std: np.ndarray):
        m, s = torch.as_tensor(mean, dtype=torch.float32), torch.as_tensor(std, dtype=torch.float32)
        for net in self.networks().values():
            net.obs_mean.copy_(m)
            net.obs_std.copy_(s)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions (n, 6) in [-1, 1] for observations (n, 43)."""
        return self.actor(torch.from_numpy(np.asarray(obs, np.float32))).numpy()

    def update(self, batch) -> dict:
        obs, act, rew, next_obs, done = batch
        c = self.cfg
        # Critic: one TD step towards y = r + gamma Q'(s', mu'(s')) (Eq. 18-19; target networks for stable y).
        with torch.no_grad():
            y = rew + c.gamma * (1.0 - done) * self.critic_target(next_obs, self.actor_target(next_obs))
        critic_loss = ((self.critic(obs, act) - y) ** 2).mean()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        if self.updates < c.critic_warmup_updates:
            soft_update(self.critic_target, self.critic, c.tau)
            self.updates += 1
            return {"critic_loss": critic_loss.item(), "actor_loss": float("nan")}
        actor_loss = self.actor_step(obs, act)
        self.updates += 1
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss}

    def actor_step(self, obs, act=None) -> float:
        """Actor: ascend Q(s, mu(s)) (Eq. 14), then the actor's and the critic's target networks follow (soft
        update); returns the actor loss. The critic is frozen for this backward: its weight gradients would be
        thrown away anyway, and not computing them saves ~6 % of the update."""
        with frozen(self.critic):
            actor_loss = self.awr_loss(obs, act) if self.cfg.awr_beta > 0 else self.actor_loss(obs)
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
        self.actor_opt.step()
        soft_update(self.actor_target, self.actor, self.cfg.tau)
        soft_update(self.critic_target, self.critic, self.cfg.tau)
        return actor_loss.item()

    def state_dict(self) -> dict:
        out = {k: v.state_dict() for k, v in self.networks().items()}
        out.update(actor_opt=self.actor_opt.state_dict(), critic_opt=self.critic_opt.state_dict(), updates=self.updates)
        if self.anchor is not None:
            out["anchor"] = self.anchor.state_dict()
        return out

    def load_state_dict(self, s: dict):
        for k, net in self.networks().items():
            net.load_state_dict(s[k])
        self.actor_opt.load_state_dict(s["actor_opt"])
        self.critic_opt.load_state_dict(s["critic_opt"])
        self.updates = s["updates"]
        if "anchor" in s:
            self.set_anchor()
            self.anchor.load_state_dict(s["anchor"])


def adam(params, lr):
    """Adam; the fused CPU kernel where this torch has it (measured ~9 % faster per update here)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError):
        return torch.optim.Adam(params, lr=lr)


class frozen:
    """Context: the module's parameters do not require grad inside."""

    def __init__(self, *modules):
        self.params = [p for m in modules for p in m.parameters()]

    def __enter__(self):
        for p in self.params:
            p.requires_grad_(False)

    def __exit__(self, *exc):
        for p in self.params:
            p.requires_grad_(True)


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float):
    """theta' <- tau theta + (1 - tau) theta' (parameters only; the normalization buffers are fixed)."""
    torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
