"""The plan file's two sides held together: what training/plan_file.py writes, the C parser
(runtime/baselines/ffm_plan.c, through libffm_baselines.so, the sources ffm-flight links) reads back bit for
bit; and what it refuses, the writer could not have written."""
import ctypes as C
import os
import zlib
from pathlib import Path

import numpy as np
import pytest

from ffm.training import plan_file
from ffm.training.plan_teacher import PlanTeacherError, baselines_lib

REPO = Path(__file__).resolve().parents[2]
LIB_PATH = Path(os.environ.get("FFM_BASELINES_LIB") or REPO / "build" / "lib" / "libffm_baselines.so")
LIMITS = np.array([6, 6, 6, 3, 3, 3], float)


def _lib():
    try:
        return baselines_lib(LIB_PATH)   # the plan parser's one ctypes binding (training/plan_teacher.py)
    except PlanTeacherError as e:
        pytest.skip(str(e))


def _parse(lib, data: bytes):
    buf = C.create_string_buffer(lib.ffm_plan_size())
    err = C.create_string_buffer(256)
    rc = lib.ffm_plan_parse(buf, data, len(data), err, len(err))
    return rc, buf, err.value.decode()


def _plan(n, seed):
    rng = np.random.default_rng(seed)
    tau = rng.uniform(-1, 1, (n, 6)) * LIMITS
    tau[0] = LIMITS                                   # the bounds themselves are allowed
    q = np.cumsum(rng.normal(0, 0.05, (n, 6)), axis=0)
    qd = rng.normal(0, 2.0, (n, 6))
    qt = rng.normal(size=4)
    return tau, q, qd, dict(start_joint_pos=q[0].copy(), target_pos=rng.uniform(-2, 2, 3),
                            target_quat=qt / np.linalg.norm(qt), obstacle_radius_m=0.137, effort_limits=LIMITS)


@pytest.mark.parametrize("n, seed", [(1, 0), (238, 1), (plan_file.MAX_STEPS, 2)])
def test_what_python_writes_the_c_parser_reads_back_bit_for_bit(n, seed):
    lib = _lib()
    tau, q, qd, h = _plan(n, seed)
    rc, buf, err = _parse(lib, plan_file.format_plan(tau, q, qd, **h))
    assert rc == 0, err
    assert lib.ffm_plan_steps(buf) == n
    t, a, b = np.zeros(6), np.zeros(6), np.zeros(6)
    for k in range(n):
        assert lib.ffm_plan_step(buf, k, t, a, b) == 0
        assert np.array_equal(t, tau[k]) and np.array_equal(a, q[k]) and np.array_equal(b, qd[k])
    assert lib.ffm_plan_step(buf, n, t, a, b) != 0                    # past the end: refused


def test_a_byte_changed_after_writing_is_refused_by_the_crc_and_re_signed_by_the_field():
    lib = _lib()
    tau, q, qd, h = _plan(10, 3)
    data = plan_file.format_plan(tau, q, qd, **h)
    assert b"\n0 6 6 6 3 3 3 " in data                                 # step 0 at the bounds exactly
    bad = data.replace(b"\n0 6 ", b"\n0 7 ", 1)                        # 7 Nm on joint 1
    rc, _, err = _parse(lib, bad)
    assert rc != 0 and "crc" in err.lower(), err
    body = bad[:bad.rindex(b"crc32 ")]                                  # re-signed: the field check refuses it
    rc2, _, err2 = _parse(lib, body + b"crc32 %08x\n" % zlib.crc32(body))
    assert rc2 != 0 and "line 8" in err2 and "tau1" in err2, err2
