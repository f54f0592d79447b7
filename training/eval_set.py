"""eval-set: fly every scenario of a held-out set through the C flight loop and tabulate the simulator's verdicts.

    python -m ffm.training.eval_set [--set benchmark|validation] [--controller mlp|pd-ik|resolved-rate|hold-avoid|plan|mlp-hold|mlp-rate]
                                    [--policy FILE.h|FILE.pt] [--obstacle-radius M|scenario] [--noise 0|1]
                                    [--jobs 2] [--out DIR]
    make eval-set [SET=benchmark] [CONTROLLER=mlp] [POLICY=...] [NOISE=0] [JOBS=2] [OUT=dir] [ARGS=...]

Every scenario file is validated first (training/scenarios.py check_file: the simulator's loader, then the
distribution's reachability and time rules); a bad one is named and nothing flies (exit 2). A --policy is
exported (a .pt) and compiled into one ffm-flight once (`make flight-policy`, as the launcher does), then
every flight flies that binary; the policy CRC the runtime reports is checked against the header's on every
flight. Each flight is one run of the flight launcher (ffm.flight.launcher: private network namespace,
lcm-logger, ffsim-node and ffm-flight in lockstep over LCM), --jobs at a time (default 2: both cores).

The verdict of each episode is the simulator's (the node's result, read by the launcher's node_verdict),
never recomputed here. Written into OUT: episodes.csv (one row per scenario), summary.json, and each flight's
run folder under flights/ (the .lcmlog is deleted for strict successes unless --keep-logs).
Printed: strict success % (0.05 m / 5 deg held >= 1 s, no collision), capture % (the paper's rule: region
0.2 m / 30 deg entered and stayed in, no collision), median and p90 time to capture (first entry into the
paper region, over the captured episodes; and the strict one's first entry over the strict successes), min
obstacle and self clearance, peak sum(qdot^2), collision episodes; the last line is

    eval-set: <N> scenarios, strict success <S>%, capture <C>%, median capture <T> s, collisions <K>

Against what physics allows (--reference, default docs/data/time_optimal.csv, `none` to leave out): each
benchmark scenario with a verified time-optimal reference (training/time_optimal.py, docs/time_optimal.md) gets
the reference's strict entry time (`time_optimal_s`) and the episode's strict entry over it
(`strict_over_optimal`; a miss is infinitely slow, so the median is finite only while more than half of those
scenarios succeed), printed as

    against the time-optimal reference (<N> scenarios where it is computed): strict <K> of <N>, strict entry / optimal: median <R>

References computed after the flights: `--rejoin DIR` judges DIR's episodes again against --reference as it
is now, without flying (episodes.csv and summary.json rewritten, atomically).

The reference file names its scenarios by file name only, so it applies to the files of the benchmark folder
(sim_ode/scenarios/benchmark/), never to a file elsewhere that happens to share a name.

Exit status: 0 every flight ran (whatever the verdicts), 2 a scenario was invalid or a flight could not run.
"""
from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ffm import REPO
from ffm.flight.launcher import CONTROLLERS, POLICY_CONTROLLERS, RADIUS_CONTROLLERS
from ffm.training.time_optimal import is_verified

COLUMNS = ["index", "scenario", "controller", "noise", "seed", "exit_status", "verdict", "paper_success",
           "strict_success", "collision", "time_to_capture_s", "strict_time_to_capture_s", "strict_longest_hold_s",
           "paper_longest_hold_s", "min_distance_m", "min_orientation_error_deg", "final_distance_m",
           "final_orientation_error_deg", "min_obstacle_clearance_m", "min_self_clearance_m",
           "min_target_clearance_m", "peak_joint_speed_sq", "self_collisions", "obstacle_collisions",
           "time_estimate_s", "obstacle_radius", "time_optimal_s", "strict_over_optimal", "wall_s", "error",
           "run_dir", "plan", "plan_outcome"]
