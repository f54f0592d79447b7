"""Hostile and unlucky logs and outputs (issue 13): absurd record lengths are bounded and resynced, a lie in
the END event is never a success, conflicting END events are a failure, and every output is written
whole or refused with one line (exit 2), never over a device."""
import errno
import json
import os
import stat
import struct
import subprocess
import sys

import lcm
import pytest
from conftest import REPO, cli, command, env, episode_event, health, state, write_log

from ffm.logtools import __main__ as logtools_main
from ffm.logtools import flightlog, summary
from ffm.logtools.flightlog import episode_event_t

HEADER = 4 + 8 + 8 + 4 + 4
T0 = 1_700_000_000_000_000


def crafted(path, ends, steps=20):
    """START, states and commands, then the END events given (episode_event_t messages)."""
    events = [("FFM_EPISODE", episode_event(episode_event_t.START).encode())]
    for k in range(steps + 1):
        events.append(("FFM_STATE", state(k).encode()))
        if k < steps:
            events.append(("FFM_COMMAND", command(k).encode()))
    events.append(("FFM_HEALTH", health(steps).encode()))
    events += [("FFM_EPISODE", e.encode()) for e in ends]
    w = lcm.EventLog(str(path), "w", overwrite=True)
    for i, (ch, data) in enumerate(events):
        w.write_event(T0 + i * 1000, ch, data)
    w.close()
    return path


def captured_end(steps=20, **kw):
    """An END the node would send for a captured, held episode (the verdict fields where the type has them)."""
    e = episode_event(episode_event_t.END, steps)
    e.time_to_capture_s, e.capture_hold_fraction, e.min_distance_m = 0.3, 1.0, 0.01
    verdict = {"paper_captured": 1, "paper_held": 1, "paper_success": 1, "verdict": 3, "capture_d0_m": 0.2,
               "capture_theta0_deg": 30.0, "strict_d_m": 0.05, "strict_theta_deg": 5.0, "strict_hold_s": 1.0,
               "paper_longest_hold_s": 0.2, "strict_time_to_capture_s": -1.0}
    for k, v in {**verdict, **kw}.items():
        if hasattr(e, k) or k not in verdict:
            setattr(e, k, v)
    return e


# --- every read bounded ------------------------------------------------------------------------------------

@pytest.mark.parametrize("field,value", [("data", 0x7FFFFFFF), ("channel", 0x7FFFFFFF), ("data", -5),
                                         ("channel", 0), ("data", 1 << 29), ("channel", 64)])
def test_absurd_record_length_is_bounded_and_resynced(good_log, tmp_path, field, value):
    path, offsets, events = good_log
    k = 12
    data = bytearray(path.read_bytes())
    at = offsets[k] + (24 if field == "data" else 20)
    data[at:at + 4] = struct.pack(">i", value)
    bad = tmp_path / "absurd.lcmlog"
    bad.write_bytes(bytes(data))
    # In a child first: the old reader (lcm's) died of SIGSEGV on 0x7fffffff
    p = subprocess.run([sys.executable, "-c", "import sys; from ffm.logtools import flightlog; "
                        "log = flightlog.read(sys.argv[1]); print(log.events, len(log.warnings))", str(bad)],
                       capture_output=True, text=True, env=env(), timeout=60)
    assert p.returncode == 0, p.stderr
    log = flightlog.read(bad)
    assert len(log.warnings) == 1 and log.skipped == 1, log.warnings
    assert f"damaged record header at byte {offsets[k]}" in log.warnings[0]
    assert f"next record at byte {offsets[k + 1]}" in log.warnings[0]
    assert log.events == len(events) - 1 and log.bytes_read == log.file_size
    p = cli("summary", bad)
    assert p.returncode == 1 and "Traceback" not in p.stderr and "damaged record header" in p.stderr


def test_absurd_length_in_the_last_record_ends_the_read(good_log, tmp_path):
    path, offsets, events = good_log
    data = bytearray(path.read_bytes())
    data[offsets[-1] + 24:offsets[-1] + 28] = struct.pack(">i", 0x7FFFFFFF)
    bad = tmp_path / "absurd_last.lcmlog"
    bad.write_bytes(bytes(data))
    log = flightlog.read(bad)
    assert log.events == len(events) - 1 and log.bytes_read == offsets[-1]
    assert len(log.warnings) == 1 and f"byte {offsets[-1]}" in log.warnings[0]


# --- a lie must not read as success ------------------------------------------------------------------------

def test_a_captured_end_is_a_success_exit_0(tmp_path):
    log = flightlog.read(crafted(tmp_path / "ok.lcmlog", [captured_end()]))
    ok, why = summary.success(summary.metrics(log))
    assert ok, why
    assert cli("summary", tmp_path / "ok.lcmlog").returncode == 0
    p = subprocess.run([sys.executable, "-m", "ffm.logtools.summary", str(tmp_path / "ok.lcmlog")],
                       capture_output=True, text=True, env=env(), cwd=REPO)
    assert p.returncode == 0 and "SUCCESS" in p.stdout


@pytest.mark.parametrize("name", ["min_distance_m", "min_orientation_error_deg", "time_to_capture_s",
                                  "capture_hold_fraction", "min_obstacle_clearance_m", "peak_joint_speed_sq"])
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_metrics_are_a_failure_with_a_message(tmp_path, name, value):
    path = crafted(tmp_path / "nan.lcmlog", [captured_end(**{name: value})])
    m = summary.metrics(flightlog.read(path))
    ok, why = summary.success(m)
    assert not ok and name in why and "not finite" in why, why
    assert m[name] is None and name in m["invalid_metrics"]
    out = tmp_path / "s.json"
    p = subprocess.run([sys.executable, "-m", "ffm.logtools.summary", str(path), "--json", str(out)],
                       capture_output=True, text=True, env=env(), cwd=REPO)
    assert p.returncode == 1 and "FAILURE" in p.stdout and "Traceback" not in p.stderr, p.stderr
    assert json.loads(out.read_text())[name] is None       # valid JSON: NaN is not JSON
    p = cli("summary", path)
    assert p.returncode == 1 and "not finite" in p.stdout


