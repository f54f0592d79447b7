"""paper_curves: the 2M runs' figure, their rows, and the per-run table (first captured and held, wall)."""
import csv
import json

import pytest

from ffm.training import paper_curves
from ffm.training.train import METRIC_FIELDS

EVAL_FIELDS = ["episode", "global_step", "wall_s", "return", "min_d", "captured_and_held"]


def fake_run(path, n, seed=0, held_from=None, captured_from=None):
    """n training episodes of 400 steps at 100 steps/s; a greedy evaluation every 10th episode, captured and
    held from episode held_from on; training episodes captured (in to the end) from captured_from on."""
    path.mkdir()
    (path / "config.json").write_text(json.dumps({"source": "training/configs/case1.toml", "run": {"seed": seed},
                                                  "agent": {"buffer_size": 50000}, "reward": {"d0": 0.2}}))
    with open(path / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=METRIC_FIELDS, extrasaction="ignore")
        w.writeheader()
        for i in range(n):
            cap = captured_from is not None and i >= captured_from
            w.writerow({"episode": i, "global_step": 400 * (i + 1), "wall_s": 4.0 * (i + 1), "return": -400 + i,
                        "min_d": 1.0 - i / n, "min_theta_deg": 30.0, "time_in_capture_s": 2.0 if cap else 0.0,
                        "capture_fraction_after_entry": 1.0 if cap else 0.0})
    with open(path / "eval.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=EVAL_FIELDS)
        w.writeheader()
        for i in range(9, n, 10):
            w.writerow({"episode": i, "global_step": 400 * (i + 1), "wall_s": 4.0 * (i + 1) + 1, "return": 0,
                        "min_d": 0.5 - i / (4 * n), "captured_and_held": held_from is not None and i >= held_from})


def test_table_says_when_each_run_first_captured_and_held(tmp_path, capsys):
    fake_run(tmp_path / "learns", 100, held_from=45, captured_from=60)
    fake_run(tmp_path / "never", 100, seed=1)
    out = tmp_path / "c"
    assert paper_curves.main([str(tmp_path / "learns"), str(tmp_path / "never"), "--out", str(out)]) == 0
    rows = {r["run"]: r for r in csv.DictReader(open(tmp_path / "c-runs.csv"))}
    assert rows["learns"]["first_held_step"] == "20000" and rows["learns"]["first_held_episode"] == "49"
    assert rows["learns"]["greedy_captured_and_held"] == "6" and rows["learns"]["greedy_evals"] == "10"
    assert rows["learns"]["training_captured"] == "40" and rows["learns"]["first_training_capture_step"] == "24400"
    assert rows["learns"]["env_steps"] == "40000" and rows["learns"]["wall_s"] == "400.0"
    assert rows["never"]["first_held_step"] == "" and rows["never"]["greedy_captured_and_held"] == "0"
    text = capsys.readouterr().out
    assert "| learns | 50,000 | 100 | 40,000 | 0.11 | 6 of 10 | 20,000, 49, 0.06 |" in text
    assert "| never | 50,000 | 100 | 40,000 | 0.11 | 0 of 10 | never |" in text
    assert (tmp_path / "c.png").stat().st_size > 1000
    assert len(list(csv.DictReader(open(tmp_path / "c.csv")))) == 200


def test_prior_run_comes_from_an_earlier_csv(tmp_path, capsys):
    fake_run(tmp_path / "old", 30, held_from=20)
    assert paper_curves.main([str(tmp_path / "old"), "--out", str(tmp_path / "first")]) == 0
    capsys.readouterr()
    assert paper_curves.main(["--prior", "old", str(tmp_path / "first.csv"), str(tmp_path / "old" / "eval.csv"),
                              "--prior", "old", str(tmp_path / "first.csv"), "--out", str(tmp_path / "again")]) == 0
    text = capsys.readouterr().out
    assert "| old |  | 30 | 12,000 | 0.03 | 1 of 3 | 12,000, 29, 0.03 |" in text
    assert "| old |  | 30 | 12,000 | 0.03 | - (no eval.csv) | - |" in text


@pytest.mark.parametrize("argv, msg", [
    (["{d}/none"], "no config.json"),
    (["--prior", "x", "{d}/first.csv"], "no file"),
    (["--prior", "other", "{d}/r/metrics.csv"], "not a paper_curves CSV"),
    (["--prior", "a", "b", "c", "d"], "give RUN CSV [EVAL_CSV]"),
    (["{d}/r", "--window", "0"], "--window 0"),
    ([], "no runs"),
])
def test_refuses_bad_input(tmp_path, argv, msg, capsys):
    fake_run(tmp_path / "r", 3)
    with pytest.raises(SystemExit) as e:
        paper_curves.main([a.format(d=tmp_path) for a in argv] + ["--out", str(tmp_path / "c")])
    assert msg in str(e.value) + capsys.readouterr().err