# columns a file of an earlier version may lack (--rejoin reads them as empty)
OPTIONAL_COLUMNS = {"plan", "plan_outcome"}
PLAN_OUTCOMES = ("completed", "refused", "aborted")
DEFAULT_REFERENCE = REPO / "docs" / "data" / "time_optimal.csv"


class EvalError(Exception):
    pass


def _bad(option, why):
    return EvalError(f"bad option {option}: {why}")


def scenario_files(set_name: str, files: list[str] | None) -> list[Path]:
    from ffm.training import scenarios
    if files:
        return [Path(f) for f in files]
    if set_name not in scenarios.SET_DIRS:
        raise _bad("--set", f"{set_name!r}: expected benchmark or validation")
    out = scenarios.set_files(set_name)
    if not out:
        raise EvalError(f"no *.scenario files in {scenarios.SET_DIRS[set_name]}")
    return out


def validate_all(paths: list[Path]) -> dict:
    """Every file checked before anything flies: {path: Draw}; EvalError naming the first bad one."""
    from ffm.training import scenarios
    kin, out = scenarios.Kinematics(), {}
    for p in paths:
        try:
            out[p] = scenarios.check_file(p, kin=kin)
        except scenarios.ScenarioError as e:
            raise EvalError(f"invalid scenario: {e}") from None
    return out


def load_reference(path: Path) -> dict[str, float]:
    """The verified rows of a time-optimal reference CSV (training/time_optimal.py's): {scenario file name:
    strict entry time, s}. Rows not verified are left out (their torques did not hold the capture when flown).
    EvalError naming the file, the line and the column of anything malformed."""
    try:
        text = path.read_text()
    except OSError as e:
        raise _bad("--reference", f"{path}: {e.strerror or e}") from None
    reader = csv.DictReader(text.splitlines())
    need = ("scenario", "time_to_capture_s", "status")
    missing = [c for c in need if c not in (reader.fieldnames or [])]
    if missing:
        raise _bad("--reference", f"{path}: no column {', '.join(missing)} in its header line")
    out: dict[str, float] = {}
    for line, row in enumerate(reader, start=2):
        name, status = (row.get("scenario") or "").strip(), (row.get("status") or "").strip()
        if not name.endswith(".scenario") or "/" in name or name.startswith("."):
            raise _bad("--reference", f"{path} line {line}: column scenario = {name!r}: expected a file name "
                                      "NNN.scenario of the benchmark")
        if not is_verified(status):
            continue
        try:
            t = float(row.get("time_to_capture_s") or "")
        except ValueError:
            t = float("nan")
        if not (math.isfinite(t) and 0.0 < t <= 1e3):
            raise _bad("--reference", f"{path} line {line}: column time_to_capture_s = "
                                      f"{row.get('time_to_capture_s')!r}: expected seconds > 0 on a verified row")
        if name in out:
            raise _bad("--reference", f"{path} line {line}: scenario {name} has a second verified row")
        out[name] = t
    return out


def reference_for(path: Path, refs: dict[str, float]) -> float | None:
    """The reference time of a scenario file: only a file of the benchmark folder (the CSV names files by name)."""
    from ffm.training import scenarios
    if path.resolve().parent != scenarios.SET_DIRS["benchmark"].resolve():
        return None
    return refs.get(path.name)


def join_reference(row: dict, t_opt: float | None) -> dict:
    """Adds time_optimal_s and strict_over_optimal (inf for a miss) to an episode row that has a reference."""
    if t_opt is None or row["exit_status"] not in (0, 1):
        return row
    row["time_optimal_s"] = t_opt
    ts = row.get("strict_time_to_capture_s")
    hit = row.get("strict_success") and ts is not None and math.isfinite(float(ts))
    row["strict_over_optimal"] = round(float(ts) / t_opt, 4) if hit else float("inf")
    return row


