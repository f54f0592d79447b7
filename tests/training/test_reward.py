"""Each term of Eq. 20-28, on constructed states, equals its formula."""
import math

import numpy as np
import pytest

from ffm.training.reward import RewardConfig, pose_error, reward_terms

PAPER = RewardConfig(K_d=0.1, K_theta=0.001, d0=0.2, theta0_deg=30, r1=1, r2=2, p_l=1.0, self_safety_distance=0.02,
                     p_Ob=0.5, d_Ob=0.3, p_j=0.005)
FAR = dict(self_clearance=0.5, target_clearance=0.5, obstacle_com_distance=1.0, obstacle_clearance=1.0, qdot_sq_sum=0.0)


def quat_about_y(deg):
    h = math.radians(deg) / 2
    return np.array([math.cos(h), 0, math.sin(h), 0])


def test_pose_error_distance_and_quaternion_angle():
    d, th = pose_error([0.8, 0, 1.6], quat_about_y(90), [0.8, 0.3, 2.0], quat_about_y(30))
    assert d == pytest.approx(0.5)
    assert math.degrees(th) == pytest.approx(60.0)
    # q and -q are the same orientation (the |.| of Eq. 24)
    _, th2 = pose_error([0, 0, 0], quat_about_y(90), [0, 0, 0], -quat_about_y(30))
    assert math.degrees(th2) == pytest.approx(60.0)
    # Eq. 23-24 literally: 2 acos(Re(q_T * conj(q_e))), via a Hamilton product
    qt, qe = np.array([0.7, 0.1, 0.7, 0.1]), np.array([0.9, 0.3, -0.2, 0.2])
    qt, qe = qt / np.linalg.norm(qt), qe / np.linalg.norm(qe)
    w = qt[0] * qe[0] + qt[1:] @ qe[1:]  # Re(q_T conj(q_e))
    assert pose_error([0, 0, 0], qt, [0, 0, 0], qe)[1] == pytest.approx(2 * math.acos(abs(w)))


def test_guidance_terms():
    t = reward_terms(PAPER, d=1.3, theta_deg=80.0, **FAR)
    assert t["distance"] == pytest.approx(-0.1 * 1.3)
    assert t["orientation"] == pytest.approx(-0.001 * 80.0)
    assert t["r_d"] == 0 and t["r_theta"] == 0 and t["p_l"] == 0 and t["p_Ob"] == 0 and t["p_j"] == 0
    assert t["p_fault"] == 0
    assert t["reward"] == pytest.approx(-0.13 - 0.08)
    assert not t["in_capture"]


def test_capture_bonuses():
    t = reward_terms(PAPER, d=0.15, theta_deg=40.0, **FAR)  # inside d0 only
    assert t["r_d"] == 1.0 and t["r_theta"] == 0.0 and not t["in_capture"]
    t = reward_terms(PAPER, d=0.15, theta_deg=10.0, **FAR)  # both
    assert t["r_d"] == 1.0 and t["r_theta"] == 2.0 and t["in_capture"]
    assert t["reward"] == pytest.approx(-0.015 - 0.01 + 3.0)
    t = reward_terms(PAPER, d=0.25, theta_deg=10.0, **FAR)  # theta alone pays nothing (Eq. 25)
    assert t["r_d"] == 0.0 and t["r_theta"] == 0.0
    t = reward_terms(PAPER, d=0.2, theta_deg=10.0, **FAR)  # strict inequality at the threshold
    assert t["r_d"] == 0.0


def test_self_collision_penalty():
    base = dict(FAR)
    assert reward_terms(PAPER, 1.0, 0.0, **{**base, "self_clearance": 0.019})["p_l"] == -1.0
    assert reward_terms(PAPER, 1.0, 0.0, **{**base, "self_clearance": 0.021})["p_l"] == 0.0
    # links against the target count too, once
    t = reward_terms(PAPER, 1.0, 0.0, **{**base, "self_clearance": -0.1, "target_clearance": -0.1})
    assert t["p_l"] == -1.0
    assert reward_terms(PAPER, 1.0, 0.0, **{**base, "target_clearance": 0.01})["p_l"] == -1.0
    off = RewardConfig(**{**PAPER.__dict__, "p_l_includes_target": False})
    assert reward_terms(off, 1.0, 0.0, **{**base, "target_clearance": 0.01})["p_l"] == 0.0


def test_obstacle_penalty_com_and_capsule():
    t = reward_terms(PAPER, 1.0, 0.0, **{**FAR, "obstacle_com_distance": 0.29, "obstacle_clearance": 0.5})
    assert t["p_Ob"] == -0.5
    t = reward_terms(PAPER, 1.0, 0.0, **{**FAR, "obstacle_com_distance": 0.31, "obstacle_clearance": 0.01})
    assert t["p_Ob"] == 0.0  # the paper's rule looks at link centres only
    cap = RewardConfig(**{**PAPER.__dict__, "obstacle_distance": "capsule"})
    assert reward_terms(cap, 1.0, 0.0, **{**FAR, "obstacle_com_distance": 0.31, "obstacle_clearance": 0.01})["p_Ob"] == -0.5


def test_velocity_penalty_and_sum():
    t = reward_terms(PAPER, 0.1, 5.0, **{**FAR, "qdot_sq_sum": 160.0, "self_clearance": 0.0,
                                          "obstacle_com_distance": 0.1})
    assert t["p_j"] == pytest.approx(-0.005 * 160.0)
    want = -0.1 * 0.1 - 0.001 * 5.0 + 1.0 + 2.0 - 1.0 - 0.5 - 0.8
    assert t["reward"] == pytest.approx(want)


