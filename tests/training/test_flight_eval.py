"""training/flight_eval.py: flights through the real C loop, the success rule, and bad arguments."""
import json
import os
import re
import shutil
from pathlib import Path

import pytest

from ffm.training import flight_eval

ROOT = flight_eval.REPO


def test_table_aggregates_over_seeds():
    rows = [dict(name="a", noise=False, success=True, min_distance_m=d, time_to_capture_s=None) for d in (0.05, 0.07)]
    md = flight_eval.table(rows + [dict(name="a", noise=True, noise_frame="inertial", success=False, min_distance_m=0.3)])
    assert "| a | off | 2 | 2/2 | 0.060 (0.050-0.070) |" in md
    assert "| a | inertial | 1 | 0/1 | 0.300 |" in md


def test_bad_arguments_are_named(tmp_path, capsys):
    bad = tmp_path / "x.txt"
    bad.write_text("")
    for argv, word in [(["--policy", f"p={bad}"], "expected a checkpoint"), (["--policy", "p=/nonexistent.pt"], "does not exist"),
                       (["--controller", "lqr"], "--controller must be one of"), (["--noise", "maybe", "--controller", "mlp"], "--noise"),
                       ([], "nothing to fly")]:
        with pytest.raises(SystemExit) as e:
            flight_eval.main(argv + ["--out", str(tmp_path / "o")])
        assert e.value.code == 2
        assert word in capsys.readouterr().err
    with pytest.raises(ValueError, match="noise_frame must be"):
        flight_eval.fly(tmp_path / "f", noise=True, noise_frame="camera")
    with pytest.raises(ValueError, match="only applies to the mlp"):
        flight_eval.fly(tmp_path / "f", policy=bad, controller="pd-ik")


def test_shipped_checkpoint_flies_and_nothing_is_overwritten(tmp_path):
    # make test-training builds the node and the runtime first; a missing one is a failure, not a skip
    assert (ROOT / "build/bin/ffsim-node").exists() and shutil.which("lcm-logger"), "needs make all and lcm-logger"
    out = tmp_path / "eval"
    flight_eval.main(["--policy", f"shipped={ROOT / 'runtime/policy/default_policy.pt'}", "--noise", "off", "--seeds", "1",
                      "--out", str(out), "--no-progress"])
    (r,) = json.loads((out / "results.json").read_text())
    assert r["success"] and r["min_distance_m"] < 0.2 and r["cycle_slips"] == 0
    shipped = re.search(r"#define FFM_POLICY_CRC32 (0x[0-9a-f]+)u", Path(os.environ.get("FFM_POLICY_HEADER", ROOT / "build/gen/default_policy.h")).read_text())
    assert r["policy_hash"] == shipped.group(1)     # the exported header is the shipped policy's
    assert "| shipped | off | 1 | 1/1 |" in (out / "table.md").read_text()
    with pytest.raises(SystemExit):
        flight_eval.main(["--controller", "mlp", "--out", str(out)])
    with pytest.raises(FileExistsError):
        flight_eval.fly(out / "shipped-noise_off-seed1")
