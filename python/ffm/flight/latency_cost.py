"""What latency costs (issue 16): the same lockstep flight with the plant's actuation delay modelled.

The simulator node's `--actuation-delay-ms MS` makes each command take effect MS into its 25 ms step, the
previous torque on until then: what a plant sees of a computer that answers MS after its state was sampled.
In lockstep that is deterministic, so each row below is exact and repeats on any machine, loaded or not:
the cost of a delay is the policy's, not the scheduler's. Every flight goes through the flight launcher
(each in a private network namespace of its own: lcm-logger, ffm-flight, ffsim-node over LCM, ttl=0) and is
judged by the simulator's verdict (RUN_DIR/result.json).

    python -m ffm.flight.latency_cost [--delays 0,5,10,20] [--controllers mlp,resolved-rate] [--noise 0,1]
                                      [--out DIR]

Writes DIR/latency_cost.csv (one row per flight) and prints a table; exit 2 when a flight did not run.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from ffm import REPO
from ffm.fileio import atomic_write_text
from ffm.flight.launcher import CONTROLLERS

FIELDS = ("controller", "noise", "delay_ms", "verdict", "strict_success", "paper_success", "min_distance_m",
          "min_orientation_error_deg", "time_to_capture_s", "strict_longest_hold_s", "final_distance_m",
          "peak_joint_speed_sq", "actuation_delay_mean_us")


def _list(ap: argparse.ArgumentParser, option: str, text: str, parse, ok) -> list:
    try:
        values = [parse(v) for v in text.split(",") if v.strip()]
    except ValueError:
        ap.error(f"bad {option} {text!r}: expected a comma-separated list")
    if not values or not all(ok(v) for v in values):
        ap.error(f"bad {option} {text!r}: a value is out of range")
    return values


def fly(bin_dir: Path, run_dir: Path, controller: str, noise: int, delay_ms: float, seed: int) -> dict:
    cmd = [sys.executable, "-m", "ffm.flight.launcher", "--mode", "lockstep", "--controller", controller,
           "--noise", str(noise), "--seed", str(seed), "--actuation-delay-ms", repr(delay_ms), "--run-dir",
           str(run_dir), "--bin", str(bin_dir), "--quiet"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode not in (0, 1):   # 1: the episode failed, which is a result; 2: the flight did not run
        raise RuntimeError(f"{controller} at {delay_ms} ms: the flight did not run (exit {p.returncode}): "
                           f"{p.stderr.strip().splitlines()[-1] if p.stderr.strip() else ''}")
    record = json.loads((run_dir / "result.json").read_text())[0]
    row = {"controller": controller, "noise": noise, "delay_ms": delay_ms}
    for k in FIELDS[4:]:
        row[k] = record.get(k)
    row["verdict"] = record["verdict_name"]      # the node's own name of its verdict (ffsim_verdict_name)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ffm.flight.latency_cost", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--delays", default="0,2.5,5,10,15,20,24", help="actuation delays, ms, each in [0, 25)")
    ap.add_argument("--controllers", default="mlp,resolved-rate", help=f"from {', '.join(CONTROLLERS)}")
    ap.add_argument("--noise", default="0,1", help="0 and/or 1: the paper's sensor noise (seed --seed)")
    ap.add_argument("--seed", type=int, default=1, help="the node's noise seed (default 1)")
    ap.add_argument("--bin", default=str(REPO / "build" / "bin"), help="ffsim-node and ffm-flight (default build/bin)")
    ap.add_argument("--out", default="", help="folder for latency_cost.csv (default: a new temporary folder)")
    a = ap.parse_args(argv)
    delays = _list(ap, "--delays", a.delays, float, lambda d: 0.0 <= d < 25.0)
    controllers = _list(ap, "--controllers", a.controllers, str, lambda c: c in CONTROLLERS)
    noises = _list(ap, "--noise", a.noise, int, lambda n: n in (0, 1))
    if not all((Path(a.bin) / exe).is_file() for exe in ("ffsim-node", "ffm-flight")):
        ap.error(f"bad --bin {a.bin!r}: no ffsim-node and ffm-flight there (run `make` first)")
    out = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="latency-cost-"))
    out.mkdir(parents=True, exist_ok=True)
    rows, n = [], len(delays) * len(controllers) * len(noises)
    with tempfile.TemporaryDirectory(prefix="latency-cost-runs-") as tmp:
        for c in controllers:
            for noise in noises:
                for d in delays:
                    print(f"\rlatency_cost: flight {len(rows) + 1}/{n}: {c}, noise {noise}, delay {d:g} ms   ",
                          end="", file=sys.stderr, flush=True)
                    try:
                        rows.append(fly(Path(a.bin), Path(tmp) / f"{c}-{noise}-{d:g}", c, noise, d, a.seed))
                    except RuntimeError as e:
                        print(f"\nlatency_cost: {e}", file=sys.stderr)
                        return 2
    print(file=sys.stderr)
    lines = [",".join(FIELDS)] + [",".join(str(r[k]) for k in FIELDS) for r in rows]
    atomic_write_text(out / "latency_cost.csv", "\n".join(lines) + "\n")
    print("| controller | noise | delay ms | verdict | strict | min d m | min theta deg | capture s | strict hold s | final d m |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        cap = f"{r['time_to_capture_s']:.2f}" if r["time_to_capture_s"] >= 0 else "never"
        print(f"| {r['controller']} | {r['noise']} | {r['delay_ms']:g} | {r['verdict']} | {'yes' if r['strict_success'] else 'no'} "
              f"| {r['min_distance_m']:.4f} | {r['min_orientation_error_deg']:.2f} | {cap} | {r['strict_longest_hold_s']:.2f} "
              f"| {r['final_distance_m']:.4f} |")
    print(f"latency_cost: {len(rows)} flights, rows in {out / 'latency_cost.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
