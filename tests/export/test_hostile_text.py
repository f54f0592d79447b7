"""Checkpoint text is data, never code (issue 13, "data becomes code").

The exporter copies provenance and config strings from the checkpoint into the header. Each hostile string
below would, written naively, close the comment block, splice a line, bend a string literal through a
trigraph, or plant a marker that a text reader of headers (runtime/tools/policy_file.c) finds first. The
header must still compile under the runtime's own flags (-std=c99: trigraphs on) with -Werror, define
nothing but the expected arrays, and carry each provenance string back byte for byte through its literal.
"""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from ffm import obs as ffm_obs
from ffm.export import ffm_checkpoint, ffm_export

ROOT = Path(__file__).resolve().parents[2]
CC = os.environ.get("CC", "cc")

HOSTILE = {
    "backslash-newline": "ok \\\nint injected_bs = 1; //",
    "comment-close": "x */ int injected_close = 1; /* y",
    "spliced-close": "x *\\\n/ int injected_splice = 1; /*",
    "trigraph": "x ??/\" int injected_tri = 1; \"??/\n int injected_tri2 = 2;",
    "trigraph-close": "*??/\n/ int injected_tri3 = 3; /*",
    "nested-open": "/* nested",
    "marker": "#define FFM_POLICY_CRC32 0x1u\nstatic const float ffm_policy_w1[1] = {0};",
    "non-ascii": "caf\u00e9 \u2713 \u00fcber \U0001F680",
    "control": "a\x00b\x1b[31m\r\x7f\tc",
    "hex-greedy": "\x01abc 0x41",
}
EXPECTED_SYMBOLS = {"ffm_policy_" + n for n in ("w1", "b1", "w2", "b2", "w3", "b3", "obs_mean", "obs_std",
                                               "action_scale")}

PROBE = r"""
#include <stdio.h>
#include <string.h>
#include POLICY
void hex(const char *name, const char *s, size_t n);
void hex(const char *name, const char *s, size_t n) {
    size_t i;
    printf("%s=", name);
    for (i = 0; i < n; i++) printf("%02x", (unsigned char)s[i]);
    printf("\n");
}
int main(void) {
    /* sizeof - 1: every byte of the literal, NULs included */
    hex("date", FFM_POLICY_DATE, sizeof FFM_POLICY_DATE - 1);
    hex("git_commit", FFM_POLICY_GIT_COMMIT, sizeof FFM_POLICY_GIT_COMMIT - 1);
    hex("source", FFM_POLICY_SOURCE, sizeof FFM_POLICY_SOURCE - 1);
    printf("crc=%lx\n", (unsigned long)FFM_POLICY_CRC32);
    printf("w1=%g b3=%g\n", (double)ffm_policy_w1[0], (double)ffm_policy_b3[5]);
    printf("sizes=%u %u %u\n", (unsigned)sizeof ffm_policy_w1, (unsigned)sizeof ffm_policy_obs_mean,
           (unsigned)sizeof ffm_policy_action_scale);
    return 0;
}
"""


@pytest.fixture(scope="module")
def lay():
    return ffm_obs.ObsLayout()


def hostile_ckpt(tmp_path, lay, text):
    torch.manual_seed(0)
    a = ffm_checkpoint.Actor(lay.dim)
    ck = ffm_checkpoint.make(a.mlp_state_dict(), torch.zeros(lay.dim), torch.ones(lay.dim), lay.version, lay.hash,
                             config={"case": 1, text: text, "note": [text, 1.5]},
                             provenance={"date": text, "git_commit": text + "c", "source": "s:" + text})
    p = tmp_path / "hostile.pt"
    ffm_checkpoint.save(p, ck)
    return p, ck


def export(ckpt, out):
    return subprocess.run([sys.executable, "-m", "ffm.export.ffm_export", str(ckpt), "-o", str(out)],
                          capture_output=True, text=True)


@pytest.mark.skipif(shutil.which(CC) is None, reason="needs a C compiler")
def test_hostile_provenance_stays_data(tmp_path, lay):
    """Every hostile string at once (one compile of a 2.5 MB header is the cost of this test)."""
    text = " | ".join(HOSTILE[k] for k in sorted(HOSTILE))
    ckpt, ck = hostile_ckpt(tmp_path, lay, text)
    header = tmp_path / "policy.h"
    r = export(ckpt, header)
    assert r.returncode == 0, r.stderr
    raw = header.read_bytes()
    assert all(b == 0x0A or 0x20 <= b < 0x7F for b in raw), "the header is printable ASCII"
    body = raw.decode()
    # A text reader that looks for the first "#define FFM_POLICY_CRC32 " or "ffm_policy_w1[" finds the real one.
    assert body.count("#define FFM_POLICY_CRC32 ") == 1 and body.count("ffm_policy_w1[") == 1
    # Only the exporter's lines start with '#': every directive is one of its own.
    directives = [ln.split()[1] for ln in body.splitlines() if ln.startswith("#") and len(ln.split()) > 1]
    assert all(d in ("FFM_POLICY_HEADER_H",) or d.startswith("FFM_POLICY_") for d in directives), directives

    # 1. It compiles as the runtime compiles it (trigraphs on under -std=c99), warnings as errors.
    probe = tmp_path / "probe.c"
    probe.write_text(PROBE + "const void *keep[] = {" + ", ".join(sorted(EXPECTED_SYMBOLS)) + "};\n")
    obj, exe = tmp_path / "probe.o", tmp_path / "probe"
    c = subprocess.run([CC, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-trigraphs",
                        f'-DPOLICY="{header}"', "-c", str(probe), "-o", str(obj)], capture_output=True, text=True)
    assert c.returncode == 0, c.stderr
    # 2. It defines exactly the arrays (and the probe's own): no injected symbol of any kind.
    nm = subprocess.run(["nm", "--defined-only", str(obj)], capture_output=True, text=True, check=True).stdout
    syms = {ln.split()[-1] for ln in nm.splitlines() if ln.strip()}
    assert syms == EXPECTED_SYMBOLS | {"keep", "main", "hex"}, syms
    # 3. The provenance comes back byte for byte from the literals, and the arrays are the checkpoint's.
    subprocess.run([CC, str(obj), "-o", str(exe)], check=True)
    out = dict(ln.split("=", 1) for ln in subprocess.run([str(exe)], capture_output=True, text=True,
                                                         check=True).stdout.splitlines())
    want = {"date": text, "git_commit": text + "c", "source": "s:" + text}
    for k, v in want.items():
        assert bytes.fromhex(out[k]) == v.encode("utf-8"), k
    assert int(out["crc"], 16) == ffm_export.crc32_of(ffm_export.export_arrays(ck))
    assert out["sizes"] == f"{4 * lay.dim * 400} {4 * lay.dim} 24"


def test_c_string_round_trips_every_byte():
    """Every byte value 0..255 (as UTF-8 of code points, and lone bytes through surrogateescape) survives."""
    s = "".join(chr(i) for i in range(1, 0x300)) + "\udcff\udc80"
    lit = ffm_export.c_string(s)
    assert all(0x20 <= ord(ch) < 0x7F for ch in lit)
    body = lit[1:-1]
    out, i = bytearray(), 0
    while i < len(body):
        if body[i] == "\\":
            out.append(int(body[i + 1:i + 4], 8))
            i += 4
        else:
            assert body[i] not in '"?*#[{'
            out.append(ord(body[i]))
            i += 1
    assert bytes(out) == s.encode("utf-8", "surrogateescape")
    assert set(ffm_export.comment_safe(s)) <= set(chr(c) for c in range(0x20, 0x7F)) - set("*\\?#[")
