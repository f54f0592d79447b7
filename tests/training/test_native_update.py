"""agent.update = "native" (training/native/ffm_update.cpp through training/native_update.py) against the autograd
DDPG and the graph update, its resume, and its guards.

Tolerances, stated:
- native fp32 against DDPG.update (autograd), 50 updates: 1e-5 of each tensor's largest magnitude, the bound the
  graph update meets (measured 3.9e-6). Not 0: oneDNN's fp32 GEMMs and this Adam loop round differently from
  torch's kernels in the last bits, and Adam carries them on. A real difference is far larger (a different tau:
  test_native_update_is_not_trivially_equal).
- native bf16 against native fp32, 20 updates: each tensor's difference a nonzero fraction below 0.3 of its
  change (measured at most 0.17; the graph's bf16 update 0.21), the bound of the graph and fused bf16 tests.
"""
import csv

import numpy as np
import pytest
import torch

from conftest import CONFIGS
from ffm.training import native_update, train
from ffm.training.ddpg import DDPG, DDPGConfig
from ffm.training.stacked import GraphDDPG, StackedDDPG, layout
from test_fused import FAST, actor, assert_bf16_change_near_fp32, batches, make, worst

REL_TOL = 1e-5
# oneDNN has bf16 matmuls only on CPUs with bf16 arithmetic (AVX-512 BF16, AMX); an AVX2 CPU runs the fp32 tests
NEEDS_BF16 = pytest.mark.skipif(not native_update.bf16_supported(),
                                reason="this CPU has no bf16 GEMMs in oneDNN (needs AVX-512 BF16 or AMX)")


def native(**kw):
    return make(GraphDDPG, update="native", **kw)


# native fp32 against autograd (50 updates, REL_TOL): test_stacked.py's
# test_graph_update_equals_the_autograd_update_to_the_stated_tolerance[native]


def test_native_update_is_not_trivially_equal():
    ref, n = make(DDPG), native(tau=0.006)
    b = batches(1)[0]
    ref.update(b), n.update(b)
    assert worst(ref, n) > 1e2 * REL_TOL


def test_native_update_with_the_pre_tanh_penalty_equals_the_graph_update():
    g, n = make(GraphDDPG, update="graph", pre_tanh_l2=0.5), native(pre_tanh_l2=0.5)
    for b in batches(10):
        lg, ln = g.update(b), n.update(b)
    assert worst(g, n) <= REL_TOL
    assert abs(lg["actor_loss"] - ln["actor_loss"]) <= REL_TOL * abs(lg["actor_loss"])
    assert worst(native(), native(pre_tanh_l2=0.5)) == 0.0    # same start; the term is what differs below
    a, p = native(), native(pre_tanh_l2=0.5)
    for b in batches(3):
        a.update(b), p.update(b)
    assert worst(a, p) > 1e2 * REL_TOL


def test_critic_warmup_holds_the_actor_in_the_native_update():
    ref, n = make(DDPG, critic_warmup_updates=3), native(critic_warmup_updates=3)
    a0 = {k: v.clone() for k, v in n.actor.state_dict().items()}
    for b in batches(6):
        ref.update(b)
        l2 = n.update(b)
        if n.updates <= 3:
            assert all(torch.equal(a0[k], v) for k, v in n.actor.state_dict().items())
            assert np.isnan(l2["actor_loss"])
    assert worst(ref, n) <= 1e-4     # the graph test's bound after a warm-up (the first actor Adam step)


@NEEDS_BF16
def test_bf16_native_update_stays_near_fp32():
    assert_bf16_change_near_fp32(native(), native(gemm_dtype="bf16"))


