"""logtools mcap / lcmlog: LCM log -> MCAP -> LCM log is lossless (a real flight and a truncated one), the MCAP
reads back with the `mcap` library with every message's schema present, the JSON channels carry the decoded
messages under their generated JSON Schema, and the 3D scene's frames put the tool where the log says."""
import json

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from conftest import cli
from ffm.logtools import flightlog, lcmschema, robot


def events(path):
    log = flightlog.open_log(path)
    return [(e.num, e.timestamp_us, e.channel, e.data) for e in flightlog.raw_events(log)], log


def round_trip(src, tmp_path, *extra):
    m, back = tmp_path / "flight.mcap", tmp_path / "back.lcmlog"
    p1 = cli("mcap", src, "-o", m, *extra, check=0)
    p2 = cli("lcmlog", m, "-o", back, check=0)
    return m, back, p1, p2


def test_real_flight_round_trip_is_byte_identical(flight, tmp_path):
    log_path, _ = flight
    m, back, p1, _ = round_trip(log_path, tmp_path)
    a, la = events(log_path)
    b, lb = events(back)
    assert len(a) > 800 and not la.warnings and not lb.warnings
    assert a == b, "events differ after lcmlog -> MCAP -> lcmlog"
    assert back.read_bytes() == log_path.read_bytes()
    assert f"{len(a)} LCM events" in p1.stdout
    # and the way back of the way back is the same MCAP content
    m2 = tmp_path / "again.mcap"
    cli("mcap", back, "-o", m2, check=0)
    assert messages(m2, "lcm") == messages(m, "lcm")


def test_truncated_log_converts_what_is_readable(flight, tmp_path):
    log_path, _ = flight
    cut = tmp_path / "cut.lcmlog"
    data = log_path.read_bytes()
    cut.write_bytes(data[: len(data) - 150])           # the logger killed mid-record
    m, back, p1, _ = round_trip(cut, tmp_path)
    assert "warning:" in p1.stderr and "truncated" in p1.stderr
    a, la = events(cut)
    b, lb = events(back)
    assert la.warnings and not lb.warnings
    assert a == b and len(a) > 800
    assert data.startswith(back.read_bytes())           # whole records only, the cut one dropped
    assert cli("mcap", cut, "-o", tmp_path / "s.mcap", "--strict").returncode == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["back.lcmlog", "cut.lcmlog", "flight.mcap", "s.mcap"]


def messages(path, encoding=None):
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.sequence, bytes(m.data)) for _, c, m in make_reader(f).iter_messages(log_time_order=False)
                if encoding is None or c.message_encoding == encoding]


@pytest.fixture(scope="module")
def flight_mcap(flight, tmp_path_factory):
    out = tmp_path_factory.mktemp("mcap") / "flight.mcap"
    cli("mcap", flight[0], "-o", out, check=0)
    return out


