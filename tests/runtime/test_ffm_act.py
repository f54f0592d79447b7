"""ffm-act, the command-line face of the runtime: parsing, errors naming the line, guards, --policy."""
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
FFM_ACT = ROOT / "build" / "bin" / "ffm-act"
GEN = ROOT / "build" / "gen"

pytestmark = pytest.mark.skipif(not FFM_ACT.exists(), reason="build/bin/ffm-act not built (make)")

OBS = ("0,0,0,0,0,0,0,0,0,0,0,0,0,0,2.675,1,0,0,0,0,0,0,0,0,0,0.8,0,1.6,0.70710677,0,0.70710677,0,"
       "0,0,0,0,0,0,1.5,0,1,1.34000933,1.57079637")


def run(args, stdin):
    return subprocess.run([str(FFM_ACT), *args], input=stdin, capture_output=True, text=True)


def test_help():
    r = run(["--help"], "")
    assert r.returncode == 0 and "usage: ffm-act" in r.stdout and "--policy" in r.stdout


def test_comma_and_space_separated_agree():
    a = run([], OBS + "\n")
    b = run([], OBS.replace(",", "  ") + "\n")
    assert a.returncode == 0 and a.stdout == b.stdout
    t = [float(x) for x in a.stdout.split()]
    assert len(t) == 6 and all(abs(v) <= 6 for v in t[:3]) and all(abs(v) <= 3 for v in t[3:])


def test_bad_line_names_line_number():
    r = run([], "# comment\n" + OBS + "\n\n" + OBS.replace("2.675", "2.6x75") + "\n")
    assert r.returncode == 1
    assert "line 4" in r.stderr and "2.6x75" in r.stderr
    assert len(r.stdout.splitlines()) == 1  # what came before the bad line was answered
    r = run([], OBS + "\n1,2,3\n")
    assert r.returncode == 1 and "line 2: expected 43 values" in r.stderr


def test_guarded_input_gives_safe_action():
    for bad in ("nan", "inf", "-1e300", "1e30"):
        r = run(["--faults"], bad + OBS[1:] + "\n")
        assert r.returncode == 0, r.stderr
        vals = r.stdout.split()
        assert [float(v) for v in vals[:6]] == [0.0] * 6
        assert int(vals[6], 16) & 0x6, (bad, vals)
        assert "line 1: fault" in r.stderr


def test_policy_file_matches_compiled_and_detects_tampering(tmp_path):
    # the header compiled into ffm-act: exported at build time from the shipped checkpoint (runtime.mk)
    hdr = Path(os.environ.get("FFM_POLICY_HEADER", GEN / "default_policy.h"))
    assert hdr.exists(), hdr
    assert run(["--policy", str(hdr)], OBS + "\n").stdout == run([], OBS + "\n").stdout
    text = hdr.read_text()
    i = text.index("static const float ffm_policy_w2")
    k = text.index("{", i) + 1
    while not text[k].isdigit():
        k += 1
    # change the leading digit of the first w2 weight: a different float32 for sure
    tampered = text[:k] + ("1" if text[k] != "1" else "2") + text[k + 1:]
    bad = tmp_path / "tampered.h"
    bad.write_text(tampered)
    r = run(["--policy", str(bad)], OBS + "\n")
    assert r.returncode == 2 and "checksum mismatch" in r.stderr and r.stdout == ""
    wrong = tmp_path / "layout.h"
    line = next(ln for ln in text.splitlines() if ln.startswith("#define FFM_POLICY_LAYOUT_HASH "))
    h = int(line.split()[2].rstrip("u"), 16)
    wrong.write_text(text.replace(line, "#define FFM_POLICY_LAYOUT_HASH 0x%08xu" % (h ^ 0x10)))
    r = run(["--policy", str(wrong)], OBS + "\n")
    assert r.returncode == 2 and "layout mismatch" in r.stderr
    wrong.write_text(text.replace(line, "#define FFM_POLICY_LAYOUT_HASH 0x1%08xu" % h))  # 33 bits: no truncation
    r = run(["--policy", str(wrong)], OBS + "\n")
    assert r.returncode == 2 and "not an exported policy header" in r.stderr


def test_int8_header_is_refused_naming_its_format():
    # ffm-act parses fp32 headers; an int8 one (format 2) flies compiled in: a clear refusal, not a missing array
    hdr = Path(os.environ.get("FFM_POLICY_HEADER_INT8", GEN / "default_policy_int8.h"))
    assert hdr.exists(), hdr
    r = run(["--policy", str(hdr)], OBS + "\n")
    assert r.returncode == 2 and r.stdout == ""
    assert "FFM_POLICY_HEADER_FORMAT 2" in r.stderr and "fp32 headers (format 1) only" in r.stderr


def test_info():
    r = run(["--info"], "")
    assert r.returncode == 0 and "dims: 43-400-300-6" in r.stdout
    assert np.unique([ln.split()[-1] for ln in r.stdout.splitlines() if ln.startswith("crc32")][0:1]).size == 1
