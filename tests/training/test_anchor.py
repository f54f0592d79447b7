"""agent.anchor_weight: the actor loss pulls towards the frozen starting actor; 0 is the paper's loss."""
import numpy as np
import torch

from ffm.training.ddpg import DDPG, DDPGConfig


def batch(n=64, rng=np.random.default_rng(0)):
    f = lambda *s: torch.from_numpy(rng.standard_normal(s).astype(np.float32))  # noqa: E731
    return f(n, 43), f(n, 6).clamp(-1, 1), f(n, 1), f(n, 43), torch.zeros(n, 1)


def drift(weight, updates=150):
    torch.manual_seed(0)
    agent = DDPG(43, 6, DDPGConfig(anchor_weight=weight, actor_lr=3e-3))
    agent.set_anchor()
    probe = batch()[0]
    start = agent.act(probe.numpy())
    for _ in range(updates):
        agent.update(batch())
    return float(np.abs(agent.act(probe.numpy()) - start).mean()), agent


def test_anchor_holds_the_actor_near_its_start():
    free, _ = drift(0.0)
    held, _ = drift(50.0)
    assert held < 0.25 * free, (held, free)


def test_zero_weight_is_the_paper_loss():
    torch.manual_seed(1)
    agent = DDPG(43, 6, DDPGConfig())
    agent.set_anchor()
    obs = batch()[0]
    assert torch.equal(agent.actor_loss(obs), -agent.critic(obs, agent.actor(obs)).mean())


def test_anchor_survives_resume():
    _, agent = drift(1.0, updates=5)
    other = DDPG(43, 6, DDPGConfig(anchor_weight=1.0))
    other.load_state_dict(agent.state_dict())
    obs = batch()[0]
    assert torch.equal(other.anchor(obs), agent.anchor(obs))
