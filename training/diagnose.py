"""Why a DDPG run does (not) learn, from evidence: `python -m ffm.training.diagnose RUN_DIR [--episodes N] [--out DIR]`.

Loads a train.py run folder's resume.pt (actor, critic, replay buffer, config; torch.load(weights_only=True)
through train.load_resume, never unpickled), flies N greedy and N noisy episodes in the run's own training
environment (its config, substep and reward: training/env.py and training/reward.py, not a copy), and
measures four things:

  Q scale        Q(s_t, mu(s_t)) against the realised discounted return-to-go G_t along the greedy episodes
                 (bias, correlation), and Q(s, a) on replay samples against their n-step returns
                 sum_k gamma^k r_{t+k} + gamma^n Q(s_{t+n}, mu(s_{t+n}));
  saturation     the share of actions with |a| > 0.99 of the bound per joint, the pre-tanh magnitudes, the
                 tanh gradient 1 - mu^2 the actor's update passes through, the time the torques sit at the limits;
  noise scale    the run's exploration noise now (sigma at its step, OU stationary std, measured std and lag-1
                 correlation, correlation time against the episode) against the action range and against
                 the spread of the greedy actions over states;
  reward terms   each term of reward.reward_terms per step and per episode (greedy, noisy), the replay buffer's
                 rewards (a reward > 0 can only come from a capture bonus r1/r2: every other term is <= 0), and
                 over the whole run (metrics.csv) how many training episodes ever reached d < d0.

Writes into --out (default RUN_DIR/diagnosis): report.md (the tables), diagnosis.json (every number),
diagnosis.png (one figure). Episode return-to-go: the run bootstraps its last step (timeout_is_terminal =
false), so G_t is reported two ways: the plain sum to the end over the steps whose truncated tail weighs
gamma^(T-t) <= 0.05, and bootstrapped at T with the critic's own Q(s_T, mu(s_T)) over all steps.
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ffm.export import ffm_checkpoint
from ffm.fileio import WriteError, atomic_write_json, atomic_write_text, ensure_dir
from ffm.training import config as config_mod
from ffm.training.ddpg import Critic, ExplorationNoise
from ffm.training.env import FFMBatchEnv, obs_layout
from ffm.training.train import ResumeError, episode_seed, load_resume, read_csv

TERMS = ("distance", "orientation", "r_d", "r_theta", "p_l", "p_Ob", "p_j", "p_fault")
"""reward.reward_terms' terms (what env.step's info carries), in the report's order."""
SATURATION = 0.99
"""|a| above this share of the bound counts as saturated."""
TRUNCATION_WEIGHT = 0.05
"""The plain return-to-go is compared only where the cut-off tail weighs gamma^(T-t) <= this."""


class DiagnoseError(ValueError):
    """A run folder this tool cannot read; the message names the file and what is wrong."""


@dataclass
class Run:
    path: Path
    cfg: config_mod.Config
    actor: ffm_checkpoint.Actor
    critic: Critic
    buffer: dict
    global_step: int
    episode: int
    metrics: list = field(default_factory=list)


def load_run(run_dir) -> Run:
    """The run's config, actor, critic and replay buffer from RUN_DIR/resume.pt (weights_only load)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise DiagnoseError(f"{run_dir}: not a directory (give a train.py run folder)")
    path = run_dir / "resume.pt"
    if not path.is_file():
        raise DiagnoseError(f"{path}: not found (the critic and the replay buffer are in a train.py run's resume.pt)")
    try:
        r = load_resume(path)
    except ResumeError as e:
        raise DiagnoseError(str(e)) from None
    try:
        cfg = config_mod.from_checkpoint_dict(r["config"])
    except config_mod.ConfigError as e:
        raise DiagnoseError(f"{path}: config: {e}") from None
    agent, buf = r["agent"], r["buffer"]
    for key in ("actor", "critic"):
        if not isinstance(agent, dict) or not isinstance(agent.get(key), dict):
            raise DiagnoseError(f"{path}: agent.{key}: missing (not a DDPG/TD3 resume file)")
    lay = obs_layout()
    hidden = tuple(cfg.agent.hidden_sizes)
    actor, critic = ffm_checkpoint.Actor(lay.dim, hidden, 6), Critic(lay.dim, 6, hidden)
    for key, net in (("actor", actor), ("critic", critic)):
        try:
            net.load_state_dict(agent[key])
        except (RuntimeError, KeyError, TypeError) as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise DiagnoseError(f"{path}: agent.{key}: does not fit a {lay.dim}-{hidden}-6 network ({first})") from None
        net.eval()
    for key in ("obs", "act", "rew", "next_obs", "done", "size", "pos"):
        if not isinstance(buf, dict) or key not in buf:
            raise DiagnoseError(f"{path}: buffer.{key}: missing")
    n = int(buf["size"])
    if n < 1 or buf["obs"].shape != (n, lay.dim) or buf["act"].shape != (n, 6) or buf["rew"].shape != (n,):
        raise DiagnoseError(f"{path}: buffer: shapes obs {buf['obs'].shape}, act {buf['act'].shape}, rew "
                            f"{buf['rew'].shape} for size {n}: not a {lay.dim}-observation, 6-action buffer")
    return Run(run_dir, cfg, actor, critic, buf, int(r["global_step"]), int(r["episode"]),
               read_csv(run_dir / "metrics.csv"))


@torch.no_grad()
def preactivation(actor: ffm_checkpoint.Actor, obs) -> np.ndarray:
    """The actor's output before its tanh (mu = tanh(u)), (n, 6)."""
    x = (torch.as_tensor(np.asarray(obs, np.float32)) - actor.obs_mean) / actor.obs_std
    return actor.l3(torch.relu(actor.l2(torch.relu(actor.l1(x))))).numpy()


