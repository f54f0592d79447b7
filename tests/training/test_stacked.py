"""The one-graph update over K stacked learners (training/stacked.py) against the autograd DDPG, and its resume.

Tolerances, stated:
- K stacked learners against each learner alone (the same update code at K = 1), fp32: bit for bit
  (REL 0). Every operation is batched over the learner axis; nothing crosses rows.
- the graph update against DDPG.update (autograd), fp32, each of 50 updates from the same state (lockstep):
  1e-5 of each tensor's largest magnitude (measured 3e-6 graph, 5e-6 native). Not 0: the graph's Adam and its flat-buffer casts are not torch's
  kernels, so the last bits differ and Adam carries them on. A real difference is far larger: the bias
  corrections computed in fp32 instead of float64 (1 - 0.999 in fp32 is 5e-5 off) gave 3e-2 after 10
  updates, a different tau 1e-3 after one (test_graph_update_is_not_trivially_equal).
These run the update eagerly (agent.compile = false, the same function torch.compile compiles: compiling it
costs minutes on this loaded machine); `make bench-train` runs it compiled.
"""
import csv

import numpy as np
import pytest
import torch

from conftest import CONFIGS
from ffm.export import ffm_checkpoint
from ffm.training import train
from ffm.training.ddpg import DDPG, DDPGConfig
from ffm.training.stacked import GraphDDPG, StackedDDPG
from test_fused import FAST, assert_bf16_change_near_fp32, batches, make, worst

REL_TOL = 1e-5


@pytest.mark.parametrize("update", ["graph", "native"])
def test_graph_update_equals_the_autograd_update_to_the_stated_tolerance(update):
    """50 updates in lockstep: before each, the graph (or native) learner takes the autograd learner's whole
    state (networks, targets, Adam moments and step counts: the resume format both share), then both take
    one update on the same batch, and every parameter, both losses and the Adam moments agree to REL_TOL
    (measured: 3e-6 graph, 5e-6 native). Not free-running: two fp32 implementations whose sums round
    differently drift apart by chance, not by error (on a Zen 5 CPU one ReLU unit's sign flipped on one sample
    at update 43 of a free run and the critic's first layer jumped from 2e-6 to 5e-5, 3e-4 by update 50,
    Adam carrying it; on Sapphire Rapids the same seed stayed at 4e-6). Each update is what is held equal."""
    ref, g = make(DDPG), make(GraphDDPG, update=update)
    assert worst(ref, g) == 0.0                        # same construction, same initial weights
    for b in batches(50):
        g.load_state_dict(ref.state_dict())
        assert worst(ref, g) == 0.0
        l1, l2 = ref.update(b), g.update(b)
        assert worst(ref, g) <= REL_TOL
        assert abs(l1["critic_loss"] - l2["critic_loss"]) <= REL_TOL * abs(l1["critic_loss"])
        assert abs(l1["actor_loss"] - l2["actor_loss"]) <= REL_TOL * abs(l1["actor_loss"])
    s1, s2 = ref.state_dict(), g.state_dict()
    for opt in ("actor_opt", "critic_opt"):
        for i, st in s1[opt]["state"].items():
            assert torch.allclose(st["exp_avg"], s2[opt]["state"][i]["exp_avg"], rtol=1e-3, atol=1e-9)
            assert float(st["step"]) == float(s2[opt]["state"][i]["step"]) == 50


def test_graph_update_is_not_trivially_equal():
    ref, g = make(DDPG), make(GraphDDPG, tau=0.006)
    b = batches(1)[0]
    ref.update(b), g.update(b)
    assert worst(ref, g) > 1e2 * REL_TOL


def test_critic_warmup_holds_the_actor_in_the_graph_update():
    ref, g = make(DDPG, critic_warmup_updates=3), make(GraphDDPG, critic_warmup_updates=3)
    a0 = {k: v.clone() for k, v in g.actor.state_dict().items()}
    for b in batches(6):
        ref.update(b), g.update(b)
        if g.updates <= 3:
            assert all(torch.equal(a0[k], v) for k, v in g.actor.state_dict().items())
    # 1e-4 here (measured 3.8e-5, actor l3.weight): the actor's first Adam step sets each weight's change to
    # about +-lr whatever its gradient's size, so near-zero gradient elements pass the critic's last-bit
    # differences (1e-7, three warm-up updates) on at full step size
    assert worst(ref, g) <= 10 * REL_TOL
    st = g.state_dict()        # the actor's Adam counted only its own 3 steps
    assert {float(v["step"]) for v in st["actor_opt"]["state"].values()} == {3.0}
    assert {float(v["step"]) for v in st["critic_opt"]["state"].values()} == {6.0}


