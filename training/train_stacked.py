"""K learners in one process: K x n_envs simulators, K learners in one stacked update (training/stacked.py).

    python -m ffm.training.train_stacked --config training/configs/case1.toml --seeds 0 1 2 --out runs/case1
    python -m ffm.training.train_stacked --out runs/case1 --seeds 0 1 2 --resume
    python -m ffm.training.train_stacked --config training/configs/case1.toml --out runs/case1 \
        --config training/configs/case2.toml --out runs/case2 --seeds 0        # two cases, one learner each
    python -m ffm.training.train_stacked --out runs/case1 --out runs/case2 --seeds 0 --resume
    python -m ffm.training.train_stacked --config training/configs/case1.toml --out runs/case1 --seeds 1 2 \
        --config training/configs/case2.toml --out runs/case2 --seeds 0                  # seeds per case

Several cases: give --config and --out once per case, in pairs (the i-th --out belongs to the i-th
--config); every case trains every --seeds seed, or, with --seeds given once per --out, its own. The cases
may differ in [env], [reward] and run.eval_noise_on (what each learner's own environment does), not in
[agent] or the rest of [run] (one stacked update, one loop: the same networks, optimiser, batch, UTD,
episode length and checkpoint cadence).

Seed s of case OUT trains into its own run folder OUT-seed<s>, with what train.py writes there (metrics.csv, eval.csv,
curve.png, checkpoint.pt, best.pt, resume.pt, config.json, summary.json) in train.py's formats: a seed's
folder is a train.py run folder (`train --out OUT-seed<s> --resume` continues that seed alone).

Each seed is the run train.py makes of it (--seed s, agent.update = "graph"): the same environment episodes,
exploration noise, replay draws and normalization, and its learner is row s of the stacked update, which
equals the learner alone (tests/training/test_stacked.py: a K = 2 run's actors against two single-seed
runs). What is shared is only the machine: the K learners' GEMMs run as batched GEMMs in one compiled graph
(one dispatch for all K), the simulators of all seeds step one after another on the main thread while the
update runs beside them (agent.overlap_updates). The seeds checkpoint together (same episode counts), and
--resume needs every seed's resume.pt at the same episode.
"""
from __future__ import annotations

import argparse
import copy
import json
import random
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ffm import sim as ffsim
from ffm.fileio import WriteError
from ffm.training import config as config_mod
from ffm.training.ddpg import ExplorationNoise
from ffm.training.env import FFMBatchEnv, captured_and_held
from ffm.training.her import make_buffer
from ffm.training.plots import training_curve
from ffm.training.stacked import StackedDDPG
from ffm.training.train import (EVAL_FIELDS, METRIC_FIELDS, ResumeError, atomic_torch_save, atomic_write_text,
                                better, episode_seed, greedy_episode, load_resume, read_csv, save_checkpoint,
                                to_plain, write_csv)


PER_LEARNER_RUN_KEYS = ("seed", "eval_noise_on")
"""[run] keys a stacked learner may have of its own; the rest of [run] and all of [agent] are shared."""


