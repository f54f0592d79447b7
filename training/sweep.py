"""Seed and scenario sweeps as Ray tasks: train every grid point, fly it through the C loop, tabulate.

    python -m ffm.training.sweep training/sweeps/cases_seeds.toml --out runs/sweep-x [--num-cpus N]
    make sweep [GRID=training/sweeps/cases_seeds.toml] [OUT=runs/sweep-<date>] [ARGS="--num-cpus 2"]

A grid file (TOML; read and validated by training/config.py, load_grid) names the algorithm, the cases and the training seeds, optionally a training budget and a
cartesian product of overrides, and how to evaluate each trained policy:

    algo  = "dagger"                 # dagger (training.imitation) | ddpg | td3 (training.train)
    cases = [1, 2, 3]                # training/configs/case<N>.toml
    seeds = [0, 1, 2]                # training seeds
    [train]                          # optional budget: total_steps (ddpg, td3); iterations, episodes,
    iterations = 6                   #   fit_steps (dagger)
    [grid.set]                       # optional: every combination is a grid point; ddpg/td3 keys are the
    "reward.p_j" = [0.0, 0.005]      #   config's section.key (train.py --set), dagger keys are imitation options
    [evaluation]
    noise = ["off", "on"]            # sensor noise of the flights
    seeds = [1, 2]                   # simulator seeds of the flights
    mode = "lockstep"                # optional: lockstep (default) | realtime
    checkpoint = "best"              # optional, ddpg/td3: best (best.pt, default) | last (checkpoint.pt)

Each grid point (case x seed x override combination) is one Ray task (num_cpus=1): it trains in a
subprocess (`python -m ffm.training.train ... --no-progress` or `python -m ffm.training.imitation ...`), then flies
the checkpoint through training.flight_eval.fly (the flight launcher, ffm.flight.launcher: the real C
runtime over LCM, in a private network namespace) once per evaluation noise x seed, and returns one row per flight with the grid point, what the
training cost (wall time, env steps, episodes; for train.py the first captured-and-held evaluation from its
summary.json) and the flight metrics. A failed training or flight becomes a row carrying its error; the
other tasks go on, and the exit status is 1.

Ray: with RAY_ADDRESS set, `ray.init(address=$RAY_ADDRESS)` joins that cluster (its address and resources
are printed); otherwise a local Ray is started with --num-cpus (default: this machine's cores), no
dashboard, quiet logs, and stopped at the end.

Where tasks run: a task on another node of a cluster runs from that node's copy of this module
(training/sweep.py of the checkout Ray imports it from, the same path on every node unless a runtime_env
working_dir says otherwise) and uses that checkout's build/ (libffsim, libffm_obs, ffm-flight, ffsim-node)
and .venv. The assumption is therefore **the same built checkout (`make all`, the same commit) at the same
path on every node**; a runtime_env working_dir works only if it holds such a built tree (Ray's upload skips
git-ignored paths, build/ and .venv among them). Run folders are written under the absolute --out path on
the node that ran the task: on a cluster without a shared filesystem the checkpoints and flight logs stay
on those nodes (each row names its node); the rows themselves come back to the driver.

Outputs in --out, written as tasks finish (ray.wait), so a stopped sweep loses nothing already finished:
sweep.json (the grid, its points, the commit, the Ray resources), results.jsonl (one line per row,
appended), table.md (one row per grid point x eval noise over the eval seeds; rewritten after every task),
results.csv (at the end), points/<point>/ (train/ the run folder, train.log, flight-noise_<n>-seed<s>/).
An --out that holds an earlier sweep is refused; nothing is overwritten.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import ctypes
import datetime
import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from ffm.training import flight_eval
from ffm.training.config import (  # noqa: F401 - the grid format lives with the configs (re-exported)
    ALGOS, BUDGET, DAGGER_SET, EVAL_KEYS, RESERVED_SET, TOP_KEYS, GridError, load_grid, points, toml_value,
    train_overrides)

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "training" / "configs"
FLIGHT_KEYS = ("success", "min_distance_m", "min_orientation_error_deg", "time_to_capture_s",
               "capture_hold_fraction", "peak_joint_speed_sq", "min_obstacle_clearance_m", "self_collisions",
               "cycle_slips", "safe_mode_ticks", "stale_ticks", "policy_hash")
RESULT_FILES = ("sweep.json", "results.jsonl", "table.md", "results.csv", "points")


def training_command(p: dict, run_dir: Path, python: str = sys.executable) -> list[str]:
    config = str(CONFIGS / f"case{p['case']}.toml")
    if p["algo"] == "dagger":
        cmd = [python, "-m", "ffm.training.imitation", "--config", config, "--seed", str(p["seed"]), "--out", str(run_dir)]
        for k, v in {**p["train"], **p["set"]}.items():
            cmd += [f"--{k.replace('_', '-')}", str(v)]
        return cmd
    cmd = [python, "-m", "ffm.training.train", "--config", config, "--seed", str(p["seed"]), "--out", str(run_dir),
           "--no-progress"]
    if "total_steps" in p["train"]:
        cmd += ["--total-steps", str(p["train"]["total_steps"])]
    for o in train_overrides(p):
        cmd += ["--set", o]
    return cmd


# ------------------------------------------------------------------------------------------ the task


def _die_with_parent():
    """In the training subprocess: the signal mask of a normal process (see _signals_unblocked), and
    SIGTERM when the Ray worker that started it dies (a cancelled task, a stopped Ray), so no orphan keeps
    training."""
    signal.pthread_sigmask(signal.SIG_SETMASK, [])
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except OSError:
        pass


@contextlib.contextmanager
def _signals_unblocked():
    """A Ray worker runs its task with SIGINT blocked, and a blocked signal stays blocked across fork and
    exec. The flight launcher undoes that for itself and its children (it stops them with SIGTERM, and
    gives each a normal mask); children forked inside this block get an empty mask anyway, so nothing a
    task starts depends on that. The worker's own mask is restored after."""
    old = signal.pthread_sigmask(signal.SIG_SETMASK, [])
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _train_env() -> dict:
    env = dict(os.environ)
    env.setdefault("FFSIM_LIB", str(REPO / "build/lib/libffsim.so"))
    env.setdefault("FFM_OBS_LIB", str(REPO / "build/lib/libffm_obs.so"))
    return env


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.replace("\r", "\n").splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def point_fields(p: dict) -> dict:
    return {"point": p["name"], "index": p["index"], "algo": p["algo"], "case": p["case"], "seed": p["seed"],
            "set": dict(p["set"])}