@torch.no_grad()
def q_value(critic: Critic, obs, act) -> np.ndarray:
    return critic(torch.as_tensor(np.asarray(obs, np.float32)), torch.as_tensor(np.asarray(act, np.float32))).numpy()


def return_to_go(rewards, gamma: float, bootstrap=None) -> np.ndarray:
    """G_t = sum_{k >= t} gamma^(k - t) r_k (+ gamma^(T - t) bootstrap), rewards (T, ...) -> (T, ...)."""
    r = np.asarray(rewards, float)
    g = np.zeros_like(r)
    acc = np.zeros(r.shape[1:]) if bootstrap is None else np.asarray(bootstrap, float).copy()
    for t in range(len(r) - 1, -1, -1):
        acc = r[t] + gamma * acc
        g[t] = acc
    return g


def saturation(actions, threshold: float = SATURATION) -> np.ndarray:
    """Per joint, the share of actions with |a| > threshold (actions (..., 6) in units of the bound)."""
    a = np.abs(np.asarray(actions, float)).reshape(-1, np.shape(actions)[-1])
    return (a > threshold).mean(axis=0)


def compare(q, g) -> dict:
    """Q against a realised return: bias (mean Q - G), relative bias, correlation, means."""
    q, g = np.asarray(q, float).ravel(), np.asarray(g, float).ravel()
    corr = float(np.corrcoef(q, g)[0, 1]) if len(q) > 1 and q.std() > 0 and g.std() > 0 else float("nan")
    return {"n": int(len(q)), "mean_q": float(q.mean()), "mean_g": float(g.mean()), "bias": float((q - g).mean()),
            "relative_bias": float((q - g).mean() / max(abs(g.mean()), 1e-9)), "corr": corr,
            "rmse": float(np.sqrt(((q - g) ** 2).mean()))}


def fly(run: Run, episodes: int, noisy: bool, seed: int, bar=None) -> dict:
    """N episodes in the run's training env (one simulator each, in lockstep), greedy or with the run's
    exploration noise at its current sigma. Returns (T, N, ...) arrays of everything the report uses."""
    cfg = run.cfg
    env = FFMBatchEnv.from_config(cfg, n=episodes, sim_threads=1)
    noise = ExplorationNoise(cfg.agent, episodes, 6, seed=seed + 1)
    obs = env.reset([episode_seed(seed, i) for i in range(episodes)])
    noise.reset()
    rec = {k: [] for k in ("obs", "u", "mu", "behaviour", "executed", "noise", "q_mu", "q_exec", "reward", "d",
                           "theta_deg", *TERMS)}
    done = False
    while not done:
        u = preactivation(run.actor, obs)
        mu = np.tanh(u)
        eps = noise.sample(run.global_step) if noisy else np.zeros_like(mu)
        a = np.clip(mu + eps, -1.0, 1.0).astype(np.float32)
        next_obs, reward, done, info = env.step(a)
        ex = info["executed_action"]
        for k, v in (("obs", obs), ("u", u), ("mu", mu), ("behaviour", a), ("executed", ex), ("noise", eps),
                     ("q_mu", q_value(run.critic, obs, mu)), ("q_exec", q_value(run.critic, obs, ex)),
                     ("reward", reward), ("d", info["d"]), ("theta_deg", info["theta_deg"])):
            rec[k].append(np.array(v, dtype=float))
        for k in TERMS:
            rec[k].append(np.asarray(info[k], float))
        obs = next_obs
        if bar is not None:
            bar.update(1)
    out = {k: np.stack(v) for k, v in rec.items()}
    out["q_last"] = q_value(run.critic, obs, run.actor(torch.as_tensor(obs)).detach().numpy())
    out["summaries"] = [env.episode_summary(i) for i in range(episodes)]
    out["sigma"] = noise.sigma(run.global_step) if noisy else 0.0
    return out


