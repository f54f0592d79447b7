"""The study tools' refusals (issue 14 substep transfer, issue 16 latency cost): a bad option is named, the
exit is 2 and nothing is created. (Their measurements are in docs/training.md and docs/flight.md; a run
trains or flies for many minutes, which is not a unit test.)"""
import subprocess
import sys

import pytest


def run(module, *args):
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("args, named", [
    (["--substeps", "2e-3"], "--substeps"),          # coarser than ffsim accepts
    (["--substeps", "0"], "--substeps"),
    (["--substeps", "fast"], "--substeps"),
    (["--config", "training/configs/nope.toml"], "--config"),
])
def test_substep_transfer_refuses_a_bad_option_before_any_work(tmp_path, args, named):
    out = tmp_path / "xfer"
    p = run("ffm.training.substep_transfer", "--out", str(out), *args)
    assert p.returncode == 2 and f"bad {named}" in p.stderr, p.stderr
    assert not out.exists()


@pytest.mark.parametrize("args, named", [
    (["--delays", "25"], "--delays"),                # a whole period is not an actuation delay
    (["--delays", "-1"], "--delays"),
    (["--delays", "x"], "--delays"),
    (["--controllers", "lqr"], "--controllers"),
    (["--noise", "2"], "--noise"),
    (["--bin", "/nonexistent"], "--bin"),
])
def test_latency_cost_refuses_a_bad_option_before_any_flight(tmp_path, args, named):
    out = tmp_path / "lc"
    p = run("ffm.flight.latency_cost", "--out", str(out), *args)
    assert p.returncode == 2 and f"bad {named}" in p.stderr, p.stderr
    assert not out.exists()