def test_nan_verdict_field_is_a_failure(tmp_path):
    if not hasattr(episode_event_t(), "paper_success"):
        pytest.skip("episode_event_t has no verdict fields in this build")
    path = crafted(tmp_path / "nanv.lcmlog", [captured_end(paper_longest_hold_s=float("nan"))])
    ok, why = summary.success(summary.metrics(flightlog.read(path)))
    assert not ok and "paper_longest_hold_s" in why


def test_the_simulators_verdict_is_read_not_recomputed(tmp_path):
    """Entered the region (a capture time) but left it: the old rule said SUCCESS, the node says LEFT_REGION."""
    if not hasattr(episode_event_t(), "paper_success"):
        pytest.skip("episode_event_t has no verdict fields in this build")
    path = crafted(tmp_path / "left.lcmlog", [captured_end(paper_held=0, paper_success=0, verdict=1)])
    ok, why = summary.success(summary.metrics(flightlog.read(path)))
    assert not ok and "LEFT_REGION" in why
    path = crafted(tmp_path / "stopped.lcmlog", [captured_end(stopped=1)])
    ok, why = summary.success(summary.metrics(flightlog.read(path)))
    assert not ok and "stopped" in why
    path = crafted(tmp_path / "liar.lcmlog", [captured_end(verdict=0)])   # paper_success but NO_CAPTURE
    ok, why = summary.success(summary.metrics(flightlog.read(path)))
    assert not ok and "contradicts" in why


@pytest.mark.parametrize("second", ["forged-success", "replayed"])
def test_two_end_events_for_one_episode_are_conflicting(tmp_path, second):
    first = episode_event(episode_event_t.END, 20)          # the node's: never captured
    other = captured_end() if second == "forged-success" else episode_event(episode_event_t.END, 20)
    path = crafted(tmp_path / "two.lcmlog", [first, other])
    m = summary.metrics(flightlog.read(path))
    ok, why = summary.success(m)
    assert not ok and "conflicting END events" in why and m["conflicting_end_events"] == 2
    p = cli("summary", path)
    assert p.returncode == 1 and "conflicting END events" in p.stdout


def test_help_documents_the_exit_codes():
    for sub in ("summary", "export", "plot", "compare", "all"):
        p = cli(sub, "--help")
        assert p.returncode == 0 and "1  the episode failed" in p.stdout and "2  the tool itself failed" in p.stdout
    p = subprocess.run([sys.executable, "-m", "ffm.logtools.summary", "--help"], capture_output=True, text=True,
                       env=env(), cwd=REPO)
    assert "1 the episode\nfailed" in p.stdout or "1 the episode" in p.stdout


# --- every write checked -----------------------------------------------------------------------------------

def _enospc(*_a, **_k):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize("sub", ["summary", "export", "plot", "all"])
def test_full_disk_is_exit_2_naming_the_file(good_log, tmp_path, monkeypatch, capsys, sub):
    path, _, _ = good_log
    out = tmp_path / "out"
    args = {"summary": ["summary", str(path), "--json", str(out)], "export": ["export", str(path), "-o", str(out)],
            "plot": ["plot", str(path), "-o", str(out), "--only", "pose_error"],
            "all": ["all", str(path), "-o", str(out)]}[sub]
    monkeypatch.setattr(os, "fsync", _enospc)               # the disk fills as the first file is committed
    rc = logtools_main.main(args)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "No space left on device" in err and str(out) in err and len(err.strip().splitlines()) >= 1
    left = [] if not out.exists() else [p for p in out.rglob("*") if p.is_file()] if out.is_dir() else [out]
    assert left == [], left                                 # nothing half-written, no temporary file


def _device(path):
    os.mknod(path, 0o600 | stat.S_IFCHR, os.makedev(1, 3))  # a /dev/null twin
    return path


@pytest.mark.skipif(os.geteuid() != 0, reason="mknod needs root")
@pytest.mark.parametrize("case", ["summary-json", "export-dir", "export-file", "plot-file", "all-file"])
def test_output_onto_a_device_is_refused_and_the_device_untouched(good_log, tmp_path, case):
    path, _, _ = good_log
    d = tmp_path / "o"
    if case == "summary-json":
        dev = _device(tmp_path / "dev")
        p = cli("summary", path, "--json", dev)
    elif case == "export-dir":
        dev = _device(tmp_path / "dev")
        p = cli("export", path, "-o", dev)
    elif case == "export-file":
        d.mkdir()
        dev = _device(d / "FFM_STATE.csv")
        p = cli("export", path, "-o", d)
    elif case == "plot-file":
        d.mkdir()
        dev = _device(d / "pose_error.png")
        p = cli("plot", path, "-o", d, "--only", "pose_error")
    else:
        d.mkdir()
        dev = _device(d / "summary.json")
        p = cli("all", path, "-o", d)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert str(dev) in p.stderr and "Traceback" not in p.stderr
    assert stat.S_ISCHR(os.stat(dev).st_mode) and os.stat(dev).st_rdev == os.makedev(1, 3)
    assert not [x for x in tmp_path.rglob("*.tmp*")]


def test_write_to_dev_full_is_refused(good_log):
    path, _, _ = good_log
    p = cli("summary", path, "--json", "/dev/full")
    assert p.returncode == 2 and "/dev/full" in p.stderr and "not a regular file" in p.stderr
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)