def replay_chains(buf: dict, n_envs: int, n: int, capacity: int):
    """Chronological indices j (into the buffer's arrays) where transitions j, j + n_envs, ... j + (n-1) n_envs
    are n consecutive steps of one episode: each next_obs equals the following obs, checked, not assumed.
    Returns (order, starts): order maps chronological positions to buffer rows (a full ring starts at pos)."""
    size, pos = int(buf["size"]), int(buf["pos"])
    order = (pos + np.arange(size)) % size if size >= capacity else np.arange(size)
    o, no = buf["obs"][order], buf["next_obs"][order]
    m = size - n_envs
    if m <= 0 or n < 1:
        return order, np.zeros(0, int)
    link = np.all(no[:m] == o[n_envs:], axis=1)       # transition j is followed by j + n_envs in its episode
    starts = np.arange(size - (n - 1) * n_envs) if n > 1 else np.arange(size)
    if n > 1:
        idx = starts[:, None] + n_envs * np.arange(n - 1)[None, :]
        ok = np.zeros(len(starts), bool)
        inside = idx[:, -1] < m
        ok[inside] = link[idx[inside]].all(axis=1)
        starts = starts[ok]
    return order, starts


def replay_analysis(run: Run, n_step: int, samples: int, rng: np.random.Generator) -> dict:
    buf, acfg = run.buffer, run.cfg.agent
    ne = run.cfg.run.n_envs
    order, starts = replay_chains(buf, ne, n_step, acfg.buffer_size)
    rew = buf["rew"][order].astype(float)
    mu_all = np.tanh(preactivation(run.actor, buf["obs"]))
    out = {"size": int(buf["size"]), "n_step": n_step, "chains": int(len(starts)),
           "reward_mean": float(rew.mean()), "reward_min": float(rew.min()), "reward_max": float(rew.max()),
           "bonus_transitions": int((rew > 0).sum()), "bonus_share": float((rew > 0).mean()),
           "saturation_mu": saturation(mu_all).tolist(), "mu_std": mu_all.std(axis=0).tolist(),
           "tanh_grad": float((1 - mu_all ** 2).mean()),
           "executed_saturation": saturation(buf["act"]).tolist()}
    if len(starts) == 0:
        out["q_vs_nstep"] = None
        return out
    pick = rng.choice(starts, size=min(samples, len(starts)), replace=False)
    k = np.arange(n_step)
    g = (acfg.gamma ** k[None, :] * rew[pick[:, None] + ne * k[None, :]]).sum(axis=1)
    last = order[pick + ne * (n_step - 1)]
    s_n = buf["next_obs"][last]
    boot = q_value(run.critic, s_n, np.tanh(preactivation(run.actor, s_n)))
    g = g + acfg.gamma ** n_step * (1.0 - buf["done"][last].astype(float)) * boot
    q = q_value(run.critic, buf["obs"][order[pick]], buf["act"][order[pick]])
    out["q_vs_nstep"] = compare(q, g)
    out["scatter"] = (q.tolist(), g.tolist())
    # No return can exceed r_max / (1 - gamma), r_max the largest reward ever stored: a Q above it is overestimation.
    out["q_ceiling"] = out["reward_max"] / (1.0 - acfg.gamma) if acfg.gamma < 1 else None
    out["q_above_ceiling"] = float((q > out["q_ceiling"]).mean()) if out["q_ceiling"] is not None else None
    return out


def history(run: Run) -> dict:
    """Over the whole run (metrics.csv): training episodes that ever paid a capture bonus."""
    rows = run.metrics
    if not rows:
        return {"episodes": 0}
    d0 = run.cfg.reward.d0
    min_d = np.array([float(r["min_d"]) for r in rows])
    tin = np.array([float(r["time_in_capture_s"]) for r in rows])
    return {"episodes": len(rows), "episodes_d_below_d0": int((min_d < d0).sum()),
            "episodes_in_capture": int((tin > 0).sum()), "capture_steps": int(round(tin.sum() / 0.025)),
            "best_min_d": float(min_d.min()), "last": min(200, len(rows)),
            "median_min_d_last": float(np.median(min_d[-200:]))}


