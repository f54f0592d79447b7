"""ffm-flight --controller mlp-rate: a policy that commands joint rates, flown by C (issue 15; training/rate_loop.py).

What must hold: the header's kind (FFM_POLICY_ACTION) decides who may fly it (mlp and mlp-hold refuse a rate policy,
mlp-rate a torque one, each before anything starts, naming the kind); ffm-flight's default controller is the one for
the compiled-in kind; and through the C loop a rate policy flies what training flew in-process (the same C functions,
through ctypes), so the numbers measured in training are the flight's.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ffm.flight import launcher

REPO = launcher.REPO
BIN = Path(os.environ.get("FFM_BIN", REPO / "build" / "bin"))
RATE_PT = REPO / "runtime" / "policy" / "default_policy.pt"     # the shipped default: a joint-rate policy
PAPER_PT = REPO / "runtime" / "policy" / "paper_policy.pt"      # the paper-scenario torque policy
SAFETY_S = 600


@pytest.fixture(scope="module", autouse=True)
def built():
    for exe in ("ffsim-node", "ffm-flight"):
        if not (BIN / exe).exists():
            pytest.fail(f"{BIN / exe} missing: run `make` first (make test-launcher builds it)")
    if shutil.which("lcm-logger") is None:
        pytest.fail("lcm-logger missing: make deps")


def build_flight(d: Path, ckpt: Path, kind: int) -> Path:
    """An ffm-flight with ckpt compiled in (make flight-policy, as the launcher builds one); its header's kind checked."""
    header = d / (ckpt.stem + ".h")
    r = subprocess.run([sys.executable, str(REPO / "export" / "ffm_export.py"), str(ckpt), "-o", str(header)],
                       cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"#define FFM_POLICY_ACTION {kind}\n" in header.read_text()
    r = subprocess.run(["make", "-s", "--no-print-directory", "flight-policy", f"POLICY_HEADER={header}",
                        f"FLIGHT_POLICY_DIR={d / 'build'}"], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr        # its --check passed: the default controller for its kind
    return d / "build" / "ffm-flight"


@pytest.fixture(scope="module")
def rate_flight(tmp_path_factory) -> Path:
    return build_flight(tmp_path_factory.mktemp("rate"), RATE_PT, 1)      # the shipped rate policy


@pytest.fixture(scope="module")
def torque_flight(tmp_path_factory) -> Path:
    return build_flight(tmp_path_factory.mktemp("torque"), PAPER_PT, 0)   # the paper-scenario torque policy


def check(exe, *args):
    return subprocess.run([str(exe), *args, "--check"], capture_output=True, text=True, timeout=60)


def test_the_launcher_picks_the_controller_by_the_policys_kind(rate_flight, tmp_path):
    assert launcher.policy_controller(str(RATE_PT)) == "mlp-rate"
    assert launcher.policy_controller(str(PAPER_PT)) == "mlp"
    header = rate_flight.parent.parent / (RATE_PT.stem + ".h")
    assert launcher.policy_controller(str(header)) == "mlp-rate"
    torque_h = tmp_path / "torque.h"
    torque_h.write_text(header.read_text().replace("#define FFM_POLICY_ACTION 1\n", "#define FFM_POLICY_ACTION 0\n"))
    assert launcher.policy_controller(str(torque_h)) == "mlp"


def test_the_headers_kind_decides_who_flies_it(rate_flight, torque_flight):
    r = check(rate_flight)
    assert r.returncode == 0 and "controller mlp-rate and the compiled-in policy pass" in r.stdout, r.stdout + r.stderr
    for controller in ("mlp", "mlp-hold"):
        r = check(rate_flight, "--controller", controller)
        assert r.returncode == 3, r.stdout + r.stderr
        assert "commands joint rates (FFM_POLICY_ACTION 1), not torques: fly it with --controller mlp-rate" in r.stderr
    for controller in ("hold-avoid", "resolved-rate"):          # who does not fly the policy is not concerned
        assert check(rate_flight, "--controller", controller).returncode == 0
    r = check(torque_flight, "--controller", "mlp-rate")
    assert r.returncode == 3 and "the compiled-in one commands torques (FFM_POLICY_ACTION 0)" in r.stderr, r.stderr
    r = check(torque_flight)
    assert r.returncode == 0 and "controller mlp " in r.stdout, r.stdout
    r = check(BIN / "ffm-flight")                               # the build's: the shipped default, a rate policy
    assert r.returncode == 0 and "controller mlp-rate " in r.stdout, r.stdout
    assert launcher.compiled_controller(str(BIN)) == "mlp-rate"
    assert launcher.compiled_controller(str(torque_flight.parent)) == "mlp"


def test_mlp_rate_flies_what_training_flew_in_process(tmp_path):
    """The paper scenario, lockstep, no noise: the C flight's episode (the node's verdict) against the same policy
    flown in-process through training/rate_loop.py (imitation.evaluate, the flight substep). The launcher is not told
    the controller: it takes the policy's own (mlp-rate for a joint-rate checkpoint). The two run the same C
    (libffm_baselines.so's sources) on the same observations; the MLP differs only in float rounding order (C's
    ffm_act against torch), so the episodes agree to a few millimetres, not bit for bit."""
    from ffm.export import ffm_checkpoint
    from ffm.logtools import flightlog
    from ffm.training import imitation
    from ffm.training.rate_loop import RateActuator
    rd = tmp_path / "run"
    # no --controller: the launcher flies a policy by the controller for its kind (launcher.policy_controller)
    p = subprocess.run([sys.executable, "-m", "ffm.flight.launcher", "--bin", str(BIN), "--mode", "lockstep",
                        "--policy", str(RATE_PT), "--run-dir", str(rd)],
                       cwd=REPO, capture_output=True, text=True, timeout=SAFETY_S)
    assert p.returncode in (0, 1), p.stderr
    out = (rd / "runtime.out").read_text()
    m = re.search(r"mlp-rate: hold-avoid holds from seq (\d+) \(d ([0-9.]+) m, theta ([0-9.]+) deg\)", out)
    assert m, out
    assert float(m.group(2)) <= 0.2 and float(m.group(3)) <= 30.0
    import json
    flown = json.loads((rd / "result.json").read_text())
    ck = ffm_checkpoint.load(RATE_PT)
    assert ffm_checkpoint.action_of(ck) == "joint_rate"
    actor = ffm_checkpoint.actor_from_checkpoint(ck)
    ref = imitation.evaluate(actor, [0], noise_on=False, scenario_fn=lambda s: None,
                             actuator_fn=lambda n: RateActuator(n))[0]
    (res,) = flown                                               # the node's END record of its one episode
    for k in ("strict_success", "paper_success", "collision"):
        assert int(res[k]) == int(ref[k]), (k, res, ref)
    assert abs(res["min_distance_m"] - ref["min_distance_m"]) <= 5e-3, (res, ref)
    assert abs(res["time_to_capture_s"] - ref["time_to_capture_s"]) <= 0.1, (res, ref)
    log = flightlog.read(str(rd / "flight.lcmlog"))
    torques = np.array([c.torque for c in log.messages("FFM_COMMAND")])
    assert len(torques) >= 390 and np.all(np.abs(torques) <= np.array([6, 6, 6, 3, 3, 3]) + 1e-9)


def zero_residual_checkpoint(path: Path) -> Path:
    """A residual policy (FFM_POLICY_ACTION 2) whose last layer is zero: its outputs are exactly 0, so mlp-rate must fly
    hold-avoid's own rates through hold-avoid's execution: hold-avoid, torque for torque."""
    import torch
    from ffm import obs as ffm_obs
    from ffm.export import ffm_checkpoint
    from ffm.training.rate_loop import RESIDUAL_SCALE
    lay = ffm_obs.ObsLayout()
    torch.manual_seed(0)
    actor = ffm_checkpoint.Actor(lay.dim)
    with torch.no_grad():
        actor.l3.weight.zero_()
        actor.l3.bias.zero_()
    ck = ffm_checkpoint.make(actor.mlp_state_dict(), torch.zeros(lay.dim), torch.ones(lay.dim), lay.version, lay.hash,
                             config={"kind": "zero residual"}, action="joint_rate_residual",
                             action_scale=tuple(RESIDUAL_SCALE), provenance={"source": "test_mlp_rate"})
    ffm_checkpoint.save(path, ck)
    return path


def flight_torques(run_dir: Path, *args) -> np.ndarray:
    from ffm.logtools import flightlog
    p = subprocess.run([sys.executable, "-m", "ffm.flight.launcher", "--bin", str(BIN), "--mode", "lockstep",
                        "--run-dir", str(run_dir), *args], cwd=REPO, capture_output=True, text=True, timeout=SAFETY_S)
    assert p.returncode in (0, 1), p.stderr
    log = flightlog.read(str(run_dir / "flight.lcmlog"))
    return np.array([c.torque for c in log.messages("FFM_COMMAND")])


def test_a_zero_residual_policy_flies_hold_avoid_torque_for_torque(tmp_path):
    """FFM_POLICY_ACTION 2 through the C loop: the launcher picks mlp-rate for it, mlp-rate adds its (zero) outputs to
    ffm_hold_avoid_rates at the measured state and executes the sum; the commanded torques equal a hold-avoid flight's
    on the same scenario, every one of them, before the hand-over and after it."""
    ck = zero_residual_checkpoint(tmp_path / "zero_residual.pt")
    assert launcher.policy_controller(str(ck)) == "mlp-rate"
    flight = build_flight(tmp_path / "b", ck, 2)
    r = check(flight)
    assert r.returncode == 0 and "controller mlp-rate and the compiled-in policy pass" in r.stdout, r.stdout + r.stderr
    for controller in ("mlp", "mlp-hold"):
        r = check(flight, "--controller", controller)
        assert r.returncode == 3 and "(FFM_POLICY_ACTION 2), not torques" in r.stderr, r.stderr
    residual = flight_torques(tmp_path / "residual", "--policy", str(ck))
    hold_avoid = flight_torques(tmp_path / "hold_avoid", "--controller", "hold-avoid")
    assert len(residual) >= 390 and residual.shape == hold_avoid.shape
    assert np.any(residual != 0)
    assert np.array_equal(residual, hold_avoid)
