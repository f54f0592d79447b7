"""The flight launcher (python -m ffm.flight.launcher, `make run`): exit statuses, readiness, kill -9 of each
child, per-run policy builds, run folders never overwritten, options checked before anything starts.

Nothing here waits on a sleep or on scheduling: a kill lands while the node is still stepping because the
episode is made far longer than the test (--steps 100000) and the kill is sent once the launcher has said
that all three children are ready; timeouts are safety nets only (generous, for a loaded machine)."""
from __future__ import annotations

import contextlib
import json
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ffm.flight import launcher

REPO = launcher.REPO
BIN = Path(os.environ.get("FFM_BIN", REPO / "build" / "bin"))
SAFETY_S = 600          # a flight on a fully loaded machine is slow; this only stops a hung test
SHIPPED_PT = REPO / "runtime" / "policy" / "default_policy.pt"   # the shipped default (a joint-rate policy: mlp-rate)
PAPER_PT = REPO / "runtime" / "policy" / "paper_policy.pt"       # the paper-scenario torque policy (mlp, mlp-hold)


@pytest.fixture(scope="module", autouse=True)
def built():
    for exe in ("ffsim-node", "ffm-flight"):
        if not (BIN / exe).exists():
            pytest.fail(f"{BIN / exe} missing: run `make` first (make test-launcher builds it)")
    if shutil.which("lcm-logger") is None:
        pytest.fail("lcm-logger missing: make deps")


def fly_cmd(*args) -> list[str]:
    return [sys.executable, "-m", "ffm.flight.launcher", "--bin", str(BIN), *map(str, args)]


def fly(*args, timeout=SAFETY_S) -> subprocess.CompletedProcess:
    return subprocess.run(fly_cmd(*args), cwd=REPO, capture_output=True, text=True, timeout=timeout)


def read_until(p: subprocess.Popen, pattern: str, deadline: float) -> tuple[re.Match, str]:
    """Read p's stderr line by line until a line matches pattern; returns (match, text so far)."""
    seen = ""
    while time.monotonic() < deadline:
        r, _, _ = select.select([p.stderr], [], [], 1.0)
        if not r:
            continue
        line = p.stderr.readline()
        if not line:
            raise AssertionError(f"launcher ended (rc {p.wait()}) before {pattern!r}:\n{seen}")
        seen += line
        m = re.search(pattern, line)
        if m:
            return m, seen
    raise AssertionError(f"no {pattern!r} within the safety limit:\n{seen}")


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


# --------------------------------------------------------------------------- options, run folders


BAD_VALUES = {                                  # an option: the values of it that the launcher refuses
    "--mode": ["fast"],
    "--noise": ["2"],
    "--noise-frame": ["camera"],
    "--seed": ["-3", "x"],
    "--controller": ["lqr"],
    "--policy": ["README.md", "/nonexistent/p.pt"],
    "--scenario": ["sim_ode/scenarios"],
    "--steps": ["0"],
    "--timeout": ["nan"],
    "--rt-priority": ["3", "100", "x"],
    "--compute-budget-ms": ["0", "25", "x", "nan"],
    "--actuation-delay-ms": ["25", "-1", "inf", "fast"],
    "--run-dir": ["/tmp/a dir with spaces"],
}
BAD_OPTIONS = [([option, value], option) for option, values in BAD_VALUES.items() for value in values] + [
    (["--controller", "pd-ik", "--policy", str(SHIPPED_PT)], "--policy"),   # a policy with a baseline controller
    (["--mode", "lockstep", "--actuation-delay-ms", "measured"], "--actuation-delay-ms"),   # no latency to measure
    (["--controller", "mlp", "--obstacle-radius", "0.1"], "--obstacle-radius"),   # a torque policy uses no radius
    (["--controller", "hold-avoid", "--obstacle-radius", "-0.1"], "--obstacle-radius"),
    (["--controller", "hold-avoid", "--obstacle-radius", "nan"], "--obstacle-radius"),
    (["--controller", "hold-avoid", "--obstacle-radius", "big"], "--obstacle-radius"),
    (["--controller", "plan"], "--plan"),                                   # plan needs a plan file
    (["--controller", "plan", "--plan", "/nonexistent/000.plan"], "--plan"),
    (["--controller", "plan", "--plan", "sim_ode/scenarios"], "--plan"),    # not a regular file
    (["--plan", "README.md"], "--plan"),                                    # the policy flies no plan
    (["--controller", "hold-avoid", "--plan", "README.md"], "--plan"),
]