class Seed:
    """One seed's run: its environment, buffer, noise, counters and rows; its learner is row k of the stack."""

    def __init__(self, cfg, k, out: Path, stack: StackedDDPG):
        run, acfg = cfg.run, cfg.agent
        self.cfg, self.k, self.out, self.stack = cfg, k, out, stack
        self.learner = stack.learners[k]
        self.label = out.name
        self.env = FFMBatchEnv.from_config(cfg, n=run.n_envs, sim_threads=run.sim_threads)
        self.eval_env = FFMBatchEnv.from_config(cfg, n=1, max_substep=ffsim.default_substep(),
                                                noise_on=run.eval_noise_on, sim_threads=1) \
            if run.eval_every_episodes > 0 else None
        self.buffer = make_buffer(cfg, self.env.lay, 6, seed=run.seed + 1)
        self.noise = ExplorationNoise(acfg, run.n_envs, 6, seed=run.seed + 2)
        self.behaviour = copy.deepcopy(self.learner.actor).requires_grad_(False)
        self.episode, self.global_step, self.wall_before, self.update_debt, self.normalized = 0, 0, 0.0, 0.0, False
        self.best_eval, self.first_success = None, None
        self.metrics_rows, self.eval_rows = [], []
        self.last_losses = {"critic_loss": float("nan"), "actor_loss": float("nan")}

    def load(self, resume):
        self.stack.load_learner_state_dict(self.k, resume["agent"])
        self.buffer.load_state_dict(resume["buffer"])
        self.noise.load_state_dict(resume["noise"])
        self.episode, self.global_step, self.wall_before = resume["episode"], resume["global_step"], resume["wall_s"]
        self.update_debt, self.normalized = resume["update_debt"], resume["normalized"]
        self.best_eval, self.first_success = resume["best_eval"], resume["first_success"]
        self.metrics_rows = [r for r in read_csv(self.out / "metrics.csv") if int(r["episode"]) < self.episode]
        self.eval_rows = [r for r in read_csv(self.out / "eval.csv") if int(r["episode"]) <= self.episode]

    def refresh(self):
        with torch.no_grad():
            for d, s in zip(self.behaviour.state_dict().values(), self.learner.actor.state_dict().values()):
                d.copy_(s)

    def act(self, obs):
        with torch.no_grad():
            return self.behaviour(torch.from_numpy(np.asarray(obs, np.float32))).numpy()

    def normalize(self):
        data = self.buffer.normalization_data()
        mean, std = data.mean(0), np.maximum(data.std(0), self.cfg.agent.obs_std_floor)
        m, s = torch.as_tensor(mean, dtype=torch.float32), torch.as_tensor(std, dtype=torch.float32)
        for net in self.learner.networks().values():
            net.obs_mean.copy_(m)
            net.obs_std.copy_(s)
        self.normalized = True

    def checkpoint(self, wall):
        cfg, out = self.cfg, self.out
        save_checkpoint(out / "checkpoint.pt", self.learner, cfg, self.env.lay, self.episode, self.global_step)
        atomic_torch_save(to_plain({
            "agent": self.stack.learner_state_dict(self.k), "buffer": self.buffer.state_dict(),
            "noise": self.noise.state_dict(), "torch_rng": torch.get_rng_state(), "numpy_rng": np.random.get_state(),
            "python_rng": random.getstate(), "episode": self.episode, "global_step": self.global_step, "wall_s": wall,
            "update_debt": self.update_debt, "normalized": self.normalized, "best_eval": self.best_eval,
            "first_success": self.first_success, "config": cfg.to_dict()}), out / "resume.pt")
        write_csv(out / "metrics.csv", METRIC_FIELDS, self.metrics_rows)
        write_csv(out / "eval.csv", EVAL_FIELDS, self.eval_rows)
        if self.metrics_rows:
            training_curve(self.metrics_rows, out / "curve.png", d0=cfg.reward.d0, eval_rows=self.eval_rows,
                           title=f"{Path(cfg.source).stem}: ddpg (stacked), seed {cfg.run.seed}, "
                                 f"{self.global_step} steps")
        summary = {"episodes": self.episode, "env_steps": self.global_step, "wall_s": round(wall, 1),
                   "updates": self.stack.updates, "best_eval": self.best_eval,
                   "first_captured_and_held": self.first_success,
                   "best_min_d_training": min((float(r["min_d"]) for r in self.metrics_rows), default=None),
                   "train_substep_s": cfg.env.max_substep, "eval_substep_s": ffsim.default_substep(),
                   "stacked_seeds": self.stack.k}
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m ffm.training.train_stacked", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", action="append", default=[],
                   help="TOML config, once per --out (with --resume: the one stored in each seed's resume.pt)")
    p.add_argument("--out", action="append", required=True,
                   help="run folder prefix: seed s trains into OUT-seed<s>; repeat it with --config per case")
    p.add_argument("--seeds", type=int, nargs="+", action="append", required=True,
                   help="the seeds, e.g. 0 1 2: once for every case, or once per --out (in the same order)")
    p.add_argument("--resume", action="store_true", help="continue every seed from its resume.pt")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override a config value")
    p.add_argument("--total-steps", type=int, help="shortcut for --set run.total_steps=N (per seed)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (log lines per checkpoint instead)")
    p.add_argument("--stop-after-episodes", type=int, help=argparse.SUPPRESS)   # tests: an interruption
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    for seeds in args.seeds:
        if len(set(seeds)) != len(seeds) or min(seeds) < 0:
            sys.exit(f"--seeds {' '.join(map(str, seeds))}: give distinct seeds >= 0")
    if len(args.seeds) not in (1, len(args.out)):
        sys.exit(f"--seeds given {len(args.seeds)} times for {len(args.out)} --out: once, or once per --out")
    overrides = list(args.set) + ([f"run.total_steps={args.total_steps}"] if args.total_steps is not None else [])
    if len(set(args.out)) != len(args.out):
        sys.exit(f"--out {' '.join(args.out)}: give each case its own --out")
    if not args.resume:
        if not args.config:
            sys.exit("--config is required (unless --resume)")
        if len(args.config) != len(args.out):
            sys.exit(f"{len(args.config)} --config for {len(args.out)} --out: give them in pairs, one per case")
    seeds_of = args.seeds * len(args.out) if len(args.seeds) == 1 else args.seeds
    runs = [(i, s, Path(f"{o}-seed{s}")) for i, o in enumerate(args.out) for s in seeds_of[i]]
    outs = [out for _, _, out in runs]
    cfgs, resumes = [], []
    for i, s, out in runs:
        try:
            if args.resume:
                if not (out / "resume.pt").exists():
                    sys.exit(f"--resume: {out / 'resume.pt'} not found")
                resumes.append(load_resume(out / "resume.pt"))
                cfg = config_mod.from_checkpoint_dict(resumes[-1]["config"], overrides)
            else:
                if (out / "resume.pt").exists():
                    sys.exit(f"{out} already holds a run (resume.pt): use --resume, or another --out")
                cfg = config_mod.load(args.config[i], overrides + [f"run.seed={s}"])
        except ResumeError as e:
            sys.exit(f"--resume: {e}")
        except config_mod.ConfigError as e:
            sys.exit(f"config error: {e}")
        if cfg.run.seed != s:
            sys.exit(f"{out}: its run.seed is {cfg.run.seed}, not {s}")
        cfgs.append(cfg)
    c0 = cfgs[0]
    if c0.run.validation_every_episodes:
        sys.exit("config error: run.validation_every_episodes is train.py's (train_stacked has no validation passes)")
    if c0.run.algo != "ddpg" or c0.agent.update not in ("graph", "native"):
        sys.exit("config error: train_stacked runs DDPG with agent.update = \"graph\" or \"native\" (run.algo = "
                 "\"ddpg\")")
    shared = lambda c: {"agent": c.to_dict()["agent"],  # noqa: E731
                        "run": {k: v for k, v in c.to_dict()["run"].items() if k not in PER_LEARNER_RUN_KEYS}}
    for c, out in zip(cfgs[1:], outs[1:]):
        if shared(c) != shared(c0):
            a, b = shared(c), shared(c0)
            diff = sorted(f"{sec}.{k}" for sec in a for k in set(a[sec]) | set(b[sec]) if a[sec].get(k) != b[sec].get(k))
            sys.exit(f"config error: {out} differs from {outs[0]} in {', '.join(diff)}: stacked learners share "
                     "[agent] and [run] (all but run.seed and run.eval_noise_on)")
    if resumes and len({(r["episode"], r["global_step"]) for r in resumes}) != 1:
        sys.exit("--resume: the seeds' resume files are at different episodes: resume each with train.py --resume")
    try:
        return _train(args, cfgs, outs, resumes)
    except (WriteError, ValueError) as e:
        sys.exit(f"train_stacked: {e}")


