"""Fault injection on the LCM loop (ffm.flight.fault_proxy between node and runtime, real time): the
runtime's and the node's counters account for every injected fault, safe mode comes and goes as
specified, and no command is ever non-finite. The table in docs/reliability.md comes from these runs."""
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import BIN, REPO

from ffm.logtools import flightlog

STEPS = 160  # 4 s of real time per run


def faulty_flight(procs, tmp_path, proxy_args, steps=STEPS, during=None):
    log_path = tmp_path / "flight.lcmlog"
    report = tmp_path / "faults.json"
    logger = procs.logger(log_path)
    proxy = procs.start("proxy", sys.executable, "-m", "ffm.flight.fault_proxy", "--report", report, "--seed", "3", *proxy_args)
    runtime = procs.start("runtime", BIN / "ffm-flight", "--mode", "realtime", "--command-channel", "RT_COMMAND")
    time.sleep(0.5)
    node = procs.start("node", BIN / "ffsim-node", "--mode", "realtime", "--quiet", "--substep", "2e-4", "--steps", str(steps),
                       "--state-channel", "SIM_STATE")
    if during:
        during(node)
    node.wait(60)
    time.sleep(0.3)
    log = procs.finish(logger, log_path, runtime, proxy)
    injected = json.loads(report.read_text())
    health = log.messages("FFM_HEALTH")[-1]
    node_line = procs.output("node").strip().splitlines()[-1]
    received = int(node_line.split("ffsim-node: ")[1].split(" commands received")[0])
    torques = np.array([c.torque for c in log.messages("FFM_COMMAND")])
    assert np.all(np.isfinite(torques)), "a non-finite command"
    if os.environ.get("FFM_FAULT_REPORT"):   # one JSON line per run, for the table in docs/reliability.md
        row = {"test": os.environ.get("PYTEST_CURRENT_TEST", "").split("::")[-1].split(" ")[0], "injected": injected,
               "runtime": {k: getattr(health, k) for k in ("ticks", "states_received", "sequence_gaps", "duplicate_states",
                                                          "rejected_states", "stale_ticks", "safe_mode_ticks", "safe_mode_entries")},
               "node_commands_received": received, "commands": len(torques), "max_abs_torque": float(np.abs(torques).max()),
               "all_finite": bool(np.all(np.isfinite(torques)))}
        with open(os.environ["FFM_FAULT_REPORT"], "a") as f:
            f.write(json.dumps(row) + "\n")
    return log, injected, health, received


def test_dropped_states_are_sequence_gaps(procs, tmp_path):
    log, inj, h, _ = faulty_flight(procs, tmp_path, ["--drop-states", "0.1"])
    assert inj["dropped_states"] > 5
    # a drop after the last relayed state leaves no later state to reveal it
    assert inj["dropped_states"] - 2 <= h.sequence_gaps <= inj["dropped_states"], (inj, h.sequence_gaps)
    assert h.rejected_states == 0 and h.duplicate_states == 0
    # and the log inspection shows them: the relayed FFM_STATE stream has exactly those holes
    out = tmp_path / "summary.json"
    r = subprocess.run([sys.executable, "-m", "logtools", "summary", str(log.path), "--json", str(out)],
                       capture_output=True, text=True, cwd=REPO)
    assert r.returncode in (0, 1), r.stderr      # 1: the 4 s episode did not capture; the log was read
    seq = json.loads(out.read_text())["state_sequence"]
    assert seq["missing"] == h.sequence_gaps and seq["duplicates"] == 0, seq


def test_duplicated_states_are_counted_as_duplicates(procs, tmp_path):
    log, inj, h, _ = faulty_flight(procs, tmp_path, ["--dup-states", "0.1"])
    assert inj["duplicated_states"] > 5
    assert h.duplicate_states == inj["duplicated_states"]
    assert h.sequence_gaps == 0 and h.rejected_states == 0


def test_reordered_states_are_rejected_as_out_of_order(procs, tmp_path):
    log, inj, h, _ = faulty_flight(procs, tmp_path, ["--reorder-states", "0.1"])
    n = inj["reordered_states"]
    assert n > 5
    # each held-back state arrives after a newer one: rejected; the newer one jumped a gap of one
    assert n - 1 <= h.rejected_states <= n and n - 1 <= h.sequence_gaps <= n, (inj, h.rejected_states, h.sequence_gaps)


def test_dropped_and_duplicated_commands_are_seen_by_the_node(procs, tmp_path):
    log, inj, h, received = faulty_flight(procs, tmp_path, ["--drop-commands", "0.2", "--dup-commands", "0.1"])
    assert inj["dropped_commands"] > 5 and inj["duplicated_commands"] > 3
    expected = inj["relayed_commands"] - inj["dropped_commands"] + inj["duplicated_commands"]
    delivered = log.records["FFM_COMMAND"]                         # what the proxy put on FFM_COMMAND
    assert expected - 1 <= len(delivered) <= expected, (inj, len(delivered))   # one may be held back at the end
    # the node counts what reached it while its episode ran (the runtime goes on commanding after it)
    end_us = [r.timestamp_us for r in log.records["FFM_EPISODE"] if r.msg.kind == 1][-1]
    before_end = sum(r.timestamp_us <= end_us for r in delivered)
    assert before_end - 2 <= received <= before_end, (received, before_end)
    # lost commands are the node's business (it holds the last one): they never put the runtime in safe mode.
    # On a busy machine the node itself can fall behind 40 Hz, and states that stop coming are a STALE entry
    # (reason 1), which is right; any other reason while the episode ran would be the commands' doing.
    entered = [r for r in log.records["FFM_RUNTIME_EVENT"] if r.msg.to_mode == 1 and r.msg.reason != 16
               and r.timestamp_us <= end_us]
    assert all(r.msg.reason == 1 for r in entered), [r.msg.text for r in entered]
    assert h.sequence_gaps == 0 and h.rejected_states == 0


