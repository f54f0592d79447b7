"""training/eval_set.py (make eval-set): two scenarios flown end to end through the C loop (launcher, LCM,
lockstep), the CSV and the last line's shape, the verdict read from the simulator; bad input refused first."""
import csv
import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from ffm.training import eval_set, scenarios as S

ROOT = eval_set.REPO
BIN = ROOT / "build" / "bin"
LAST = re.compile(r"^eval-set: (\d+) scenarios, strict success (\d+\.\d|n/a)%, capture (\d+\.\d|n/a)%, "
                  r"median capture (\d+\.\d\d|n/a) s, collisions (\d+)$")

needs_loop = pytest.mark.skipif(
    not all(os.access(BIN / x, os.X_OK) for x in ("ffsim-node", "ffm-flight"))
    or shutil.which("lcm-logger") is None or shutil.which("unshare") is None,
    reason="needs build/bin/ffsim-node, ffm-flight, lcm-logger and unshare")


def easy_scenario(path):
    """A short reach (estimate 4.5 s) with the obstacle well off the path: resolved-rate captures it."""
    cfg = S.TaskConfig(goal_joint_low=[0.2, -0.05, -0.05, 0.35, 0.35, 0.3],
                       goal_joint_high=[0.2, -0.05, -0.05, 0.35, 0.35, 0.3], start_joint_jitter=0.0,
                       obstacle_path_clearance=[0.3, 0.3])
    d = S.TaskSampler(cfg).draw(np.random.default_rng(1))
    path.write_text(S.format_scenario(d.scenario, ["easy: tests/training/test_eval_set.py"], d.goal_joint_pos))
    return path


@needs_loop
def test_two_scenarios_end_to_end(tmp_path):
    easy = easy_scenario(tmp_path / "easy.scenario")
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "ffm.training.eval_set", "--controller", "resolved-rate",
                        "--scenarios", str(easy), str(S.set_files("benchmark")[0]), "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    lines = p.stdout.strip().splitlines()
    m = LAST.match(lines[-1])
    assert m, lines[-1]
    assert m.group(1) == "2"
    assert "strict success" in p.stdout and "capture (paper" in p.stdout and "p90" in p.stdout
    assert "min clearance" in p.stdout and "peak sum(qdot^2)" in p.stdout
    assert "2/2" in p.stderr   # the progress bar
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert len(rows) == 2 and list(rows[0]) == eval_set.COLUMNS
    for r in rows:
        # the verdict is the simulator's (the node's result), not recomputed
        node = json.loads((out / "flights" / f"{int(r['index']):03d}" / "result.json").read_text())[0]
        assert r["verdict"] == node["verdict_name"]
        assert int(r["strict_success"]) == node["strict_success"] and int(r["paper_success"]) == node["paper_success"]
        assert r["exit_status"] == ("0" if node["paper_success"] else "1")
    assert rows[0]["paper_success"] == "1" and rows[0]["collision"] == "0"   # the easy one
    s = json.loads((out / "summary.json").read_text())
    assert s["flown"] == 2 and s["capture_pct"] >= 50.0
    assert f"capture {s['capture_pct']:.1f}%" in lines[-1]


def test_invalid_scenario_refused_before_anything_flies(tmp_path, capsys):
    bad = tmp_path / "bad.scenario"
    bad.write_text((S.set_files("benchmark")[0]).read_text().replace("target_radius     = 0.1", "target_radius = -1"))
    out = tmp_path / "out"
    assert eval_set.main(["--scenarios", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "target_radius" in err and str(bad) in err
    assert not out.exists()
    for argv, word in ((["--controller", "lqr"], "--controller"), (["--noise", "2"], "--noise"),
                       (["--controller", "pd-ik", "--policy", "x.pt"], "--policy"), (["--set", "train"], "--set")):
        assert eval_set.main(argv + ["--out", str(out)]) == 2
        assert word in capsys.readouterr().err
