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
    # benchmark 000 has a verified time-optimal reference (docs/data/time_optimal.csv); the easy file has none
    assert rows[0]["time_optimal_s"] == "" and float(rows[1]["time_optimal_s"]) == 4.925
    assert "against the time-optimal reference (1 scenarios where it is computed): strict " in p.stdout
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
                       (["--controller", "pd-ik", "--policy", "x.pt"], "--policy"), (["--set", "train"], "--set"),
                       (["--controller", "plan"], "--plans"), (["--plans", str(tmp_path)], "--plans"),
                       (["--controller", "plan", "--plans", str(bad)], "--plans"),
                       (["--actuation-delay-ms", "25"], "--actuation-delay-ms"),
                       (["--actuation-delay-ms", "fast"], "--actuation-delay-ms")):
        assert eval_set.main(argv + ["--out", str(out)]) == 2
        assert word in capsys.readouterr().err


def _row(i, strict, t=None):
    return {"index": i, "exit_status": 0 if strict else 1, "strict_success": int(strict), "paper_success": int(strict),
            "collision": 0, "verdict": "DOCKED" if strict else "TIMEOUT", "strict_time_to_capture_s": t}


def test_the_reference_joins_benchmark_files_by_name_and_a_miss_is_infinitely_slow(tmp_path):
    ref = tmp_path / "ref.csv"
    ref.write_text("scenario,time_to_capture_s,status\n000.scenario,5.0,verified\n001.scenario,4.0,verified"
                   " (held by hold-avoid from the entry on)\n002.scenario,3.0,not verified (collision)\n"
                   "003.scenario,4.0,verified\n")
    refs = eval_set.load_reference(ref)
    assert refs == {"000.scenario": 5.0, "001.scenario": 4.0, "003.scenario": 4.0}    # only verified rows
    bench = S.set_files("benchmark")
    assert eval_set.reference_for(bench[0], refs) == 5.0 and eval_set.reference_for(bench[2], refs) is None
    elsewhere = tmp_path / "000.scenario"                    # the same name outside the benchmark folder
    elsewhere.write_text(bench[0].read_text())
    assert eval_set.reference_for(elsewhere, refs) is None
    rows = [eval_set.join_reference(_row(0, True, 8.0), 5.0), eval_set.join_reference(_row(1, False), 4.0),
            eval_set.join_reference(_row(3, True, 6.0), 4.0), _row(4, True, 7.0)]
    assert rows[0]["strict_over_optimal"] == 1.6 and rows[1]["strict_over_optimal"] == float("inf")
    assert "time_optimal_s" not in rows[3]
    s = eval_set.summarize(rows)
    assert (s["reference_scenarios"], s["reference_strict"], s["median_strict_over_optimal"]) == (3, 2, 1.6)
    assert "against the time-optimal reference (3 scenarios where it is computed): strict 2 of 3, strict entry / " \
           "optimal: median 1.60" in eval_set.report(s)
    # two misses of three: the median is a miss
    rows[0] = eval_set.join_reference(_row(0, False), 5.0)
    assert eval_set.summarize(rows)["median_strict_over_optimal"] == float("inf")


