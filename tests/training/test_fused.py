"""The fused update (training/fused.py) against the autograd one, and the fast routes' resume.

Tolerance of the equality test: 1e-6 of each tensor's largest magnitude, after 200 updates. Measured here
(torch 2.15, this CPU) the two updates are bit for bit equal: the fused one runs the same kernels on the
same shapes and alignments (addmm, mm(grad.t(), x), sum(0), threshold/tanh_backward, the fused Adam kernel
per tensor, foreach lerp). The tolerance only admits a last-bit drift (fp32 eps 1.2e-7, a few roundings
over 200 updates) should a kernel on another CPU treat a buffer's tail differently; any real difference (a
missing term, a wrong scale or sign, the critic not updated before the actor) is 1e-4 or more after one
update (test_fused_update_is_not_trivially_equal checks that the test can tell).
"""
import csv

import numpy as np
import pytest
import torch

from conftest import CONFIGS
from ffm.export import ffm_checkpoint
from ffm.training import train
from ffm.training.ddpg import DDPG, DDPGConfig
from ffm.training.fused import FusedDDPG

REL_TOL = 1e-6
N_UPDATES = 200


def make(cls, **kw):
    torch.manual_seed(0)
    agent = cls(43, 6, DDPGConfig(**kw))
    g = torch.Generator().manual_seed(1)
    agent.set_normalization(torch.randn(43, generator=g).numpy(), (torch.rand(43, generator=g) + 0.5).numpy())
    return agent


def batches(n, b=128, seed=2):
    g = torch.Generator().manual_seed(seed)
    return [(torch.randn(b, 43, generator=g), torch.rand(b, 6, generator=g) * 2 - 1, torch.randn(b, generator=g),
             torch.randn(b, 43, generator=g), (torch.rand(b, generator=g) < 0.05).float()) for _ in range(n)]


def worst(a, b):
    """Largest |difference| over every parameter of every network, relative to the tensor's max |value|."""
    out = 0.0
    for k, net in a.networks().items():
        for (n, p), (_, q) in zip(net.named_parameters(), b.networks()[k].named_parameters()):
            out = max(out, ((p - q).abs().max() / p.abs().max().clamp_min(1e-30)).item())
    return out


