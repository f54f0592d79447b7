"""The study tools' refusals (issue 14 substep transfer, issue 16 latency cost): a bad option is named, the
exit is 2 and nothing is created. (Their measurements are in docs/training.md and docs/flight.md; a run
trains or flies for many minutes, which is not a unit test.)"""
import subprocess
import sys

import pytest

TRANSFER, LATENCY = "ffm.training.substep_transfer", "ffm.flight.latency_cost"


@pytest.mark.parametrize("module, args, named", [
    (TRANSFER, ["--substeps", "2e-3"], "--substeps"),          # coarser than ffsim accepts
    (TRANSFER, ["--substeps", "0"], "--substeps"),
    (TRANSFER, ["--substeps", "fast"], "--substeps"),
    (TRANSFER, ["--config", "training/configs/nope.toml"], "--config"),
    (LATENCY, ["--delays", "25"], "--delays"),                 # a whole period is not an actuation delay
    (LATENCY, ["--delays", "-1"], "--delays"),
    (LATENCY, ["--delays", "x"], "--delays"),
    (LATENCY, ["--controllers", "lqr"], "--controllers"),
    (LATENCY, ["--noise", "2"], "--noise"),
    (LATENCY, ["--bin", "/nonexistent"], "--bin"),
])
def test_a_study_tool_refuses_a_bad_option_before_any_work(tmp_path, module, args, named):
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", module, "--out", str(out), *args], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2 and f"bad {named}" in p.stderr, p.stderr
    assert not out.exists()