def test_fault_penalty_only_in_safe_mode_and_zero_gives_the_paper_reward():
    assert reward_terms(PAPER, 1.0, 0.0, **FAR, obs_fault=True)["p_fault"] == -1.0
    assert reward_terms(PAPER, 1.0, 0.0, **FAR, obs_fault=False)["p_fault"] == 0.0
    paper_only = RewardConfig(**{**PAPER.__dict__, "p_fault": 0.0})
    assert reward_terms(paper_only, 1.0, 0.0, **FAR, obs_fault=True)["reward"] == pytest.approx(-0.1)


def test_batched_terms_match_scalar():
    rng = np.random.default_rng(0)
    n = 50
    args = dict(d=rng.uniform(0, 0.5, n), theta_deg=rng.uniform(0, 60, n), self_clearance=rng.uniform(-0.05, 0.1, n),
                target_clearance=rng.uniform(-0.05, 0.1, n), obstacle_com_distance=rng.uniform(0.1, 0.6, n),
                obstacle_clearance=rng.uniform(-0.1, 0.5, n), qdot_sq_sum=rng.uniform(0, 100, n))
    batch = reward_terms(PAPER, **args)["reward"]
    for i in range(n):
        assert batch[i] == pytest.approx(float(reward_terms(PAPER, **{k: v[i] for k, v in args.items()})["reward"]))


def test_reward_in_env_uses_truth_and_obs_uses_sensor_model(case1):
    """With noise on, the observation's target differs from the truth, the reward's d is the true one."""
    import dataclasses
    from ffm.training.env import FFMBatchEnv
    from ffm import sim as ffsim
    env_cfg = dataclasses.replace(case1.env, noise_on=True, max_substep=1e-3)
    env = FFMBatchEnv(env_cfg, case1.reward, n=1)
    env.reset([3])
    obs, reward, _, info = env.step(np.zeros((1, 6)))
    truth = env.sims[0].state()
    d_true = np.linalg.norm(truth.target_pos - truth.ee_pos)
    assert info["d"][0] == pytest.approx(d_true)
    sl = env.lay.slices
    assert not np.allclose(obs[0, sl["target_pos"]], truth.target_pos, atol=1e-4)  # noisy observation
    assert np.allclose(obs[0, sl["target_pos"]], env.sims[0].measured().target_pos, atol=1e-6)
    th_deg = math.degrees(pose_error(truth.target_pos, truth.target_quat, truth.ee_pos, truth.ee_quat)[1])
    coms = [env.sims[0].link_com(k) for k in range(1, 7)]
    ob = min(np.linalg.norm(c - truth.obstacle_pos) for c in coms)
    cl = env.sims[0].clearances()
    want = reward_terms(case1.reward, d_true, th_deg, cl.self_min, cl.target_min, ob, cl.obstacle_min,
                        float(np.sum(truth.joint_vel ** 2)), obs_fault=info["obs_faults"][0] != 0)["reward"]
    assert reward[0] == pytest.approx(float(want))
    assert ffsim.default_substep() < env_cfg.max_substep


def test_progress_shaping_telescopes_and_is_the_only_change():
    """reward.progress_d/progress_theta: over an episode the discounted shaping terms sum to
    gamma^T Phi(s_T) - Phi(s_0) (Ng et al.'s identity, why it leaves the optimal policy unchanged), and the
    shaped reward is the paper's plus that term, step by step, for the same torques."""
    from conftest import CONFIGS
    from ffm.training import config as config_mod
    from ffm.training.env import FFMBatchEnv
    from ffm.training.reward import shaping_potential
    T, g = 40, 0.99
    plain = config_mod.load(str(CONFIGS / "case1.toml"), [f"env.episode_steps={T}"])
    shaped = config_mod.load(str(CONFIGS / "case1.toml"), [f"env.episode_steps={T}", "reward.progress_d=10",
                                                            "reward.progress_theta=0.05"])
    rng = np.random.default_rng(5)
    actions = np.clip(np.cumsum(rng.normal(0, 0.3, (T, 6)), axis=0), -1, 1)
    envs = [FFMBatchEnv.from_config(c, n=1, sim_threads=1) for c in (plain, shaped)]
    for e in envs:
        e.reset([3])
    d0, th0 = envs[1]._pose_error()
    phi0 = shaping_potential(shaped.reward, d0, np.degrees(th0))[0]
    disc, diffs = 0.0, []
    for t, a in enumerate(actions):
        (_, r0, _, i0), (_, r1, _, i1) = (e.step(a[None]) for e in envs)
        assert "progress" not in i0 and i1["d"][0] == i0["d"][0]     # the paper's reward untouched, same flight
        diffs.append(abs(r1[0] - r0[0] - i1["progress"][0]))
        disc += g ** t * i1["progress"][0]
    phiT = shaping_potential(shaped.reward, i1["d"][0], i1["theta_deg"][0])
    assert max(diffs) < 1e-12
    assert disc == pytest.approx(g ** T * phiT - phi0, abs=1e-9)
    assert abs(disc) > 0.1          # the flight moved the pose: the identity is not 0 = 0


def test_progress_shaping_refuses_a_gamma_it_cannot_keep_invariant():
    from conftest import CONFIGS
    from ffm.training import config as config_mod
    with pytest.raises(config_mod.ConfigError, match="shaping_gamma"):
        config_mod.load(str(CONFIGS / "case1.toml"), ["reward.progress_d=1", "agent.gamma=0.98"])
    with pytest.raises(config_mod.ConfigError, match="her_fraction"):
        config_mod.load(str(CONFIGS / "case1.toml"), ["reward.progress_d=1", "agent.her_fraction=0.5"])
    with pytest.raises(ValueError, match="prev_potential"):
        reward_terms(RewardConfig(progress_d=1.0), 1.0, 0.0, **FAR)