def stacked_learner(seeds, **kw):
    """Learners of these seeds, stacked; seed s normalizes with its own mean/std (drawn from seed s)."""
    s = StackedDDPG(43, 6, DDPGConfig(**kw), len(seeds), seeds=seeds)
    for seed, lr in zip(seeds, s.learners):
        g = torch.Generator().manual_seed(seed)
        mean, std = torch.randn(43, generator=g), torch.rand(43, generator=g) + 0.5
        for net in lr.networks().values():
            net.obs_mean.copy_(mean), net.obs_std.copy_(std)
    s.sync_normalization()
    s.refresh_low()
    return s


@pytest.mark.parametrize("dtype", ["fp32", "bf16"])
def test_stacked_learners_equal_each_learner_alone(dtype):
    """K = 2 learners (seeds 5 and 7, their own normalization and batches) updated together: learner k's
    networks and Adam state are bit for bit those of learner k updated alone (K = 1)."""
    both = stacked_learner([5, 7], gemm_dtype=dtype)
    alone = [stacked_learner([5], gemm_dtype=dtype), stacked_learner([7], gemm_dtype=dtype)]
    b0, b1 = batches(10, seed=3), batches(10, seed=4)
    for x, y in zip(b0, b1):
        both.update(tuple(torch.stack([u, v]) for u, v in zip(x, y)))
        alone[0].update(tuple(u.unsqueeze(0) for u in x))
        alone[1].update(tuple(v.unsqueeze(0) for v in y))
    for k in range(2):
        sb, sa = both.learner_state_dict(k), alone[k].learner_state_dict(0)
        for net in ("actor", "critic", "actor_target", "critic_target"):
            for n, t in sb[net].items():
                assert torch.equal(t, sa[net][n]), (k, net, n)
        for opt in ("actor_opt", "critic_opt"):
            for i, st in sb[opt]["state"].items():
                assert torch.equal(st["exp_avg_sq"], sa[opt]["state"][i]["exp_avg_sq"])
    assert not torch.equal(both.learners[0].actor.l1.weight, both.learners[1].actor.l1.weight)


def test_state_dicts_cross_between_autograd_and_graph():
    ref, g = make(DDPG), make(GraphDDPG)
    bs = batches(12)
    for b in bs[:6]:
        ref.update(b)
    g.load_state_dict(ref.state_dict())
    for b in bs[6:]:
        ref.update(b), g.update(b)
    assert worst(ref, g) <= REL_TOL
    back = make(DDPG)
    back.load_state_dict(g.state_dict())
    assert worst(back, g) == 0.0
    assert g.actor.l1.weight.data_ptr() == g.stack.P["actor"].data_ptr()


def test_bf16_graph_update_stays_near_fp32():
    assert_bf16_change_near_fp32(make(GraphDDPG), make(GraphDDPG, gemm_dtype="bf16"))


def test_graph_refuses_what_it_does_not_compute():
    with pytest.raises(ValueError, match="anchor"):
        DDPGConfig(update="graph", anchor_weight=1.0).check()
    with pytest.raises(ValueError, match="must be"):
        DDPGConfig(update="graphs").check()
    with pytest.raises(ValueError, match="pre_tanh_l2 > 0 needs"):
        DDPGConfig(update="autograd", pre_tanh_l2=0.5).check()
    with pytest.raises(ValueError, match="pre_tanh_l2 must be"):
        DDPGConfig(update="graph", pre_tanh_l2=-1.0).check()


class PreTanhDDPG(DDPG):
    """The autograd reference of agent.pre_tanh_l2: -Q(s, mu(s)) + LAM * mean u^2, u the pre-tanh output."""
    LAM = 0.5

    def actor_loss(self, obs):
        act = self.actor
        x = (obs - act.obs_mean) / act.obs_std
        u = act.l3(torch.relu(act.l2(torch.relu(act.l1(x)))))
        return -self.critic(obs, torch.tanh(u)).mean() + self.LAM * (u * u).mean()


