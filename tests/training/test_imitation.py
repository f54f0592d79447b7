"""The resolved-rate teacher and the DAgger imitation that made the shipped policy."""
import subprocess
import sys
from pathlib import Path

import numpy as np

from ffm.export import ffm_checkpoint
from ffm import sim as ffsim
from ffm.training import imitation
from ffm.training.baselines import TORQUE_BOUNDS, ResolvedRate

REPO = Path(__file__).resolve().parents[2]


def test_teacher_captures_and_holds_the_paper_target():
    teacher, sim = ResolvedRate(), ffsim.Simulator(max_substep=5e-4)
    sim.reset()
    for _ in range(400):
        u = teacher.torque(sim, sim.measured())
        assert np.all(np.abs(u) <= TORQUE_BOUNDS)
        sim.step(u)
    r = sim.episode_result()
    assert r.time_to_capture_s > 0 and r.capture_hold_fraction > 0.9, r.as_dict()
    assert r.min_distance_m < 0.06 and r.min_orientation_error_deg < 1.0 and r.self_collisions == 0


def test_rotation_error_is_the_rotation_vector():
    q = np.array([np.cos(0.2), 0, np.sin(0.2), 0])          # 0.4 rad about y
    np.testing.assert_allclose(ffsim.rotation_error(q, [1, 0, 0, 0]), [0, 0.4, 0], atol=1e-12)
    np.testing.assert_allclose(ffsim.rotation_error(-q, [1, 0, 0, 0]), [0, 0.4, 0], atol=1e-12)  # sign-free


def test_a_short_dagger_run_writes_a_checkpoint_that_exports(tmp_path):
    imitation.main(["--out", str(tmp_path / "run"), "--iterations", "1", "--episodes", "4", "--fit-steps", "100",
                    "--delay-fraction", "0.5"])
    ck = ffm_checkpoint.load(tmp_path / "run" / "checkpoint.pt")
    assert ck["config"]["algo"] == "dagger" and ck["config"]["iteration"] == 1
    assert (tmp_path / "run" / "history.json").exists() and (tmp_path / "run" / "evaluation.json").exists()
    r = subprocess.run([sys.executable, REPO / "export" / "ffm_export.py", tmp_path / "run" / "checkpoint.pt",
                        "-o", tmp_path / "p.h"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "ffm_policy_w1" in (tmp_path / "p.h").read_text()
