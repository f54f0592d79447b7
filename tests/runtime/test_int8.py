"""The int8 build (runtime/README.md, "int8"): the exporter's int8 header, the C core's int8 forward pass
against the numpy reference (ffm.export.ffm_quant) bit for bit, the compile-time refusal of a mismatched
header, and one lockstep flight of the int8 header through the C loop on the paper scenario, judged by the
one verdict (the simulator's): it must capture and hold the target (CAPTURED or DOCKED)."""
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ffm import obs as ffm_obs
from ffm.export import ffm_checkpoint, ffm_export, ffm_quant

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "runtime/policy/default_policy.pt"
CORE = ROOT / "runtime/core"
CORE_SRC = [CORE / f for f in ("ffm_obs.c", "ffm_mlp.c", "ffm_mlp_q8.c", "ffm_crc32.c", "ffm_policy.c",
                               "ffm_policy_compiled.c")]
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-D_POSIX_C_SOURCE=200809L"]


def int8_header() -> Path:
    h = Path(os.environ.get("FFM_POLICY_HEADER_INT8", ROOT / "build/gen/default_policy_int8.h"))
    assert h.is_file(), f"{h}: build it first (make build/gen/default_policy_int8.h)"
    return h


@pytest.fixture(scope="module")
def ck():
    return ffm_checkpoint.load(SHIPPED)


def test_quantizer_bounds_and_zero_row():
    w = np.array([[0.5, -0.25, 0.001], [0, 0, 0], [-3.0, 1.5, 2.9999]], np.float32)
    q, s = ffm_quant.quantize_rows(w)
    assert q.dtype == np.int8 and s.dtype == np.float32 and np.all(s > 0)
    assert np.abs(q).max() == 127 and q[0, 0] == 127 and q[2, 0] == -127
    assert np.all(q[1] == 0) and s[1] == 1.0                       # an all-zero row: scale 1, codes 0
    err = np.abs(q.astype(np.float64) * s[:, None] - w)
    assert np.all(err <= s[:, None] / 2 * (1 + 1e-6))              # round to nearest: half a step at most


def test_int8_header_is_deterministic_and_marked(ck, tmp_path):
    sha = "0" * 64
    a, crc_a = ffm_export.render_header(ck, sha, int8=True)
    b, crc_b = ffm_export.render_header(ck, sha, int8=True)
    assert a == b and crc_a == crc_b
    text = a.decode()
    assert "#define FFM_POLICY_HEADER_FORMAT 2\n" in text
    assert "#define FFM_POLICY_Q8_VERSION %d\n" % ffm_quant.Q8_VERSION in text
    assert "static const int8_t ffm_policy_w2q[300 * 400] = {" in text
    assert "ffm_policy_w2[" not in text                            # no fp32 copy of the quantized layer
    assert int(re.search(r"#define FFM_POLICY_CRC32 (0x[0-9a-f]+)u", text).group(1), 16) == crc_a
    fp32, _ = ffm_export.render_header(ck, sha)
    assert "#define FFM_POLICY_HEADER_FORMAT 1\n" in fp32.decode() and len(a) < len(fp32) / 2


def _compile(header: Path, out: Path, main: Path):
    return subprocess.run(["cc", "-O2", *STRICT, f"-I{CORE}", f'-DFFM_POLICY_HEADER="{header}"', str(main),
                           *map(str, CORE_SRC), "-o", str(out), "-lm"], capture_output=True, text=True)