def training_cost(p: dict, run_dir: Path, wall_s: float) -> dict:
    """What training cost: the subprocess's wall time, env steps, episodes (and for train.py the first
    captured-and-held greedy evaluation, from its summary.json)."""
    cost = {"train_wall_s": round(wall_s, 1), "train_env_steps": None, "train_episodes": None,
            "first_held_env_steps": None, "first_held_wall_s": None}
    if p["algo"] == "dagger":
        hist = json.loads((run_dir / "history.json").read_text())
        episodes = p["set"].get("episodes", p["train"].get("episodes", 16))
        cost.update(train_env_steps=hist[-1]["samples"], train_episodes=len(hist) * episodes,
                    train_reported_wall_s=round(hist[-1]["wall_s"], 1),
                    train_eval_hold=hist[-1]["hold"])
    else:
        s = json.loads((run_dir / "summary.json").read_text())
        first = s.get("first_captured_and_held") or {}
        cost.update(train_env_steps=s.get("env_steps"), train_episodes=s.get("episodes"),
                    train_reported_wall_s=s.get("wall_s"), first_held_env_steps=first.get("global_step"),
                    first_held_wall_s=first.get("wall_s"),
                    best_eval_min_d=(s.get("best_eval") or {}).get("min_d"))
    return cost


def run_point(p: dict, out: str, evaluation: dict, train_timeout_s: float | None = None) -> list[dict]:
    """One grid point: train, then fly the checkpoint for every eval noise x seed. Never raises for a
    failed training or flight: those are rows with an `error`. (Ray runs this as the task.)"""
    t0 = time.time()
    base = {**point_fields(p), "node": socket.gethostname(), "error": None}
    pdir = Path(out) / "points" / p["name"]
    run_dir = pdir / "train"
    pdir.mkdir(parents=True, exist_ok=True)
    cmd = training_command(p, run_dir)
    base["train_dir"] = str(run_dir)
    log = pdir / "train.log"

    def failed(msg, detail=""):
        return [{**base, "error": msg, "error_detail": detail[-3000:], "task_wall_s": round(time.time() - t0, 1)}]

    try:
        with open(log, "w") as f:
            f.write("$ " + " ".join(cmd) + "\n")
            f.flush()
            proc = subprocess.run(cmd, cwd=REPO, env=_train_env(), stdout=f, stderr=subprocess.STDOUT,
                                  stdin=subprocess.DEVNULL, timeout=train_timeout_s, preexec_fn=_die_with_parent)
    except subprocess.TimeoutExpired:
        return failed(f"training did not finish in {train_timeout_s:.0f} s (see {log})")
    train_wall = time.time() - t0
    text = log.read_text(errors="replace")
    if proc.returncode != 0:
        return failed(f"training exited with status {proc.returncode}: {_last_line(text)}", text[-3000:])
    try:
        cost = training_cost(p, run_dir, train_wall)
    except (OSError, ValueError, KeyError, IndexError) as e:
        return failed(f"training left no readable summary in {run_dir}: {type(e).__name__}: {e}")
    ckpt = run_dir / "checkpoint.pt"
    if p["algo"] != "dagger" and evaluation["checkpoint"] == "best" and (run_dir / "best.pt").is_file():
        ckpt = run_dir / "best.pt"
    if not ckpt.is_file():
        return failed(f"training wrote no checkpoint ({ckpt} missing)")
    base.update(cost, checkpoint=str(ckpt))
    rows = []
    for noise in evaluation["noise"]:
        for seed in evaluation["seeds"]:
            fdir = pdir / f"flight-noise_{'on' if noise else 'off'}-seed{seed}"
            row = {**base, "eval_noise": "on" if noise else "off", "eval_seed": seed, "flight_dir": str(fdir)}
            try:
                with _signals_unblocked():
                    r = flight_eval.fly(fdir, policy=ckpt, controller="mlp", noise=noise, seed=seed, mode=evaluation["mode"])
                row.update({k: r.get(k) for k in FLIGHT_KEYS})
            except Exception as e:   # noqa: BLE001 - a flight that could not run is a row, not the end of the task
                msg = str(e)
                row.update(error=f"flight failed: {type(e).__name__}: {msg.splitlines()[0] if msg else ''}",
                           error_detail=msg[-3000:])
            row["task_wall_s"] = round(time.time() - t0, 1)
            rows.append(row)
    return rows


