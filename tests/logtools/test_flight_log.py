"""The inspection tools on logs that the flight loop writes (ffm.flight.launcher, lockstep): summary, export,
plot, compare and the `all` bundle that `make inspect` runs."""
import csv
import json

import numpy as np
import pytest
from conftest import cli

from ffm.logtools import flightlog, report, summary


@pytest.fixture(scope="session")
def flight_log(flight):
    return flightlog.read(flight[0])


def test_flight_log_reads_clean(flight_log):
    log = flight_log
    assert log.warnings == [] and log.skipped == 0 and log.bytes_read == log.file_size
    # every state once; a busy machine may add lockstep resends (the node re-sends an unanswered state after
    # 100 ms: the same seq again), never a gap
    assert len({(r.msg.episode, r.msg.seq) for r in log.records["FFM_STATE"]}) == 401
    assert len(log.records["FFM_EPISODE"]) == 2


def test_summary_prints_the_metrics_of_summary_json(flight, tmp_path):
    path, run_summary = flight
    p = cli("summary", path, "--json", tmp_path / "rep.json", check=0)
    rep = json.loads((tmp_path / "rep.json").read_text())
    # the same numbers, field by field and bit for bit (JSON round trip of the same doubles)
    assert rep["metrics"] == run_summary
    assert run_summary["controller"] == "mlp-rate"      # from the runtime's start event: the shipped default's controller
    # and the same table the flight run printed, computed from summary.json's own values
    assert summary.table(run_summary) in p.stdout
    ok, why = summary.success(run_summary)
    assert f"{'SUCCESS' if ok else 'FAILURE'}: {why}" in p.stdout


def test_summary_channels_sequences_safe_mode_and_slips(flight, flight_log):
    rep = report.report(flight_log)
    log, m = flight_log, flight[1]
    ch = {c["channel"]: c for c in rep["channels"]}
    resends = len(log.records["FFM_STATE"]) - 401        # lockstep resends on a busy machine (0 when idle)
    assert ch["FFM_STATE"]["count"] == 401 + resends and ch["FFM_COMMAND"]["count"] == len(log.records["FFM_COMMAND"])
    assert ch["FFM_STATE"]["rate_hz"] > 0 and 0 <= ch["FFM_STATE"]["first_s"] < 0.05   # time zero: the START event
    assert rep["episodes"] == [{**rep["episodes"][0], "episode": 0, "steps": 400, "complete": True}]
    sq = rep["state_sequence"]
    assert sq["gaps"] == 0 and sq["missing"] == 0 and sq["duplicates"] == resends
    assert sq["episodes"][0]["expected"] == 401 and sq["episodes"][0]["missing_at_end"] == 0
    assert rep["commands"]["states_unanswered"] == 0
    # a repeated answer is the runtime re-sending its command for a state the node re-sent, or, on a machine
    # so busy that no state came for a whole period, a stale tick's zero-torque SAFE command for the last
    # state (runtime/flight/flight_loop.c): so every NOMINAL repeat has a state resend behind it
    answers = {}
    for c in log.messages("FFM_COMMAND"):
        answers.setdefault((c.episode, c.state_seq), []).append(c)
    nominal_repeats = sum(1 for cs in answers.values() for c in cs[1:] if c.mode == 0)
    safe_repeats = sum(1 for cs in answers.values() for c in cs[1:] if c.mode != 0)
    assert rep["commands"]["repeated_answers"] == nominal_repeats + safe_repeats
    assert nominal_repeats <= resends
    assert all(all(t == 0.0 for t in c.torque) for cs in answers.values() for c in cs[1:] if c.mode != 0)
    # safe-mode intervals: one per entry into SAFE in the runtime's events, the health counter agrees
    ev = log.messages("FFM_RUNTIME_EVENT")
    entries = [e for e in ev if e.to_mode == 1 and e.from_mode == 0]
    starts = [e for e in ev if e.reason & 16]
    sm = rep["safe_mode_intervals"]
    assert len(sm) == len(entries) + len(starts)
    assert [s["start_tick"] for s in sm] == [e.tick for e in ev if e.to_mode == 1]
    closed = [s for s in sm if not s.get("open")]
    assert all(s["ticks"] == s["end_tick"] - s["start_tick"] >= 0 for s in closed)
    assert m["safe_mode_entries"] >= len(entries)
    assert rep["cycle_slips"]["cycle_slips"] == m["cycle_slips"]
    assert rep["runtime_states_received"] >= 401


