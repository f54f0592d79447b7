"""Hindsight relabelling (training/her.py): a relabelled transition is the one the environment would have given
with that target, relabelled targets come from the same episode's future, and a HER run resumes exactly."""
import copy
import csv

import numpy as np
import pytest
import torch

from conftest import CONFIGS
from ffm import sim as ffsim
from ffm.export import ffm_checkpoint
from ffm.training import config as config_mod
from ffm.training import train
from ffm.training.ddpg import ReplayBuffer
from ffm.training.env import FFMBatchEnv, obs_layout
from ffm.training.her import HindsightReplayBuffer, make_buffer
from test_fused import FAST

STEPS = 40


def fly(env, actions, seed=7):
    """One episode of the given actions: (obs, next_obs, reward, info) per step."""
    obs = env.reset([seed])
    out = []
    for a in actions:
        nobs, r, _, info = env.step(a[None])
        out.append((obs[0].copy(), nobs[0].copy(), float(r[0]), copy.deepcopy(info)))
        obs = nobs
    return out


def test_relabelled_transition_is_what_the_env_gives_with_that_target():
    """Fly case 1 once and store it; relabel rows; fly the same torques again with the target moved to the
    relabelled pose: the relabelled observations, next observations and rewards are that flight's."""
    cfg = config_mod.load(str(CONFIGS / "case1.toml"), [f"env.episode_steps={STEPS}"])
    rng = np.random.default_rng(3)
    actions = np.clip(np.cumsum(rng.normal(0, 0.3, (STEPS, 6)), axis=0), -1, 1) * 0.5   # smooth, moving
    env = FFMBatchEnv.from_config(cfg, n=1, sim_threads=1)
    flight = fly(env, actions)
    buf = HindsightReplayBuffer(100, env.lay, 6, seed=0, fraction=1.0, reward_cfg=cfg.reward, n_envs=1,
                                episode_steps=STEPS)
    for o, no, r, info in flight:
        buf.add(o[None], np.zeros((1, 6), np.float32), np.array([r], np.float32), no[None], np.zeros(1), info)
    sl = env.lay.slices
    compared = 0
    for row in (0, 5, 12, 20, 31, 39):
        idx = np.array([row])
        o, no, r = buf.obs[idx].copy(), buf.next_obs[idx].copy(), buf.rew[idx].copy()
        j = buf._relabel(idx, o, no, r)[0]
        assert row <= j < STEPS
        g_pos, g_quat = buf.next_obs[j, sl["ee_pos"]], buf.next_obs[j, sl["ee_quat"]]
        moved = FFMBatchEnv.from_config(cfg, n=1, sim_threads=1)
        sc = ffsim.Scenario.from_buffer_copy(moved.scenarios[0])
        sc.target_pos[:] = [float(x) for x in g_pos]
        sc.target_quat[:] = [float(x) for x in g_quat]
        moved.scenarios = [sc]
        o2, no2, r2, info2 = fly(moved, actions)[row]
        if info2["target_clearance"][0] < cfg.reward.target_safety_distance or \
                flight[row][3]["target_clearance"][0] < cfg.reward.target_safety_distance:
            continue      # the one term relabelling does not recompute (her.py docstring)
        np.testing.assert_allclose(o[0], o2, atol=2e-5, rtol=1e-5)
        np.testing.assert_allclose(no[0], no2, atol=2e-5, rtol=1e-5)
        assert abs(float(r[0]) - r2) < 1e-4, (row, j, float(r[0]), r2)
        if j == row:
            assert r2 > 0      # the target at the pose reached: the capture bonuses
        compared += 1
    assert compared >= 4
    assert not np.allclose(buf.rew[:STEPS], buf.goal_free[:STEPS])   # the goal terms were not zero


