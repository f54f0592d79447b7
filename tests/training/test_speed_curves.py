"""speed_curves: runs' curves against wall time, and its refusals."""
import csv

import pytest

from ffm.training import speed_curves
from ffm.training.train import METRIC_FIELDS


def fake_run(path, n, speed):
    path.mkdir()
    with open(path / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=METRIC_FIELDS, extrasaction="ignore")
        w.writeheader()
        for i in range(n):
            w.writerow({"episode": i, "global_step": 400 * (i + 1), "wall_s": 400 * (i + 1) / speed,
                        "return": -400 + i, "min_d": 1.0 - i / n})


def test_speed_curves_plots_runs_against_wall_time(tmp_path, capsys):
    fake_run(tmp_path / "slow", 50, 100.0)
    fake_run(tmp_path / "fast", 50, 400.0)
    assert speed_curves.main([str(tmp_path / "slow"), str(tmp_path / "fast"), "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c.png").stat().st_size > 1000
    out = capsys.readouterr().out
    assert "slow: 20000 env steps in 3.3 min (100 steps/s)" in out
    assert "fast: 20000 env steps in 0.8 min (400 steps/s)" in out


@pytest.mark.parametrize("argv, msg", [(["{d}/none"], "no metrics.csv rows"), (["{d}/r", "--window", "0"], "--window 0")])
def test_speed_curves_refuses_bad_input(tmp_path, argv, msg):
    fake_run(tmp_path / "r", 3, 10.0)
    with pytest.raises(SystemExit) as e:
        speed_curves.main([a.format(d=tmp_path) for a in argv] + ["--out", str(tmp_path / "c")])
    assert msg in str(e.value)