def test_every_message_has_its_schema(flight, flight_mcap):
    log = flightlog.read(flight[0])
    with open(flight_mcap, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 0
        for ch in summary.channels.values():
            assert ch.schema_id in summary.schemas, f"{ch.topic}: schema {ch.schema_id} not in the file"
        n, topics = 0, {}
        for schema, channel, message in reader.iter_messages():
            assert schema is not None and schema.id == channel.schema_id, channel.topic
            topics[channel.topic] = (channel.message_encoding, schema.encoding, schema.name)
            n += 1
    assert n == summary.statistics.message_count
    for ch, cls in flightlog.CHANNELS.items():
        assert topics[ch] == ("lcm", "lcm", f"ffm.{cls.__name__}")
        assert topics[f"{ch}/json"] == ("json", "jsonschema", f"ffm.{cls.__name__}")
    assert topics["/tf"] == ("protobuf", "protobuf", "foxglove.FrameTransforms")
    assert topics["/scene/robot"] == topics["/scene/trail"] == ("protobuf", "protobuf", "foxglove.SceneUpdate")
    assert topics["LCM_SELF_TEST"][:2] == ("lcm", "lcm")
    # the lcm schemas are the .lcm files themselves
    for s in summary.schemas.values():
        if s.encoding == "lcm" and s.name.startswith("ffm."):
            assert s.data.decode() == (lcmschema.LCMTYPES / f"{s.name[4:]}.lcm").read_text()
    assert summary.statistics.channel_message_counts and log.events == sum(
        c for cid, c in summary.statistics.channel_message_counts.items() if summary.channels[cid].message_encoding == "lcm")


def test_json_channels_are_the_decoded_messages(flight, flight_mcap):
    log = flightlog.read(flight[0])
    with open(flight_mcap, "rb") as f:
        reader = make_reader(f)
        got = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.message_encoding != "json":
                continue
            doc = json.loads(message.data)
            ch = channel.metadata["lcm_channel"]
            if ch not in got:      # validate the first of each channel against its schema in the file
                jsonschema.validate(doc, json.loads(schema.data))
            got.setdefault(ch, []).append(doc)
    for ch in flightlog.CHANNELS:
        recs = log.records[ch]
        assert len(got[ch]) == len(recs)
        for r, doc in zip(recs[:: max(1, len(recs) // 20)], got[ch][:: max(1, len(recs) // 20)]):
            for ctype, name, count in lcmschema.fields(flightlog.CHANNELS[ch].__name__):
                v = getattr(r.msg, name)
                assert doc[name] == (list(v) if count and name not in flightlog.TEXT_FIELDS.get(ch, ()) else v), (ch, name)


def _protobuf_class(schema):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool, pending = descriptor_pool.DescriptorPool(), list(fds.file)
    while pending:          # dependencies first, in whatever order the set lists them
        left = []
        for fd in pending:
            try:
                pool.Add(fd)
            except TypeError:
                left.append(fd)
        assert len(left) < len(pending), "unresolvable FileDescriptorSet"
        pending = left
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def _quat(q):
    return np.array([q.w, q.x, q.y, q.z])


def test_scene_frames_put_the_tool_where_the_log_says(flight, flight_mcap):
    """Compose /tf world->base->link1..link6->tcp from the MCAP alone (the schema inside it decodes it) and
    compare with the logged ee_pos and ee_quat: the frames, and so the capsules locked to them, are right."""
    states = flightlog.read(flight[0]).records["FFM_STATE"]
    classes, tfs, robot_updates, trails = {}, [], [], []
    with open(flight_mcap, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=["/tf", "/scene/robot", "/scene/trail"]):
            cls = classes.setdefault(schema.name, _protobuf_class(schema))
            msg = cls.FromString(message.data)
            {"/tf": tfs, "/scene/robot": robot_updates, "/scene/trail": trails}[channel.topic].append((message.log_time, msg))
    assert len(tfs) == len(states)
    worst_p = worst_q = 0.0
    for (t, m), r in zip(tfs, states):
        assert t == r.timestamp_us * 1000
        tree = {tf.child_frame_id: tf for tf in m.transforms}
        p, R = np.zeros(3), np.eye(3)
        chain, frame = [], "tcp"
        while frame != "world":
            chain.append(tree[frame])
            frame = tree[frame].parent_frame_id
        for tf in reversed(chain):
            p = p + R @ np.array([tf.translation.x, tf.translation.y, tf.translation.z])
            R = R @ robot.quat_matrix(_quat(tf.rotation))
        worst_p = max(worst_p, float(np.abs(p - np.array(r.msg.ee_pos)).max()))
        q = robot.matrix_quat(R)
        worst_q = max(worst_q, float(min(np.abs(q - r.msg.ee_quat).max(), np.abs(q + r.msg.ee_quat).max())))
        tg = tree["target"]
        assert [tg.translation.x, tg.translation.y, tg.translation.z] == list(r.msg.target_pos)
    assert worst_p < 1e-9 and worst_q < 1e-9, (worst_p, worst_q)
    ids = {e.id for e in robot_updates[0][1].entities}
    assert {"base", "target", "obstacle", "tcp"} | {f"capsule/link{i}" for i in range(1, 7)} <= ids
    caps = {e.id: e for e in robot_updates[0][1].entities}
    assert caps["capsule/link3"].cylinders[0].size.z == pytest.approx(0.75)     # the URDF's link 3
    last = trails[-1][1].entities[0].lines[0]
    assert len(last.points) == len(states)
    assert [last.points[-1].x, last.points[-1].y, last.points[-1].z] == list(states[-1].msg.ee_pos)


def test_link_frames_match_the_simulator():
    """robot.py's forward kinematics of the URDF against the simulator's own capsules (ffm.sim)."""
    from ffm import sim
    rob = robot.load()
    s = sim.Simulator(max_substep=1e-3)
    try:
        for q in np.random.default_rng(7).uniform(-3, 3, (5, 6)):
            s.reset(sim.default_scenario(initial_joint_pos=q))
            st = s.state()
            fr = robot.forward(rob, st.base_pos, st.base_quat, st.joint_pos)
            for i, (p0, p1, r) in enumerate(robot.capsule_segments(rob, fr), start=1):
                c = s.capsule(i)
                assert np.allclose(p0, c.p0, atol=1e-12) and np.allclose(p1, c.p1, atol=1e-12) and r == c.radius
            assert np.allclose(fr["tcp"][0], st.ee_pos, atol=1e-12)
    finally:
        s.close()


@pytest.mark.parametrize("kind", ["missing", "empty", "text"])
def test_bad_inputs_exit_2_and_write_nothing(tmp_path, kind):
    src = tmp_path / "in"
    if kind == "empty":
        src.write_bytes(b"")
    elif kind == "text":
        src.write_text("not a log at all\n" * 10)
    for sub, out in (("mcap", tmp_path / "o.mcap"), ("lcmlog", tmp_path / "o.lcmlog")):
        p = cli(sub, src, "-o", out)
        assert p.returncode == 2, (sub, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and "error" in lines[0] and str(src) in lines[0] and "Traceback" not in p.stderr
        assert not out.exists()
    assert sorted(x.name for x in tmp_path.iterdir()) == ([] if kind == "missing" else ["in"])


def test_truncated_mcap_converts_what_is_readable(flight, flight_mcap, tmp_path):
    cut = tmp_path / "cut.mcap"
    data = flight_mcap.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    back = tmp_path / "back.lcmlog"
    p = cli("lcmlog", cut, "-o", back, check=0)
    assert "warning:" in p.stderr and "damaged or truncated MCAP" in p.stderr
    b, _ = events(back)
    a, _ = events(flight[0])
    assert 0 < len(b) < len(a) and a[: len(b)] == b
    assert cli("lcmlog", cut, "-o", tmp_path / "s.lcmlog", "--strict").returncode == 3


def test_mcap_without_lcm_channels_is_refused(tmp_path):
    from mcap.writer import Writer
    m = tmp_path / "other.mcap"
    with open(m, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        w.add_message(w.register_channel("/x", "json", sid), 1, b"{}", 1)
        w.finish()
    p = cli("lcmlog", m, "-o", tmp_path / "o.lcmlog")
    assert p.returncode == 2 and "no lcm-encoded messages" in p.stderr and not (tmp_path / "o.lcmlog").exists()


def test_help():
    for sub in ("mcap", "lcmlog", "replay"):
        p = cli(sub, "--help", check=0)
        assert "usage:" in p.stdout



def test_bench_runs_and_checks_the_round_trip():
    import subprocess
    import sys
    from conftest import REPO, env
    p = subprocess.run([sys.executable, "-m", "ffm.logtools.bench", "--episodes", "1", "--repeat", "1"],
                       capture_output=True, text=True, env=env(), cwd=REPO, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "events/s" in p.stdout and "of the read" in p.stdout and "lcmlog (way back)" in p.stdout


def test_corrupt_payload_and_unknown_channel_keep_their_bytes(tmp_path):
    """A payload that does not decode and a channel with no type travel raw (and back, byte for byte); only
    the decodable ones get a JSON twin; the corrupt one is the usual warning."""
    from conftest import write_log
    src = tmp_path / "c.lcmlog"
    write_log(src, extra=[(4, "FFM_STATE", b"\x00" * 8 + b"short"), (7, "SOMEONE_ELSES", b"\x01\x02\x03")])
    m, back, p1, _ = round_trip(src, tmp_path)
    assert "corrupt record skipped" in p1.stderr and "unknown channels skipped: SOMEONE_ELSES (1 messages)" in p1.stderr
    assert back.read_bytes() == src.read_bytes()
    a, _ = events(src)
    js = messages(m, "json")
    assert len(messages(m, "lcm")) == len(a) and len(js) == len(a) - 2
    assert b"\x00" * 8 + b"short" in [d for t, _, _, d in messages(m, "lcm") if t == "FFM_STATE"]


def test_the_viewers_reader_reads_it(flight_mcap):
    """@mcap/core's McapIndexedReader (the TypeScript reader of Foxglove and Lichtblick, run by node) reads
    every message, each with its schema, and the same channels and counts as the Python reader."""
    import os
    import subprocess
    from ffm.logtools import replay
    chk = replay.bundle_path().parent / "mcap_check.mjs"
    if not chk.exists():
        pytest.fail(f"{chk} missing: run `make replay-js` (`make test-logtools` builds it)")
    p = subprocess.run(["node", str(chk), str(flight_mcap)], capture_output=True, text=True, timeout=300,
                       cwd=chk.parent, env=dict(os.environ))
    assert p.returncode == 0, p.stderr
    ts = json.loads(p.stdout)
    with open(flight_mcap, "rb") as f:
        summ = make_reader(f).get_summary()
    py = {c.topic: (c.message_encoding, summ.schemas[c.schema_id].name, summ.schemas[c.schema_id].encoding,
                    summ.statistics.channel_message_counts[cid]) for cid, c in summ.channels.items()}
    got = {t: (c["messageEncoding"], c["schemaName"], c["schemaEncoding"], c["count"]) for t, c in ts["channels"].items()}
    assert got == py and ts["noSchema"] == 0 and ts["messages"] == summ.statistics.message_count
    st = ts["channels"]["FFM_STATE/json"]["firstJson"]
    assert set(st) == set(lcmschema.json_schema("FFM_STATE")["properties"]) and len(st["joint_pos"]) == 6


# --- every write checked, hostile content ------------------------------------------------------------------

def _enospc(*_a, **_k):
    import errno
    import os
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize("sub", ["mcap", "lcmlog", "replay"])
def test_full_disk_is_exit_2_naming_the_file(good_log, tmp_path, monkeypatch, capsys, sub):
    import os
    from ffm.logtools import __main__ as logtools_main
    path, _, _ = good_log
    src = path
    if sub == "lcmlog":
        src = tmp_path / "in.mcap"
        assert logtools_main.main(["mcap", str(path), "-o", str(src)]) == 0
    out = tmp_path / "out" / "file"
    monkeypatch.setattr(os, "fsync", _enospc)               # the disk fills as the file is committed
    rc = logtools_main.main([sub, str(src), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "No space left on device" in err and str(out) in err, err
    assert list((tmp_path / "out").iterdir()) == []         # nothing half-written, no temporary file


@pytest.mark.parametrize("sub", ["mcap", "lcmlog", "replay"])
def test_output_onto_a_directory_is_refused(good_log, tmp_path, sub):
    path, _, _ = good_log
    src = path
    if sub == "lcmlog":
        src = tmp_path / "in.mcap"
        cli("mcap", path, "-o", src, check=0)
    d = tmp_path / "adir"
    d.mkdir()
    p = cli(sub, src, "-o", d)
    assert p.returncode == 2 and "refusing to replace it: it is a directory" in p.stderr and list(d.iterdir()) == []


def test_non_finite_and_hostile_fields_convert(tmp_path):
    """NaN and infinities in a state, a runtime event text with markup: the JSON twin has null (JSON has no
    NaN) and validates, the raw bytes come back unchanged, the replay is written."""
    import lcm
    from conftest import T0, episode_event, state
    from ffm.logtools.flightlog import episode_event_t, runtime_event_t
    src = tmp_path / "h.lcmlog"
    w = lcm.EventLog(str(src), "w", overwrite=True)
    w.write_event(T0, "FFM_EPISODE", episode_event(episode_event_t.START).encode())
    for k in range(5):
        s = state(k)
        if k == 2:
            s.base_pos, s.joint_pos = [float("nan"), 0.0, 0.0], [float("inf"), 0, 0, 0, 0, float("-inf")]
        w.write_event(T0 + 1000 * (k + 1), "FFM_STATE", s.encode())
    e = runtime_event_t()
    e.text = list(b"</script><b>x</b>".ljust(96, b"\0"))
    w.write_event(T0 + 9000, "FFM_RUNTIME_EVENT", e.encode())
    w.close()
    m, back, p1, _ = round_trip(src, tmp_path)
    assert back.read_bytes() == src.read_bytes()
    assert "1 states with a non-finite pose field" in p1.stderr and len(messages(m, "protobuf")) == 1 + 4 + 1   # robot, 4 /tf, 1 trail
    with open(m, "rb") as f:
        docs = {}
        for schema, ch, msg in make_reader(f).iter_messages(log_time_order=False):
            if ch.message_encoding == "json":
                doc = json.loads(msg.data)
                jsonschema.validate(doc, json.loads(schema.data))
                docs.setdefault(ch.topic, []).append(doc)
    assert docs["FFM_STATE/json"][2]["base_pos"][0] is None and docs["FFM_STATE/json"][2]["joint_pos"][5] is None
    assert docs["FFM_RUNTIME_EVENT/json"][0]["text"] == "</script><b>x</b>"
    p = cli("replay", src, "-o", tmp_path / "h.html", check=0)
    assert "</script><b>" not in (tmp_path / "h.html").read_text().split('id="ffm-data">')[1].split("</script>")[0]