def test_fp32_fused_update_equals_the_autograd_update():
    ref, fused = make(DDPG), make(FusedDDPG, update="fused")
    assert worst(ref, fused) == 0.0                      # same construction, same initial weights
    for b in batches(N_UPDATES // 4):
        for _ in range(4):                               # reuse batches: 200 updates, 50 batches drawn
            l1, l2 = ref.update(b), fused.update(b)
    assert worst(ref, fused) <= REL_TOL
    assert abs(l1["critic_loss"] - l2["critic_loss"]) <= REL_TOL * abs(l1["critic_loss"])
    assert abs(l1["actor_loss"] - l2["actor_loss"]) <= REL_TOL * abs(l1["actor_loss"])
    # the optimizer state too (exp_avg_sq of every tensor, in torch's format)
    s1, s2 = ref.state_dict(), fused.state_dict()
    for opt in ("actor_opt", "critic_opt"):
        for i, st in s1[opt]["state"].items():
            assert torch.allclose(st["exp_avg_sq"], s2[opt]["state"][i]["exp_avg_sq"], rtol=1e-5, atol=0)
            assert float(st["step"]) == float(s2[opt]["state"][i]["step"]) == N_UPDATES


def test_fused_update_is_not_trivially_equal():
    """The tolerance can tell a wrong update: a different tau is caught after one update."""
    ref, fused = make(DDPG), make(FusedDDPG, update="fused", tau=0.006)
    b = batches(1)[0]
    ref.update(b), fused.update(b)
    assert worst(ref, fused) > 1e3 * REL_TOL


def test_critic_warmup_holds_the_actor_in_the_fused_update():
    ref, fused = make(DDPG, critic_warmup_updates=3), make(FusedDDPG, update="fused", critic_warmup_updates=3)
    a0 = {k: v.clone() for k, v in fused.actor.state_dict().items()}
    for b in batches(5):
        ref.update(b), fused.update(b)
        if fused.updates <= 3:
            assert all(torch.equal(a0[k], v) for k, v in fused.actor.state_dict().items())
    assert worst(ref, fused) <= REL_TOL


def test_state_dicts_cross_between_the_updates():
    """A resume file of the autograd update continues in the fused one (and back), the weights stay views."""
    ref, fused = make(DDPG), make(FusedDDPG, update="fused")
    bs = batches(12)
    for b in bs[:6]:
        ref.update(b)
    fused.load_state_dict(ref.state_dict())
    back = make(DDPG)
    for b in bs[6:]:
        ref.update(b), fused.update(b)
    assert worst(ref, fused) <= REL_TOL
    back.load_state_dict(fused.state_dict())
    assert worst(back, fused) == 0.0
    fused.f_actor.check_bound()
    assert fused.actor.l1.weight.data_ptr() == fused.f_actor.flat.data_ptr()


def test_bf16_update_stays_near_fp32():
    """bf16 GEMMs (fp32 master weights): not equal, but each tensor's 20-update change agrees with fp32's
    to within 30 % (measured 2-19 % here: Adam normalizes, so bf16 rounding of small gradients shows as a
    fraction of the step), and stays finite."""
    assert_bf16_change_near_fp32(make(FusedDDPG, update="fused"), make(FusedDDPG, update="fused", gemm_dtype="bf16"))


def assert_bf16_change_near_fp32(f32, bf, n=20, bound=0.3):
    """After n updates on the same batches, each tensor's bf16 - fp32 difference is a nonzero fraction below
    `bound` of its fp32 change, and every bf16 tensor is finite (the fused, graph and compiled graph tests)."""
    p0 = {k: {n: p.clone() for n, p in net.named_parameters()} for k, net in f32.networks().items()}
    for b in batches(n):
        f32.update(b), bf.update(b)
    for k, net in f32.networks().items():
        for (name, p), (_, q) in zip(net.named_parameters(), bf.networks()[k].named_parameters()):
            ratio = ((p - q).norm() / (p - p0[k][name]).norm()).item()
            assert 0.0 < ratio < bound, (k, name, ratio)
            assert torch.isfinite(q).all()


def test_fused_refuses_what_it_does_not_compute():
    with pytest.raises(ValueError, match="anchor"):
        DDPGConfig(update="fused", anchor_weight=1.0).check()
    with pytest.raises(ValueError, match="need update"):
        DDPGConfig(gemm_dtype="bf16").check()


FAST = ["--set", "env.max_substep=1e-3", "--set", "run.n_envs=2", "--set", "agent.learning_starts=200",
        "--set", "agent.batch_size=32", "--no-progress"]


def actor(out):
    return ffm_checkpoint.load(out / "checkpoint.pt")["actor"]


@pytest.mark.parametrize("route", ["fused", "fused-overlap"])
def test_paper_faithful_fast_route_resumes_exactly(tmp_path, route):
    """8 episodes in one go == 4, a stop after 6 (2 lost), resume, the rest: the same actor bit for bit,
    the same metrics rows. 'fused-overlap' is the paper-faithful fast route (updates in a thread beside
    the simulators, training/collect.py): deterministic, so exact too."""
    sets = ["--set", "agent.update=fused"] + (["--set", "agent.overlap_updates=true", "--set", "run.sim_threads=1"]
                                              if route == "fused-overlap" else [])
    common = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "400", "--set", "env.episode_steps=50",
              "--set", "run.checkpoint_every_episodes=4", "--set", "run.eval_every_episodes=0"] + sets + FAST
    straight, broken = tmp_path / "straight", tmp_path / "broken"
    assert train.main(common + ["--out", str(straight)]) == 0
    assert train.main(common + ["--out", str(broken), "--stop-after-episodes", "6"]) == 0
    assert len(list(csv.DictReader(open(broken / "metrics.csv")))) == 4
    assert train.main(["--out", str(broken), "--resume", "--no-progress"]) == 0
    w1, w2 = actor(straight), actor(broken)
    assert all(torch.equal(w1[k], w2[k]) for k in w1)
    r1 = [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(open(straight / "metrics.csv"))]
    r2 = [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(open(broken / "metrics.csv"))]
    assert r1 == r2 and len(r1) == 8


def test_fused_route_trains_like_the_autograd_route(tmp_path):
    """The same short run through train.py with either update: the same actor (fp32 fused == autograd)."""
    common = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "200", "--set", "env.episode_steps=50",
              "--set", "run.eval_every_episodes=0"] + FAST
    assert train.main(common + ["--out", str(tmp_path / "a")]) == 0
    assert train.main(common + ["--out", str(tmp_path / "f"), "--set", "agent.update=fused"]) == 0
    wa, wf = actor(tmp_path / "a"), actor(tmp_path / "f")
    for k in wa:
        np.testing.assert_allclose(wf[k].numpy(), wa[k].numpy(), rtol=0, atol=REL_TOL * wa[k].abs().max().item())