_BOOLS = ("paper_success", "strict_success", "collision")
_INTS = ("index", "noise", "seed", "exit_status", "self_collisions", "obstacle_collisions")
_TEXT = ("scenario", "controller", "verdict", "error", "run_dir", "plan", "plan_outcome")


def read_episodes(path: Path) -> list[dict]:
    """The rows of an episodes.csv this tool wrote, typed as fly_one returns them (empty cells None); a file
    without its columns, or a cell that is not its column's type, is refused, naming the line and column."""
    try:
        with open(path, newline="") as f:
            rd = csv.DictReader(f)
            if rd.fieldnames is None or set(COLUMNS) - OPTIONAL_COLUMNS - set(rd.fieldnames):
                raise EvalError(f"{path}: not an episodes.csv of eval-set (columns {rd.fieldnames})")
            raw = list(rd)
    except OSError as e:
        raise EvalError(f"{path}: cannot read: {e.strerror}") from None
    rows = []
    for line, r in enumerate(raw, start=2):
        t = {}
        for k in COLUMNS:
            v = r.get(k) or ""
            try:
                if k in _TEXT:
                    t[k] = v
                elif v == "":
                    t[k] = None
                elif k in _BOOLS:              # written as 0 / 1 (fly_one's ints)
                    if v not in ("0", "1"):
                        raise ValueError(v)
                    t[k] = int(v)
                elif k in _INTS:
                    t[k] = int(v)
                else:
                    t[k] = float(v)
            except ValueError:
                want = "0 or 1" if k in _BOOLS else "an integer" if k in _INTS else "a number"
                raise EvalError(f"{path}: line {line}, column {k}: {v!r} is not {want}") from None
        rows.append(t)
    return rows


def rejoin(out: Path, reference: str) -> int:
    """--rejoin: the episodes of an earlier run judged again against the references as they are now (a
    reference computed after the flights), without flying: episodes.csv and summary.json rewritten, atomically."""
    from ffm.fileio import atomic_write_json, atomic_write_text
    try:
        rows = read_episodes(out / "episodes.csv")
        try:
            old = json.loads((out / "summary.json").read_text())
        except (OSError, ValueError):
            raise EvalError(f"{out / 'summary.json'}: missing or not JSON") from None
        refs = {} if reference == "none" else load_reference(Path(reference))
    except EvalError as e:
        print(f"eval-set: {e}", file=sys.stderr)
        return 2
    bench = REPO / "sim_ode" / "scenarios" / "benchmark"
    for r in rows:
        r.pop("time_optimal_s", None)
        r.pop("strict_over_optimal", None)
        if old.get("set") == "benchmark":
            join_reference(r, reference_for(bench / r["scenario"], refs))
    atomic_write_text(out / "episodes.csv", _episodes_csv(rows))
    s = summarize(rows)
    for k in ("set", "controller", "policy", "obstacle_radius", "noise", "actuation_delay_ms", "out", "plans",
              "flown_with_plan", *(f"plans_{o}" for o in PLAN_OUTCOMES)):
        if k in old:
            s[k] = old[k]
    atomic_write_json(out / "summary.json", {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                                             for k, v in s.items()})
    print(f"episodes: {out / 'episodes.csv'} (judged again against {reference})")
    print(report(s), flush=True)
    return 0


def _episodes_csv(rows: list[dict]) -> str:
    import io
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in COLUMNS})
    return buf.getvalue()


