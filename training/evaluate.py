"""Evaluate a checkpoint: `python -m ffm.training.evaluate CKPT [--config C] [--noise on|off] [--seeds N] --out DIR`.

Runs the greedy actor (no exploration noise) for N seeds at the FLIGHT-DEFAULT substep (ffsim
default_substep(), 0.025 ms), whatever substep the policy was trained at, all N simulators in one
ffsim.step_many call. Seeds change the sensor noise (when on) and, with a randomized scenario, the scenario.
Prints a table and writes DIR/eval.json (per-episode and aggregate metrics), DIR/episode_<seed>.png
(paper Fig. 6: d and theta vs time with the thresholds, joint torques; plus sum qdot^2 and clearances)
and DIR/trace_<seed>.npz (the time series).

Metrics per episode: min d, min theta, time to capture (first step with d < d0 and theta < theta0),
fraction of the time after first entry spent in the capture region, in capture at the end,
captured-and-held (entered, >= 90 % of the time after entry inside, inside at the end), peak sum(qdot^2),
min geometric obstacle clearance, self-collision steps (geometric clearance < 0), penalty steps, and
safe-action steps (observation out of the runtime's plausible range: the runtime would command zero torque,
and so does the environment).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import torch

from ffm.export import ffm_checkpoint
from ffm import sim as ffsim
from ffm.fileio import WriteError, atomic_write_json, atomic_write_via, ensure_dir
from ffm.training import config as config_mod
from ffm.training.env import FFMBatchEnv, captured_and_held, obs_layout
from ffm.training.plots import episode_figure

TABLE = [("seed", "{:>6}"), ("return", "{:>8.1f}"), ("min_d", "{:>7.3f}"), ("min_theta_deg", "{:>9.2f}"),
         ("time_to_capture_s", "{:>8.2f}"), ("capture_fraction_after_entry", "{:>6.2f}"),
         ("captured_and_held", "{:>5}"), ("peak_qdot_sq", "{:>9.1f}"), ("min_obstacle_clearance", "{:>8.3f}"),
         ("self_collision_steps", "{:>6}"), ("safe_action_steps", "{:>6}")]
HEAD = ["seed", "return", "min d", "min th deg", "t cap s", "frac", "held", "peak qd^2", "obst clr", "selfcol",
        "safe"]


def run_episodes(actor, cfg, seeds, noise_on, max_substep=None, threads=2):
    """Greedy episodes, one simulator per seed. Returns (summaries, traces)."""
    sub = ffsim.default_substep() if max_substep is None else max_substep
    env = FFMBatchEnv.from_config(cfg, n=len(seeds), max_substep=sub, noise_on=noise_on,
                      sim_threads=threads)
    obs = env.reset(seeds)
    keys = ("d", "theta_deg", "qdot_sq", "obstacle_clearance", "self_clearance")
    trace = {k: [] for k in keys + ("torque", "t")}
    done = False
    with torch.no_grad():
        while not done:
            action = actor(torch.from_numpy(obs)).numpy()
            obs, _, done, info = env.step(action)
            for k in keys:
                trace[k].append(info[k].copy())
            trace["torque"].append(info["torque"].copy())
            trace["t"].append(env.sims[0].state().sim_time)
    summaries = []
    for i, s in enumerate(seeds):
        summ = env.episode_summary(i)
        summ["seed"] = int(s)
        summ["captured_and_held"] = captured_and_held(summ)
        summaries.append(summ)
    traces = [{"t": np.array(trace["t"]), **{k: np.array(trace[k])[:, i] for k in keys},
               "torque": np.array(trace["torque"])[:, i, :]} for i in range(len(seeds))]
    return summaries, traces, sub


def aggregate(summaries):
    def stat(k):
        v = np.array([s[k] for s in summaries], float)
        f = v[np.isfinite(v)]
        return {"mean": float(f.mean()) if f.size else None, "min": float(f.min()) if f.size else None,
                "max": float(f.max()) if f.size else None, "n_finite": int(f.size)}
    keys = ["return", "min_d", "min_theta_deg", "time_to_capture_s", "capture_fraction_after_entry",
            "time_in_capture_s", "peak_qdot_sq", "min_obstacle_clearance", "self_collision_steps", "collision_steps",
            "safe_action_steps"]
    out = {k: stat(k) for k in keys}
    out["episodes"] = len(summaries)
    out["success_rate"] = float(np.mean([s["captured_and_held"] for s in summaries]))
    out["entered_rate"] = float(np.mean([math.isfinite(s["time_to_capture_s"]) for s in summaries]))
    out["self_collision_free_rate"] = float(np.mean([s["self_collision_steps"] == 0 for s in summaries]))
    out["obstacle_collision_free_rate"] = float(np.mean([s["obstacle_collision_steps"] == 0 for s in summaries]))
    return out


def format_table(summaries) -> str:
    lines = ["  ".join(f"{h:>{len(fmt.format(summaries[0][k]) if summaries else h)}}" for h, (k, fmt) in zip(HEAD, TABLE))]
    for s in summaries:
        lines.append("  ".join(fmt.format(s[k] if not isinstance(s[k], bool) else ("yes" if s[k] else "no"))
                               for k, fmt in TABLE))
    return "\n".join(lines)


def _json_safe(x):
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return _json_safe(x.item())
    return x


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ffm.training.evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", help="an ffm checkpoint (.pt), e.g. runs/case1-seed0/best.pt")
    p.add_argument("--config", help="TOML config for the environment and reward (default: the checkpoint's own)")
    p.add_argument("--noise", choices=["on", "off", "config"], default="config",
                   help="sensor noise: on, off, or as the config says (default)")
    p.add_argument("--seeds", type=int, default=5, help="number of seeds (episodes), default 5")
    p.add_argument("--seed0", type=int, default=0, help="first seed (seeds seed0 .. seed0+N-1)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a config value (e.g. env.scenario=\"random\")")
    p.add_argument("--out", help="directory for eval.json, plots and traces (default: next to the checkpoint)")
    p.add_argument("--plots", type=int, default=3, help="how many episodes to plot (default 3)")
    p.add_argument("--threads", type=int, default=2, help="simulator threads (default 2)")
    p.add_argument("--compare-train-substep", action="store_true",
                   help="also run the same seeds at the training substep and report the difference (what the "
                        "coarse training substep costs); the main results stay at the flight default")
    a = p.parse_args(argv)
    for name, v, lo, hi in (("--seeds", a.seeds, 1, 100_000), ("--seed0", a.seed0, 0, 2**31 - 1),
                            ("--plots", a.plots, 0, 100_000), ("--threads", a.threads, 1, 1024)):
        if not lo <= v <= hi:
            p.error(f"{name} {v}: must be in [{lo}, {hi}]")

    torch.set_num_threads(1)
    lay = obs_layout()
    try:
        ck = ffm_checkpoint.load(a.checkpoint, expect_layout=(lay.version, lay.hash), expect_dims=(lay.dim, 6))
    except ffm_checkpoint.CheckpointError as e:
        sys.exit(f"checkpoint error: {e}")
    try:
        if a.config:
            cfg = config_mod.load(a.config, a.set)
        elif ck["config"].get("algo") == "dagger":   # an imitation run's config says how it was taught, not the task
            sys.exit(f"config error: {a.checkpoint} was trained by imitation (training/imitation.py): its config is not "
                     "a training config; give the task with --config (e.g. training/configs/random.toml)")
        else:
            cfg = config_mod.from_checkpoint_dict(ck["config"], a.set)
    except (config_mod.ConfigError, KeyError, ValueError) as e:
        sys.exit(f"config error: {e}")
    # what the actor's outputs command is the checkpoint's, whatever the config says: a joint-rate actor flies
    # through the C rate loop (training/rate_loop.py), as ffm-flight's mlp-rate flies it
    cfg.env.action = ffm_checkpoint.action_of(ck)
    if cfg.env.action == "joint_rate_residual":   # its rad/s per unit are the checkpoint's, as C reads the header's
        scale = [float(x) for x in ck["action_scale"]]
        if len(set(scale)) != 1:
            sys.exit(f"{a.checkpoint}: a residual's action_scale must be one value for every joint ([env].residual_scale), "
                     f"got {scale}")
        cfg.env.residual_scale = scale[0]
    out = Path(a.out) if a.out else Path(a.checkpoint).with_suffix("").parent / f"eval-{Path(a.checkpoint).stem}"
    try:
        ensure_dir(out)                   # before the episodes: a bad --out fails now, not after the work
        return _evaluate(a, ck, cfg, out)
    except WriteError as e:
        sys.exit(f"evaluate: {e}")


def _evaluate(a, ck, cfg, out):
    noise_on = cfg.env.noise_on if a.noise == "config" else a.noise == "on"
    actor = ffm_checkpoint.actor_from_checkpoint(ck)
    seeds = list(range(a.seed0, a.seed0 + a.seeds))
    summaries, traces, sub = run_episodes(actor, cfg, seeds, noise_on, threads=a.threads)

    agg = aggregate(summaries)
    report = {"checkpoint": str(a.checkpoint), "provenance": ck["provenance"], "config_source": cfg.source,
              "noise_on": noise_on, "substep_s": sub, "trained_substep_s": cfg.env.max_substep,
              "scenario": cfg.env.scenario, "seeds": seeds, "aggregate": agg, "episodes": summaries}
    if a.compare_train_substep:
        coarse, _, _ = run_episodes(actor, cfg, seeds, noise_on, max_substep=cfg.env.max_substep, threads=a.threads)
        agg_c = aggregate(coarse)
        diff = {k: {"flight": agg[k]["mean"], "train_substep": agg_c[k]["mean"]}
                for k in ("return", "min_d", "min_theta_deg", "time_to_capture_s", "time_in_capture_s")}
        diff["success_rate"] = {"flight": agg["success_rate"], "train_substep": agg_c["success_rate"]}
        diff["max_abs_min_d_difference_m"] = float(max(abs(x["min_d"] - y["min_d"]) for x, y in zip(summaries, coarse)))
        report["train_substep_comparison"] = {"episodes": coarse, "mean": diff}
    atomic_write_json(out / "eval.json", _json_safe(report), indent=2)
    for s, tr in list(zip(summaries, traces))[:a.plots]:
        episode_figure(tr, out / f"episode_{s['seed']}.png", d0=cfg.reward.d0, theta0_deg=cfg.reward.theta0_deg,
                       title=f"{Path(a.checkpoint).name}, seed {s['seed']}, noise {'on' if noise_on else 'off'}, "
                             f"substep {sub * 1e3:g} ms")
        atomic_write_via(out / f"trace_{s['seed']}.npz", lambda tmp, tr=tr: np.savez_compressed(tmp, **tr),
                         suffix=".npz")
    print(f"{a.checkpoint}: {len(seeds)} episodes, noise {'on' if noise_on else 'off'}, substep {sub * 1e3:g} ms "
          f"(trained at {cfg.env.max_substep * 1e3:g} ms), scenario {cfg.env.scenario}")
    print(format_table(summaries))
    print(f"success (captured and held) {agg['success_rate']:.0%}, entered {agg['entered_rate']:.0%}, "
          f"mean min d {agg['min_d']['mean']:.3f} m, mean min theta {agg['min_theta_deg']['mean']:.2f} deg, "
          f"self-collision-free {agg['self_collision_free_rate']:.0%}")
    if a.compare_train_substep:
        d = report["train_substep_comparison"]["mean"]
        print(f"at the training substep {cfg.env.max_substep * 1e3:g} ms instead: mean min d "
              f"{d['min_d']['train_substep']:.3f} m (flight {d['min_d']['flight']:.3f}), success "
              f"{d['success_rate']['train_substep']:.0%} (flight {d['success_rate']['flight']:.0%}), largest "
              f"per-episode min d difference {d['max_abs_min_d_difference_m'] * 1e3:.1f} mm")
    print(f"wrote {out}/eval.json and plots")
    return 0


if __name__ == "__main__":
    sys.exit(main())