def episode_block(tr: dict, gamma: float) -> dict:
    """The per-trace statistics: Q against the return-to-go, saturation, noise, reward terms."""
    T = len(tr["reward"])
    h = math.ceil(math.log(TRUNCATION_WEIGHT) / math.log(gamma)) if 0 < gamma < 1 else T
    g_plain = return_to_go(tr["reward"], gamma)
    g_boot = return_to_go(tr["reward"], gamma, bootstrap=tr["q_last"])
    win = max(T - h, 0)
    ex, mu, eps = tr["executed"], tr["mu"], tr["noise"]
    flat_eps = eps.reshape(-1, 6)
    lag1 = float(np.corrcoef(eps[1:].ravel(), eps[:-1].ravel())[0, 1]) if flat_eps.std() > 0 else float("nan")
    return {
        "steps": T, "episodes": int(tr["reward"].shape[1]),
        "q_vs_g_plain": compare(tr["q_mu"][:win], g_plain[:win]) if win > 0 else None, "plain_window": win,
        "q_vs_g_boot": compare(tr["q_mu"], g_boot),
        "q_exec_vs_g_boot": compare(tr["q_exec"], g_boot),
        "saturation_mu": saturation(mu).tolist(), "saturation_executed": saturation(ex).tolist(),
        "u_abs_median": np.median(np.abs(tr["u"]).reshape(-1, 6), axis=0).tolist(),
        "u_abs_p95": np.percentile(np.abs(tr["u"]).reshape(-1, 6), 95, axis=0).tolist(),
        "tanh_grad": float((1 - mu ** 2).mean()),
        "mu_std_over_time": mu.reshape(-1, 6).std(axis=0).tolist(),
        "noise_std": flat_eps.std(axis=0).tolist(), "noise_lag1": lag1,
        "clipped_share": float((np.abs(mu + eps) > 1.0).mean()),
        "safe_share": float(np.mean(np.all(ex == 0, axis=-1) & np.any(tr["behaviour"] != 0, axis=-1))),
        "terms_per_step": {k: float(tr[k].mean()) for k in (*TERMS, "reward")},
        "terms_per_episode": {k: float(tr[k].sum(axis=0).mean()) for k in (*TERMS, "reward")},
        "bonus_steps": int((tr["r_d"] > 0).sum()), "capture_steps": int((tr["r_theta"] > 0).sum()),
        "min_d": float(tr["d"].min()), "median_min_d": float(np.median(tr["d"].min(axis=0))),
        "final_d": float(np.median(tr["d"][-1])), "min_theta_deg": float(tr["theta_deg"].min()),
        "identical_episodes": bool(np.all(tr["reward"] == tr["reward"][:, :1])),
        "_g_boot": g_boot, "_g_plain": g_plain,
    }


def diagnose(run: Run, episodes: int = 8, seed: int = 0, n_step: int = 50, buffer_samples: int = 4096,
             progress: bool = True) -> dict:
    """Every number of the report (plus the traces for the figure, under keys starting with '_')."""
    if episodes < 1:
        raise DiagnoseError(f"--episodes {episodes}: must be >= 1")
    if n_step < 1:
        raise DiagnoseError(f"--n-step {n_step}: must be >= 1")
    acfg, T = run.cfg.agent, run.cfg.env.episode_steps
    torch.set_num_threads(1)
    with tqdm(total=2 * T, unit="step", desc="diagnose: fly greedy + noisy", disable=not progress,
              mininterval=1.0) as bar:
        greedy = fly(run, episodes, False, seed + 30_000, bar)
        noisy = fly(run, episodes, True, seed + 40_000, bar)
    replay = replay_analysis(run, n_step, buffer_samples, np.random.default_rng(seed))
    theta = acfg.ou_theta
    sigma = noisy["sigma"]
    ou = acfg.exploration == "ou"
    rep = {
        "run": str(run.path), "global_step": run.global_step, "episode": run.episode,
        "algo": run.cfg.run.algo, "gamma": acfg.gamma, "episode_steps": T,
        "greedy": episode_block(greedy, acfg.gamma), "noisy": episode_block(noisy, acfg.gamma),
        "replay": replay, "history": history(run),
        "noise": {"kind": acfg.exploration, "sigma_now": sigma, "sigma_start": acfg.exploration_sigma,
                  "sigma_final": acfg.exploration_sigma_final, "ou_theta": theta if ou else None,
                  "stationary_std": sigma / math.sqrt(2 * theta - theta ** 2) if ou else sigma,
                  "correlation_steps": -1.0 / math.log(1 - theta) if ou and 0 < theta < 1 else 0.0},
        "_greedy": greedy, "_noisy": noisy,
    }
    if replay.get("q_ceiling") is not None:
        rep["greedy"]["q_above_ceiling"] = float(np.mean(greedy["q_mu"] > replay["q_ceiling"]))
    return rep