def build_policy(policy: Path, out: Path, bin_dir: Path) -> tuple[Path, str]:
    """Export (a .pt) and compile the policy into one ffm-flight; a bin folder with it and the node."""
    from ffm.flight.launcher import header_crc
    pdir = out / "policy"
    pdir.mkdir(parents=True, exist_ok=True)
    header = pdir / "policy.h"
    if policy.suffix == ".pt":
        r = subprocess.run([sys.executable, "-m", "ffm.export.ffm_export", str(policy), "-o", str(header)],
                           capture_output=True, text=True)
        if r.returncode:
            raise EvalError(f"export of {policy} failed:\n{r.stdout}{r.stderr}")
    elif policy.suffix == ".h":
        header.write_bytes(policy.read_bytes())
    else:
        raise _bad("--policy", f"{policy}: expected an exported header (.h) or a checkpoint (.pt)")
    crc = header_crc(header)
    if crc is None:
        raise EvalError(f"{header}: no FFM_POLICY_CRC32: not an exported policy header")
    r = subprocess.run(["make", "-s", "--no-print-directory", "-C", str(REPO), "flight-policy",
                        f"BUILD={bin_dir.parent}", f"POLICY_HEADER={header}", f"FLIGHT_POLICY_DIR={pdir / 'build'}"],
                       capture_output=True, text=True)
    exe = pdir / "build" / "ffm-flight"
    if r.returncode or not os.access(exe, os.X_OK):
        raise EvalError(f"make flight-policy failed:\n{r.stdout}{r.stderr}")
    b = out / "bin"
    b.mkdir(exist_ok=True)
    for name, target in (("ffsim-node", bin_dir / "ffsim-node"), ("ffm-flight", exe)):
        link = b / name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(target.resolve())
    return b, crc


def plan_for(plans: Path, scenario: Path) -> Path | None:
    """--controller plan: the scenario's plan file in the --plans folder (<stem>.plan), or None."""
    from ffm.training.time_optimal import plan_path
    f = plan_path(plans, Path(scenario).name)
    return f if f.is_file() else None


def plan_outcome(runtime_out: Path) -> str:
    """How the runtime's plan ended, from its phase lines (docs/baselines.md, plan): completed (the whole plan
    flown, then hold-avoid), refused (at the start: another situation), aborted (tracking or target), or ""
    when it says none (it never started, or the file is missing)."""
    import re
    try:
        text = runtime_out.read_text(errors="replace")
    except OSError:
        return ""
    ends = re.findall(r"plan: (completed|refused|aborted) at", text)
    return ends[-1] if ends else ""


def fly_one(i: int, path: Path, args, out: Path, bin_dir: Path, crc: str | None, draw) -> dict:
    from ffm.flight.launcher import LaunchError, node_verdict
    from ffm.logtools import flightlog
    rd = out / "flights" / f"{i:03d}"
    seed = args.seed + i
    controller, extra, plan = args.controller, (["--obstacle-radius", args.obstacle_radius] if args.obstacle_radius else []), ""
    if controller == "plan":
        f = plan_for(args.plans, path)
        if f is not None:
            extra, plan = ["--plan", str(f)], f.name
        else:     # no plan for this scenario: what the mission flies without one, told the radius it knows
            controller, extra = "hold-avoid", ["--obstacle-radius", "scenario"]
    cmd = [sys.executable, "-m", "ffm.flight.launcher", "--quiet", "--mode", "lockstep", "--controller",
           controller, "--noise", str(args.noise), "--seed", str(seed), "--scenario", str(path),
           "--run-dir", str(rd), "--timeout", str(args.timeout), "--bin", str(bin_dir),
           "--actuation-delay-ms", args.actuation_delay_ms, *extra]
    t0 = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True)
    row = {"index": i, "scenario": str(path), "controller": controller, "noise": args.noise, "seed": seed,
           "exit_status": p.returncode, "wall_s": round(time.monotonic() - t0, 2), "run_dir": str(rd),
           "time_estimate_s": round(draw.time_estimate_s, 3), "obstacle_radius": float(draw.scenario.obstacle_radius),
           "error": "", "plan": plan}
    rd.mkdir(parents=True, exist_ok=True)
    (rd / "launcher.out").write_text(p.stdout + p.stderr)
    if plan:
        row["plan_outcome"] = plan_outcome(rd / "runtime.out")
    if p.returncode not in (0, 1):
        row["error"] = (p.stderr.strip().splitlines() or ["launcher exit %d" % p.returncode])[-1]
        return row
    try:
        log = flightlog.read(str(rd / "flight.lcmlog"))
        nv = node_verdict(rd, log)
        if nv is None:
            raise LaunchError("the node reported no verdict")
        if crc is not None:
            summ = json.loads((rd / "summary.json").read_text())
            if str(summ.get("policy_hash", "")).lower() != crc:
                raise LaunchError(f"the runtime flew policy {summ.get('policy_hash')}, the header is {crc}")
    except (LaunchError, flightlog.LogError, OSError, ValueError) as e:
        row["exit_status"], row["error"] = 2, str(e)
        return row
    f = nv["fields"]
    row.update({k: f.get(k) for k in COLUMNS if k in f and k not in row})
    row["verdict"] = nv["verdict"]
    for k in ("paper_success", "strict_success", "collision"):
        row[k] = int(bool(f.get(k)))
    for k in ("time_to_capture_s", "strict_time_to_capture_s"):
        if row.get(k) is not None and row[k] < 0:
            row[k] = float("nan")
    if row["exit_status"] != (0 if nv["success"] else 1):
        row["error"] = f"launcher exit {row['exit_status']} but the simulator says {nv['verdict']}"
        row["exit_status"] = 2
    if row["strict_success"] and not args.keep_logs:
        (rd / "flight.lcmlog").unlink(missing_ok=True)
    return row


