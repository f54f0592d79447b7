"""One verdict, computed once (issue 12, must-show 2): the same episode gets the same verdict from the END
event in the log, the node's own result file, `logtools summary`, flight_eval (the launcher's exit status)
and the Gymnasium env. Flown through the C loop in lockstep: the shipped policy (it captures and holds the
paper target) and pd-ik (it enters the capture region and leaves it again: a failure by the paper's rule
"entered and then stayed in")."""
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from ffm import sim as ffsim
from ffm.export import ffm_checkpoint
from ffm.logtools import flightlog, summary
from ffm.training import flight_eval
from ffm.training.env import FFMBatchEnv, captured_and_held

ROOT = flight_eval.REPO
SHIPPED = ROOT / "runtime/policy/default_policy.pt"


def end_event(log_path: Path):
    log = flightlog.read(log_path)
    ends = [m for m in log.messages("FFM_EPISODE") if m.kind == 1]
    assert len(ends) == 1, "one END per episode"
    return log, ends[0]


def env_verdict(case1) -> dict:
    """The shipped actor flown greedily in the env at the flight-default substep, noise off."""
    import dataclasses
    ck = ffm_checkpoint.load(SHIPPED)
    actor = ffm_checkpoint.actor_from_checkpoint(ck)
    env_cfg = dataclasses.replace(case1.env, action=ffm_checkpoint.action_of(ck))   # a rate policy: as mlp-rate flies
    env = FFMBatchEnv(env_cfg, case1.reward, case1.random_scenario, n=1, max_substep=ffsim.default_substep(),
                      noise_on=False, sim_threads=1)
    obs, done = env.reset([0]), False
    with torch.no_grad():
        while not done:
            obs, _, done, _ = env.step(actor(torch.from_numpy(obs)).numpy())
    return env.episode_summary(0)


@pytest.mark.parametrize("controller", ["shipped", "pd-ik"])
def test_the_same_episode_gets_one_verdict_everywhere(tmp_path, case1, controller):
    assert (ROOT / "build/bin/ffsim-node").exists() and shutil.which("lcm-logger"), "needs make all and lcm-logger"
    from ffm.flight import launcher
    if controller == "shipped":     # the compiled-in policy, by the controller for its kind (mlp-rate: joint rates)
        controller = launcher.compiled_controller(str(ROOT / "build/bin"))
    r = flight_eval.fly(tmp_path / "flight", controller=controller, mode="lockstep", seed=0)
    run = Path(r["run_dir"])
    log, end = end_event(run / "flight.lcmlog")
    (node,) = json.loads((run / "result.json").read_text())           # the node's own file, not the bus
    m = summary.metrics(log)
    ok, why = summary.success(m)
    name = ffsim.verdict_name(end.verdict)
    # END event == node result file == logtools summary == flight_eval (the launcher's exit status)
    assert node["verdict_name"] == name and bool(node["paper_success"]) == bool(end.paper_success)
    assert ok == bool(end.paper_success) == r["success"], (name, why)
    assert bool(node["strict_success"]) == bool(end.strict_success)
    if controller == "pd-ik":
        assert name == "LEFT_REGION" and not ok and end.time_to_capture_s >= 0   # entered, then left
    else:
        assert name in ("CAPTURED", "DOCKED") and ok
        # ... and the env judges the shipped policy's episode the same (its own float32 actor in torch,
        # so the trajectory matches the C one to rounding, not bit for bit; the verdict is the same)
        s = env_verdict(case1)
        assert s["verdict"] == name and captured_and_held(s) == ok and s["strict_success"] == bool(end.strict_success)
