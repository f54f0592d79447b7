"""One verdict, computed once (issue 12): the Gymnasium env reports the simulator's verdict, and that verdict
follows the documented rules (sim_ode/verdict.conf) on a real trajectory, recomputed here independently
from the per-step pose errors the env saw."""
import math

import numpy as np
import pytest

from ffm import sim as ffsim
from ffm.training.baselines import TORQUE_BOUNDS, ResolvedRate
from ffm.training.env import FFMBatchEnv, FFMEnv, captured_and_held

SUBSTEP = 5e-4   # the training substep: a 10 s episode in a few seconds of CPU


def rules_by_hand(d, theta_deg, collided, dt, th):
    """The verdict's rules written out once more, for this test only: paper capture = entered the region
    (d < d0 and theta < theta0) and inside at every step after; strict = a run of steps inside
    (d <= d_s and theta <= theta_s) lasting >= hold (last step's time - first step's time)."""
    inside = (d < th["capture_d0_m"]) & (theta_deg < th["capture_theta0_deg"])
    entered = bool(inside.any())
    held = entered and bool(inside[int(np.argmax(inside)):].all())
    strict = (d <= th["strict_d_m"]) & (theta_deg <= th["strict_theta_deg"])
    longest, start = 0.0, None
    for k, s in enumerate(strict):
        if s:
            start = k if start is None else start
            longest = max(longest, (k - start) * dt)
        else:
            start = None
    return {"paper_captured": entered, "paper_held": held, "paper_success": held and not collided,
            "strict_longest_hold_s": longest,
            "strict_success": longest >= th["strict_hold_s"] - 1e-9 and not collided}


def fly(env, controller, seed):
    env.reset([seed])
    sim = env.sims[0]
    d, th = [], []
    dd, tt = env._pose_error()
    d.append(float(dd[0])), th.append(float(np.degrees(tt[0])))
    done = False
    while not done:
        a = controller(sim) / TORQUE_BOUNDS
        _, _, done, info = env.step(a.reshape(1, 6))
        d.append(float(info["d"][0])), th.append(float(info["theta_deg"][0]))
    return np.array(d), np.array(th)


@pytest.mark.parametrize("controller_name", ["resolved-rate", "zero-torque"])
def test_env_verdict_is_the_simulators_and_follows_the_rules(case1, controller_name):
    teacher = ResolvedRate()
    controllers = {"resolved-rate": lambda sim: teacher.torque(sim, sim.measured()),
                   "zero-torque": lambda sim: np.zeros(6)}
    env = FFMBatchEnv(case1.env, case1.reward, case1.random_scenario, n=1, max_substep=SUBSTEP, noise_on=False)
    d, th = fly(env, controllers[controller_name], seed=1)
    s = env.episode_summary(0)
    r = env.sims[0].episode_result()
    # the env's summary carries the simulator's verdict, field for field
    assert s["verdict"] == ffsim.verdict_name(r.verdict)
    assert (s["paper_success"], s["strict_success"], s["collision"]) == (bool(r.paper_success), bool(r.strict_success),
                                                                          bool(r.collision))
    assert captured_and_held(s) == bool(r.paper_success)
    # ... and that verdict is what the rules say about this trajectory
    thresholds = ffsim.default_verdict_config().as_dict()
    assert thresholds == r.thresholds.as_dict()
    dt = ffsim.default_config().control_dt
    want = rules_by_hand(d, th, s["collision"], dt, thresholds)
    assert s["paper_captured"] == want["paper_captured"]
    assert s["paper_held"] == want["paper_held"]
    assert s["paper_success"] == want["paper_success"]
    assert s["strict_success"] == want["strict_success"]
    assert math.isclose(s["strict_longest_hold_s"], want["strict_longest_hold_s"], abs_tol=1e-9)
    if controller_name == "zero-torque":   # the arm never moves: it never gets near the target
        assert s["verdict"] == "NO_CAPTURE" and not s["paper_success"]
    else:                                  # the teacher captures the paper target and holds it
        assert s["paper_success"] and s["verdict"] in ("CAPTURED", "DOCKED")


def test_gym_env_reports_the_verdict_at_truncation(case1):
    env = FFMEnv(case1, max_substep=SUBSTEP, noise_on=False)
    env.reset(seed=0)
    truncated, info = False, {}
    while not truncated:
        _, _, _, truncated, info = env.step(np.zeros(6, np.float32))
    summary = info["episode_summary"]
    assert summary["verdict"] == ffsim.verdict_name(env.batch.sims[0].episode_result().verdict) == "NO_CAPTURE"
    assert summary["paper_success"] is False and summary["strict_success"] is False