def _pct(x, n):
    return 100.0 * x / n if n else float("nan")


def summarize(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["exit_status"] in (0, 1)]
    n = len(ok)

    def col(k, rs=ok):
        return np.array([float(r[k]) for r in rs if r.get(k) is not None and math.isfinite(float(r[k]))])
    cap = [r for r in ok if r["paper_success"]]
    strict = [r for r in ok if r["strict_success"]]
    tc, ts = col("time_to_capture_s", cap), col("strict_time_to_capture_s", strict)

    def q(a, p):
        return float(np.percentile(a, p)) if a.size else float("nan")
    qd = col("peak_joint_speed_sq")
    ref = [r for r in ok if r.get("strict_over_optimal") is not None]
    ratios = np.array([float(r["strict_over_optimal"]) for r in ref])      # inf for a miss
    return {
        "reference_scenarios": len(ref), "reference_strict": sum(1 for r in ref if r["strict_success"]),
        # the misses are +inf in the median: it is finite only while more than half succeed
        "median_strict_over_optimal": float(np.median(ratios)) if ratios.size else float("nan"),
        "scenarios": len(rows), "flown": n, "flights_failed": len(rows) - n,
        "strict_success_pct": _pct(len(strict), n), "capture_pct": _pct(len(cap), n),
        "median_capture_s": q(tc, 50), "p90_capture_s": q(tc, 90),
        "median_strict_capture_s": q(ts, 50), "p90_strict_capture_s": q(ts, 90),
        "min_obstacle_clearance_m": q(col("min_obstacle_clearance_m"), 0),
        "min_self_clearance_m": q(col("min_self_clearance_m"), 0),
        "peak_qdot_sq_max": float(qd.max()) if qd.size else float("nan"),
        "peak_qdot_sq_median": q(qd, 50),
        "collisions": sum(1 for r in ok if r["collision"]),
        "self_collision_episodes": sum(1 for r in ok if (r.get("self_collisions") or 0) > 0),
        "obstacle_collision_episodes": sum(1 for r in ok if (r.get("obstacle_collisions") or 0) > 0),
        "verdicts": {v: sum(1 for r in ok if r["verdict"] == v) for v in sorted({r["verdict"] for r in ok})},
    }