def test_c_int8_forward_equals_numpy_reference(ck, tmp_path):
    """The C int8 build's torques on the 10,000 recorded states (check-bits' set) equal the numpy reference's
    bit for bit (stated bound: 0; the tanh of both is correctly rounded), and the fault words agree."""
    states = Path(os.environ.get("FFM_BITS_STATES", ROOT / "build/gen/bits_states.f64"))
    assert states.is_file(), f"{states}: make build/gen/bits_states.f64"
    exe = tmp_path / "bits_int8"
    r = _compile(int8_header(), exe, ROOT / "tests/runtime/bits_main.c")
    assert r.returncode == 0, r.stderr
    n = 10000
    r = subprocess.run([str(exe), str(states), str(n), str(tmp_path / "t.f32")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    torque = np.fromfile(tmp_path / "t.f32", "<f4").reshape(n, 6)
    lay = ffm_obs.ObsLayout()
    raw = np.fromfile(states, "<f8", count=n * 41).reshape(n, 41)
    rec = lay.new_states(n)
    off = 0
    for name in lay.state_dtype.names:
        k = lay.state_dtype[name].shape[0]
        rec[name] = raw[:, off:off + k]
        off += k
    obs, faults = lay.build_batch(rec)
    ok = faults == 0
    assert ok.sum() > 9000
    assert np.all(torque[~ok] == 0)                                # refused states: the safe action
    a_ref, _ = ffm_quant.forward(ffm_quant.int8_arrays(ck), obs[ok])
    t_ref = (a_ref * ck["action_scale"].numpy()).astype(np.float32)
    assert np.array_equal(torque[ok], t_ref), np.abs(torque[ok] - t_ref).max()


@pytest.mark.parametrize("edit,message", [
    (("#define FFM_POLICY_Q8_VERSION 1", "#define FFM_POLICY_Q8_VERSION 2"), "FFM_POLICY_Q8_VERSION"),
    (("#define FFM_POLICY_HEADER_FORMAT 2", "#define FFM_POLICY_HEADER_FORMAT 3"), "neither 1 (fp32) nor 2 (int8)"),
])
def test_mismatched_int8_header_does_not_compile(tmp_path, edit, message):
    text = int8_header().read_text()
    assert edit[0] in text
    bad = tmp_path / "bad.h"
    bad.write_text(text.replace(edit[0], edit[1]))
    r = subprocess.run(["cc", *STRICT, f"-I{CORE}", f'-DFFM_POLICY_HEADER="{bad}"', "-c",
                        str(CORE / "ffm_policy_compiled.c"), "-o", str(tmp_path / "x.o")], capture_output=True, text=True)
    assert r.returncode != 0 and message in r.stderr, r.stderr


def test_int8_flight_captures_and_holds(tmp_path):
    """make run POLICY=<the int8 header>, lockstep: the launcher builds ffm-flight with the header, flies the
    paper scenario in a private network namespace, and the simulator's verdict says CAPTURED or DOCKED."""
    from ffm import sim as ffsim
    from ffm.logtools import flightlog
    from ffm.training import flight_eval
    r = flight_eval.fly(tmp_path / "flight", policy=int8_header(), controller="mlp", mode="lockstep", seed=0)
    run = Path(r["run_dir"])
    ends = [m for m in flightlog.read(run / "flight.lcmlog").messages("FFM_EPISODE") if m.kind == 1]
    assert len(ends) == 1
    name = ffsim.verdict_name(ends[0].verdict)
    assert name in ("CAPTURED", "DOCKED") and r["success"] and ends[0].paper_success, (name, r)
    # what flew is the int8 header (the launcher copies it beside the log and refuses a runtime whose health
    # reports another policy CRC)
    assert (run / "policy.h").read_bytes() == int8_header().read_bytes()


def test_l1_weight_only_study_checkpoint(ck, tmp_path):
    """The layer-1 int8 study (not shipped): l1.weight becomes q * s with one scale per input, within half a step
    of the original, at most 255 levels per input; every other tensor is untouched; the CLI writes a checkpoint
    that loads, and names a bad input."""
    st, dw = ffm_quant.l1_weight_only(ck)
    w = ck["actor"]["l1.weight"].numpy()
    wq = st["actor"]["l1.weight"].numpy()
    s = np.abs(w).max(axis=0) / np.float32(127.0)                # one scale per input (column of l1.weight)
    assert wq.shape == w.shape and wq.dtype == np.float32 and dw > 0
    assert np.all(np.abs(wq - w) <= s[None, :] / 2 * (1 + 1e-5))
    assert all(len(np.unique(wq[:, i])) <= 255 for i in range(w.shape[1]))
    for k in ck["actor"]:
        if k != "l1.weight":
            assert np.array_equal(st["actor"][k].numpy(), ck["actor"][k].numpy()), k
    assert np.array_equal(w, ffm_checkpoint.load(SHIPPED)["actor"]["l1.weight"].numpy())   # the input is not modified
    out = tmp_path / "l1q.pt"
    assert ffm_quant.main([str(SHIPPED), "-o", str(out)]) == 0
    assert np.array_equal(ffm_checkpoint.load(out)["actor"]["l1.weight"].numpy(), wq)
    assert ffm_quant.main([str(tmp_path / "missing.pt"), "-o", str(tmp_path / "x.pt")]) == 2
    assert not (tmp_path / "x.pt").exists()
