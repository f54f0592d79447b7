"""Train a policy: `python -m ffm.training.train --config training/configs/case1.toml --out runs/case1-seed0`.

Writes into --out:
  metrics.csv      one row per training episode (return, min d, min theta, time in capture region,
                   collisions, wall time, ...)
  eval.csv         one row per periodic greedy evaluation (flight-default substep)
  curve.png        episode return + moving average (paper Fig. 4) and min d
  checkpoint.pt    latest actor in the ffm checkpoint format (export/ffm_checkpoint.py): exportable
  best.pt          the greedy-evaluated best actor so far (captured-and-held first, then min d)
  resume.pt        critic, targets, optimizers, replay buffer, noise and RNG states: `--resume`
  config.json      the resolved config;  summary.json  totals and the first captured-and-held evaluation
Checkpoint and resume file are written together, atomically, every [run] checkpoint_every_episodes, so an
interruption loses at most that interval: `--resume` restarts at the last one and truncates the CSVs to it.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ffm.export import ffm_checkpoint
from ffm.fileio import WriteError, atomic_write_bytes
from ffm import sim as ffsim
from ffm.training import config as config_mod
from ffm.training.collect import Learner
from ffm.training.ddpg import ExplorationNoise
from ffm.training.env import FFMBatchEnv, captured_and_held
from ffm.training.her import make_buffer
from ffm.training.plots import training_curve, validation_curve

METRIC_FIELDS = ["episode", "global_step", "wall_s", "return", "min_d", "min_theta_deg", "time_in_capture_s",
                 "time_to_capture_s", "capture_fraction_after_entry", "collision_steps", "self_collision_steps",
                 "obstacle_collision_steps", "penalty_steps", "min_obstacle_clearance", "peak_qdot_sq",
                 "safe_action_steps", "exploration_sigma", "critic_loss", "actor_loss"]
VALIDATION_FIELDS = ["episode", "global_step", "wall_s", "n", "strict_success", "capture", "collision_episodes",
                     "safe_action_episodes", "median_capture_s", "median_strict_capture_s", "median_min_d"]
EVAL_FIELDS = ["episode", "global_step", "wall_s", "return", "min_d", "min_theta_deg", "time_in_capture_s",
               "time_to_capture_s", "capture_fraction_after_entry", "captured_and_held", "strict_success", "verdict",
               "collision_steps", "min_obstacle_clearance", "peak_qdot_sq", "safe_action_steps"]


def episode_seed(run_seed: int, episode: int) -> int:
    """Seed of training episode `episode` (sensor noise, random scenario): independent of n_envs and of
    resuming, so a resumed run replays the same episodes."""
    return int(np.random.SeedSequence([run_seed, episode]).generate_state(1, np.uint64)[0] >> 1)


def make_agent(cfg, obs_dim):
    """DDPG (agent.update = "autograd"), the fused DDPG (training/fused.py) or TD3."""
    from ffm.training.fused import make_agent as make
    try:
        return make(cfg.run.algo, obs_dim, 6, cfg.agent)
    except ValueError as e:
        sys.exit(f"config error: {e}")


def atomic_torch_save(obj, path: Path):
    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def atomic_write_text(path: Path, text: str):
    atomic_write_bytes(path, text.encode())


# The resume file holds only what torch.load(weights_only=True) accepts (tensors, numbers, strings, None,
# lists, dicts): loading it never runs code from the file. numpy arrays become tensors (uint32 via int64: torch
# has no general uint32), tuples and numpy scalars are tagged so that to_plain(x) -> from_plain gives x back
# bit for bit (the RNG states, the replay buffer).
_ND, _TUPLE = "__ndarray__", "__tuple__"


def to_plain(x):
    if isinstance(x, np.ndarray):
        a = np.ascontiguousarray(x)
        t = torch.from_numpy(a.astype(np.int64) if a.dtype == np.uint32 else a.copy())
        return {_ND: t, "dtype": a.dtype.str}
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, tuple):
        return {_TUPLE: [to_plain(v) for v in x]}
    if isinstance(x, list):
        return [to_plain(v) for v in x]
    if isinstance(x, dict):
        return {k: to_plain(v) for k, v in x.items()}
    return x


def from_plain(x):
    if isinstance(x, dict):
        if _ND in x:
            return x[_ND].numpy().astype(np.dtype(x["dtype"]), copy=True)
        if _TUPLE in x:
            return tuple(from_plain(v) for v in x[_TUPLE])
        return {k: from_plain(v) for k, v in x.items()}
    if isinstance(x, list):
        return [from_plain(v) for v in x]
    return x


RESUME_KEYS = ("agent", "buffer", "noise", "torch_rng", "numpy_rng", "python_rng", "episode", "global_step",
               "wall_s", "update_debt", "normalized", "best_eval", "first_success", "config")


class ResumeError(ValueError):
    """A resume file that is not one this trainer wrote; the message says why."""


def load_resume(path: Path) -> dict:
    """The resume file, loaded with weights_only=True: a pickle that names any callable (a crafted file
    that would run code) is refused before anything in it runs."""
    try:
        raw = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - torch raises UnpicklingError, RuntimeError, ... for a bad file
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ResumeError(f"{path}: refused: not a plain-data resume file (it is loaded without unpickling "
                          f"code; {type(e).__name__}: {first})") from None
    if not isinstance(raw, dict) or set(RESUME_KEYS) - set(raw):
        missing = sorted(set(RESUME_KEYS) - set(raw)) if isinstance(raw, dict) else list(RESUME_KEYS)
        raise ResumeError(f"{path}: not a resume file of this trainer (missing {', '.join(missing)})")
    return from_plain(raw)


def read_csv(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_csv(path: Path, fields, rows):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def save_checkpoint(path: Path, agent, cfg, lay, episode, global_step, extra=None):
    scale = ffm_checkpoint.DEFAULT_ACTION_SCALE
    if cfg.env.action != "torque":   # a joint-rate actor: its header flies with ffm-flight --controller mlp-rate
        from ffm.training.rate_loop import command_scale
        scale = command_scale(cfg.env)
    ck = ffm_checkpoint.make(
        agent.actor.mlp_state_dict(), agent.actor.obs_mean, agent.actor.obs_std, lay.version, lay.hash,
        config=cfg.to_dict(), action=cfg.env.action, action_scale=scale,
        provenance={"source": f"training/train.py {cfg.run.algo} episode {episode} step {global_step}",
                    "episodes": episode, "env_steps": global_step, **(extra or {})},
        training_state={"episode": episode, "global_step": global_step, "algo": cfg.run.algo})
    ffm_checkpoint.save(path, ck)


def greedy_episode(agent, env: FFMBatchEnv, seeds) -> list[dict]:
    """One noise-free episode per simulator of env; returns their summaries."""
    obs = env.reset(seeds)
    done = False
    while not done:
        obs, _, done, _ = env.step(agent.act(obs))
    return [env.episode_summary(i) for i in range(env.n)]


def validation_env(cfg, sim_threads) -> FFMBatchEnv:
    """One simulator per validation scenario (sim_ode/scenarios/validation/), at the training substep."""
    import dataclasses
    from ffm.training import scenarios
    files = scenarios.set_files("validation")
    if not files:
        raise ValueError("run.validation_every_episodes: no validation scenarios (sim_ode/scenarios/validation/)")
    env_cfg = dataclasses.replace(cfg.env, scenario="paper", scenario_file="")    # reset keeps the scenarios set
    env = FFMBatchEnv(env_cfg, cfg.reward, n=len(files), noise_on=cfg.run.eval_noise_on, sim_threads=sim_threads)
    env.scenarios = [ffsim.load_scenario_file(str(f)) for f in files]
    return env


def validation_pass(agent, env: FFMBatchEnv) -> dict:
    """The greedy actor over the validation set: the verdicts summarized (noise seed of scenario i = i)."""
    res = greedy_episode(agent, env, list(range(env.n)))
    cap = [r["paper_time_to_capture_s"] for r in res if r["paper_success"]]   # the verdict's, not the reward's region
    strict = [r["strict_time_to_capture_s"] for r in res if r["strict_success"]]
    med = lambda v: round(float(np.median(v)), 3) if v else float("nan")  # noqa: E731
    return {"n": len(res), "strict_success": sum(r["strict_success"] for r in res) / len(res),
            "capture": sum(r["paper_success"] for r in res) / len(res),
            "collision_episodes": sum(r["collision_steps"] > 0 for r in res),
            "safe_action_episodes": sum(r["safe_action_steps"] > 0 for r in res),
            "median_capture_s": med(cap), "median_strict_capture_s": med(strict),
            "median_min_d": round(float(np.median([r["min_d"] for r in res])), 4)}


def better(a: dict | None, b: dict) -> bool:
    """Is evaluation b better than a? Captured-and-held first, then time in capture, then min d."""
    if a is None:
        return True
    key = lambda r: (bool(r["captured_and_held"]), float(r["time_in_capture_s"]), -float(r["min_d"]))  # noqa: E731
    return key(b) > key(a)


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m ffm.training.train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", help="TOML config (training/configs/case1.toml ...); with --resume the config "
                   "stored in the run's resume.pt is used (plus any --set) and this is ignored")
    p.add_argument("--out", required=True, help="run directory (created); runs/ is git-ignored")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a config value, e.g. --set run.total_steps=20000 --set env.max_substep=2e-4")
    p.add_argument("--total-steps", type=int, help="shortcut for --set run.total_steps=N (also extends a resumed run)")
    p.add_argument("--seed", type=int, help="shortcut for --set run.seed=N")
    p.add_argument("--init-actor", metavar="CKPT", help="start the actor (and its normalization) from this "
                   "checkpoint, e.g. the imitation run's; pair it with agent.critic_warmup_updates")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (log lines per checkpoint instead)")
    p.add_argument("--stop-after-episodes", type=int, help=argparse.SUPPRESS)  # tests: simulate an interruption
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    out = Path(args.out)
    resume_path = out / "resume.pt"
    overrides = list(args.set)
    if args.total_steps is not None:
        overrides.append(f"run.total_steps={args.total_steps}")
    if args.seed is not None:
        overrides.append(f"run.seed={args.seed}")

    # Everything the run is told is checked here, before any work and before anything is written.
    resume = None
    if args.resume:
        if not resume_path.exists():
            sys.exit(f"--resume: {resume_path} not found (no checkpoint was written yet?)")
        try:
            resume = load_resume(resume_path)
            cfg = config_mod.from_checkpoint_dict(resume["config"], overrides)
        except ResumeError as e:
            sys.exit(f"--resume: {e}")
        except config_mod.ConfigError as e:
            sys.exit(f"config error: {e}")
        for k in ("episode", "global_step"):
            if not isinstance(resume[k], int) or isinstance(resume[k], bool) or resume[k] < 0:
                sys.exit(f"--resume: {resume_path}: {k} = {resume[k]!r} is not a count")
    else:
        if not args.config:
            sys.exit("--config is required (unless --resume)")
        try:
            cfg = config_mod.load(args.config, overrides)
        except config_mod.ConfigError as e:
            sys.exit(f"config error: {e}")
        if resume_path.exists():
            sys.exit(f"{out} already holds a run (resume.pt): use --resume, or another --out")
    if args.stop_after_episodes is not None and args.stop_after_episodes < 1:
        sys.exit(f"--stop-after-episodes {args.stop_after_episodes}: must be >= 1")
    init = None
    if args.init_actor and resume is None:
        from ffm import obs as ffm_obs
        lay0 = ffm_obs.ObsLayout()
        try:
            init = ffm_checkpoint.load(args.init_actor, expect_layout=(lay0.version, lay0.hash))
        except ffm_checkpoint.CheckpointError as e:
            sys.exit(f"--init-actor {args.init_actor}: {e}")
        if ffm_checkpoint.action_of(init) != cfg.env.action:   # its outputs mean something else in this env
            sys.exit(f"--init-actor {args.init_actor}: its outputs command {ffm_checkpoint.action_of(init)}, the config's "
                     f"[env].action is {cfg.env.action!r} (--set env.action={ffm_checkpoint.action_of(init)})")
    try:
        return _train(args, cfg, out, resume_path, resume, init)
    except WriteError as e:
        sys.exit(f"train: {e}")


def _train(args, cfg, out, resume_path, resume, init):
    run, acfg = cfg.run, cfg.agent
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise WriteError(f"{out}: cannot create the run directory: {e.strerror or e}") from None
    atomic_write_text(out / "config.json", json.dumps(cfg.to_dict(), indent=2, sort_keys=True))

    # Threads: measured in docs/training.md; on 2 shared cores more torch threads only add contention.
    torch.set_num_threads(run.torch_threads)
    torch.manual_seed(run.seed)
    np.random.seed(run.seed)
    random.seed(run.seed)

    env = FFMBatchEnv.from_config(cfg, n=run.n_envs, sim_threads=run.sim_threads)
    flight_substep = ffsim.default_substep()
    eval_env = FFMBatchEnv.from_config(cfg, n=1, max_substep=flight_substep,
                           noise_on=run.eval_noise_on, sim_threads=1) if run.eval_every_episodes > 0 else None
    val_env = validation_env(cfg, run.sim_threads) if run.validation_every_episodes > 0 else None
    lay = env.lay
    agent = make_agent(cfg, lay.dim)
    buffer = make_buffer(cfg, lay, 6, seed=run.seed + 1)
    noise = ExplorationNoise(acfg, run.n_envs, 6, seed=run.seed + 2)
    # agent.overlap_updates: the updates run in a thread beside the next env step (training/collect.py).
    learner = Learner(agent, buffer, acfg.batch_size, overlap=acfg.overlap_updates)

    episode, global_step, wall_before, update_debt, normalized = 0, 0, 0.0, 0.0, False
    best_eval, first_success = None, None
    metrics_rows, eval_rows = read_csv(out / "metrics.csv"), read_csv(out / "eval.csv")
    val_rows = read_csv(out / "validation.csv")
    if resume is not None:
        agent.load_state_dict(resume["agent"])
        buffer.load_state_dict(resume["buffer"])
        noise.load_state_dict(resume["noise"])
        torch.set_rng_state(resume["torch_rng"])
        np.random.set_state(resume["numpy_rng"])
        random.setstate(resume["python_rng"])
        episode, global_step, wall_before = resume["episode"], resume["global_step"], resume["wall_s"]
        update_debt, normalized = resume["update_debt"], resume["normalized"]
        best_eval, first_success = resume["best_eval"], resume["first_success"]
        # Rows written after the checkpoint belong to the lost interval: drop them (they are replayed).
        metrics_rows = [r for r in metrics_rows if int(r["episode"]) < episode]
        eval_rows = [r for r in eval_rows if int(r["episode"]) <= episode]
        val_rows = [r for r in val_rows if int(r["episode"]) <= episode]
    else:
        metrics_rows, eval_rows, val_rows = [], [], []
        if init is not None:
            for net in (agent.actor, agent.actor_target):
                net.load_state_dict({**net.state_dict(), **init["actor"]})
            agent.set_normalization(init["obs_mean"].numpy(), init["obs_std"].numpy())
            agent.set_anchor()
            normalized = True   # keep the actor's normalization: the warm-start is only valid with it

    learner.refresh()       # the behaviour actor of overlap_updates <- the loaded or initial actor
    t_start = time.perf_counter()
    wall = lambda: wall_before + time.perf_counter() - t_start  # noqa: E731
    last_losses = {"critic_loss": float("nan"), "actor_loss": float("nan")}
    bar = tqdm(total=run.total_steps, initial=min(global_step, run.total_steps), unit="step", dynamic_ncols=True,
               disable=args.no_progress, mininterval=1.0, desc=f"{run.algo} {Path(cfg.source).stem}")

    def checkpoint():
        save_checkpoint(out / "checkpoint.pt", agent, cfg, lay, episode, global_step)
        # The resume file is written after the checkpoint: if the process dies between the two, the older
        # resume file is still consistent with itself (it just loses one more interval).
        atomic_torch_save(to_plain({
            "agent": agent.state_dict(), "buffer": buffer.state_dict(), "noise": noise.state_dict(),
            "torch_rng": torch.get_rng_state(), "numpy_rng": np.random.get_state(), "python_rng": random.getstate(),
            "episode": episode, "global_step": global_step, "wall_s": wall(), "update_debt": update_debt,
            "normalized": normalized, "best_eval": best_eval, "first_success": first_success,
            "config": cfg.to_dict()}), resume_path)
        write_csv(out / "metrics.csv", METRIC_FIELDS, metrics_rows)
        write_csv(out / "eval.csv", EVAL_FIELDS, eval_rows)
        if val_rows:
            write_csv(out / "validation.csv", VALIDATION_FIELDS, val_rows)
            validation_curve(val_rows, out / "validation.png",
                             title=f"{Path(cfg.source).stem}: {run.algo}, seed {run.seed}: greedy actor on the "
                                   f"validation set")
        if metrics_rows:
            training_curve(metrics_rows, out / "curve.png", d0=cfg.reward.d0, eval_rows=eval_rows,
                           title=f"{Path(cfg.source).stem}: {run.algo}, seed {run.seed}, {global_step} steps")
        summary = {"episodes": episode, "env_steps": global_step, "wall_s": round(wall(), 1),
                   "updates": agent.updates, "best_eval": best_eval, "first_captured_and_held": first_success,
                   "best_min_d_training": min((float(r["min_d"]) for r in metrics_rows), default=None),
                   "train_substep_s": cfg.env.max_substep, "eval_substep_s": flight_substep,
                   "validation_last": val_rows[-1] if val_rows else None,
                   "validation_best_strict": max((float(r["strict_success"]) for r in val_rows), default=None)}
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))

    stop_at = args.stop_after_episodes
    while global_step < run.total_steps:
        seeds = [episode_seed(run.seed, episode + i) for i in range(run.n_envs)]
        obs = env.reset(seeds)
        noise.reset()
        done = False
        while not done:
            sigma_now = noise.sigma(global_step)
            action = np.clip(learner.act(obs) + noise.sample(global_step), -1.0, 1.0).astype(np.float32)
            next_obs, reward, done, info = env.step(action)
            terminal = np.full(run.n_envs, float(done and acfg.timeout_is_terminal), np.float32)
            # The executed action: zero where the runtime's safe action replaced the policy's.
            buffer.add(obs, info["executed_action"], reward, next_obs, terminal, info)
            obs = next_obs
            global_step += run.n_envs
            bar.update(run.n_envs)
            if global_step >= acfg.learning_starts:
                if not normalized:
                    # Fix the normalization once, from everything collected so far (the warm-up).
                    data = buffer.normalization_data()
                    agent.set_normalization(data.mean(0), np.maximum(data.std(0), acfg.obs_std_floor))
                    learner.refresh()
                    normalized = True
                update_debt += run.n_envs * acfg.updates_per_step
                n_updates = 0
                while update_debt >= 1.0:
                    n_updates += 1
                    update_debt -= 1.0
                learner.run(n_updates)      # inline, or in the thread while the next step is simulated
                last_losses = learner.last_losses
        learner.settle()                    # no update in flight past an episode's end
        last_losses = learner.last_losses
        for i in range(run.n_envs):
            s = env.episode_summary(i)
            metrics_rows.append({"episode": episode + i, "global_step": global_step, "wall_s": round(wall(), 2),
                                 **{k: s[k] for k in METRIC_FIELDS if k in s},
                                 "exploration_sigma": round(sigma_now, 4), **last_losses})
        prev_episode, episode = episode, episode + run.n_envs
        last = metrics_rows[-run.n_envs:]
        postfix = {"ep": episode, "ret": f"{np.mean([r['return'] for r in last]):.0f}",
                   "min_d": f"{min(r['min_d'] for r in last):.3f}",
                   "t_cap": f"{max(r['time_in_capture_s'] for r in last):.1f}s"}
        if eval_env is not None and episode // run.eval_every_episodes > prev_episode // run.eval_every_episodes:
            ev = greedy_episode(agent, eval_env, [episode_seed(run.seed + 10_000, episode)])[0]
            ev_row = {"episode": episode, "global_step": global_step, "wall_s": round(wall(), 2),
                      **{k: ev[k] for k in EVAL_FIELDS if k in ev}, "captured_and_held": captured_and_held(ev)}
            eval_rows.append(ev_row)
            if better(best_eval, ev_row):
                best_eval = ev_row
                save_checkpoint(out / "best.pt", agent, cfg, lay, episode, global_step,
                                extra={"eval_min_d": f"{ev['min_d']:.4f}"})
            if ev_row["captured_and_held"] and first_success is None:
                first_success = ev_row
            postfix["eval_d"] = f"{ev['min_d']:.3f}"
            postfix["held"] = "yes" if ev_row["captured_and_held"] else "no"
        if val_env is not None and \
                episode // run.validation_every_episodes > prev_episode // run.validation_every_episodes:
            v = validation_pass(agent, val_env)
            rank = lambda r: (float(r["strict_success"]), float(r["capture"]), -int(r["collision_episodes"]))  # noqa: E731
            if not val_rows or rank(v) > max(rank(r) for r in val_rows):    # model selection on the validation set
                save_checkpoint(out / "best_validation.pt", agent, cfg, lay, episode, global_step,
                                extra={"validation_strict": f"{v['strict_success']:.4f}",
                                       "validation_capture": f"{v['capture']:.4f}"})
            val_rows.append({"episode": episode, "global_step": global_step, "wall_s": round(wall(), 2), **v})
            postfix["val_strict"] = f"{100 * v['strict_success']:.0f}%"
            postfix["val_capture"] = f"{100 * v['capture']:.0f}%"
        bar.set_postfix(postfix)
        if episode // run.checkpoint_every_episodes > prev_episode // run.checkpoint_every_episodes \
                or global_step >= run.total_steps:
            checkpoint()
            line = f"[{wall():8.1f}s] checkpoint: episode {episode} step {global_step}: " + \
                ", ".join(f"{k} {v}" for k, v in postfix.items())
            print(line, flush=True) if args.no_progress else tqdm.write(line)
        if stop_at is not None and episode >= stop_at:
            break
    bar.close()
    learner.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