def _train(args, cfgs, outs, resumes):
    c0 = cfgs[0]
    run, acfg = c0.run, c0.agent
    for cfg, out in zip(cfgs, outs):
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise WriteError(f"{out}: cannot create the run directory: {e.strerror or e}") from None
        atomic_write_text(out / "config.json", json.dumps(cfg.to_dict(), indent=2, sort_keys=True))
    torch.set_num_threads(run.torch_threads)
    np.random.seed(run.seed)
    random.seed(run.seed)
    from ffm.training.env import obs_layout
    stack = StackedDDPG(obs_layout().dim, 6, acfg, len(cfgs), seeds=[c.run.seed for c in cfgs])
    seeds = [Seed(cfg, k, out, stack) for k, (cfg, out) in enumerate(zip(cfgs, outs))]
    if resumes:
        for sd, r in zip(seeds, resumes):
            sd.load(r)
        torch.set_rng_state(resumes[0]["torch_rng"])
        np.random.set_state(resumes[0]["numpy_rng"])
        random.setstate(resumes[0]["python_rng"])
    stack.sync_normalization()
    stack.refresh_low()
    for sd in seeds:
        sd.refresh()
    pool = ThreadPoolExecutor(1, thread_name_prefix="ffm-learner") if acfg.overlap_updates else None
    pending = [None]
    losses = [None]

    def updates(batches):
        out = None
        for b in batches:
            out = stack.update(b)
        return out

    def settle():
        if pending[0] is not None:
            losses[0] = pending[0].result()
            pending[0] = None
        for sd in seeds:
            sd.refresh()

    def run_updates(n):
        if n <= 0:
            return
        per = [[sd.buffer.sample(acfg.batch_size) for _ in range(n)] for sd in seeds]
        batches = [tuple(torch.stack([per[k][i][j] for k in range(len(seeds))]) for j in range(5)) for i in range(n)]
        if pool is not None:
            settle()
        # agent.update = "native": the n updates of all K learners in one library call (StackedDDPG.prepare_updates)
        prepared = stack.prepare_updates(batches)
        work = prepared if prepared is not None else (lambda: updates(batches))
        if pool is None:
            losses[0] = work()
        else:
            pending[0] = pool.submit(work)

    t_start = time.perf_counter()
    wall = lambda sd: sd.wall_before + time.perf_counter() - t_start  # noqa: E731
    s0 = seeds[0]
    bar = tqdm(total=run.total_steps * len(seeds), initial=min(s0.global_step, run.total_steps) * len(seeds),
               unit="step", dynamic_ncols=True, disable=args.no_progress, mininterval=1.0,
               desc=f"ddpg x{len(seeds)} " + ",".join(sorted({Path(sd.cfg.source).stem for sd in seeds})))
    while s0.global_step < run.total_steps:
        obs = [sd.env.reset([episode_seed(sd.cfg.run.seed, sd.episode + i) for i in range(run.n_envs)]) for sd in seeds]
        for sd in seeds:
            sd.noise.reset()
        done = False
        while not done:
            sigma_now = s0.noise.sigma(s0.global_step)
            for k, sd in enumerate(seeds):
                action = np.clip(sd.act(obs[k]) + sd.noise.sample(sd.global_step), -1.0, 1.0).astype(np.float32)
                next_obs, reward, done, info = sd.env.step(action)
                terminal = np.full(run.n_envs, float(done and acfg.timeout_is_terminal), np.float32)
                sd.buffer.add(obs[k], info["executed_action"], reward, next_obs, terminal, info)
                obs[k] = next_obs
                sd.global_step += run.n_envs
            bar.update(run.n_envs * len(seeds))
            if s0.global_step >= acfg.learning_starts:
                if not s0.normalized:
                    for sd in seeds:
                        sd.normalize()
                        sd.refresh()
                    stack.sync_normalization()
                s0.update_debt += run.n_envs * acfg.updates_per_step
                n_updates = 0
                while s0.update_debt >= 1.0:
                    n_updates += 1
                    s0.update_debt -= 1.0
                for sd in seeds[1:]:
                    sd.update_debt = s0.update_debt
                run_updates(n_updates)
        settle()
        for k, sd in enumerate(seeds):
            if losses[0] is not None:
                sd.last_losses = {"critic_loss": losses[0]["critic_loss"][k].item(),
                                  "actor_loss": losses[0]["actor_loss"][k].item()}
            for i in range(run.n_envs):
                s = sd.env.episode_summary(i)
                sd.metrics_rows.append({"episode": sd.episode + i, "global_step": sd.global_step,
                                        "wall_s": round(wall(sd), 2), **{f: s[f] for f in METRIC_FIELDS if f in s},
                                        "exploration_sigma": round(sigma_now, 4), **sd.last_losses})
        prev_episode = s0.episode
        for sd in seeds:
            sd.episode += run.n_envs
        episode = s0.episode
        line = []
        for sd in seeds:
            if sd.eval_env is not None and episode // run.eval_every_episodes > prev_episode // run.eval_every_episodes:
                ev = greedy_episode(sd.learner, sd.eval_env, [episode_seed(sd.cfg.run.seed + 10_000, episode)])[0]
                ev_row = {"episode": episode, "global_step": sd.global_step, "wall_s": round(wall(sd), 2),
                          **{f: ev[f] for f in EVAL_FIELDS if f in ev}, "captured_and_held": captured_and_held(ev)}
                sd.eval_rows.append(ev_row)
                if better(sd.best_eval, ev_row):
                    sd.best_eval = ev_row
                    save_checkpoint(sd.out / "best.pt", sd.learner, sd.cfg, sd.env.lay, episode, sd.global_step,
                                    extra={"eval_min_d": f"{ev['min_d']:.4f}"})
                if ev_row["captured_and_held"] and sd.first_success is None:
                    sd.first_success = ev_row
                line.append(f"{sd.label}: eval min d {ev['min_d']:.3f}")
        if episode // run.checkpoint_every_episodes > prev_episode // run.checkpoint_every_episodes \
                or s0.global_step >= run.total_steps:
            for sd in seeds:
                sd.checkpoint(wall(sd))
            last = [np.mean([r["return"] for r in sd.metrics_rows[-run.n_envs:]]) for sd in seeds]
            msg = f"[{wall(s0):8.1f}s] checkpoint: episode {episode} step {s0.global_step} per seed: return " + \
                ", ".join(f"{x:.0f}" for x in last) + ("; " + "; ".join(line) if line else "")
            print(msg, flush=True) if args.no_progress else tqdm.write(msg)
        if args.stop_after_episodes is not None and episode >= args.stop_after_episodes:
            break
    bar.close()
    settle()
    if pool is not None:
        pool.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