# --- report -------------------------------------------------------------------------------------------------

def _f(x, nd=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{nd}f}" if isinstance(x, float) else str(x)


def _joints(v, nd=3, pct=False):
    return " / ".join(f"{100 * x:.0f} %" if pct else f"{x:.{nd}f}" for x in v)


def markdown(rep: dict) -> str:
    g, n, rp, hi, no = rep["greedy"], rep["noisy"], rep["replay"], rep["history"], rep["noise"]
    L = [f"# Diagnosis of `{rep['run']}` ({rep['algo']}, {rep['global_step']:,} env steps, {rep['episode']:,} "
         f"episodes)", "",
         f"{g['episodes']} greedy and {n['episodes']} noisy episodes of {g['steps']} steps in the run's training "
         f"env{' (the greedy ones identical: deterministic scenario and sensor)' if g['identical_episodes'] else ''}; "
         f"gamma {rep['gamma']}; replay buffer {rp['size']:,} transitions.", "",
         "## Q scale against returns", "",
         "| Q against | n | mean Q | mean G | bias Q - G | bias / abs(mean G) | corr | RMSE |", "|---|---|---|---|---|---|---|---|"]

    def row(name, c):
        if c is None:
            L.append(f"| {name} | 0 | n/a | n/a | n/a | n/a | n/a | n/a |")
        else:
            L.append(f"| {name} | {c['n']:,} | {c['mean_q']:.2f} | {c['mean_g']:.2f} | {c['bias']:+.2f} | "
                     f"{100 * c['relative_bias']:+.0f} % | {_f(c['corr'], 2)} | {c['rmse']:.2f} |")
    row(f"greedy G_t, plain (t < {g['plain_window']}: tail weight <= {TRUNCATION_WEIGHT})", g["q_vs_g_plain"])
    row("greedy G_t bootstrapped at T with Q(s_T, mu(s_T)), all t", g["q_vs_g_boot"])
    row("noisy: Q(s_t, a_t executed) vs bootstrapped G_t", n["q_exec_vs_g_boot"])
    row(f"replay: Q(s, a) vs {rp['n_step']}-step return + bootstrap ({rp['chains']:,} chains)", rp["q_vs_nstep"])
    if rp.get("q_above_ceiling") is not None:
        L += ["", f"No return made of the stored rewards exceeds r_max / (1 - gamma) = {rp['q_ceiling']:+.2f} (r_max = "
              f"{rp['reward_max']:+.3f}, the largest reward in the buffer): {100 * rp['q_above_ceiling']:.1f} % of the "
              f"sampled replay Q(s, a) and {100 * g['q_above_ceiling']:.1f} % of the greedy Q(s_t, mu(s_t)) lie above it."]
    L += ["", "## Actor saturation (|a| > 0.99 of the bound; joints 1-6)", "",
          "| quantity | greedy episodes | noisy episodes | replay states |", "|---|---|---|---|",
          f"| share of mu(s) saturated | {_joints(g['saturation_mu'], pct=True)} | {_joints(n['saturation_mu'], pct=True)} "
          f"| {_joints(rp['saturation_mu'], pct=True)} |",
          f"| share of executed torques at the limit | {_joints(g['saturation_executed'], pct=True)} | "
          f"{_joints(n['saturation_executed'], pct=True)} | {_joints(rp['executed_saturation'], pct=True)} |",
          f"| median abs pre-tanh u | {_joints(g['u_abs_median'], 2)} | {_joints(n['u_abs_median'], 2)} | |",
          f"| 95th pct abs pre-tanh u | {_joints(g['u_abs_p95'], 2)} | {_joints(n['u_abs_p95'], 2)} | |",
          f"| mean tanh gradient 1 - mu^2 | {g['tanh_grad']:.3f} | {n['tanh_grad']:.3f} | {rp['tanh_grad']:.3f} |",
          "", "## Exploration noise scale", "",
          "| quantity | value |", "|---|---|",
          f"| kind, sigma now (at step {rep['global_step']:,}) | {no['kind']}, {no['sigma_now']:.4f} "
          f"(start {no['sigma_start']}, final {no['sigma_final']}) |",
          f"| stationary std (units of the bound; range is +-1) | {no['stationary_std']:.3f} |",
          f"| measured noise std per joint (noisy episodes) | {_joints(n['noise_std'])} |",
          f"| measured lag-1 correlation | {_f(n['noise_lag1'])} |",
          f"| correlation time | {no['correlation_steps']:.1f} steps = {0.025 * no['correlation_steps']:.2f} s "
          f"(episode {rep['episode_steps']} steps) |",
          f"| spread of greedy actions over replay states (std of mu) | {_joints(rp['mu_std'])} |",
          f"| spread of greedy actions along the greedy episode (std over t) | {_joints(g['mu_std_over_time'])} |",
          f"| noise std / spread over replay states | "
          f"{_joints([a / max(b, 1e-9) for a, b in zip(n['noise_std'], rp['mu_std'])], 2)} |",
          f"| share of behaviour actions clipped at +-1 | {100 * n['clipped_share']:.1f} % |",
          "", "## Reward terms (reward.reward_terms)", "",
          "| term | greedy per step | greedy per episode | noisy per step | noisy per episode |", "|---|---|---|---|---|"]
    for k in (*TERMS, "reward"):
        L.append(f"| {k} | {g['terms_per_step'][k]:+.4f} | {g['terms_per_episode'][k]:+.2f} | "
                 f"{n['terms_per_step'][k]:+.4f} | {n['terms_per_episode'][k]:+.2f} |")
    L += ["", "| where | value |", "|---|---|",
          f"| greedy: min d, median final d, min theta | {g['min_d']:.3f} m, {g['final_d']:.3f} m, "
          f"{g['min_theta_deg']:.1f} deg |",
          f"| noisy: min d over episodes, median of the episodes' min d | {n['min_d']:.3f} m, {n['median_min_d']:.3f} m |",
          f"| steps with a bonus r_d (r_theta) paid: greedy, noisy | {g['bonus_steps']} ({g['capture_steps']}), "
          f"{n['bonus_steps']} ({n['capture_steps']}) of {g['steps'] * g['episodes']} each |",
          f"| replay: transitions with reward > 0 (only a bonus gives > 0) | {rp['bonus_transitions']:,} of "
          f"{rp['size']:,} ({100 * rp['bonus_share']:.2f} %); reward mean {rp['reward_mean']:+.3f}, range "
          f"{rp['reward_min']:+.2f} .. {rp['reward_max']:+.2f} |"]
    if hi["episodes"]:
        L.append(f"| whole run (metrics.csv): training episodes with min d < d0, with time in capture | "
                 f"{hi['episodes_d_below_d0']:,}, {hi['episodes_in_capture']:,} of {hi['episodes']:,} "
                 f"({hi['capture_steps']:,} steps in capture in all); best min d {hi['best_min_d']:.3f} m, median "
                 f"of the last {hi['last']} episodes {hi['median_min_d_last']:.3f} m |")
    return "\n".join(L) + "\n"


