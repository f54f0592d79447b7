"""Evaluate actors and classical controllers through the C flight loop, the way they would fly.

Each flight is one run of the flight launcher (ffm.flight.launcher, what `make run` uses): the checkpoint
exported to a header and compiled into ffm-flight in the flight's own folder, the simulator node and the
runtime talking LCM inside a private network namespace, lcm-logger recording, the metrics from the log
(logtools.summary) and the verdict the simulator's own. Nothing is evaluated in Python: what this reports
is what the flight runtime did.

    python -m ffm.training.flight_eval --policy dagger=runtime/policy/default_policy.pt \
        --controller resolved-rate --noise off,on --seeds 1,2,3 --out runs/eval-cases

Writes into --out: one folder per flight (flight.lcmlog, summary.json, the processes' output),
results.json (every flight) and table.md (one row per entry and noise setting, over the seeds).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

from tqdm import tqdm

from ffm.flight.launcher import CONTROLLERS

REPO = Path(__file__).resolve().parent.parent


class FlightError(RuntimeError):
    """The flight could not run (build, netns or process failure), as opposed to a flight that failed."""


def fly(run_dir: Path, *, policy: Path | None = None, controller: str = "mlp", noise: bool = False, seed: int = 0,
        mode: str = "lockstep", noise_frame: str = "ee", timeout_s: float = 600.0) -> dict:
    """One flight through the flight launcher (python -m ffm.flight.launcher, the one `make run` uses);
    returns its summary.json plus what flew it. The launcher validates the options, builds the policy
    into run_dir, runs the three processes in a private network namespace and judges the episode by the
    simulator's verdict: `success` is its verdict (exit 0), never recomputed here.
    policy: a checkpoint (.pt) or exported header (.h) for the mlp controller (None: the shipped default); a joint-rate
    policy flies with mlp-rate (launcher.policy_controller).
    noise_frame: "ee" (the paper's: on the EE-relative vectors) or "inertial" (on the inertial values).
    Raises FlightError when the flight could not run (the launcher's exit 2)."""
    if noise_frame not in ("ee", "inertial"):
        raise ValueError(f"noise_frame must be ee or inertial, got {noise_frame!r}")
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    if policy is not None and not Path(policy).is_file():
        raise FileNotFoundError(f"policy {policy}: no such file")
    if controller == "mlp":     # a policy, by the controller for its kind: a --policy file's, or the compiled-in one's
        from ffm.flight.launcher import compiled_controller, policy_controller
        controller = (policy_controller(str(policy)) if policy is not None
                      else compiled_controller(os.environ.get("FFM_BIN", str(REPO / "build/bin"))))
    if policy is not None and controller not in ("mlp", "mlp-rate"):
        raise ValueError(f"a policy file only applies to the mlp (or, for a joint-rate policy, mlp-rate) controller, "
                         f"not {controller!r}")
    run_dir = Path(run_dir)
    if run_dir.is_dir() and any(run_dir.iterdir()):
        raise FileExistsError(f"{run_dir} exists and is not empty: choose another run folder")
    cmd = [sys.executable, "-m", "ffm.flight.launcher", "--quiet", "--mode", mode, "--noise", "1" if noise else "0",
           "--noise-frame", noise_frame, "--seed", str(seed), "--controller", controller,
           "--run-dir", str(run_dir.resolve()), "--timeout", str(timeout_s),
           "--bin", os.environ.get("FFM_BIN", str(REPO / "build/bin"))]
    if policy is not None:
        cmd += ["--policy", str(Path(policy).resolve())]
    # The launcher stops its children itself (TERM, then KILL, by process group; they die with it).
    p = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        out, _ = p.communicate(timeout=timeout_s + 60)   # the launcher's own --timeout comes first
    except subprocess.TimeoutExpired as e:
        p.terminate()
        try:
            out, _ = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate()
        raise FlightError(f"flight in {run_dir} did not finish in {timeout_s:.0f} s") from e
    text = out.decode(errors="replace")
    if run_dir.is_dir():
        (run_dir / "launcher.out").write_text(text)
    summary = run_dir / "summary.json"
    # the launcher: 0 the episode succeeded, 1 it failed (still a result), 2 the flight could not run
    if p.returncode not in (0, 1) or not summary.is_file():
        raise FlightError(f"flight in {run_dir} could not run (exit {p.returncode}):\n{text[-2000:]}")
    r = json.loads(summary.read_text())
    verdict = json.loads((run_dir / "verdict.json").read_text())
    r.update(controller=controller, policy=str(policy) if policy else "default", mode=mode, seed=seed,
             noise=bool(noise), noise_frame=noise_frame if noise else None, run_dir=str(run_dir))
    r["success"] = p.returncode == 0
    r["verdict"] = (verdict.get("node") or {}).get("verdict")
    r["verdict_why"] = verdict.get("why")
    return r


def stats(vals):
    """mean, min, max and count of the values that are not None or NaN (None if there are none)."""
    vals = [v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if not vals:
        return None
    return {"mean": sum(vals) / len(vals), "min": min(vals), "max": max(vals), "n": len(vals)}


METRICS = [("min_distance_m", "min d (m)", "{:.3f}"), ("min_orientation_error_deg", "min theta (deg)", "{:.2f}"),
           ("time_to_capture_s", "capture (s)", "{:.2f}"), ("capture_hold_fraction", "held", "{:.0%}"),
           ("peak_joint_speed_sq", "peak sum qd^2", "{:.2f}"), ("min_obstacle_clearance_m", "obstacle clearance (m)", "{:.3f}"),
           ("self_collisions", "self-coll.", "{:.0f}"), ("cycle_slips", "slips", "{:.0f}")]


def format_stats(st, fmt):
    """'mean (min-max)' with fmt, the mean alone when all are equal, '-' when there is nothing."""
    if st is None:
        return "-"
    if st["n"] == 1 or st["min"] == st["max"]:
        return fmt.format(st["mean"])
    return f"{fmt.format(st['mean'])} ({fmt.format(st['min'])}-{fmt.format(st['max'])})"


def noise_label(r: dict) -> str:
    """off, on (the paper's EE-relative noise) or inertial."""
    if not r["noise"]:
        return "off"
    return "inertial" if r.get("noise_frame") == "inertial" else "on"


def table(results: list[dict]) -> str:
    """Markdown, one row per (entry, noise): mean over seeds (min-max in brackets); capture (s) over the
    flights that captured; success = the simulator's verdict (the launcher's exit 0)."""
    groups: dict = {}
    for r in results:
        groups.setdefault((r["name"], noise_label(r)), []).append(r)
    head = ["entry", "noise", "flights", "success"] + [h for _, h, _ in METRICS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (name, noise), rs in groups.items():
        row = [name, noise, str(len(rs)), f"{sum(r['success'] for r in rs)}/{len(rs)}"]
        for key, _, fmt in METRICS:
            row.append(format_stats(stats([r.get(key) for r in rs]), fmt))
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def parse_entry(text: str, kind: str) -> tuple[str, str, Path | None]:
    """--policy NAME=PATH or PATH; --controller NAME."""
    if kind == "controller":
        if text not in CONTROLLERS:
            raise argparse.ArgumentTypeError(f"--controller must be one of {', '.join(CONTROLLERS)}, got {text!r}")
        return text, text, None
    name, sep, path = text.partition("=")
    if not sep:
        name, path = Path(text).parent.name or Path(text).stem, text
    p = Path(path)
    if p.suffix not in (".pt", ".h"):
        raise argparse.ArgumentTypeError(f"--policy {text}: expected a checkpoint (.pt) or exported header (.h)")
    if not p.is_file():
        raise argparse.ArgumentTypeError(f"--policy {text}: {p} does not exist")
    return name, "mlp", p


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m ffm.training.flight_eval", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", action="append", default=[], metavar="NAME=CKPT",
                    help="an actor to fly (checkpoint .pt or header .h); repeatable")
    ap.add_argument("--controller", action="append", default=[], metavar="NAME",
                    help=f"a controller built into ffm-flight: {', '.join(CONTROLLERS)} (mlp = the shipped policy, flown by "
                         "the controller for its kind: mlp-rate for the joint-rate default); repeatable")
    ap.add_argument("--noise", default="off,on",
                    help="comma-separated: off, on (the paper's, EE-relative), inertial (on the inertial values) (default off,on)")
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated simulator seeds (default 1,2,3)")
    ap.add_argument("--mode", default="lockstep", choices=["lockstep", "realtime"])
    ap.add_argument("--out", required=True, type=Path, help="output folder (must not hold an earlier evaluation)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    try:
        entries = [parse_entry(t, "policy") for t in args.policy] + [parse_entry(t, "controller") for t in args.controller]
        noises = []
        for n in args.noise.split(","):
            if n not in ("off", "on", "inertial"):
                raise argparse.ArgumentTypeError(f"--noise: expected off, on or inertial, got {n!r}")
            noises.append(n)
        seeds = [int(s) for s in args.seeds.split(",")]
    except (argparse.ArgumentTypeError, ValueError) as e:
        ap.error(str(e))
    if not entries:
        ap.error("nothing to fly: give --policy and/or --controller")
    if (args.out / "results.json").exists():
        ap.error(f"{args.out}/results.json exists: choose another --out (nothing is overwritten)")
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = [(e, n, s) for e in entries for n in noises for s in seeds]
    results = []
    for (name, controller, policy), noise, seed in tqdm(jobs, desc="flights", file=sys.stderr, disable=args.no_progress):
        d = args.out / f"{name}-noise_{noise}-seed{seed}"
        r = fly(d, policy=policy, controller=controller, noise=noise != "off", seed=seed, mode=args.mode,
                noise_frame="inertial" if noise == "inertial" else "ee")
        r["name"] = name
        results.append(r)
        (args.out / "results.partial.json").write_text(json.dumps(results, indent=1) + "\n")
    (args.out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    (args.out / "results.partial.json").unlink()
    md = table(results)
    (args.out / "table.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