@pytest.mark.parametrize("dtype", ["fp32", pytest.param("bf16", marks=NEEDS_BF16)])
def test_stacked_native_learners_equal_each_learner_alone(dtype):
    cfg = DDPGConfig(update="native", gemm_dtype=dtype)
    stack = StackedDDPG(43, 6, cfg, 2, seeds=[3, 4])
    alone = [StackedDDPG(43, 6, cfg, 1, seeds=[s]) for s in (3, 4)]
    for st in [stack] + alone:
        st.sync_normalization()
    for b0, b1 in zip(batches(5, seed=7), batches(5, seed=8)):
        stack.update(tuple(torch.stack([x, y]) for x, y in zip(b0, b1)))
        alone[0].update(tuple(x.unsqueeze(0) for x in b0)), alone[1].update(tuple(x.unsqueeze(0) for x in b1))
    for i in range(2):
        for name in stack.P:
            assert torch.equal(stack.P[name][i], alone[i].P[name][0]), (i, name)


def test_native_update_flushes_denormals_inside_and_restores_the_callers_mode():
    """Adam's v of a parameter whose gradient is 0 decays by beta2 per step; a denormal v is read as 0 inside
    the native update (DAZ), where torch's Adam keeps it. The padding of the flat rows has gradient 0 always."""
    n = native()
    st = n.stack
    o, k, _ = layout(n.critic)[0][-1]
    pad = o + k                                                    # padding after the critic's last tensor
    st.V["critic"][0, pad] = 1e-39                                 # denormal in fp32
    n.update(batches(1)[0])
    assert st.V["critic"][0, pad].item() == 0.0
    x = np.float32(1e-38) / np.float32(10.0)                       # the caller's mode: denormals still exist
    assert x != 0.0


def test_native_update_refuses_bad_buffers():
    n = native()
    obs, act, rew, nobs, done = batches(1)[0]
    with pytest.raises(ValueError, match="obs must be a contiguous CPU torch.float32"):
        n.update((obs.double(), act, rew, nobs, done))
    with pytest.raises(ValueError, match="act must be"):
        n.update((obs, act[:, :5].contiguous(), rew, nobs, done))
    with pytest.raises(ValueError, match="next_obs must be"):
        n.update((obs, act, rew, nobs.t().contiguous().t(), done))     # not contiguous
    st = n.stack
    fn = st._fn[True]
    with pytest.raises(RuntimeError, match="batch out of 1..65536"):
        fn.func.handle(0)


def test_library_rejects_a_bad_shape_with_a_reason():
    lib = native_update.load()
    shape = native_update.Shape(abi_version=native_update.ABI_VERSION, obs_dim=43, act_dim=6, hidden1=400,
                                hidden2=300, batch=128, bf16=0, actor_row=10, critic_row=10, gamma=0.99, tau=0.005)
    err = native_update.ctypes.create_string_buffer(256)
    assert not lib.ffm_update_create(native_update.ctypes.byref(shape), err, len(err))
    assert b"actor offsets overlap or exceed actor_row" in err.value
    shape.abi_version = 99
    assert not lib.ffm_update_create(native_update.ctypes.byref(shape), err, len(err))
    assert b"abi_version 99" in err.value


@pytest.mark.parametrize("route", ["native-fp32", "native-fp32-overlap",
                                   pytest.param("native-bf16-overlap", marks=NEEDS_BF16)])
def test_native_route_resumes_exactly(tmp_path, route):
    """The paper-faithful route with the native update (bf16 copies cached across updates, updates in a thread
    beside the simulators; fp32 where the CPU has no bf16): 8 episodes in one go == a stop after 6 (2 lost),
    resume, the rest."""
    sets = ["--set", "agent.update=native"]
    if route.endswith("-overlap"):
        sets += ["--set", "agent.overlap_updates=true", "--set", "run.sim_threads=1"]
    if route.startswith("native-bf16"):
        sets += ["--set", "agent.gemm_dtype=bf16"]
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


