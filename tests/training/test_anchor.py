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


def test_without_a_starting_actor_the_anchor_is_zero():
    """No --init-actor (set_anchor never called): mu_0 = 0, the prior of a residual actor; the loss is the normalized Q
    plus anchor_weight * mean mu(s)^2, and updates pull the actions towards zero."""
    torch.manual_seed(2)
    agent = DDPG(43, 6, DDPGConfig(anchor_weight=2.0))
    obs = batch()[0]
    a = agent.actor(obs)
    q = agent.critic(obs, a)
    want = -q.mean() / q.abs().mean().detach().clamp_min(1e-6) + 2.0 * (a ** 2).mean()
    assert torch.allclose(agent.actor_loss(obs), want)
    sizes = {}
    for weight in (0.0, 50.0):
        torch.manual_seed(3)
        agent = DDPG(43, 6, DDPGConfig(anchor_weight=weight, actor_lr=3e-3))
        for _ in range(150):
            agent.update(batch())
        sizes[weight] = float(np.abs(agent.act(obs.numpy())).mean())
    assert sizes[50.0] < 0.25 * sizes[0.0], sizes