def test_pre_tanh_penalty_in_the_graph_update_equals_its_autograd_form():
    ref, g = make(PreTanhDDPG), make(GraphDDPG, pre_tanh_l2=PreTanhDDPG.LAM)
    plain = make(GraphDDPG)
    for b in batches(50):
        l1, l2 = ref.update(b), g.update(b)
        plain.update(b)
    assert worst(ref, g) <= REL_TOL
    assert abs(l1["actor_loss"] - l2["actor_loss"]) <= REL_TOL * abs(l1["actor_loss"])
    assert worst(plain, g) > 1e2 * REL_TOL              # the term is there: without it the actor differs


def actor(out):
    return ffm_checkpoint.load(out / "checkpoint.pt")["actor"]


@pytest.mark.parametrize("route", ["graph-bf16-overlap", "graph-fp32"])
def test_graph_route_resumes_exactly(tmp_path, route):
    """The paper-faithful route with the graph update (bf16 copies cached across updates, updates in a
    thread beside the simulators): 8 episodes in one go == a stop after 6 (2 lost), resume, the rest."""
    sets = ["--set", "agent.update=graph"]
    if route == "graph-bf16-overlap":
        sets += ["--set", "agent.gemm_dtype=bf16", "--set", "agent.overlap_updates=true", "--set", "run.sim_threads=1"]
    common = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "400", "--set", "env.episode_steps=50",
              "--set", "run.checkpoint_every_episodes=4", "--set", "run.eval_every_episodes=0"] + sets + FAST
    straight, broken = tmp_path / "straight", tmp_path / "broken"
    assert train.main(common + ["--out", str(straight)]) == 0
    assert train.main(common + ["--out", str(broken), "--stop-after-episodes", "6"]) == 0
    assert train.main(["--out", str(broken), "--resume", "--no-progress"]) == 0
    w1, w2 = actor(straight), actor(broken)
    assert all(torch.equal(w1[k], w2[k]) for k in w1)
    r1 = [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(open(straight / "metrics.csv"))]
    r2 = [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(open(broken / "metrics.csv"))]
    assert r1 == r2 and len(r1) == 8


def test_graph_route_trains_near_the_autograd_route(tmp_path):
    common = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "200", "--set", "env.episode_steps=50",
              "--set", "run.eval_every_episodes=0"] + FAST
    assert train.main(common + ["--out", str(tmp_path / "a")]) == 0
    assert train.main(common + ["--out", str(tmp_path / "g"), "--set", "agent.update=graph"]) == 0
    wa, wg = actor(tmp_path / "a"), actor(tmp_path / "g")
    for k in wa:
        np.testing.assert_allclose(wg[k].numpy(), wa[k].numpy(), rtol=0, atol=REL_TOL * wa[k].abs().max().item())


# ---- K seeds in one process (training/train_stacked.py)

def metrics(out):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(open(out / "metrics.csv"))]


@pytest.mark.parametrize("update", ["graph", "native"])
def test_stacked_run_equals_single_seed_runs_and_resumes_exactly(tmp_path, update):
    """train_stacked --seeds 0 1 (overlap, fp32): each seed's actor and metrics rows bit for bit those of
    train.py --seed s alone; a stop after 6 episodes and --resume give the same again. native: the K learners'
    owed updates go to the library in one call (StackedDDPG.prepare_updates), train.py's one learner's too."""
    from ffm.training import train_stacked
    sets = ["--set", f"agent.update={update}", "--set", "agent.overlap_updates=true", "--set", "run.sim_threads=1",
            "--set", "env.episode_steps=50", "--set", "run.checkpoint_every_episodes=4",
            "--set", "run.eval_every_episodes=8"] + FAST
    cfg = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "400"]
    assert train_stacked.main(cfg + sets + ["--out", str(tmp_path / "st"), "--seeds", "0", "1"]) == 0
    for s in (0, 1):
        assert train.main(cfg + sets + ["--out", str(tmp_path / f"alone{s}"), "--seed", str(s)]) == 0
        w1, w2 = actor(tmp_path / f"st-seed{s}"), actor(tmp_path / f"alone{s}")
        assert all(torch.equal(w1[k], w2[k]) for k in w1), s
        assert metrics(tmp_path / f"st-seed{s}") == metrics(tmp_path / f"alone{s}")
    assert not torch.equal(actor(tmp_path / "st-seed0")["l1.weight"], actor(tmp_path / "st-seed1")["l1.weight"])
    broken = ["--out", str(tmp_path / "br"), "--seeds", "0", "1"]
    assert train_stacked.main(cfg + sets + broken + ["--stop-after-episodes", "6"]) == 0
    assert train_stacked.main(broken + ["--resume", "--no-progress"]) == 0
    for s in (0, 1):
        w1, w2 = actor(tmp_path / f"st-seed{s}"), actor(tmp_path / f"br-seed{s}")
        assert all(torch.equal(w1[k], w2[k]) for k in w1), s
        assert metrics(tmp_path / f"br-seed{s}") == metrics(tmp_path / f"st-seed{s}")


