"""TD3 (Fujimoto et al. 2018), an option beside the paper's DDPG (training/ddpg.py), which it extends:

1. twin critics, the target takes the smaller:   y = r + gamma (1 - done) min(Q1', Q2')(s', a')
2. target policy smoothing:                      a' = clip(mu'(s') + clip(N(0, policy_noise), -c, c), -1, 1)
3. delayed actor and target updates:             every policy_delay critic updates

Same networks (the actor is the runtime's ffm_checkpoint.Actor), replay buffer, exploration noise and
normalization as DDPG; only the update differs.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import torch

from ffm.training.ddpg import DDPG, Critic, DDPGConfig, adam, init_final_layer, soft_update


@dataclass
class TD3Config(DDPGConfig):
    """DDPGConfig plus the three TD3 hyperparameters (the TD3 paper's values)."""
    policy_noise: float = 0.2
    """Std of the smoothing noise on the target action (normalized units)."""
    noise_clip: float = 0.5
    """The smoothing noise is clipped to +-this."""
    policy_delay: int = 2
    """Critic updates per actor (and target) update."""


class TD3(DDPG):
    def __init__(self, obs_dim: int, act_dim: int, cfg: TD3Config):
        super().__init__(obs_dim, act_dim, cfg)
        self.critic2 = Critic(obs_dim, act_dim, tuple(cfg.hidden_sizes))
        init_final_layer(self.critic2.l3, cfg.init_final_layer)
        self.critic2_target = copy.deepcopy(self.critic2)
        # One optimizer over both critics: they share the loss (sum of the two TD errors).
        self.critic_opt = adam(list(self.critic.parameters()) + list(self.critic2.parameters()), cfg.critic_lr)
        self.last_actor_loss = 0.0

    def networks(self) -> dict:
        return {**super().networks(), "critic2": self.critic2, "critic2_target": self.critic2_target}

    def update(self, batch) -> dict:
        obs, act, rew, next_obs, done = batch
        c = self.cfg
        with torch.no_grad():
            smoothing = (torch.randn_like(act) * c.policy_noise).clamp(-c.noise_clip, c.noise_clip)
            next_act = (self.actor_target(next_obs) + smoothing).clamp(-1.0, 1.0)
            q_next = torch.min(self.critic_target(next_obs, next_act), self.critic2_target(next_obs, next_act))
            y = rew + c.gamma * (1.0 - done) * q_next
        critic_loss = ((self.critic(obs, act) - y) ** 2).mean() + ((self.critic2(obs, act) - y) ** 2).mean()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.updates += 1
        if self.updates <= c.critic_warmup_updates:   # the actor waits for a critic that means something
            soft_update(self.critic_target, self.critic, c.tau)
            soft_update(self.critic2_target, self.critic2, c.tau)
            return {"critic_loss": critic_loss.item(), "actor_loss": float("nan")}
        if self.updates % c.policy_delay == 0:
            self.last_actor_loss = self.actor_step(obs, act)
            soft_update(self.critic2_target, self.critic2, c.tau)
        return {"critic_loss": critic_loss.item(), "actor_loss": self.last_actor_loss}