def _fmt(x, nd=1):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def report(s: dict) -> str:
    lines = [
        f"flown {s['flown']} of {s['scenarios']} ({s['flights_failed']} flights failed to run); verdicts {s['verdicts']}",
        f"strict success (0.05 m, 5 deg, held >= 1 s, no collision): {_fmt(s['strict_success_pct'])} %",
        f"capture (paper: 0.2 m, 30 deg entered and stayed in, no collision): {_fmt(s['capture_pct'])} %",
        f"time to capture (paper region, captured episodes): median {_fmt(s['median_capture_s'], 2)} s, "
        f"p90 {_fmt(s['p90_capture_s'], 2)} s; strict region (strict successes): median "
        f"{_fmt(s['median_strict_capture_s'], 2)} s, p90 {_fmt(s['p90_strict_capture_s'], 2)} s",
        f"min clearance: obstacle {_fmt(s['min_obstacle_clearance_m'], 3)} m, self {_fmt(s['min_self_clearance_m'], 3)} m",
        f"peak sum(qdot^2): max {_fmt(s['peak_qdot_sq_max'], 2)}, median {_fmt(s['peak_qdot_sq_median'], 2)} rad^2/s^2",
        f"collision episodes: {s['collisions']} (self {s['self_collision_episodes']}, obstacle "
        f"{s['obstacle_collision_episodes']})",
    ]
    if s.get("flown_with_plan") is not None:
        lines.append(f"flown with a plan: {s['flown_with_plan']} of {s['scenarios']} (the others: hold-avoid, "
                     f"told the scenario's obstacle radius); the plans: "
                     + ", ".join(f"{o} {s.get('plans_' + o, 0)}" for o in PLAN_OUTCOMES))
    if s.get("reference_scenarios"):
        lines.append(f"against the time-optimal reference ({s['reference_scenarios']} scenarios where it is computed): "
                     f"strict {s['reference_strict']} of {s['reference_scenarios']}, strict entry / optimal: median "
                     f"{_fmt(s['median_strict_over_optimal'], 2)}")
    lines += [
        f"eval-set: {s['flown']} scenarios, strict success {_fmt(s['strict_success_pct'])}%, capture "
        f"{_fmt(s['capture_pct'])}%, median capture {_fmt(s['median_capture_s'], 2)} s, collisions {s['collisions']}",
    ]
    return "\n".join(lines)


