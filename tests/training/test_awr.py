"""agent.awr_beta: the actor is fit by advantage-weighted regression onto the replayed actions (AWAC), not along the
critic's action gradient: it moves towards the tried actions the critic rates higher, and only those."""
import numpy as np
import pytest
import torch

from ffm.training.ddpg import DDPG, DDPGConfig


class BowlCritic(torch.nn.Module):
    """Q(s, a) = -|a - best|^2: a critic that knows the best action."""
    def __init__(self, best):
        super().__init__()
        self.best = torch.nn.Parameter(torch.as_tensor(best, dtype=torch.float32), requires_grad=False)

    def forward(self, obs, act):
        return -((act - self.best) ** 2).sum(dim=1, keepdim=True)


def fit(awr_beta, tried_low, tried_high, best, steps=300):
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    agent = DDPG(43, 6, DDPGConfig(awr_beta=awr_beta, actor_lr=3e-3))
    agent.critic, agent.critic_target = BowlCritic(best), BowlCritic(best)
    obs = torch.from_numpy(rng.standard_normal((256, 43)).astype(np.float32))
    for _ in range(steps):
        act = torch.from_numpy(rng.uniform(tried_low, tried_high, (256, 6)).astype(np.float32))   # what was tried
        agent.actor_step(obs, act)
    return agent.act(obs.numpy())


def test_awr_moves_the_actor_towards_the_better_tried_actions_and_no_further():
    best = np.array([0.5, -0.4, 0.3, 0.0, -0.2, 0.6], np.float32)
    assert np.abs(fit(0.5, -1.0, 1.0, best) - best).mean() < 0.15          # tried everywhere: it finds the best
    # tried only in [-1, -0.5]: it goes to the best of those (near -0.5), not along the critic's gradient beyond them
    # (which is where the paper's actor loss goes)
    best_far = np.full(6, 0.8, np.float32)
    awr = fit(0.5, -1.0, -0.5, best_far)
    assert np.all(awr.mean(axis=0) < -0.4) and np.all(awr.mean(axis=0) > -0.8), awr.mean(axis=0)
    dpg = fit(0.0, -1.0, -0.5, best_far)
    assert np.all(dpg.mean(axis=0) > 0.0), dpg.mean(axis=0)


def test_awr_is_refused_where_the_update_has_no_such_actor():
    with pytest.raises(ValueError, match="awr_beta"):
        DDPGConfig(awr_beta=1.0, update="fused").check()
    with pytest.raises(ValueError, match="awr_beta must be >= 0"):
        DDPGConfig(awr_beta=-1.0).check()
