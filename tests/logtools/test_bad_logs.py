"""Crafted bad logs: truncated, corrupt records, damaged headers, unknown channels, empty, missing, not LCM.
Each is read as far as it can be, with a warning that says where; what cannot be read at all exits 2."""
import json

import pytest
from conftest import cli, write_log

from ffm.logtools import flightlog, report

HEADER = 4 + 8 + 8 + 4 + 4


def n_records(log):
    return {c: len(r) for c, r in log.records.items()}


def test_good_crafted_log_reads_clean(good_log):
    path, offsets, events = good_log
    log = flightlog.read(path)
    assert log.warnings == [] and log.skipped == 0
    assert log.bytes_read == log.file_size and log.events == len(events)
    assert n_records(log) == {"FFM_STATE": 21, "FFM_COMMAND": 20, "FFM_HEALTH": 5, "FFM_EPISODE": 2,
                              "FFM_RUNTIME_EVENT": 0}
    assert [r.offset for r in log.records["FFM_STATE"]] == [o for o, (c, _) in zip(offsets, events) if c == "FFM_STATE"]
    rep = report.report(log)
    assert rep["state_sequence"]["gaps"] == 0 and rep["commands"]["states_unanswered"] == 0


@pytest.mark.parametrize("cut", ["payload", "header"])
def test_truncated_log_warns_with_the_byte_offset_and_gives_results_for_what_was_read(good_log, tmp_path, cut):
    path, offsets, events = good_log
    k = 30                                          # cut inside event k
    keep = offsets[k] + (HEADER + len(events[k][0]) + 7 if cut == "payload" else 10)
    bad = tmp_path / "truncated.lcmlog"
    bad.write_bytes(path.read_bytes()[:keep])
    log = flightlog.read(bad)
    assert len(log.warnings) == 1, log.warnings
    w = log.warnings[0]
    assert "truncated" in w and f"byte {offsets[k]}" in w, w
    assert log.bytes_read == offsets[k] and log.events == k
    expect = {c: sum(1 for ch, _ in events[:k] if ch == c) for c in flightlog.CHANNELS}
    assert n_records(log) == expect
    # the CLI: results for what was read, the warning on stderr, exit 1: the episode did not end, so it
    # failed (3 with --strict; 2 is kept for a tool that could not do its job)
    p = cli("summary", bad, "--json", tmp_path / "rep.json", check=1)
    assert f"byte {offsets[k]}" in p.stderr and "truncated" in p.stderr
    rep = json.loads((tmp_path / "rep.json").read_text())
    assert rep["bytes_read"] == offsets[k] and rep["metrics"]["episode_incomplete"] is True
    assert rep["channels"][0] == {**rep["channels"][0], "channel": "FFM_STATE", "count": expect["FFM_STATE"]}
    assert "INCOMPLETE" in p.stdout and "the episode did not end" in p.stdout
    assert cli("summary", bad, "--strict").returncode == 3
    out = tmp_path / "exp"
    cli("export", bad, "-o", out, check=0)
    assert len((out / "FFM_STATE.csv").read_text().strip().splitlines()) == 1 + expect["FFM_STATE"]


def test_corrupt_record_is_skipped_with_a_warning(good_log, tmp_path):
    path, offsets, events = good_log
    k = next(i for i, (c, _) in enumerate(events) if c == "FFM_STATE" and i > 10)
    data = bytearray(path.read_bytes())
    data[offsets[k] + HEADER + len("FFM_STATE")] ^= 0xFF       # the payload's type fingerprint
    bad = tmp_path / "corrupt.lcmlog"
    bad.write_bytes(bytes(data))
    log = flightlog.read(bad)
    assert len(log.warnings) == 1 and log.skipped == 1
    assert "corrupt record skipped" in log.warnings[0] and f"byte {offsets[k]}" in log.warnings[0]
    assert "FFM_STATE" in log.warnings[0]
    got = n_records(log)
    assert got["FFM_STATE"] == 20 and got["FFM_COMMAND"] == 20 and log.bytes_read == log.file_size
    seqs = [m.seq for m in log.messages("FFM_STATE")]
    assert events[k][1] not in [r.msg.encode() for r in log.records["FFM_STATE"]]
    # the missing state shows as a sequence gap, and its command as an answer to an unlogged state
    rep = report.report(log)
    assert rep["state_sequence"]["gaps"] == 1 and rep["state_sequence"]["missing"] == 1
    assert rep["commands"]["answers_to_unlogged_states"] == 1
    missing = sorted(set(range(21)) - set(seqs))
    assert rep["state_sequence"]["episodes"][0]["gap_list"][0]["after_seq"] == missing[0] - 1
    p = cli("summary", bad, check=1)   # the crafted episode never captures: exit 1
    assert "corrupt record skipped" in p.stderr and "1 gaps (1 missing)" in p.stdout


