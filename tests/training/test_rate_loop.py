"""training/rate_loop.py: joint-rate actions flown by C (libffm_baselines.so, the sources of ffm-flight's mlp-rate), and
imitation --action joint-rate, which trains them."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ffm import sim as ffsim
from ffm.export import ffm_checkpoint
from ffm.training.baselines import TORQUE_BOUNDS
from ffm.training.rate_loop import RATE_SCALE, RESIDUAL_SCALE, RateActuator, RateLoop, ResidualRateActuator

REPO = Path(__file__).resolve().parents[2]
VALIDATION = sorted((REPO / "sim_ode" / "scenarios" / "validation").glob("*.scenario"))


def test_the_teachers_rates_executed_are_hold_avoid():
    """label() is hold-avoid's task rates (at the true state) over RATE_SCALE, and executing them is hold-avoid's
    torque, bit for bit: a student that learned the label exactly flies the teacher."""
    loop, act = RateLoop(0.2), RateActuator(1, handover=False)
    sim = ffsim.Simulator(max_substep=5e-4, noise_on=0)
    sim.reset(ffsim.load_scenario_file(VALIDATION[0]), seed=1)
    moved = 0
    for _ in range(120):
        st = sim.state()
        a = act.label(sim, st)
        qd, faults = loop.rates(st)
        assert faults == 0 and np.array_equal(a, np.clip(qd / RATE_SCALE, -1, 1))
        u = act.torques([st], a[None], np.zeros(1, dtype=np.uint32))[0]
        hold, _ = loop.hold(st)
        assert np.array_equal(u, hold)
        moved += bool(np.any(u != 0))
        sim.step(u)
    assert moved > 100


def test_any_rates_stay_in_the_bounds_and_clear_of_the_obstacle():
    """The execution is the policy's guard rail: full-scale rates held constant (a policy gone wrong) and random ones
    are flown within the torque bounds and, on these scenarios, never into the obstacle (its dampers at the assumed
    0.2 m, the distribution's largest). Not a guarantee (docs/baselines.md, mlp-rate: the RL-from-scratch actor hit
    the obstacle in 4 of 200 benchmark flights), and self-contact is not prevented against constant full-scale rates
    (the self damper acts at 4 cm, too late to brake 1 rad/s), so neither is asserted beyond this."""
    loop = RateLoop(0.2)
    rng = np.random.default_rng(3)
    for f in VALIDATION[:3]:
        for mode in ("constant", "random"):
            sim = ffsim.Simulator(max_substep=5e-4, noise_on=0)
            sim.reset(ffsim.load_scenario_file(f), seed=1)
            a = np.sign(rng.standard_normal(6))
            for k in range(400):
                if mode == "random" and k % 20 == 0:
                    a = rng.uniform(-1, 1, 6)
                u, faults = loop.execute(sim.measured(), a * RATE_SCALE)
                assert faults == 0 and np.all(np.abs(u) <= TORQUE_BOUNDS + 1e-12)
                sim.step(u)
            r = sim.episode_result().as_dict()
            assert r["obstacle_collisions"] == 0, (f.name, mode, r["min_obstacle_clearance_m"])


def test_refused_states_and_references_fly_nothing():
    loop = RateLoop(0.2)
    sim = ffsim.Simulator(max_substep=5e-4, noise_on=0)
    sim.reset(None, seed=0)
    st = sim.state()
    for bad in (np.nan, np.inf, 20.5):
        u, faults = loop.execute(st, np.array([0.1, 0.1, bad, 0.1, 0.1, 0.1]))
        assert faults != 0 and np.all(u == 0)
    act = RateActuator(2)
    u = act.torques([st, st], np.full((2, 6), 0.5), np.array([1, 0], dtype=np.uint32))   # state 0 faulted
    assert np.all(u[0] == 0) and np.any(u[1] != 0)
    with pytest.raises(ValueError, match="obstacle radius"):
        RateLoop(float("nan"))


def test_imitation_joint_rate_needs_the_hold_avoid_teacher():
    r = subprocess.run([sys.executable, "-m", "ffm.training.imitation", "--out", "/nonexistent/x", "--action",
                        "joint-rate", "--teacher", "resolved-rate"], capture_output=True, text=True)
    assert r.returncode == 2 and "--action joint-rate imitates hold-avoid's task rates" in r.stderr


def test_imitation_joint_rate_writes_a_rate_checkpoint(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ffm.training.imitation", "--out", str(tmp_path / "run"), "--action",
                        "joint-rate", "--teacher", "hold-avoid", "--config", str(REPO / "training/configs/random.toml"),
                        "--iterations", "1", "--episodes", "2", "--fit-steps", "20"],
                       cwd=REPO, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    ck = ffm_checkpoint.load(tmp_path / "run" / "checkpoint.pt")
    assert ffm_checkpoint.action_of(ck) == "joint_rate" and ck["config"]["action"] == "joint_rate"
    assert np.array_equal(ck["action_scale"].numpy(), RATE_SCALE.astype(np.float32))


def train_rl(out: Path, steps: int, *sets: str) -> dict:
    """train.py over random.toml on 2 simulators, seed 0, with the given --set overrides; its checkpoint."""
    args = [a for kv in ("run.n_envs=2", "run.sim_threads=1", *sets) for a in ("--set", kv)]
    r = subprocess.run([sys.executable, "-m", "ffm.training.train", "--config", str(REPO / "training/configs/random.toml"),
                        *args, "--total-steps", str(steps), "--seed", "0", "--out", str(out), "--no-progress"],
                       cwd=REPO, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return ffm_checkpoint.load(out / "checkpoint.pt")


def test_training_env_flies_joint_rates_and_train_writes_a_rate_checkpoint(tmp_path):
    """[env].action = "joint_rate": the env's torque is the C execution of the action's rates (what mlp-rate flies),
    and train.py's checkpoint says so (action joint_rate, action_scale RATE_SCALE), so its header flies as mlp-rate."""
    from ffm.training import config as config_mod
    from ffm.training.env import FFMBatchEnv
    cfg = config_mod.load(REPO / "training/configs/random.toml")
    cfg.env.action = "joint_rate"
    env = FFMBatchEnv.from_config(cfg, n=2, sim_threads=1)
    env.reset([5, 6])
    loop = RateLoop(0.2)
    a = np.array([[0.3, -0.2, 0.1, 0.5, -0.5, 0.2], [0.0] * 6])
    states = [ffsim.State(m.copy()) for m in env.measured]
    _, _, _, info = env.step(a)
    for i in range(2):
        want, _ = loop.execute(states[i], a[i] * RATE_SCALE)
        assert np.array_equal(info["torque"][i], want)
    ck = train_rl(tmp_path / "rl", 800, "env.action=joint_rate")
    assert ffm_checkpoint.action_of(ck) == "joint_rate"
    assert np.array_equal(ck["action_scale"].numpy(), RATE_SCALE.astype(np.float32))
    with pytest.raises(config_mod.ConfigError, match=r"\[env\].action = 'velocity'"):
        bad = tmp_path / "bad.toml"
        bad.write_text((REPO / "training/configs/random.toml").read_text().replace("[env]\n", "[env]\naction = \"velocity\"\n", 1))
        config_mod.load(bad)