class Progress:
    def __init__(self, total: int, quiet: bool):
        self.total, self.done, self.strict, self.cap, self.failed = total, 0, 0, 0, 0
        self.t0, self.quiet, self.lock = time.monotonic(), quiet, threading.Lock()

    def update(self, row):
        with self.lock:
            self.done += 1
            self.strict += int(bool(row.get("strict_success")))
            self.cap += int(bool(row.get("paper_success")))
            self.failed += int(row["exit_status"] not in (0, 1))
            if self.quiet:
                return
            w = 30
            k = int(w * self.done / self.total)
            el = time.monotonic() - self.t0
            eta = el / self.done * (self.total - self.done)
            print(f"\r[{'#' * k}{'.' * (w - k)}] {self.done}/{self.total}  strict {self.strict}  capture {self.cap}"
                  f"  failed {self.failed}  {el:.0f} s, eta {eta:.0f} s ", end="", file=sys.stderr, flush=True)

    def close(self):
        if not self.quiet:
            print(file=sys.stderr, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ffm.training.eval_set", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", default="benchmark", help="benchmark (default) | validation")
    ap.add_argument("--scenarios", nargs="+", default=None, metavar="FILE", help="fly these files instead of a set")
    ap.add_argument("--limit", type=int, default=0, help="only the first N scenarios (default all)")
    ap.add_argument("--controller", default="",
                    help="mlp | " + " | ".join(CONTROLLERS[1:]) + " (default: the policy's own, mlp for a torque "
                         "policy and mlp-rate for a joint-rate one)")
    ap.add_argument("--obstacle-radius", default="", metavar="M|scenario",
                    help="hold-avoid, mlp-hold and mlp-rate only: the radius they keep clear of (m), or 'scenario' for each file's own "
                         "(mission knowledge: the bus carries the centre only); default its 0.2 m")
    ap.add_argument("--policy", default="", help="mlp, mlp-hold and mlp-rate only: a checkpoint (.pt) or header (.h); default the shipped one")
    ap.add_argument("--plans", type=Path, default=None, metavar="DIR",
                    help="plan only (and required by it): the folder of plan files, DIR/<scenario stem>.plan "
                         "(python -m ffm.training.time_optimal --plans DIR writes them); a scenario without one "
                         "flies hold-avoid told the file's radius, and its row says so (controller hold-avoid, "
                         "plan empty)")
    ap.add_argument("--noise", default="0", help="0 | 1: the paper's sensor noise")
    ap.add_argument("--seed", type=int, default=0, help="noise seed of scenario i is SEED + i (default 0)")
    ap.add_argument("--actuation-delay-ms", default="0", metavar="MS",
                    help="the node's plant delay model: each command takes effect MS into its 25 ms step, "
                         "0 <= MS < 25 (default 0): a model mismatch the controller did not plan for")
    ap.add_argument("--jobs", type=int, default=2, help="flights at a time (default 2)")
    ap.add_argument("--timeout", type=float, default=300.0, help="per flight, s (default 300)")
    ap.add_argument("--bin", default="", help="ffsim-node and ffm-flight (default $FFM_BIN or build/bin)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (new or empty; default runs/eval-set-...)")
    ap.add_argument("--keep-logs", action="store_true", help="keep every flight.lcmlog (default: not the strict successes')")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--reference", default=str(DEFAULT_REFERENCE), metavar="CSV|none",
                    help="time-optimal references to judge the strict entry times against (default "
                         "docs/data/time_optimal.csv; its verified rows, benchmark files only); none: leave out")
    ap.add_argument("--rejoin", type=Path, default=None, metavar="DIR",
                    help="fly nothing: judge the episodes of an earlier run's DIR again against --reference as it is "
                         "now (references computed after the flights); rewrites DIR's episodes.csv and summary.json")
    a = ap.parse_args(argv)
    if a.rejoin is not None:
        return rejoin(a.rejoin.resolve(), a.reference)
    try:
        if not a.controller:   # the policy's own: a --policy file's, or the compiled-in one's (asked of ffm-flight)
            from ffm.flight.launcher import compiled_controller, policy_controller
            a.controller = (policy_controller(a.policy) if a.policy else
                            compiled_controller(str(Path(a.bin or os.environ.get("FFM_BIN") or REPO / "build" / "bin"))))
        if a.controller not in CONTROLLERS:
            raise _bad("--controller", f"{a.controller!r}: expected one of {', '.join(CONTROLLERS)}")
        if a.obstacle_radius and a.controller not in RADIUS_CONTROLLERS:
            raise _bad("--obstacle-radius", f"applies to --controller {' or '.join(RADIUS_CONTROLLERS)} only, "
                                            f"not {a.controller!r}")
        if a.obstacle_radius and a.obstacle_radius != "scenario":
            from ffm.flight.launcher import LaunchError, obstacle_radius
            try:
                obstacle_radius(a.obstacle_radius, None)
            except LaunchError as e:
                raise EvalError(str(e)) from None
        if a.noise not in ("0", "1"):
            raise _bad("--noise", f"{a.noise!r}: expected 0 or 1")
        from ffm.flight.launcher import LaunchError, actuation_delay
        try:
            a.actuation_delay_ms = actuation_delay(a.actuation_delay_ms, "lockstep")   # the launcher's one rule
        except LaunchError as e:
            raise EvalError(str(e)) from None
        if a.policy and a.controller not in POLICY_CONTROLLERS:
            raise _bad("--policy", f"applies to --controller {' or '.join(POLICY_CONTROLLERS)} only, not {a.controller!r}")
        if a.plans is not None and a.controller != "plan":
            raise _bad("--plans", f"applies to --controller plan only, not {a.controller!r}")
        if a.controller == "plan":
            if a.plans is None:
                raise _bad("--plans", "--controller plan needs the folder of plan files (--plans DIR)")
            if not a.plans.is_dir():
                raise _bad("--plans", f"{a.plans}: not a folder")
            a.plans = a.plans.resolve()
        if not 1 <= a.jobs <= 64:
            raise _bad("--jobs", f"{a.jobs}: expected 1..64")
        if a.limit < 0 or not 0 <= a.seed < 1 << 60:
            raise _bad("--limit/--seed", "must be >= 0")
        if not (math.isfinite(a.timeout) and a.timeout > 0):
            raise _bad("--timeout", f"{a.timeout}: expected seconds > 0")
        bin_dir = Path(a.bin or os.environ.get("FFM_BIN") or REPO / "build" / "bin").resolve()
        for exe in ("ffsim-node", "ffm-flight"):
            if not os.access(bin_dir / exe, os.X_OK):
                raise _bad("--bin", f"{bin_dir / exe} is missing (run `make` first)")
        paths = scenario_files(a.set, a.scenarios)
        if a.limit:
            paths = paths[:a.limit]
        draws = validate_all(paths)
        refs = {} if a.reference == "none" else load_reference(Path(a.reference))
        out = a.out or REPO / "runs" / (f"eval-set-{a.set if not a.scenarios else 'files'}-{a.controller}-noise{a.noise}-"
                                        f"{datetime.datetime.now():%Y%m%d-%H%M%S}")
        out = Path(out).resolve()
        if out.exists() and any(out.iterdir()):
            raise _bad("--out", f"{out} exists and is not empty")
        out.mkdir(parents=True, exist_ok=True)
        crc = None
        if a.policy:
            pol = Path(a.policy)
            if not pol.is_file():
                raise _bad("--policy", f"{pol}: no such file")
            print(f"eval-set: building ffm-flight with {pol} ...", file=sys.stderr, flush=True)
            bin_dir, crc = build_policy(pol.resolve(), out, bin_dir)
    except EvalError as e:
        print(f"eval-set: {e}", file=sys.stderr)
        return 2
    print(f"eval-set: {len(paths)} scenarios ({a.set if not a.scenarios else 'files'}), controller {a.controller}"
          f"{' ' + a.policy if a.policy else ''}, noise {a.noise}, lockstep, {a.jobs} at a time -> {out}",
          file=sys.stderr, flush=True)
    prog = Progress(len(paths), a.quiet)
    rows = [None] * len(paths)

    def job(i):
        r = join_reference(fly_one(i, paths[i], a, out, bin_dir, crc, draws[paths[i]]), reference_for(paths[i], refs))
        rows[i] = r
        prog.update(r)
        return r
    with ThreadPoolExecutor(max_workers=a.jobs) as ex:
        list(ex.map(job, range(len(paths))))
    prog.close()
    from ffm.fileio import atomic_write_json, atomic_write_text
    atomic_write_text(out / "episodes.csv", _episodes_csv(rows))
    s = summarize(rows)
    s.update({"set": a.set if not a.scenarios else "files", "controller": a.controller, "policy": a.policy or "shipped",
              "obstacle_radius": a.obstacle_radius or "default",
              **({"plans": str(a.plans), "flown_with_plan": sum(1 for r in rows if r.get("plan")),
                  **{f"plans_{o}": sum(1 for r in rows if r.get("plan_outcome") == o) for o in PLAN_OUTCOMES}}
                 if a.controller == "plan" else {}),
              "noise": int(a.noise), "actuation_delay_ms": float(a.actuation_delay_ms), "out": str(out)})
    atomic_write_json(out / "summary.json", {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                                             for k, v in s.items()})   # n/a (no episode) is null
    for r in rows:
        if r["exit_status"] not in (0, 1):
            print(f"flight {r['index']:03d} ({r['scenario']}) did not run: {r['error']}", file=sys.stderr)
    print(f"episodes: {out / 'episodes.csv'}")
    print(report(s), flush=True)
    return 2 if s["flights_failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