def test_export_csv_and_npz_hold_the_decoded_fields(flight_log, tmp_path):
    out = tmp_path / "exp"
    cli("export", flight_log.path, "-o", out, check=0)
    states = flight_log.messages("FFM_STATE")
    with open(out / "FFM_STATE.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(states)
    cols = rows[0].keys()
    for name in ("t_s", "log_timestamp_us", "seq", "sim_time", "base_pos_0", "base_pos_2", "base_quat_3",
                 "joint_pos_5", "joint_vel_0", "ee_pos_1", "target_quat_0", "obstacle_pos_2", "applied_torque_5"):
        assert name in cols, name
    assert "base_pos" not in cols and "joint_pos_6" not in cols
    npz = np.load(out / "FFM_STATE.npz")
    assert set(npz.files) == set(cols)
    # doubles exactly, in both files
    jp = np.array([s.joint_pos for s in states])
    np.testing.assert_array_equal(np.stack([npz[f"joint_pos_{k}"] for k in range(6)], 1), jp)
    np.testing.assert_array_equal(np.array([[float(r[f"joint_pos_{k}"]) for k in range(6)] for r in rows]), jp)
    np.testing.assert_array_equal(np.unique(npz["seq"]), np.arange(401))
    # time from the episode start on the logger clock: the first state after the START event, in order
    # (how long after depends on scheduling, so it is computed from the log, never bounded by a guess)
    start_us = flightlog.episodes(flight_log)[0].start_us
    first_state_us = flight_log.records["FFM_STATE"][0].timestamp_us
    assert npz["t_s"][0] == (first_state_us - start_us) / 1e6 and npz["t_s"][0] >= 0
    assert np.all(np.diff(npz["t_s"]) >= 0)
    cmd = np.load(out / "FFM_COMMAND.npz")
    np.testing.assert_array_equal(cmd["t_sim_s"], npz["sim_time"][cmd["state_seq"]])
    ev = np.load(out / "FFM_RUNTIME_EVENT.npz")
    assert [str(t) for t in ev["text"]] == [e.text for e in flight_log.messages("FFM_RUNTIME_EVENT")]
    assert sorted(p.name for p in out.iterdir() if p.suffix == ".csv") == sorted(
        f"{c}.csv" for c in flightlog.CHANNELS if flight_log.records[c])


PNG = b"\x89PNG\r\n\x1a\n"


def test_plot_writes_every_figure(flight_log, tmp_path):
    out = tmp_path / "plots"
    p = cli("plot", flight_log.path, "-o", out, "--label", "test flight", check=0)
    names = {"pose_error", "torques", "joint_speed", "base_drift", "runtime", "snapshots"}
    assert {x.stem for x in out.glob("*.png")} == names
    for n in names:
        data = (out / f"{n}.png").read_bytes()
        assert data[:8] == PNG and 10_000 < len(data) < 300_000, (n, len(data))
        assert str(out / f"{n}.png") in p.stdout
    assert not list(out.glob("*.partial*"))


def test_plot_series_match_the_metrics(flight, flight_log):
    from ffm.logtools import plot
    f = plot.load(flight_log)
    m = flight[1]
    assert f.d.min() == pytest.approx(m["min_distance_m"], abs=1e-12)           # noise off: measured = truth
    assert f.theta.min() == pytest.approx(m["min_orientation_error_deg"], abs=1e-6)
    assert f.qd2.max() == pytest.approx(m["peak_joint_speed_sq"], rel=1e-12)
    assert f.att_angle[0] == 0 and np.all(f.drift[0] == 0) and f.torque.shape == (len(f.t_cmd), 6)


def test_compare_two_flights(flight, noisy_flight, tmp_path):
    out = tmp_path / "cmp"
    p = cli("compare", flight[0], noisy_flight[0], "-o", out, "--label", "noise off", "noise on", check=0)
    for n in ("compare", "compare_torques"):
        assert (out / f"{n}.png").read_bytes()[:8] == PNG and str(out / f"{n}.png") in p.stdout


def test_all_bundle_for_make_inspect(flight, tmp_path):
    out = tmp_path / "inspect"
    p = cli("all", flight[0], "-o", out, check=0)
    assert (out / "summary.txt").read_text().strip() in p.stdout
    assert json.loads((out / "summary.json").read_text())["metrics"] == flight[1]
    assert (out / "export" / "FFM_STATE.npz").exists() and len(list((out / "plots").glob("*.png"))) == 6


def test_help_lists_the_subcommands():
    p = cli("--help", check=0)
    for sub in ("summary", "export", "plot", "compare", "all"):
        assert sub in p.stdout
    assert cli("plot", "--help", check=0).stdout.count("snapshots") >= 1
