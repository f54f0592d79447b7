"""Sim-to-sim transfer of the training substep (issue 14): is a policy trained on a coarse simulator still
good in the flight-default one?

The ODE substep is a fidelity setting: training at 0.5 ms costs 0.45 ms per env step, the flight default
(0.025 ms) ten times that. For each substep this trains the shipped pipeline's first stage (DAgger of the
resolved-rate teacher, case 1, `training/imitation.py`) and, with --anchor, its second (the paper's DDPG
anchored to that actor, the shipped policy's recipe in runtime/policy/README.md), both at that substep; then
flies every actor through the C flight loop at the flight default (`training/flight_eval.py`: the exported
header compiled into ffm-flight, LCM in a private network namespace, the simulator's verdict) with the
paper's noise off, on and inertial, seeds 1-3. The cheapest substep whose actors fly as well as the
flight-default one's is the one to train at.

    python -m ffm.training.substep_transfer --out runs/xfer [--substeps 2.5e-5,1e-4,2.5e-4,5e-4,1e-3] [--anchor]

Resumable: a substep whose checkpoint is there is not trained again (an interrupted anchored run resumes
with train.py's exact --resume). Writes OUT/dagger-sub<S>/, OUT/anchor-sub<S>/, OUT/eval/ (table.md,
results.json) and each training's output in OUT/<run>.log.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from ffm import REPO

ANCHOR_SETTINGS = ["agent.anchor_weight=2.0", "agent.actor_lr=1e-4", "agent.critic_warmup_updates=8000",
                   "agent.exploration_sigma=0.05", "agent.exploration_sigma_final=0.02",
                   "agent.exploration_decay_steps=40000", "run.eval_every_episodes=8",
                   "run.checkpoint_every_episodes=8", "run.sim_threads=1"]


def _run(cmd: list[str], log: Path, what: str) -> None:
    t0 = time.monotonic()
    print(f"substep_transfer: {what} ...", file=sys.stderr, flush=True)
    with open(log, "a") as f:
        rc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT).returncode
    if rc != 0:
        raise SystemExit(f"substep_transfer: {what} failed (exit {rc}): see {log}")
    print(f"substep_transfer: {what}: {time.monotonic() - t0:.0f} s of wall", file=sys.stderr, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ffm.training.substep_transfer", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="run folder (created; reused to resume)")
    ap.add_argument("--substeps", default="2.5e-5,1e-4,2.5e-4,5e-4,1e-3", help="training substeps, s, each in (0, 1e-3]")
    ap.add_argument("--config", default=str(REPO / "training" / "configs" / "case1.toml"), help="the case config (default case 1)")
    ap.add_argument("--anchor", action="store_true", help="also the anchored DDPG stage (40,000 steps per substep)")
    ap.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    a = ap.parse_args(argv)
    try:
        substeps = [float(s) for s in a.substeps.split(",") if s.strip()]
    except ValueError:
        ap.error(f"bad --substeps {a.substeps!r}: expected comma-separated seconds")
    if not substeps or not all(0.0 < s <= 1e-3 for s in substeps):
        ap.error(f"bad --substeps {a.substeps!r}: each must be in (0, 1e-3] s")
    if not Path(a.config).is_file():
        ap.error(f"bad --config {a.config!r}: no such file")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    py = sys.executable
    policies = []
    for s in substeps:
        tag = f"sub{s:g}"
        dagger = out / f"dagger-{tag}"
        if not (dagger / "checkpoint.pt").is_file():
            _run([py, "-m", "ffm.training.imitation", "--config", a.config, "--out", str(dagger), "--seed", str(a.seed),
                  "--substep", repr(s)], out / f"dagger-{tag}.log", f"DAgger at {s:g} s")
        policies += ["--policy", f"dagger-{tag}={dagger / 'checkpoint.pt'}"]
        if a.anchor:
            anchor = out / f"anchor-{tag}"
            if not (anchor / "DONE").is_file():
                _run([py, "-m", "ffm.training.train", "--config", a.config, "--out", str(anchor),
                      *(["--resume"] if (anchor / "resume.pt").is_file() else []),
                      "--init-actor", str(dagger / "checkpoint.pt"), "--total-steps", "40000", "--seed", str(a.seed),
                      "--set", f"env.max_substep={s!r}", *[x for kv in ANCHOR_SETTINGS for x in ("--set", kv)],
                      "--no-progress"], out / f"anchor-{tag}.log", f"anchored DDPG at {s:g} s")
                (anchor / "DONE").write_text("done\n")
            policies += ["--policy", f"anchor-{tag}={anchor / 'checkpoint.pt'}"]
    ev = out / "eval"
    if ev.exists():
        raise SystemExit(f"substep_transfer: {ev} holds an earlier evaluation: move it away to fly again")
    _run([py, "-m", "ffm.training.flight_eval", *policies, "--noise", "off,on,inertial", "--seeds", "1,2,3",
          "--out", str(ev), "--no-progress"], out / "eval.log", f"{len(policies) // 2} actors through the C loop")
    print((ev / "table.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