@pytest.mark.parametrize("dtype", ["fp32", pytest.param("bf16", marks=NEEDS_BF16)])
@pytest.mark.parametrize("warmup", [0, 2])
def test_prepared_updates_equal_one_update_at_a_time(warmup, dtype):
    """collect.Learner's path for the native route: n updates laid out at once and run in one library call are
    the n update() calls, bit for bit (the critic warm-up boundary inside the n included)."""
    one, many = (native(gemm_dtype=dtype, critic_warmup_updates=warmup) for _ in range(2))
    bs = batches(5)
    for b in bs:
        last = one.update(b)
    out = many.prepare_updates(bs)()
    assert worst(one, many) == 0.0
    assert out == last and many.updates == one.updates == 5
    s1, s2 = one.state_dict(), many.state_dict()
    for opt in ("actor_opt", "critic_opt"):
        for i, st in s1[opt]["state"].items():
            assert torch.equal(st["exp_avg_sq"], s2[opt]["state"][i]["exp_avg_sq"])
            assert float(st["step"]) == float(s2[opt]["state"][i]["step"])
    assert make(GraphDDPG, update="graph").prepare_updates(bs) is None     # the graph route: one at a time


def test_two_update_threads_equal_one_bit_for_bit():
    """agent.update_threads = 2 splits the K rows over two threads (rows 0-1 and 2 for K = 3, an uneven split):
    the same parameters, Adam state and losses, bit for bit, through update() and through prepare_updates()."""
    stacks = [StackedDDPG(43, 6, DDPGConfig(update="native", update_threads=t), 3, seeds=[3, 4, 5]) for t in (1, 2)]
    for st in stacks:
        st.sync_normalization()
    three = [batches(6, seed=s) for s in (7, 8, 9)]
    stacked = [tuple(torch.stack(x) for x in zip(*rows)) for rows in zip(*three)]
    losses = [[st.update(b) for b in stacked[:2]] for st in stacks]
    losses += [[st.prepare_updates(stacked[2:])()] for st in stacks]     # 4 updates in one library call per thread
    assert stacks[1]._fn[True].func.threads == 2
    for kind in ("P", "M", "V"):
        one, two = getattr(stacks[0], kind), getattr(stacks[1], kind)
        for name in one:
            assert torch.equal(one[name], two[name]), (kind, name)
    for one, two in zip(losses[0] + losses[2], losses[1] + losses[3]):
        assert torch.equal(one["critic_loss"], two["critic_loss"]) and torch.equal(one["actor_loss"], two["actor_loss"])
    assert not torch.equal(stacks[0].P["actor"][0], stacks[0].P["actor"][2])   # the rows did learn differently


def test_update_threads_is_checked():
    with pytest.raises(ValueError, match="update_threads = 3: must be 1 or 2"):
        DDPGConfig(update="native", update_threads=3).check()
    with pytest.raises(ValueError, match="update_threads = 2 needs update = \"native\""):
        DDPGConfig(update="graph", update_threads=2).check()


def test_bf16_probe_names_the_fix(monkeypatch):
    """Where the CPU has no bf16 GEMMs, asking for them fails at construction naming the setting to change, both
    in Python and in the library's own create error; where it has them, the library creates the bf16 update."""
    shape = native_update.Shape(abi_version=native_update.ABI_VERSION, obs_dim=43, act_dim=6, hidden1=400,
                                hidden2=300, batch=128, bf16=1, gamma=0.99, tau=0.005)
    n_a = [400 * 43, 400, 300 * 400, 300, 6 * 300, 6]
    n_c = [400 * 49, 400, 300 * 400, 300, 300, 1]
    shape.actor_offsets[:] = [sum(n_a[:i]) for i in range(6)]
    shape.critic_offsets[:] = [sum(n_c[:i]) for i in range(6)]
    shape.actor_row, shape.critic_row = sum(n_a), sum(n_c)
    lib = native_update.load()
    err = native_update.ctypes.create_string_buffer(512)
    h = lib.ffm_update_create(native_update.ctypes.byref(shape), err, len(err))
    assert bool(h) == native_update.bf16_supported()
    if h:
        lib.ffm_update_destroy(h)
    else:
        assert b'set agent.gemm_dtype = "fp32"' in err.value
    monkeypatch.setattr(native_update, "bf16_supported", lambda lib_path=None: False)
    with pytest.raises(ValueError, match='no bf16 GEMMs .* set agent.gemm_dtype = "fp32"'):
        native(gemm_dtype="bf16")