def figure(rep: dict, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ffm.training.plots import _save
    g, n, gb, nb, rp = rep["_greedy"], rep["_noisy"], rep["greedy"], rep["noisy"], rep["replay"]
    fig, ax = plt.subplots(2, 3, figsize=(15, 8.5))
    t = np.arange(len(g["reward"])) * 0.025
    a = ax[0, 0]
    a.plot(t, g["q_mu"][:, 0], label="Q(s_t, mu(s_t))")
    a.plot(t, gb["_g_plain"][:, 0], label="G_t (plain sum)")
    a.plot(t, gb["_g_boot"][:, 0], "--", label="G_t + gamma^(T-t) Q(s_T)")
    a.set(xlabel="t (s)", ylabel="value", title="greedy episode: Q against the return-to-go")
    a.legend(fontsize=8)
    a = ax[0, 1]
    if rp.get("q_vs_nstep"):
        q, gg = rp["scatter"]
        a.scatter(gg, q, s=3, alpha=0.4)
        lo, hi = min(min(q), min(gg)), max(max(q), max(gg))
        a.plot([lo, hi], [lo, hi], "k--", lw=1, label="Q = G")
        c = rp["q_vs_nstep"]
        a.set_title(f"replay: Q(s,a) vs {rp['n_step']}-step return (bias {c['bias']:+.2f}, corr {c['corr']:.2f})")
        a.legend(fontsize=8)
    else:
        a.set_title("replay: no complete n-step chain")
    a.set(xlabel="n-step return + bootstrap", ylabel="Q(s, a)")
    a = ax[0, 2]
    j = np.arange(1, 7)
    w = 0.27
    a.bar(j - w, 100 * np.array(gb["saturation_mu"]), w, label="greedy mu, greedy episode")
    a.bar(j, 100 * np.array(rp["saturation_mu"]), w, label="greedy mu, replay states")
    a.bar(j + w, 100 * np.array(nb["saturation_executed"]), w, label="executed, noisy episodes")
    a.set(xlabel="joint", ylabel="% of steps with |a| > 0.99", ylim=(0, 105), title="actor saturation")
    a.legend(fontsize=8)
    a = ax[1, 0]
    a.bar(j - w / 2, nb["noise_std"], w, label="exploration noise std (measured)")
    a.bar(j + w / 2, rp["mu_std"], w, label="std of mu(s) over replay states")
    a.axhline(rep["noise"]["stationary_std"], color="k", ls=":", lw=1, label="OU stationary std")
    a.set(xlabel="joint", ylabel="units of the torque bound", title="noise scale against the greedy actions' spread")
    a.legend(fontsize=8)
    a = ax[1, 1]
    keys = [k for k in (*TERMS,) if abs(gb["terms_per_episode"][k]) > 0 or abs(nb["terms_per_episode"][k]) > 0]
    x = np.arange(len(keys))
    a.bar(x - 0.2, [gb["terms_per_episode"][k] for k in keys], 0.4, label="greedy")
    a.bar(x + 0.2, [nb["terms_per_episode"][k] for k in keys], 0.4, label="noisy")
    a.set_xticks(x, keys)
    a.axhline(0, color="k", lw=0.8)
    a.set(ylabel="sum per episode", title="reward terms per episode")
    a.legend(fontsize=8)
    a = ax[1, 2]
    a.plot(t, g["d"][:, 0], "k", label="greedy")
    for i in range(n["d"].shape[1]):
        a.plot(t, n["d"][:, i], color="tab:orange", alpha=0.5, lw=0.8, label="noisy" if i == 0 else None)
    a.axhline(rep["_d0"], color="r", ls="--", lw=1, label="d0 (capture bonus)")
    a.set(xlabel="t (s)", ylabel="d (m)", title="distance to the target", ylim=(0, None))
    a.legend(fontsize=8)
    fig.suptitle(f"{Path(rep['run']).name}: {rep['algo']} at {rep['global_step']:,} env steps")
    fig.tight_layout()
    _save(fig, path)


def ab_summary(run_dir: Path, d0: float = 0.2) -> dict:
    """One arm of an A/B: its greedy evaluations (eval.csv) and training episodes (metrics.csv)."""
    ev, me = read_csv(run_dir / "eval.csv"), read_csv(run_dir / "metrics.csv")
    if not ev or not me:
        raise DiagnoseError(f"{run_dir}: no eval.csv or metrics.csv rows (not a train.py run folder with evaluations)")
    try:
        e = {k: np.array([float(r[k]) for r in ev]) for k in ("global_step", "wall_s", "min_d", "time_in_capture_s")}
        e["held"] = np.array([r["captured_and_held"] == "True" for r in ev])
        m = {k: np.array([float(r[k]) for r in me]) for k in ("global_step", "wall_s", "min_d", "time_in_capture_s")}
    except (KeyError, ValueError) as err:
        raise DiagnoseError(f"{run_dir}: bad eval.csv/metrics.csv row ({err})") from None
    first = e["global_step"][e["held"]]
    return {"name": run_dir.name, "eval": e, "metrics": m, "steps": int(m["global_step"][-1]),
            "wall_s": float(m["wall_s"][-1]), "best_eval_min_d": float(e["min_d"].min()),
            "evals": len(ev), "evals_in_region": int((e["time_in_capture_s"] > 0).sum()),
            "evals_d_below_d0": int((e["min_d"] < d0).sum()), "evals_held": int(e["held"].sum()),
            "first_held_step": int(first[0]) if len(first) else None,
            "train_episodes_d_below_d0": int((m["min_d"] < d0).sum()), "train_episodes": len(me)}


def ab_figure(arms: list[dict], path: Path, d0: float = 0.2, window: int = 40):
    """The arms' greedy min d and time in the capture region per evaluation, against env steps and wall time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ffm.training.plots import _save, moving_average
    fig, ax = plt.subplots(2, 2, figsize=(13, 8))
    for arm in arms:
        e, m = arm["eval"], arm["metrics"]
        lab = f"{arm['name']} (best {arm['best_eval_min_d']:.3f} m, held {arm['evals_held']}/{arm['evals']})"
        line, = ax[0, 0].plot(e["global_step"] / 1e3, e["min_d"], ".-", label=lab)
        c = line.get_color()
        ax[0, 1].plot(e["wall_s"] / 60, e["min_d"], ".-", color=c)
        for a, x in ((ax[0, 0], e["global_step"] / 1e3), (ax[0, 1], e["wall_s"] / 60)):
            a.plot(x[e["held"]], e["min_d"][e["held"]], "*", color=c, ms=12)
        ax[1, 0].plot(e["global_step"] / 1e3, e["time_in_capture_s"], ".-", color=c, label=arm["name"])
        ax[1, 1].plot(m["global_step"] / 1e3, moving_average(m["min_d"], window), color=c, label=arm["name"])
    for a in (ax[0, 0], ax[0, 1], ax[1, 1]):
        a.axhline(d0, color="r", ls="--", lw=1)
        a.set_ylim(0, None)
    ax[0, 0].set(xlabel="env steps (thousands)", ylabel="greedy min d (m)", title="greedy evaluations (star: captured and held)")
    ax[0, 1].set(xlabel="wall time (min)", ylabel="greedy min d (m)", title="the same against wall time (one machine, concurrent)")
    top = max([1.0] + [float(a["eval"]["time_in_capture_s"].max()) for a in arms])
    ax[1, 0].set(xlabel="env steps (thousands)", ylabel="s", title="greedy evaluation: time in the capture region",
                 ylim=(0, 1.05 * top))
    ax[1, 1].set(xlabel="env steps (thousands)", ylabel="m", title=f"training episodes: min d, {window}-episode mean")
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def _public(x):
    """The report without traces, NaN -> None (JSON has no NaN)."""
    if isinstance(x, dict):
        return {k: _public(v) for k, v in x.items() if not k.startswith("_") and k != "scatter"}
    if isinstance(x, (list, tuple)):
        return [_public(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m ffm.training.diagnose", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", metavar="RUN_DIR", nargs="?", help="a train.py run folder (its resume.pt is read, never "
                   "written)")
    p.add_argument("--ab", nargs="+", metavar="RUN", help="instead: the A/B figure of these runs' greedy evaluations "
                   "against env steps and wall time, into --out (ab.png) with a summary line per run")
    p.add_argument("--episodes", type=int, default=8, help="greedy and noisy episodes each (default 8)")
    p.add_argument("--out", help="output folder (default RUN_DIR/diagnosis)")
    p.add_argument("--seed", type=int, default=0, help="seed of the episodes, the noise and the replay sample")
    p.add_argument("--n-step", type=int, default=50, help="n of the replay buffer's n-step returns (default 50)")
    p.add_argument("--buffer-samples", type=int, default=4096, help="replay chains compared (default 4096)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    try:
        if args.ab:
            if args.run_dir or not args.out:
                raise DiagnoseError("--ab RUN...: give the runs after --ab, no RUN_DIR, and --out")
            arms = [ab_summary(Path(r)) for r in args.ab]
            out = ensure_dir(Path(args.out))
            ab_figure(arms, out / "ab.png")
            for a in arms:
                print(f"{a['name']}: {a['steps']:,} env steps in {a['wall_s'] / 60:.1f} min "
                      f"({a['steps'] / max(a['wall_s'], 1e-9):.0f} steps/s), {a['evals']} greedy evaluations: best min d "
                      f"{a['best_eval_min_d']:.3f} m, {a['evals_d_below_d0']} below d0, {a['evals_in_region']} in the "
                      f"capture region, {a['evals_held']} captured and held (first at step {a['first_held_step']}); "
                      f"training episodes below d0: {a['train_episodes_d_below_d0']} of {a['train_episodes']}")
            print(f"diagnose: wrote {out / 'ab.png'}")
            return 0
        if not args.run_dir:
            raise DiagnoseError("RUN_DIR: missing (or --ab RUN...)")
        if args.episodes < 1:
            raise DiagnoseError(f"--episodes {args.episodes}: must be >= 1")
        if args.buffer_samples < 1:
            raise DiagnoseError(f"--buffer-samples {args.buffer_samples}: must be >= 1")
        run = load_run(args.run_dir)
        out = ensure_dir(Path(args.out) if args.out else run.path / "diagnosis")
        rep = diagnose(run, args.episodes, args.seed, args.n_step, args.buffer_samples, not args.no_progress)
        rep["_d0"] = run.cfg.reward.d0
        text = markdown(rep)
        atomic_write_text(out / "report.md", text)
        atomic_write_json(out / "diagnosis.json", _public(rep))
        figure(rep, out / "diagnosis.png")
    except (DiagnoseError, WriteError) as e:
        sys.exit(f"diagnose: {e}")
    print(text, end="")
    print(f"diagnose: wrote {out / 'report.md'}, {out / 'diagnosis.json'}, {out / 'diagnosis.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
