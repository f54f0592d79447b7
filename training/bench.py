"""Where one training step's time goes: `python -m ffm.training.bench` (make bench-train).

Runs a few hundred steps of the real training step (env step on n simulators + actor forward + replay
add + gradient updates) for several settings and prints milliseconds per ENVIRONMENT step per phase and
environment steps per second, all measured in this one run (the machine is shared and noisy: compare
the ratios of one run, not absolute numbers across runs). Phases:
  sim_step       ffsim.step_many (ODE substeps)             state_read  ffsim state()/measured() copies
  obs_build      ffm_obs build_batch (the runtime's C code)  reward_and_stats  clearances, link_com, Eq. 28
  policy         actor forward for the n observations       replay_add  buffer writes
  update         DDPG updates (batch 128, 400-300 nets)
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from ffm import sim as ffsim
from ffm.training import config as config_mod
from ffm.training.ddpg import DDPG, ExplorationNoise, ReplayBuffer
from ffm.training.env import FFMBatchEnv

PHASES = ["sim_step", "state_read", "obs_build", "reward_and_stats", "policy", "replay_add", "update"]


def measure(cfg, n_envs, substep, torch_threads, updates_per_step, steps):
    torch.set_num_threads(torch_threads)
    torch.manual_seed(0)
    env = FFMBatchEnv(cfg.env, cfg.reward, cfg.random_scenario, n=n_envs, max_substep=substep, sim_threads=2)
    agent = DDPG(env.lay.dim, 6, cfg.agent)
    buf = ReplayBuffer(cfg.agent.buffer_size, env.lay.dim, 6, seed=0)
    noise = ExplorationNoise(cfg.agent, n_envs, 6, seed=0)
    obs = env.reset(list(range(n_envs)))
    # Fill enough for batches, untimed.
    for _ in range(max(2, 256 // n_envs)):
        a = np.clip(agent.act(obs) + noise.sample(0), -1, 1).astype(np.float32)
        nobs, r, done, _ = env.step(a)
        buf.add(obs, a, r, nobs, np.zeros(n_envs, np.float32))
        obs = env.reset(list(range(n_envs))) if done else nobs
    for _ in range(3):
        agent.update(buf.sample(128))  # warm the allocator
    env.timers = tm = {}
    debt, n_vec = 0.0, max(1, steps // n_envs)
    t_all = time.perf_counter()
    for _ in range(n_vec):
        t0 = time.perf_counter()
        a = np.clip(agent.act(obs) + noise.sample(0), -1, 1).astype(np.float32)
        t1 = time.perf_counter()
        nobs, r, done, _ = env.step(a)
        t2 = time.perf_counter()
        buf.add(obs, a, r, nobs, np.zeros(n_envs, np.float32))
        t3 = time.perf_counter()
        debt += n_envs * updates_per_step
        while debt >= 1:
            agent.update(buf.sample(128))
            debt -= 1
        t4 = time.perf_counter()
        tm["policy"] = tm.get("policy", 0) + t1 - t0
        tm["replay_add"] = tm.get("replay_add", 0) + t3 - t2
        tm["update"] = tm.get("update", 0) + t4 - t3
        obs = env.reset(list(range(n_envs))) if done else nobs
    total = time.perf_counter() - t_all
    n_env_steps = n_vec * n_envs
    per = {k: 1e3 * tm.get(k, 0.0) / n_env_steps for k in PHASES}
    per["total"] = 1e3 * total / n_env_steps
    per["steps_per_s"] = n_env_steps / total
    return per


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ffm.training.bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="training/configs/case1.toml")
    p.add_argument("--steps", type=int, default=400, help="environment steps per setting (default 400)")
    a = p.parse_args(argv)
    cfg = config_mod.load(a.config)
    train_sub, flight_sub = cfg.env.max_substep, ffsim.default_substep()
    settings = [
        ("naive: 1 env, torch 2 threads, UTD 1, flight substep", 1, flight_sub, 2, 1.0),
        ("1 env, torch 2 threads, UTD 1", 1, train_sub, 2, 1.0),
        ("1 env, torch 1 thread, UTD 1", 1, train_sub, 1, 1.0),
        ("4 envs (step_many), torch 1 thread, UTD 1", 4, train_sub, 1, 1.0),
        (f"4 envs, torch 1 thread, UTD {cfg.agent.updates_per_step:g} (config)", 4, train_sub, 1,
         cfg.agent.updates_per_step),
        ("4 envs, torch 1 thread, UTD 0.25", 4, train_sub, 1, 0.25),
        ("4 envs, no updates (collection only)", 4, train_sub, 1, 1e-9),
        ("4 envs, no updates, flight substep", 4, flight_sub, 1, 1e-9),
    ]
    print(f"training step breakdown, ms per environment step (config {a.config}, training substep "
          f"{train_sub * 1e3:g} ms, flight substep {flight_sub * 1e3:g} ms, {a.steps} steps each)")
    head = f"{'setting':<58}" + "".join(f"{k[:10]:>11}" for k in PHASES) + f"{'total':>9}{'steps/s':>9}"
    print(head)
    results = {}
    for name, n, sub, th, utd in settings:
        # The 2-thread settings are ~20x slower on this shared 2-core machine: fewer steps keep the bench short.
        r = measure(cfg, n, sub, th, utd, a.steps if th == 1 else max(8, a.steps // 10))
        results[name] = r
        print(f"{name:<58}" + "".join(f"{r[k]:>11.3f}" for k in PHASES) + f"{r['total']:>9.3f}{r['steps_per_s']:>9.0f}",
              flush=True)
    base = results[settings[0][0]]["steps_per_s"]
    cfg_row = results[settings[4][0]]
    print(f"config setting vs naive: {cfg_row['steps_per_s'] / base:.1f}x steps/s; update share of the config "
          f"setting {cfg_row['update'] / cfg_row['total']:.0%}, simulation {cfg_row['sim_step'] / cfg_row['total']:.0%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