def test_relabelled_targets_come_from_the_same_episode_and_later():
    """Synthetic rows (2 environments, 5-step episodes, a ring of 23 that wraps): every relabelled target is the
    achieved pose of the same environment's same episode at this step or later, never one not yet written."""
    lay = obs_layout()
    sl = lay.slices
    n, T = 2, 5
    buf = HindsightReplayBuffer(23, lay, 6, seed=1, fraction=1.0, reward_cfg=config_mod.load(
        str(CONFIGS / "case1.toml")).reward, n_envs=n, episode_steps=T)
    zero = {k: np.zeros(n) for k in ("distance", "orientation", "r_d", "r_theta")}

    def add(ep, t):
        o, no = np.zeros((n, lay.dim), np.float32), np.zeros((n, lay.dim), np.float32)
        for e in range(n):
            o[e, sl["ee_pos"]] = (ep, e, t)
            no[e, sl["ee_pos"]] = (ep, e, t + 1)
            o[e, 15], no[e, 15] = 1.0, 1.0        # ee_quat w
        buf.add(o, np.zeros((n, 6), np.float32), np.zeros(n, np.float32), no, np.zeros(n), {**zero, "t": t + 1})

    for ep in range(4):
        for t in range(T):
            add(ep, t)
    add(4, 0), add(4, 1)                          # the episode being collected: 2 of 5 steps written
    seen_k = set()
    for _ in range(200):
        obs, _, _, nobs, _ = buf.sample(32)
        src, goal = obs[:, sl["ee_pos"]].numpy(), obs[:, sl["target_pos"]].numpy()
        assert np.array_equal(goal, nobs[:, sl["target_pos"]].numpy())
        assert np.array_equal(src[:, :2], goal[:, :2])            # same episode, same environment
        k = goal[:, 2] - (src[:, 2] + 1)
        assert (k >= 0).all() and (goal[:, 2] <= T).all()
        assert (goal[src[:, 0] == 4, 2] <= 2).all()               # only what the current episode has written
        seen_k |= set(k.astype(int).tolist())
    assert seen_k == set(range(T))


def test_her_is_off_by_default_and_refuses_a_plain_resume_file():
    cfg = config_mod.load(str(CONFIGS / "case1.toml"))
    lay = obs_layout()
    assert type(make_buffer(cfg, lay, 6, 0)) is ReplayBuffer
    her = make_buffer(config_mod.load(str(CONFIGS / "case1.toml"), ["agent.her_fraction=0.8"]), lay, 6, 0)
    assert isinstance(her, HindsightReplayBuffer)
    with pytest.raises(ValueError, match="no hindsight fields"):
        her.load_state_dict(ReplayBuffer(10, lay.dim, 6, 0).state_dict())
    with pytest.raises(ValueError, match="her_fraction"):
        config_mod.load(str(CONFIGS / "case1.toml"), ["agent.her_fraction=1.5"])


def test_her_run_resumes_exactly(tmp_path):
    common = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "400", "--set", "env.episode_steps=50",
              "--set", "run.checkpoint_every_episodes=4", "--set", "run.eval_every_episodes=0",
              "--set", "agent.her_fraction=0.8"] + FAST
    straight, broken, plain = tmp_path / "straight", tmp_path / "broken", tmp_path / "plain"
    assert train.main(common + ["--out", str(straight)]) == 0
    assert train.main(common + ["--out", str(broken), "--stop-after-episodes", "6"]) == 0
    assert train.main(["--out", str(broken), "--resume", "--no-progress"]) == 0
    assert train.main(common + ["--out", str(plain), "--set", "agent.her_fraction=0"]) == 0
    w1, w2, w3 = (ffm_checkpoint.load(d / "checkpoint.pt")["actor"] for d in (straight, broken, plain))
    assert all(torch.equal(w1[k], w2[k]) for k in w1)
    assert not torch.equal(w1["l1.weight"], w3["l1.weight"])        # relabelling changed what was learned
    rows = lambda d: [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(open(d / "metrics.csv"))]  # noqa: E731
    assert rows(straight) == rows(broken)