def test_train_refuses_an_init_actor_of_the_other_kind(tmp_path):
    """A joint-rate actor warm-starting a torque env (or back) would fly its outputs as the wrong unit."""
    r = subprocess.run([sys.executable, "-m", "ffm.training.train", "--config", str(REPO / "training/configs/random.toml"),
                        "--init-actor", str(REPO / "runtime/policy/default_policy.pt"), "--total-steps", "400",
                        "--out", str(tmp_path / "x"), "--no-progress"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "its outputs command joint_rate, the config's [env].action is 'torque'" in r.stderr
    assert not (tmp_path / "x").exists()


def test_a_zero_residual_flies_hold_avoid_and_a_residual_adds_to_its_rates():
    """[env].action = "joint_rate_residual": the reference is hold-avoid's task rates at the MEASURED state (what C can
    know) plus action * RESIDUAL_SCALE. A zero residual is hold-avoid's torque bit for bit until the hand-over and after
    it; any other residual is the execution of the sum."""
    loop, act = RateLoop(0.2), ResidualRateActuator(1)
    sim = ffsim.Simulator(max_substep=5e-4, noise_on=1)
    sim.reset(ffsim.load_scenario_file(VALIDATION[0]), seed=4)
    rng = np.random.default_rng(0)
    for k in range(400):
        m = sim.measured()
        u = act.torques([m], np.zeros((1, 6)), np.zeros(1, dtype=np.uint32))[0]
        hold, _ = loop.hold(m)
        assert np.array_equal(u, hold), k
        if k % 50 == 0:
            a = rng.uniform(-1, 1, 6)
            qd, _ = loop.rates(m)
            want, _ = loop.execute(m, qd + a * RESIDUAL_SCALE)
            assert np.array_equal(ResidualRateActuator(1, handover=False).torques([m], a[None], np.zeros(1, np.uint32))[0],
                                  want)
        sim.step(u)
    assert sim.episode_result().as_dict()["strict_success"] == 1   # hold-avoid docks this one (the label is itself)
    assert np.all(act.label(sim, sim.measured()) == 0)


def test_train_writes_a_residual_checkpoint_and_td3_waits_for_its_critic(tmp_path):
    """train.py with the residual kind writes action joint_rate_residual, action_scale its [env].residual_scale; during
    agent.critic_warmup_updates TD3's actor is not updated (its weights are the initial ones at the first checkpoint)."""
    import torch
    ck = train_rl(tmp_path / "rl", 1600, "env.action=joint_rate_residual", "env.residual_scale=0.05",
                  "agent.learning_starts=400", "agent.critic_warmup_updates=100000", "run.checkpoint_every_episodes=2")
    assert ffm_checkpoint.action_of(ck) == "joint_rate_residual"
    assert np.array_equal(ck["action_scale"].numpy(), np.full(6, 0.05, np.float32))
    from ffm.training import config as config_mod
    with pytest.raises(config_mod.ConfigError, match=r"residual_scale = 0.0: must be in \(0, 20.0\]"):
        config_mod.load(REPO / "training/configs/random.toml", ["env.residual_scale=0.0"])
    # evaluate flies a residual at its checkpoint's scale (what C multiplies by), which must then be one number
    uneven = dict(ck, action_scale=torch.tensor([0.05] * 5 + [0.1]))
    ffm_checkpoint.save(tmp_path / "uneven.pt", uneven)
    r = subprocess.run([sys.executable, "-m", "ffm.training.evaluate", str(tmp_path / "uneven.pt"), "--seeds", "1",
                        "--out", str(tmp_path / "ev")], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "a residual's action_scale must be one value for every joint" in r.stderr, r.stderr
    from ffm.training.train import make_agent
    torch.manual_seed(0)
    fresh = make_agent(config_mod.load(REPO / "training/configs/random.toml"), 43)
    for k, v in fresh.actor.mlp_state_dict().items():
        assert torch.equal(ck["actor"][k], v), k          # 1200 steps of updates, all in the critic's warm-up