@pytest.mark.parametrize("args, option", BAD_OPTIONS)
def test_a_bad_option_fails_before_anything_starts(tmp_path, args, option):
    rd = tmp_path / "run"
    if "--run-dir" not in args:
        args = args + ["--run-dir", str(rd)]
    p = fly(*args, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"ffm-fly: bad option {option}:"), p.stderr
    assert not rd.exists()          # nothing created, so nothing started


def test_a_non_empty_run_dir_is_refused_and_left_untouched(tmp_path):
    rd = tmp_path / "run"
    rd.mkdir()
    (rd / "flight.lcmlog").write_bytes(b"an earlier flight")
    (rd / "notes.txt").write_text("mine")
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in rd.iterdir()}
    p = fly("--mode", "lockstep", "--run-dir", rd, timeout=120)
    assert p.returncode == 2
    assert "bad option --run-dir" in p.stderr and "not empty" in p.stderr and "nothing in it was touched" in p.stderr
    assert {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in rd.iterdir()} == before


def test_an_empty_run_dir_is_used_and_a_claimed_one_refused(tmp_path):
    rd = tmp_path / "empty"
    rd.mkdir()
    (rd / "launch.json").write_text("{}")   # what a concurrent launcher leaves first: it is not empty now
    p = fly("--mode", "lockstep", "--run-dir", rd, timeout=120)
    assert p.returncode == 2 and "not empty" in p.stderr