# --------------------------------------------------------------------------------------- the outputs


# the flight columns of flight_eval.table, up to the smoothness
TABLE_METRICS = flight_eval.METRICS[:5]


def _sets_text(s: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in s.items()) or "-"


def _short(msg: str, n: int = 140) -> str:
    msg = (msg or "").replace("|", "/").replace("\n", " ")
    return msg if len(msg) <= n else msg[:n - 3] + "..."


def _group_rows(head, groups, label):
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, rs in groups.items():
        flown = [r for r in rs if "eval_noise" in r and not r.get("error")]
        errors = [r for r in rs if r.get("error")]
        row = label(key, rs) + [str(len(flown)), f"{sum(bool(r.get('success')) for r in flown)}/{len(flown)}" if flown else "-"]
        row += [flight_eval.format_stats(flight_eval.stats([r.get(k) for r in flown]), f) for k, _, f in TABLE_METRICS]
        row += [flight_eval.format_stats(flight_eval.stats([r.get("train_wall_s") for r in rs]), "{:.0f}"),
                flight_eval.format_stats(flight_eval.stats([r.get("train_env_steps") for r in rs]), "{:.0f}")]
        if any(r["algo"] != "dagger" for r in rs):
            row.append(flight_eval.format_stats(flight_eval.stats([r.get("first_held_env_steps") for r in rs]), "{:.0f}"))
        else:
            row.append("-")
        row.append(_short(errors[0]["error"]) + (f" (+{len(errors) - 1})" if len(errors) > 1 else "") if errors else "")
        lines.append("| " + " | ".join(row) + " |")
    return lines