@pytest.mark.parametrize("text, named", [
    ("scenario,status\n000.scenario,verified\n", "no column time_to_capture_s"),
    ("scenario,time_to_capture_s,status\n000.scenario,-1,verified\n", "line 2: column time_to_capture_s"),
    ("scenario,time_to_capture_s,status\n000.scenario,nan,verified\n", "line 2: column time_to_capture_s"),
    ("scenario,time_to_capture_s,status\n000.scenario,4,verified\n../x.scenario,4,verified\n", "line 3: column scenario"),
    ("scenario,time_to_capture_s,status\n000.scenario,4,verified\n000.scenario,5,verified\n", "a second verified row"),
])
def test_a_bad_reference_file_is_named(tmp_path, capsys, text, named):
    ref = tmp_path / "ref.csv"
    ref.write_text(text)
    with pytest.raises(eval_set.EvalError, match=named):
        eval_set.load_reference(ref)
    out = tmp_path / "out"
    assert eval_set.main(["--scenarios", str(S.set_files("benchmark")[0]), "--reference", str(ref), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(ref) in err and not out.exists()


def test_rejoin_judges_earlier_flights_against_the_references_as_they_are_now(tmp_path, capsys):
    """--rejoin DIR: the rows eval-set wrote, read back typed, joined with a reference computed after the
    flights, episodes.csv and summary.json rewritten; nothing flies. A malformed cell is named."""
    out = tmp_path / "run"
    out.mkdir()
    rows = [dict(_row(0, True, 8.0), scenario="000.scenario"), dict(_row(1, False), scenario="001.scenario"),
            dict(_row(2, True, 6.0), scenario="002.scenario")]
    for r in rows:
        r.update(time_to_capture_s=5.0 if r["strict_success"] else None, error="", run_dir="flights/x")
    (out / "episodes.csv").write_text(eval_set._episodes_csv(rows))
    (out / "summary.json").write_text(json.dumps({"set": "benchmark", "controller": "hold-avoid", "noise": 1}))
    ref = tmp_path / "ref.csv"
    ref.write_text("scenario,time_to_capture_s,status\n000.scenario,5.0,verified\n001.scenario,4.0,verified\n")
    assert eval_set.main(["--rejoin", str(out), "--reference", str(ref)]) == 0
    again = eval_set.read_episodes(out / "episodes.csv")
    assert [r["time_optimal_s"] for r in again] == [5.0, 4.0, None]
    assert again[0]["strict_over_optimal"] == 1.6 and again[1]["strict_over_optimal"] == float("inf")
    assert again[0]["strict_success"] == 1 and again[1]["exit_status"] == 1 and again[2]["scenario"] == "002.scenario"
    s = json.loads((out / "summary.json").read_text())
    assert (s["reference_scenarios"], s["reference_strict"], s["controller"], s["noise"]) == (2, 1, "hold-avoid", 1)
    assert s["median_strict_over_optimal"] is None          # one of two missed: the median is infinite, n/a
    assert "against the time-optimal reference (2 scenarios where it is computed): strict 1 of 2" in capsys.readouterr().out
    text = (out / "episodes.csv").read_text()
    (out / "episodes.csv").write_text(text.replace("\n0,000.scenario,", "\nzero,000.scenario,", 1))
    assert eval_set.main(["--rejoin", str(out), "--reference", str(ref)]) == 2
    assert "line 2, column index: 'zero' is not an integer" in capsys.readouterr().err


@needs_loop
def test_the_plan_controller_flies_each_scenarios_plan_and_hold_avoid_where_it_has_none(tmp_path):
    """--controller plan --plans DIR: a scenario with DIR/<stem>.plan flies it (the runtime says it started),
    one without flies hold-avoid told the file's radius; the rows and the summary say which."""
    from ffm.training import time_optimal
    bench = S.set_files("benchmark")[0]
    easy = easy_scenario(tmp_path / "easy.scenario")
    plans = tmp_path / "plans"
    time_optimal.write_plan(plans, time_optimal.load_problem(bench), np.tile([1.0, -1.0, 0.5, 0.3, -0.3, 0.2], (20, 1)))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "ffm.training.eval_set", "--controller", "plan", "--plans", str(plans),
                        "--scenarios", str(bench), str(easy), "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert [(r["controller"], r["plan"]) for r in rows] == [("plan", "000.plan"), ("hold-avoid", "")]
    assert [r["plan_outcome"] for r in rows] == ["completed", ""]          # its 20 steps, then hold-avoid
    runtime = (out / "flights" / "000" / "runtime.out").read_text()
    assert "plan: started at seq 0 (20 steps" in runtime
    argv = json.loads((out / "flights" / "001" / "verdict.json").read_text())["children"]["runtime"]["argv"]
    assert float(argv[argv.index("--obstacle-radius") + 1]) == pytest.approx(
        float(S.check_file(easy).scenario.obstacle_radius))
    s = json.loads((out / "summary.json").read_text())
    assert s["flown_with_plan"] == 1 and "flown with a plan: 1 of 2" in p.stdout
    assert (s["plans_completed"], s["plans_refused"], s["plans_aborted"]) == (1, 0, 0)
    assert "the plans: completed 1, refused 0, aborted 0" in p.stdout


def test_a_plans_end_is_read_from_the_runtimes_phase_lines(tmp_path):
    out = tmp_path / "runtime.out"
    assert eval_set.plan_outcome(out) == ""                                # no file: none
    out.write_text("ffm-flight: plan: started at seq 0 (238 steps, crc f99d86ba)\n"
                   "ffm-flight: plan: aborted at step 39 (seq 39): joint 4 tracking error 0.105 rad (at most 0.1)\n")
    assert eval_set.plan_outcome(out) == "aborted"
    out.write_text("ffm-flight: plan: refused at start (seq 0): joint 6 is 0.041 rad from the plan's start\n")
    assert eval_set.plan_outcome(out) == "refused"


def test_against_reference_pairs_each_flight_with_its_reference_and_a_miss_is_infinitely_slow():
    from ffm.training import against_reference as A
    rows = [{"scenario": "sim_ode/scenarios/benchmark/000.scenario", "strict_success": 1, "strict_time_to_capture_s": 5.0},
            {"scenario": "sim_ode/scenarios/benchmark/010.scenario", "strict_success": 0, "strict_time_to_capture_s": None},
            {"scenario": "sim_ode/scenarios/benchmark/001.scenario", "strict_success": 1, "strict_time_to_capture_s": 4.0}]
    got = A.pairs(rows, {"000.scenario": 4.0, "010.scenario": 4.5})
    assert got == [("000.scenario", 4.0, 5.0), ("010.scenario", 4.5, float("inf"))]     # 001 has no reference