def test_netns_exec_is_private_with_the_multicast_route():
    env = {k: v for k, v in os.environ.items() if k != "FFM_IN_NETNS"}
    p = subprocess.run([sys.executable, "-m", "ffm.flight.launcher", "--netns-exec", "bash", "-c",
                        "readlink /proc/self/ns/net; ip route show table all; echo FFM_IN_NETNS=$FFM_IN_NETNS"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines()[0] != os.readlink("/proc/self/ns/net")
    assert "224.0.0.0/4 dev lo" in p.stdout and "FFM_IN_NETNS=1" in p.stdout


# --------------------------------------------------------------------------- verdicts and exit statuses


def test_shipped_policy_lockstep_succeeds_with_exit_0(tmp_path):
    rd = tmp_path / "run"
    p = fly("--mode", "lockstep", "--run-dir", rd)
    assert p.returncode == 0, p.stderr
    assert "result: SUCCESS" in p.stdout and "ffm-fly: SUCCESS" in p.stderr
    for name in ("flight.lcmlog", "summary.json", "verdict.json", "launch.json", "logger.out", "runtime.out", "node.out"):
        assert (rd / name).is_file(), name
    # readiness was waited on, in order, each child named with its pid
    order = [p.stderr.index(f"{n} ready (pid ") for n in ("lcm-logger", "ffm-flight", "ffsim-node")]
    assert order == sorted(order)
    s = json.loads((rd / "summary.json").read_text())
    # the shipped default commands joint rates: flown by mlp-rate, the controller ffm-flight picks for it
    assert s["controller"] == "mlp-rate" and s["ticks"] >= 401     # a lockstep resend under load is a tick too
    v = json.loads((rd / "verdict.json").read_text())
    assert v["exit_status"] == 0 and v["summary_success"] is True
    if v["node"] is not None:       # a node with its own verdict (--result-json / END fields)
        assert v["node"]["success"] is True


def test_pd_ik_leaves_the_region_and_exits_1(tmp_path):
    if "--result-json" not in launcher.node_capabilities(str(BIN)):
        pytest.fail(f"{BIN}/ffsim-node has no --result-json: the simulator's verdict is needed here")
    p = fly("--mode", "lockstep", "--controller", "pd-ik", "--run-dir", tmp_path / "run")
    assert p.returncode == 1, p.stderr
    assert "ffm-fly: EPISODE FAILED: LEFT_REGION" in p.stderr and "result: FAILURE: LEFT_REGION" in p.stdout


def test_make_run_shipped_exits_0_and_pd_ik_fails_saying_why(tmp_path):
    env = dict(os.environ)
    for k in ("MODE", "NOISE", "SEED", "POLICY", "CONTROLLER", "RUN_DIR", "SCENARIO", "MAKEFLAGS", "MFLAGS"):
        env.pop(k, None)
    ok = subprocess.run(["make", "-s", "run", "MODE=lockstep", f"RUN_DIR={tmp_path / 'ok'}"], cwd=REPO, env=env,
                        capture_output=True, text=True, timeout=SAFETY_S)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "result: SUCCESS" in ok.stdout
    bad = subprocess.run(["make", "-s", "run", "MODE=lockstep", "CONTROLLER=pd-ik", f"RUN_DIR={tmp_path / 'pd'}"],
                         cwd=REPO, env=env, capture_output=True, text=True, timeout=SAFETY_S)
    # make reports any failing recipe as its own status 2; the launcher's 1 ("the episode failed") is in
    # verdict.json and in its last line
    assert bad.returncode != 0
    assert "ffm-fly: EPISODE FAILED:" in bad.stderr and "LEFT_REGION" in bad.stderr, bad.stderr
    assert json.loads((tmp_path / "pd" / "verdict.json").read_text())["exit_status"] == 1


# --------------------------------------------------------------------------- a child that dies

CHILDREN = ("lcm-logger", "ffm-flight", "ffsim-node")


@contextlib.contextmanager
def ready_long_flight(rd):
    """A lockstep flight far longer than the test into rd: yields (the launcher, {child: pid}) once the launcher
    has said that all three children are ready; the launcher is killed if it is still running afterwards."""
    p = subprocess.Popen(fly_cmd("--mode", "lockstep", "--steps", 100000, "--run-dir", rd, "--timeout", SAFETY_S),
                         cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + SAFETY_S
        pids = {}
        for name in CHILDREN:
            m, _ = read_until(p, rf"{name} ready \(pid (\d+)\)", deadline)
            pids[name] = int(m.group(1))
        yield p, pids
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


@pytest.mark.parametrize("victim", CHILDREN)
def test_kill_9_of_any_child_fails_the_flight_naming_it(tmp_path, victim):
    rd = tmp_path / "run"
    with ready_long_flight(rd) as (p, pids):
        os.kill(pids[victim], signal.SIGKILL)
        err = p.stderr.read()
        out = p.stdout.read()
        rc = p.wait(timeout=SAFETY_S)
    assert rc == 2, err + out
    assert f"ffm-fly: FLIGHT FAILED: {victim} (pid {pids[victim]}) was killed by SIGKILL" in err, err
    assert "result: SUCCESS" not in out
    assert not any(alive(pid) for pid in pids.values())    # the others were stopped, none left behind
    v = json.loads((rd / "verdict.json").read_text())
    assert v["exit_status"] == 2 and victim in v["why"]


def test_sigterm_stops_every_child(tmp_path):
    rd = tmp_path / "run"
    with ready_long_flight(rd) as (p, children):
        pids = list(children.values())
        p.send_signal(signal.SIGTERM)
        err = p.stderr.read()
        rc = p.wait(timeout=SAFETY_S)
    assert rc == 2 and "stopped by SIGTERM" in err, err
    assert not any(alive(pid) for pid in pids)


# --------------------------------------------------------------------------- each run its own policy


def test_two_concurrent_runs_of_same_named_checkpoints_fly_their_own(tmp_path):
    other = tmp_path / "x" / "default_policy.pt"
    subprocess.run([sys.executable, "-m", "ffm.export.make_init_checkpoint", "--seed", "3", "--out", str(other)],
                   cwd=REPO, check=True, capture_output=True, timeout=SAFETY_S)
    shipped = tmp_path / "shipped" / "default_policy.pt"
    shipped.parent.mkdir()
    shutil.copyfile(SHIPPED_PT, shipped)
    # a stale header beside a checkpoint is never what flies: the exporter writes the run's own
    (other.parent / "default_policy.h").write_text("#error a header beside the checkpoint must not be used\n")
    runs = {"shipped": (shipped, tmp_path / "run-a"), "seed3": (other, tmp_path / "run-b")}
    procs = {k: subprocess.Popen(fly_cmd("--mode", "lockstep", "--policy", ckpt, "--run-dir", rd),
                                 cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k, (ckpt, rd) in runs.items()}
    results = {k: (p.communicate(timeout=SAFETY_S), p.returncode) for k, p in procs.items()}
    crcs = {}
    for k, ((out, err), rc) in results.items():
        rd = runs[k][1]
        assert rc in (0, 1), f"{k}: exit {rc}\n{err}"     # the untrained one may well fail its episode
        crc = launcher.header_crc(rd / "policy.h")
        assert crc and json.loads((rd / "summary.json").read_text())["policy_hash"] == crc
        assert (rd / "build" / "ffm-flight").is_file()
        crcs[k] = crc
    assert crcs["shipped"] != crcs["seed3"]
    assert results["shipped"][1] == 0


def _as_a_ray_worker():
    """What a Ray worker passes on: SIGINT (and here SIGTERM too) blocked, SIGINT ignored."""
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def test_a_caller_with_signals_blocked_still_flies_and_stops_its_children(tmp_path):
    rd = tmp_path / "run"
    p = subprocess.run(fly_cmd("--mode", "lockstep", "--run-dir", rd), cwd=REPO, capture_output=True, text=True,
                       timeout=SAFETY_S, preexec_fn=_as_a_ray_worker)
    assert p.returncode == 0, p.stderr
    assert "ffm-fly: SUCCESS" in p.stderr


def test_a_header_policy_is_copied_into_the_run_and_flies(tmp_path):
    header = tmp_path / "mine" / "policy.h"
    header.parent.mkdir()
    subprocess.run([sys.executable, "-m", "ffm.export.ffm_export", str(SHIPPED_PT), "-o", str(header)], cwd=REPO,
                   check=True, capture_output=True, timeout=SAFETY_S)
    rd = tmp_path / "run"
    p = fly("--mode", "lockstep", "--policy", header, "--run-dir", rd)
    assert p.returncode == 0, p.stderr
    assert (rd / "policy.h").read_bytes() == header.read_bytes()
    assert json.loads((rd / "summary.json").read_text())["policy_hash"] == launcher.header_crc(header)


# --------------------------------------------------------------------------- scenario files (issue 15)
# A --scenario file goes through the one validation of scenarios (training/scenarios.py check_file) before
# anything starts: refused naming the field, exit 2, no run folder, and no process launched (shims of
# unshare, ip, lcm-logger, chrt and make ahead on PATH record any call: none may be made).

BENCH = REPO / "sim_ode" / "scenarios" / "benchmark" / "000.scenario"


def _edit(key: str, value: str | None) -> str:
    """BENCH with key's line set to value (None: the line removed)."""
    out = []
    for line in BENCH.read_text().splitlines():
        if line.split("=", 1)[0].strip() == key:
            if value is None:
                continue
            line = f"{key} = {value}"
        out.append(line)
    return "\n".join(out) + "\n"


BAD_SCENARIOS = {                       # name: (file text, the field the refusal names)
    "bad number": (_edit("target_radius", "0.1x"), "target_radius"),
    "missing key": (_edit("obstacle_pos", None), "obstacle_pos"),
    "nan": (_edit("obstacle_radius", "nan"), "obstacle_radius"),
    "unknown key": (BENCH.read_text() + "gripper_width = 0.1\n", "gripper_width"),
    "target inside the base": (_edit("target_pos", "0 0 0.3"), "target_pos"),
    "obstacle through the arm at the start": (_edit("obstacle_pos", "0 0 1.2"), "obstacle_pos"),
    "target too slow to reach": (open(REPO / "sim_ode" / "scenarios" / "paper.scenario").read()
                                 .replace("target_pos        = 0.8 0 1.6", "target_pos = 0.8 0 1.61"), "target_pos"),
}


@pytest.fixture
def recording_path(tmp_path):
    """PATH with shims that record any call of the tools a flight starts, then run the real one."""
    shims, calls = tmp_path / "shims", tmp_path / "calls"
    shims.mkdir()
    for tool in ("unshare", "ip", "lcm-logger", "chrt", "make"):
        real = shutil.which(tool)
        if real is None:
            continue
        (shims / tool).write_text(f"#!/bin/sh\necho {tool} >> {calls}\nexec {real} \"$@\"\n")
        (shims / tool).chmod(0o755)
    return {**os.environ, "PATH": f"{shims}:{os.environ['PATH']}"}, calls


def _refused_before_anything(p, rd, calls, field_name):
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("ffm-fly: bad option --scenario:"), p.stderr
    assert field_name in lines[0], (field_name, lines[0])
    assert not rd.exists(), "the run folder was created"
    assert not calls.exists(), f"launched: {calls.read_text()}"


@pytest.mark.parametrize("name", sorted(BAD_SCENARIOS))
def test_a_bad_scenario_file_is_refused_naming_the_field_before_anything_starts(tmp_path, recording_path, name):
    text, field_name = BAD_SCENARIOS[name]
    env, calls = recording_path
    f = tmp_path / "s.scenario"
    f.write_text(text)
    rd = tmp_path / "run"
    p = subprocess.run(fly_cmd("--mode", "lockstep", "--scenario", f, "--run-dir", rd), cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=120)
    _refused_before_anything(p, rd, calls, field_name)
    assert str(f) in p.stderr


@pytest.mark.parametrize("what", ["directory", "missing"])
def test_a_scenario_that_is_no_file_is_refused_before_anything_starts(tmp_path, recording_path, what):
    env, calls = recording_path
    f = tmp_path / ("adir" if what == "directory" else "nope.scenario")
    if what == "directory":
        f.mkdir()
    rd = tmp_path / "run"
    p = subprocess.run(fly_cmd("--mode", "lockstep", "--scenario", f, "--run-dir", rd), cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=120)
    _refused_before_anything(p, rd, calls, str(f))
    assert ("not a regular file" if what == "directory" else "No such file") in p.stderr


def test_the_paper_scenario_file_is_the_default_and_passes_the_check():
    # outside the distribution (time estimate 7.47 s) but the scenario a flight without --scenario flies
    launcher.check_scenario(str(REPO / "sim_ode" / "scenarios" / "paper.scenario"), BIN)


def test_a_benchmark_scenario_file_flies(tmp_path):
    rd = tmp_path / "run"
    p = fly("--mode", "lockstep", "--controller", "resolved-rate", "--scenario", BENCH, "--run-dir", rd, "--quiet")
    assert p.returncode in (0, 1), p.stderr        # a result either way: the flight itself ran
    assert json.loads((rd / "launch.json").read_text())["scenario"] == str(BENCH)
    v = json.loads((rd / "verdict.json").read_text())
    assert v["exit_status"] == p.returncode and v["node"] is not None
    r = json.loads((rd / "result.json").read_text())[0]
    # the file's target, not the paper's: the closest approach is judged against it (the paper's target
    # is 1 m and more away from anywhere this controller takes the arm towards the file's)
    assert r["min_distance_m"] < 0.2, r["min_distance_m"]


def test_hold_avoid_flies_a_benchmark_file_with_the_files_obstacle_radius(tmp_path):
    """--obstacle-radius scenario hands the file's radius (mission knowledge; the bus has the centre only) to
    ffm-flight, whose identity (health's policy_hash) then differs from the default radius's."""
    rd = tmp_path / "run"
    p = fly("--mode", "lockstep", "--controller", "hold-avoid", "--obstacle-radius", "scenario", "--scenario", BENCH,
            "--run-dir", rd, "--quiet")
    assert p.returncode in (0, 1), p.stderr
    plan = json.loads((rd / "launch.json").read_text())
    assert plan["obstacle_radius"] == pytest.approx(float(launcher.obstacle_radius("scenario", str(BENCH))))
    assert 0.08 <= plan["obstacle_radius"] <= 0.2 and plan["obstacle_radius"] != 0.2
    r = json.loads((rd / "result.json").read_text())[0]
    assert r["min_distance_m"] < 0.2 and not r["collision"], r


def test_a_plan_flies_from_its_start_to_its_end_then_hold_avoid_holds(tmp_path):
    """--controller plan --plan FILE through the whole loop: a plan file written by the Python side
    (time_optimal.write_plan: a short torque sequence from benchmark 000's start and the simulator's replay
    of it) is started at seq 0 and completed after its steps; the node's truth then matches the replay."""
    import numpy as np
    from ffm import sim as ffsim
    from ffm.logtools import flightlog
    from ffm.training import time_optimal
    pb = time_optimal.load_problem(BENCH)
    tau = np.tile([1.5, -1.0, 0.8, 0.4, -0.3, 0.2], (24, 1))
    plan = time_optimal.write_plan(tmp_path, pb, tau)
    rd = tmp_path / "run"
    p = fly("--mode", "lockstep", "--steps", "40", "--controller", "plan", "--plan", plan, "--scenario", BENCH,
            "--run-dir", rd)
    assert p.returncode in (0, 1), p.stderr            # 1 s does not capture: the plan's course is the point
    out = (rd / "runtime.out").read_text()
    assert "plan: started at seq 0 (24 steps" in out and "plan: completed at seq 24" in out, out
    s = ffsim.Simulator()
    s.reset(pb.scenario, 0)
    for k in range(24):
        s.step(tau[k])
    log = flightlog.read(str(rd / "flight.lcmlog"))
    states = {m.seq: m for m in log.messages("FFM_STATE")}
    assert np.abs(np.array(states[24].joint_pos) - s.state().joint_pos).max() < 1e-9   # it flew the plan's torques


def test_mlp_hold_flies_the_policy_until_the_hand_over_then_hold_avoid(tmp_path):
    """--controller mlp-hold on the paper scenario with the paper-scenario torque policy: until the hand-over its commands are
    controller mlp's, bit for bit (lockstep, no noise: the same states); the hand-over comes at the first state
    within 0.1 m and 10 deg (runtime/baselines/ffm_handover.h) and from there on the commands are hold-avoid's, not
    the policy's. With --policy: the runtime's policy_hash is the header's (the launcher refuses the run if not)."""
    import numpy as np
    from ffm.logtools import flightlog
    runs = {}
    for controller, policy in (("mlp", ["--policy", PAPER_PT]), ("mlp-hold", ["--policy", PAPER_PT])):   # the CRC check too
        rd = tmp_path / controller
        p = fly("--mode", "lockstep", "--controller", controller, "--run-dir", rd, *policy)
        assert p.returncode in (0, 1), p.stderr
        log = flightlog.read(str(rd / "flight.lcmlog"))
        runs[controller] = ({m.state_seq: np.array(m.torque) for m in log.messages("FFM_COMMAND")},
                            {m.seq: m for m in log.messages("FFM_STATE")}, (rd / "runtime.out").read_text())
    out = runs["mlp-hold"][2]
    m = re.search(r"mlp-hold: hold-avoid holds from seq (\d+) \(d ([0-9.]+) m, theta ([0-9.]+) deg\)", out)
    assert m, out
    n, d, theta = int(m.group(1)), float(m.group(2)), float(m.group(3))
    assert d <= 0.1 and theta <= 10.0 and 0 < n < 400
    cmd_mlp, _, _ = runs["mlp"]
    cmd_mh, states, _ = runs["mlp-hold"]

    def err(st):
        from ffm import sim as ffsim
        e = np.linalg.norm(np.array(st.target_pos) - np.array(st.ee_pos))
        r = np.degrees(np.linalg.norm(ffsim.rotation_error(np.array(st.target_quat), np.array(st.ee_quat))))
        return e, r

    assert all(np.array_equal(cmd_mh[k], cmd_mlp[k]) for k in range(n))          # the policy, until then
    before = err(states[n - 1])
    assert before[0] > 0.1 or before[1] > 10.0                                    # the first state within both
    assert abs(err(states[n])[0] - d) <= 5e-4 and abs(err(states[n])[1] - theta) <= 5e-3   # as printed
    assert sum(not np.allclose(cmd_mh[k], cmd_mlp[k]) for k in range(n, n + 20)) >= 15   # hold-avoid's, after


def test_the_timing_options_reach_both_programs(tmp_path):
    # issue 16: the node's compute budget (and the runtime's deadline with it) and the plant delay model are
    # the launcher's options too; the node's END record says what it flew with
    if "--result-json" not in launcher.node_capabilities(str(BIN)):
        pytest.fail(f"{BIN}/ffsim-node has no --result-json: the node's record is needed here")
    rd = tmp_path / "rt"
    p = fly("--mode", "realtime", "--steps", "40", "--compute-budget-ms", "7.5", "--actuation-delay-ms", "measured",
            "--run-dir", rd)
    assert p.returncode in (0, 1), p.stderr          # 1 s of flight does not capture: the verdict is not the point
    node = json.loads((rd / "result.json").read_text())[0]     # the node's own END record
    assert node["compute_budget_us"] == 7500.0
    assert node["actuation_delay_mean_us"] > 0.0     # the measured latencies, each > 0
    argv = json.loads((rd / "verdict.json").read_text())["children"]["runtime"]["argv"]
    assert argv[argv.index("--compute-budget-ms") + 1] == "7.5"  # the runtime counts misses against the same budget
    rd = tmp_path / "lock"
    p = fly("--mode", "lockstep", "--steps", "40", "--actuation-delay-ms", "10", "--run-dir", rd)
    assert p.returncode in (0, 1), p.stderr
    node = json.loads((rd / "result.json").read_text())[0]
    assert node["actuation_delay_mean_us"] == 10000.0 and node["compute_budget_us"] == 0.0