def table(rows: list[dict]) -> str:
    """Markdown: one row per grid point x eval noise, aggregated over the eval seeds (mean, min-max in
    brackets; capture (s) over the flights that captured); a point whose training failed is one row with its
    error. Then, when there are several training seeds, the same over the training seeds."""
    tail = ["flights", "success"] + [h for _, h, _ in TABLE_METRICS] + ["train wall (s)", "train steps",
                                                                        "first held (steps)", "error"]
    rows = sorted(rows, key=lambda r: (r["index"], r.get("eval_noise", ""), r.get("eval_seed", -1)))
    by_point: dict = {}
    for r in rows:
        by_point.setdefault((r["index"], r.get("eval_noise", "-")), []).append(r)

    def point_label(key, rs):
        r = rs[0]
        return [r["point"], str(r["case"]), str(r["seed"]), _sets_text(r["set"]), key[1]]

    lines = _group_rows(["point", "case", "seed", "set", "noise"] + tail, by_point, point_label)
    seeds = {r["seed"] for r in rows}
    if len(seeds) > 1:
        by_setting: dict = {}
        for r in rows:
            key = (r["case"], json.dumps(r["set"], sort_keys=True), r.get("eval_noise", "-"))
            by_setting.setdefault(key, []).append(r)

        def setting_label(key, rs):
            return [str(key[0]), _sets_text(rs[0]["set"]), key[2], str(len({r["seed"] for r in rs}))]

        lines += ["", "Over the training seeds:", ""]
        lines += _group_rows(["case", "set", "noise", "train seeds"] + tail, by_setting, setting_label)
    return "\n".join(lines) + "\n"


CSV_FIRST = ["point", "index", "algo", "case", "seed"]
CSV_AFTER = ["eval_noise", "eval_seed", *FLIGHT_KEYS, "train_wall_s", "train_reported_wall_s", "train_env_steps",
             "train_episodes", "first_held_env_steps", "first_held_wall_s", "best_eval_min_d", "train_eval_hold",
             "task_wall_s", "error", "node", "checkpoint", "train_dir", "flight_dir"]


def write_csv(path: Path, rows: list[dict]):
    set_keys = sorted({k for r in rows for k in r["set"]})
    fields = CSV_FIRST + [f"set.{k}" for k in set_keys] + CSV_AFTER
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, extrasaction="ignore")
    w.writeheader()
    for r in sorted(rows, key=lambda r: (r["index"], r.get("eval_noise", ""), r.get("eval_seed", -1))):
        w.writerow({**r, **{f"set.{k}": v for k, v in r["set"].items()}})
    _atomic_write(path, buf.getvalue())


def _atomic_write(path: Path, text: str):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _git_commit() -> str | None:
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                               capture_output=True, text=True, timeout=10)
        return head.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "") if head.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def error_row(p: dict, msg: str) -> dict:
    return {**point_fields(p), "node": None, "error": msg}


# ------------------------------------------------------------------------------------------------ Ray


def start_ray(num_cpus: int | None):
    """Join $RAY_ADDRESS, or start a local Ray; returns (ray, started_here, address, resources)."""
    import logging
    import ray
    if ray.is_initialized():         # a caller (the tests) started it
        return ray, False, "(already initialized)", ray.cluster_resources()
    address = os.environ.get("RAY_ADDRESS")
    if address:
        ray.init(address=address, logging_level=logging.WARNING, log_to_driver=False)
        resources = ray.cluster_resources()
        print(f"sweep: Ray cluster at {address}: {json.dumps(resources, sort_keys=True)}", file=sys.stderr)
        return ray, True, address, resources
    # A local Ray of our own (Ray's default token authentication; ERROR level hides its notice about it).
    # Ray starts its workers at nice 15: on a busy machine (two CPU hogs) the sweep's points then get a few
    # per cent of a core and the sweep crawls; the user asked for this sweep, so it runs at the caller's
    # priority unless RAY_worker_niceness says otherwise.
    os.environ.setdefault("RAY_worker_niceness", "0")
    ray.init(num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False, logging_level=logging.ERROR,
             log_to_driver=False, object_store_memory=200 * 2**20)
    return ray, True, "local", ray.cluster_resources()


def default_out() -> Path:
    return REPO / "runs" / f"sweep-{datetime.datetime.now().strftime('%Y%m%d-%H%M%S')}"


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="python -m ffm.training.sweep", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("grid", type=Path, help="grid file (TOML), e.g. training/sweeps/cases_seeds.toml")
    ap.add_argument("--out", type=Path, default=None,
                    help="sweep folder (default runs/sweep-<date>); refused if it holds an earlier sweep")
    ap.add_argument("--num-cpus", type=int, default=None,
                    help="CPUs of the local Ray (default: this machine's count); ignored with RAY_ADDRESS")
    ap.add_argument("--train-timeout", type=float, default=None, metavar="S",
                    help="a training that runs longer than S seconds becomes an error row (default: no limit)")
    ap.add_argument("--dry-run", action="store_true", help="validate the grid, list its points and commands, run nothing")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar (a line per finished point)")
    args = ap.parse_args(argv)
    if args.num_cpus is not None and args.num_cpus < 1:
        ap.error(f"--num-cpus must be >= 1, got {args.num_cpus}")
    return ap, args


