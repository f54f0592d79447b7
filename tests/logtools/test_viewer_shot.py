"""ffm.logtools.viewer_shot without Rerun (rerun-sdk is no project dependency; `make viewer-shot` runs the real
thing): reading `rerun rrd print` into what Rerun made of each topic, the /tf rule, and bad input (one line,
exit 2, nothing written)."""
import subprocess
import sys

from conftest import REPO, env
from ffm.logtools import viewer_shot as vs

# `rerun rrd print` (rerun-cli 0.46.1) of `rerun mcap convert` of a `logtools mcap` file, one chunk per line
PRINT = """\
Chunk(chunk_18F1C7849B6ED60B3220836b6d38b080) with 1 rows (1.6 KiB) - /__mcap_metadata - data columns: [ffm.lcmlog]
Chunk(chunk_18F1C7849B7444ED3220836b6d38b092) with 1 rows (7.3 KiB) - /FFM_STATE/json - data columns: [McapChannel:id McapChannel:message_encoding McapChannel:metadata McapChannel:topic McapSchema:data McapSchema:encoding McapSchema:id McapSchema:name]
Chunk(chunk_18F1C7849B74FE533220836b6d38b094) with 1 rows (9.3 KiB) - /scene/robot - data columns: [McapChannel:id McapChannel:message_encoding McapChannel:metadata McapChannel:topic McapSchema:data McapSchema:encoding McapSchema:id McapSchema:name]
Chunk(chunk_18F1C7849B76DB553220836b6d38b09c) with 1 rows (4.9 KiB) - /tf - data columns: [McapChannel:id McapChannel:message_encoding McapChannel:metadata McapChannel:topic McapSchema:data McapSchema:encoding McapSchema:id McapSchema:name]
Chunk(chunk_18F1C7849C6539133220836b6d38b0a2) with 1 rows (10.1 KiB) - /scene/robot - data columns: [foxglove.SceneUpdate:message]
Chunk(chunk_18F1C7849CA61AC53220836b6d38b0a5) with 2970 rows (299 KiB) - /tf - data columns: [Transform3D:child_frame Transform3D:parent_frame Transform3D:quaternion Transform3D:translation]
Chunk(chunk_18F1C7849D15BD2B3220836b6d38b0a8) with 1040 rows (107 KiB) - /tf - data columns: [Transform3D:child_frame Transform3D:parent_frame Transform3D:quaternion Transform3D:translation]
Chunk(chunk_18F1C7849D3C88C73220836b6d38b0af) with 298 rows (397 KiB) - /FFM_STATE/json - data columns: [McapMessage:data]
Chunk(chunk_18F1C7849D481C613220836b6d38b0b8) with 103 rows (139 KiB) - /FFM_STATE/json - data columns: [McapMessage:data]
"""


def test_decode_table_reads_what_rerun_made_of_each_topic():
    t = vs.decode_table("Showing data after migration\nStoreInfo {\n}\n" + PRINT)
    assert sorted(t) == ["/FFM_STATE/json", "/__mcap_metadata", "/scene/robot", "/tf"]
    # rows: the data chunks only, not the channel/schema description chunk every topic gets
    assert t["/tf"]["rows"] == 2970 + 1040
    assert t["/tf"]["what"] == "decoded: Transform3D (child_frame, parent_frame, quaternion, translation)"
    assert t["/FFM_STATE/json"]["rows"] == 401
    assert t["/FFM_STATE/json"]["what"].startswith("not decoded: the payload as raw bytes")
    assert t["/scene/robot"]["rows"] == 1
    assert "foxglove.SceneUpdate:message" in t["/scene/robot"]["what"] and "not drawn" in t["/scene/robot"]["what"]
    table = vs.format_table(t)
    assert "/tf" in table and "4010" in table


def test_tf_rule():
    t = vs.decode_table(PRINT)
    assert vs.tf_problem(t, 401) is None
    assert "4010 Transform3D rows for 5000" in vs.tf_problem(t, 5000)
    raw = vs.decode_table(PRINT.replace("Transform3D:child_frame Transform3D:parent_frame Transform3D:quaternion "
                                        "Transform3D:translation", "McapMessage:data"))
    assert "did not decode /tf as Transform3D" in vs.tf_problem(raw, 401)
    assert "no /tf entity" in vs.tf_problem(vs.decode_table(PRINT.replace(" - /tf - ", " - /other - ")), 401)


def _shot(*args):
    return subprocess.run([sys.executable, "-m", "ffm.logtools.viewer_shot", *map(str, args)], capture_output=True,
                          text=True, env=env(), cwd=REPO, timeout=120)


def test_help():
    p = _shot("--help")
    assert p.returncode == 0 and "private network namespace" in p.stdout and "rerun-sdk" in p.stdout


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    out = tmp_path / "shot.png"
    log = tmp_path / "f.mcap"
    log.write_bytes(b"\x89MCAP0\r\n")
    cases = [
        (["--size", "big", log, "-o", out], "--size"),
        (["--time-at", "1.5", log, "-o", out], "--time-at"),
        (["--timeout", "1", log, "-o", out], "--timeout"),
        ([tmp_path / "missing.mcap", "-o", out], "INPUT"),
        ([log, "-o", out, "--rerun-venv", tmp_path / "no-venv"], "--rerun-venv"),
    ]
    for argv, field in cases:
        p = _shot(*argv)
        lines = p.stderr.strip().splitlines()
        assert p.returncode == 2, (argv, p.stderr)
        assert len(lines) == 1 and field in lines[0] and "Traceback" not in p.stderr, (argv, p.stderr)
    assert not out.exists()


def test_refuses_to_serve_outside_a_private_namespace(tmp_path):
    """The inside step checks that loopback is the only interface before it starts any server. The test's own
    namespace may or may not be private: outside one it refuses before starting anything; inside one it gets
    as far as starting the (missing) rerun, and says so."""
    names = sorted(ln.split(":")[0].strip() for ln in open("/proc/net/dev").read().splitlines()[2:])
    p = _shot("--inside-netns", tmp_path, tmp_path / "rerun", tmp_path, "800x600", "10", "")
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    if names != ["lo"]:
        assert "not in a private network namespace" in p.stderr
        assert not (tmp_path / "rerun.out").exists()
    else:
        assert f"cannot start {tmp_path / 'rerun'}" in p.stderr