def test_frozen_states_enter_and_leave_safe_mode(procs, tmp_path):
    """Asserted by sequence numbers and the runtime's own counters, not by tick counts: on a busy machine the
    real-time runtime slips ticks (counted as cycle slips), so 1 s of freeze is fewer executed ticks, and the
    node may send fewer than 40 states a second."""
    log, inj, h, _ = faulty_flight(procs, tmp_path, ["--freeze-states-at", "1.0", "--freeze-seconds", "1.0"])
    frozen = inj["frozen_states"]
    assert 5 <= frozen <= 45                                       # 1 s at up to 40 Hz
    assert h.sequence_gaps == frozen                               # the runtime saw exactly that hole
    ev = log.messages("FFM_RUNTIME_EVENT")
    stale = [e for e in ev if e.reason == 1]
    back = [e for e in ev if e.reason == 8 and stale and e.tick > stale[0].tick]
    assert stale and back, [e.text for e in ev]
    assert stale[0].to_mode == 1 and stale[0].ticks_since_fresh == 3, stale[0].text
    # safe for the freeze: at least most of its second on the runtime's clock (load only lengthens it)
    assert back[0].utime - stale[0].utime >= 500_000, (back[0].utime - stale[0].utime)
    # by seq: the hole is the frozen states; every command issued in between is the safe action
    seqs = sorted({s.seq for s in log.messages("FFM_STATE")})
    holes = [(a, b) for a, b in zip(seqs, seqs[1:]) if b - a > 1]
    assert len(holes) == 1 and holes[0][1] - holes[0][0] - 1 == frozen, holes
    between = [r.msg for r in log.records["FFM_COMMAND"]
               if stale[0].utime <= r.msg.utime < back[0].utime]
    assert all(c.mode == 1 and not any(c.torque) for c in between), [(c.mode, c.state_seq) for c in between]


def test_frozen_node_process_is_survived(procs, tmp_path):
    def freeze(node):
        time.sleep(1.0)
        node.send_signal(19)   # SIGSTOP: the whole node stops, mid-episode
        time.sleep(1.0)
        node.send_signal(18)   # SIGCONT
    log, inj, h, _ = faulty_flight(procs, tmp_path, [], during=freeze)
    ev = log.messages("FFM_RUNTIME_EVENT")
    assert any(e.reason == 1 for e in ev) and any(e.reason == 8 for e in ev[2:]), [e.text for e in ev]
    # in safe mode for the stop, measured on the runtime's clock (a busy machine slips ticks, so the tick
    # count is not the measure; the freeze lasts 1 s of wall time whatever the load)
    stale = next(e for e in ev if e.reason == 1)
    back = next(e for e in ev if e.reason == 8 and e.tick > stale.tick)
    assert back.utime - stale.utime >= 800_000, (back.utime - stale.utime)
    assert h.safe_mode_entries >= 1 and h.safe_mode_ticks >= 1
    end = [e for e in log.messages("FFM_EPISODE") if e.kind == 1]
    assert end and end[-1].steps == STEPS      # the node finished its episode after the freeze


def test_restarted_runtime_takes_over(procs, tmp_path):
    log_path = tmp_path / "flight.lcmlog"
    logger = procs.logger(log_path)
    first = procs.start("runtime1", BIN / "ffm-flight", "--mode", "realtime")
    time.sleep(0.5)
    node = procs.start("node", BIN / "ffsim-node", "--mode", "realtime", "--quiet", "--substep", "2e-4", "--steps", "200")
    time.sleep(1.5)
    first.send_signal(15)
    first.wait(5)
    t_stop_us = time.time() * 1e6           # the logger stamps records with the same wall clock
    time.sleep(1.0)                        # the node holds, then zero torque (counted)
    second = procs.start("runtime2", BIN / "ffm-flight", "--mode", "realtime")
    node.wait(30)
    time.sleep(0.3)
    log = procs.finish(logger, log_path, second)
    states = log.messages("FFM_STATE")
    applied = np.array([np.abs(s.applied_torque).max() for s in states])
    seq_stop = next(i for i, r in enumerate(log.records["FFM_STATE"]) if r.timestamp_us > t_stop_us)
    assert applied[seq_stop + 8: seq_stop + 30].max() == 0.0, "the node kept a torque with no runtime"
    assert applied[-40:].max() > 0.0, "the second runtime never took over"
    starts = [e for e in log.messages("FFM_RUNTIME_EVENT") if e.reason == 16]
    assert len(starts) == 2                                      # each runtime announced itself
    end = [e for e in log.messages("FFM_EPISODE") if e.kind == 1][-1]
    assert end.command_timeouts >= 20
    assert np.all(np.isfinite([c.torque for c in log.messages("FFM_COMMAND")]))