def test_stacked_cases_equal_their_runs_alone(tmp_path):
    """Two cases in one stacked process (case 1 and case 3: reward p_j, sensor noise and the evaluation's noise
    differ): each learner's actor and metrics and evaluation rows bit for bit those of train.py on its case
    alone; and each resumes."""
    from ffm.training import train_stacked
    sets = ["--set", "agent.update=graph", "--set", "agent.overlap_updates=true", "--set", "run.sim_threads=1",
            "--set", "env.episode_steps=50", "--set", "run.checkpoint_every_episodes=4",
            "--set", "run.eval_every_episodes=4", "--total-steps", "400"] + FAST
    pairs = ["--config", str(CONFIGS / "case1.toml"), "--out", str(tmp_path / "c1"),
             "--config", str(CONFIGS / "case3.toml"), "--out", str(tmp_path / "c3")]
    assert train_stacked.main(pairs + sets + ["--seeds", "0"]) == 0
    for case in ("1", "3"):
        alone = tmp_path / f"alone{case}"
        assert train.main(["--config", str(CONFIGS / f"case{case}.toml"), "--out", str(alone), "--seed", "0"]
                          + sets) == 0
        w1, w2 = actor(tmp_path / f"c{case}-seed0"), actor(alone)
        assert all(torch.equal(w1[k], w2[k]) for k in w1), case
        assert metrics(tmp_path / f"c{case}-seed0") == metrics(alone)
        ev = lambda d: [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(open(d / "eval.csv"))]  # noqa: E731
        assert ev(tmp_path / f"c{case}-seed0") == ev(alone) and ev(alone)
    assert metrics(tmp_path / "c1-seed0") != metrics(tmp_path / "c3-seed0")
    assert train_stacked.main(["--out", str(tmp_path / "c1"), "--seeds", "0", "--out", str(tmp_path / "c3"),
                               "--seeds", "0", "--resume", "--total-steps", "600", "--no-progress"] + FAST) == 0
    assert len(metrics(tmp_path / "c3-seed0")) == 12 and not (tmp_path / "c3-seed1").exists()


def test_stacked_run_refuses_bad_input(tmp_path, capsys):
    from ffm.training import train_stacked
    cfg = ["--config", str(CONFIGS / "case1.toml"), "--out", str(tmp_path / "x")]
    for argv, msg in ((cfg + ["--seeds", "1", "1", "--set", "agent.update=graph"], "distinct seeds"),
                      (cfg + ["--seeds", "0"], "agent.update = \"graph\""),
                      (["--out", str(tmp_path / "x"), "--seeds", "0", "--resume"], "resume.pt not found"),
                      (cfg + ["--out", str(tmp_path / "y"), "--seeds", "0", "--set", "agent.update=graph"],
                       "in pairs"),
                      (cfg + ["--config", str(CONFIGS / "case1_fast.toml"), "--out", str(tmp_path / "y"),
                              "--seeds", "0", "--set", "agent.update=graph"], "agent.updates_per_step"),
                      (cfg + ["--seeds", "0", "--seeds", "1"], "once per --out")):
        with pytest.raises(SystemExit) as e:
            train_stacked.main(argv)
        assert msg in str(e.value), (argv, e.value)