def test_damaged_record_header_is_skipped_to_the_next_record(good_log, tmp_path):
    path, offsets, events = good_log
    k = 12
    data = bytearray(path.read_bytes())
    data[offsets[k]] ^= 0xFF                                      # the sync word
    bad = tmp_path / "badsync.lcmlog"
    bad.write_bytes(bytes(data))
    log = flightlog.read(bad)
    assert len(log.warnings) == 1, log.warnings
    assert f"damaged record header at byte {offsets[k]}" in log.warnings[0]
    assert f"next record at byte {offsets[k + 1]}" in log.warnings[0]
    assert log.events == len(events) - 1 and log.bytes_read == log.file_size


def test_unknown_channel_is_listed_and_skipped(tmp_path):
    path = tmp_path / "unknown.lcmlog"
    write_log(path, extra=[(5, "SOMEONE_ELSES", b"\x01\x02\x03"), (9, "SOMEONE_ELSES", b"xyz"),
                           (11, "FFM_STATE_V9", b"\x00" * 40)])
    log = flightlog.read(path)
    assert log.unknown_channels == {"SOMEONE_ELSES": 2, "FFM_STATE_V9": 1}
    assert n_records(log)["FFM_STATE"] == 21 and log.skipped == 0
    assert len(log.warnings) == 1 and "unknown channels skipped" in log.warnings[0]
    assert "SOMEONE_ELSES (2 messages)" in log.warnings[0] and "FFM_STATE_V9 (1 messages)" in log.warnings[0]
    p = cli("summary", path, "--json", tmp_path / "rep.json", check=1)   # never captures: exit 1
    line = next(x for x in p.stdout.splitlines() if x.strip().startswith("SOMEONE_ELSES"))
    assert "unknown, skipped" in line and line.split()[-4] == "2"
    rep = json.loads((tmp_path / "rep.json").read_text())
    assert {"channel": "SOMEONE_ELSES", "type": None, "count": 2, "unknown": True, "skipped": True} in rep["channels"]
    out = tmp_path / "exp"
    cli("export", path, "-o", out, check=0)
    assert sorted(x.name for x in out.iterdir()) == sorted(f"{c}.{e}" for c in ("FFM_STATE", "FFM_COMMAND",
                                                           "FFM_HEALTH", "FFM_EPISODE") for e in ("csv", "npz"))


def test_lcm_self_test_channel_is_not_a_warning(tmp_path):
    path = tmp_path / "selftest.lcmlog"
    write_log(path, extra=[(0, "LCM_SELF_TEST", b"lcm self test")])
    log = flightlog.read(path)
    assert log.warnings == [] and log.unknown_channels == {"LCM_SELF_TEST": 1}


SUBCOMMANDS = {"summary": ("summary",), "export": ("export", "-o", "{tmp}/e"), "plot": ("plot", "-o", "{tmp}/p"),
               "all": ("all", "-o", "{tmp}/a")}
KINDS = {"missing": "no such file", "empty": "empty file", "garbage": "no LCM events"}
# every kind with summary, every other subcommand with an empty and a missing file (each case is a process)
CASES = [(k, "summary") for k in KINDS] + [(k, s) for s in ("export", "plot", "all") for k in ("empty", "missing")]


@pytest.mark.parametrize("kind,sub", CASES, ids=[f"{k}-{s}" for k, s in CASES])
def test_unreadable_log_is_a_clear_error_and_exit_2(tmp_path, kind, sub):
    msg = KINDS[kind]
    path = tmp_path / f"{kind}.lcmlog"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "garbage":
        path.write_bytes(b"this is not an LCM log\n" * 50)
    args = [a.format(tmp=tmp_path) for a in SUBCOMMANDS[sub]]
    p = cli(args[0], path, *args[1:])
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert f"python -m ffm.logtools {args[0]}: error: " in p.stderr and msg in p.stderr and str(path) in p.stderr
    assert "Traceback" not in p.stderr and p.stdout == ""
    assert not (tmp_path / "e").exists() and not (tmp_path / "p").exists() and not (tmp_path / "a").exists()


def test_compare_with_a_missing_log_exits_2(good_log, tmp_path):
    path, _, _ = good_log
    p = cli("compare", path, tmp_path / "nope.lcmlog", "-o", tmp_path / "c")
    assert p.returncode == 2 and "no such file" in p.stderr


def test_read_raises_logerror_for_missing_and_empty(tmp_path):
    with pytest.raises(flightlog.LogError, match="no such file"):
        flightlog.read(tmp_path / "nope.lcmlog")
    (tmp_path / "e.lcmlog").write_bytes(b"")
    with pytest.raises(flightlog.LogError, match="empty file"):
        flightlog.read(tmp_path / "e.lcmlog")
    with pytest.raises(flightlog.LogError, match="not a file"):
        flightlog.read(tmp_path)


def test_old_summary_entry_point_still_exits_2_on_a_missing_log(tmp_path):
    import subprocess
    import sys
    from conftest import REPO, env
    p = subprocess.run([sys.executable, "-m", "logtools.summary", str(tmp_path / "nope.lcmlog")],
                       capture_output=True, text=True, env=env(), cwd=REPO)
    assert p.returncode == 2 and "no such file" in p.stderr
