"""The gymnasium environment: check_env, seeding, spaces, the observation builder, randomized scenarios."""
import dataclasses

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ffm.training.env import FFMBatchEnv, FFMEnv


def coarse(cfg, **env):
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, max_substep=1e-3, **env))


def test_check_env_passes(case1):
    env = FFMEnv(coarse(case1))
    check_env(env, skip_render_check=True)


def test_check_env_passes_with_noise_and_random_scenarios(case1):
    check_env(FFMEnv(coarse(case1, noise_on=True, scenario="random")), skip_render_check=True)


def rollout(env, seed, n=30):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    out, rewards = [obs], []
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        out.append(obs)
        rewards.append(r)
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("noise,scenario", [(False, "paper"), (True, "random")])
def test_same_seed_same_episode(case1, noise, scenario):
    cfg = coarse(case1, noise_on=noise, scenario=scenario)
    a, ra = rollout(FFMEnv(cfg), 7)
    b, rb = rollout(FFMEnv(cfg), 7)
    assert np.array_equal(a, b) and np.array_equal(ra, rb)
    c, _ = rollout(FFMEnv(cfg), 8)
    if noise:  # another seed: other noise (and another scenario)
        assert not np.array_equal(a, c)


def test_actions_are_scaled_to_the_torque_bounds(case1):
    env = FFMEnv(coarse(case1))
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1, -1, 0.5, 1, -1, 0.5], np.float32))
    assert np.allclose(info["torque"], [6, -6, 3, 3, -3, 1.5])
    assert np.allclose(env.batch.sims[0].state().applied_torque, [6, -6, 3, 3, -3, 1.5])


def test_observation_is_the_runtime_builder_on_the_measured_state(case1):
    env = FFMBatchEnv(coarse(case1, noise_on=True).env, case1.reward, n=2)
    obs = env.reset([1, 2])
    obs, *_ = env.step(np.full((2, 6), 0.3))
    lay = env.lay
    for i in range(2):
        m = env.sims[i].measured()
        want, faults = lay.build({name: getattr(m, name) for name in lay.state_dtype.names})
        assert faults == 0
        assert np.array_equal(obs[i], want)


def test_truncation_after_episode_steps(case1):
    env = FFMEnv(coarse(case1, episode_steps=5))
    env.reset(seed=0)
    for k in range(5):
        _, _, term, trunc, info = env.step(np.zeros(6, np.float32))
        assert not term and trunc == (k == 4)
    s = info["episode_summary"]
    assert s["steps"] == 5 and s["min_d"] > 1.0 and s["self_collision_steps"] == 0


def test_random_scenarios_are_reachable_and_clear(case1):
    env = FFMBatchEnv(coarse(case1, scenario="random").env, case1.reward, case1.random_scenario, n=3)
    env.reset([11, 12, 13])
    targets = [np.array(s.target_pos[:]) for s in env.scenarios]
    assert not np.allclose(targets[0], targets[1])
    for i, sim in enumerate(env.sims):
        c = sim.clearances()
        assert c.obstacle_min >= case1.random_scenario.min_obstacle_clearance - 1e-9
        q = np.array(env.scenarios[i].target_quat[:])
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-6)


def test_safe_action_on_observation_fault_like_the_runtime(case1):
    """Spin the wrist past the layout's 20 rad/s: the builder flags a range fault and the environment then
    applies zero torque, as ffm_runtime does in flight; the executed action says so."""
    env = FFMBatchEnv(coarse(case1).env, case1.reward, n=1)
    env.reset([0])
    push = np.array([[0, 0, 0, 0, 0, 1.0]])
    for _ in range(200):
        _, _, _, info = env.step(push)
        if info["obs_faults"][0]:
            break
    assert info["obs_faults"][0] != 0 and abs(env.sims[0].state().joint_vel[5]) > 20
    _, _, _, info = env.step(push)
    assert info["safe_action"][0] and np.all(info["executed_action"][0] == 0)
    assert np.all(env.sims[0].state().applied_torque == 0)
    assert env.stats["safe_action_steps"][0] >= 1
    assert info["p_fault"][0] == -case1.reward.p_fault
    off = FFMBatchEnv(dataclasses.replace(coarse(case1).env, safe_action_on_fault=False), case1.reward, n=1)
    off.reset([0])
    for _ in range(200):
        _, _, _, info = off.step(push)
    assert not info["safe_action"][0] and off.sims[0].state().applied_torque[5] == 3.0