def main(argv=None) -> int:
    ap, args = parse_args(argv)
    try:
        g = load_grid(args.grid)
    except GridError as e:
        print(f"sweep: grid error: {e}", file=sys.stderr)
        return 2
    pts = points(g)
    n_flights = len(pts) * len(g["evaluation"]["noise"]) * len(g["evaluation"]["seeds"])
    if args.dry_run:
        print(f"{args.grid}: {len(pts)} grid points, {n_flights} flights")
        for p in pts:
            print(f"{p['name']}: {' '.join(training_command(p, Path('<out>/points') / p['name'] / 'train', 'python'))}")
        return 0
    out = (args.out or default_out()).resolve()
    earlier = [f for f in RESULT_FILES if (out / f).exists()]
    if earlier:
        print(f"sweep: {out} holds an earlier sweep ({', '.join(earlier)}): choose another --out "
              "(nothing is overwritten)", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)

    t_ray = time.time()
    ray, started, address, resources = start_ray(args.num_cpus)
    t_ray = time.time() - t_ray
    meta = {"grid": g, "points": pts, "flights": n_flights, "argv": sys.argv if argv is None else list(argv),
            "commit": _git_commit(), "started": datetime.datetime.now().isoformat(timespec="seconds"),
            "driver": socket.gethostname(), "repo": str(REPO), "ray": {"address": address, "resources": resources,
                                                                         "version": ray.__version__, "start_s": round(t_ray, 1)}}
    _atomic_write(out / "sweep.json", json.dumps(meta, indent=1) + "\n")
    cpus = int(resources.get("CPU", 0))
    print(f"sweep: {len(pts)} grid points ({g['algo']}), {n_flights} flights, Ray {address} with {cpus} CPUs "
          f"({'started' if address == 'local' else 'joined'} in {t_ray:.1f} s) -> {out}", file=sys.stderr)

    from tqdm import tqdm
    task = ray.remote(num_cpus=1)(run_point)
    pending = {task.remote(p, str(out), g["evaluation"], args.train_timeout): p for p in pts}
    rows: list[dict] = []
    failed_points = 0
    bar = tqdm(total=len(pts), desc="sweep", unit="point", file=sys.stderr, disable=args.no_progress, dynamic_ncols=True)
    interrupted = False
    try:
        with open(out / "results.jsonl", "a") as jl:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    p = pending.pop(ref)
                    try:
                        got = ray.get(ref)
                    except Exception as e:   # noqa: BLE001 - the task itself died (worker crash, Ray error)
                        got = [error_row(p, f"task failed: {type(e).__name__}: {_last_line(str(e))}")]
                    for r in got:
                        jl.write(json.dumps(r) + "\n")
                    jl.flush()
                    os.fsync(jl.fileno())
                    rows.extend(got)
                    bad = [r for r in got if r.get("error")]
                    failed_points += bool(bad)
                    flown = [r for r in got if "eval_noise" in r and not r.get("error")]
                    line = (f"{p['name']}: " + (f"trained {got[0]['train_wall_s']:.0f} s, {got[0]['train_env_steps']} steps; "
                                               if got[0].get("train_wall_s") is not None else "")
                            + f"{sum(bool(r.get('success')) for r in flown)}/{len(flown)} flights succeeded"
                            + (f"; ERROR {bad[0]['error']}" if bad else ""))
                    print(line, file=sys.stderr, flush=True) if args.no_progress else tqdm.write(line, file=sys.stderr)
                    _atomic_write(out / "table.md", table(rows))
                    bar.update(1)
                    bar.set_postfix(failed=failed_points)
    except KeyboardInterrupt:
        interrupted = True
        print(f"sweep: interrupted; {len(pending)} grid points not finished (cancelled)", file=sys.stderr)
        for ref in pending:
            ray.cancel(ref, force=True)
    finally:
        bar.close()
        if rows:
            _atomic_write(out / "table.md", table(rows))
            write_csv(out / "results.csv", rows)
        if started:
            ray.shutdown()
    if rows:
        print(table(rows))
    errors = sum(bool(r.get("error")) for r in rows)
    print(f"sweep: {len(rows)} rows, {errors} with errors ({failed_points} of {len(pts)} grid points) -> "
          f"{out}/table.md, results.jsonl, results.csv", file=sys.stderr)
    if interrupted:
        return 130
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
