"""The Python side and the C side agree on the observation layout because they are the same code."""
import ast
import ctypes
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ffm import obs as ffm_obs

ROOT = Path(__file__).resolve().parents[2]
FFM_ACT = ROOT / "build" / "bin" / "ffm-act"


@pytest.fixture(scope="module")
def lay():
    return ffm_obs.ObsLayout()


def scenario(lay):
    s = lay.new_states(1)
    s["ee_pos"] = [0, 0, 2.675]
    s["ee_quat"] = [1, 0, 0, 0]
    s["target_pos"] = [0.8, 0, 1.6]
    s["target_quat"] = [0.70710678, 0, 0.70710678, 0]
    s["obstacle_pos"] = [1.5, 0, 1.0]
    return s


def test_python_module_defines_no_layout():
    """ffm/obs.py must not carry its own field list: no string literal there names a field."""
    src = (ROOT / "python" / "ffm" / "obs.py").read_text()
    names = {n.value for n in ast.walk(ast.parse(src)) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    for field in ("joint_pos", "ee_quat", "target_pos", "obstacle_pos", "theta"):
        assert field not in names, f"ffm_obs.py hard-codes field {field!r}"


def test_layout_from_library(lay):
    assert lay.dim == 43
    assert lay.field_names[:2] == ["joint_pos", "joint_vel"] and lay.field_names[-2:] == ["d", "theta"]
    assert sum(f[2] for f in lay.fields) == lay.dim
    # offsets are contiguous and in order
    off = 0
    for name, o, n, *_ in lay.fields:
        assert o == off, name
        off += n
    # the state dtype mirrors the C struct: same size, all doubles
    assert lay.state_dtype.itemsize == 41 * 8
    # the hash is FNV-1a of the canonical string the library prints
    assert ffm_obs.fnv1a32(lay.canonical.encode()) == lay.hash
    assert lay.canonical.startswith(f"ffm-obs/v{lay.version};joint_pos[6]wrapped;joint_vel[6];")


def test_hash_changes_with_layout(lay):
    """The hash covers names, sizes and order: any edit of the table changes it."""
    swapped = lay.canonical.replace("ee_pos[3];ee_quat[4]", "ee_quat[4];ee_pos[3]")
    resized = lay.canonical.replace("joint_pos[6]", "joint_pos[7]")
    assert len({lay.hash, ffm_obs.fnv1a32(swapped.encode()), ffm_obs.fnv1a32(resized.encode())}) == 3


def test_python_build_is_c_build(lay):
    """ffm-act --state (the flight core's builder) and ffm_obs.build_batch give the same torques for the same
    states, and the batch equals the single-state calls byte for byte."""
    rng = np.random.default_rng(0)
    s = np.repeat(scenario(lay), 50)
    s["joint_pos"] = rng.uniform(-3, 3, (50, 6))
    q = rng.normal(size=(50, 4))
    s["ee_quat"] = q / np.linalg.norm(q, axis=1, keepdims=True)
    obs, faults = lay.build_batch(s)
    assert not faults.any()
    for i in range(0, 50, 7):
        o1, f1 = lay.build(s[i])
        assert f1 == 0 and o1.tobytes() == obs[i].tobytes()
    assert (obs[:, lay.slices["ee_quat"]][:, 0] >= 0).all()
    if not FFM_ACT.exists():
        pytest.skip("build/bin/ffm-act not built")
    raw = np.ascontiguousarray(s).view(np.float64).reshape(50, 41)
    via_state = subprocess.run([str(FFM_ACT), "--state"], input="\n".join(",".join(repr(float(v)) for v in r) for r in raw),
                               capture_output=True, text=True, check=True).stdout
    via_obs = subprocess.run([str(FFM_ACT)], input="\n".join(",".join("%.9g" % v for v in r) for r in obs),
                             capture_output=True, text=True, check=True).stdout
    assert via_state == via_obs


def test_guards_through_python(lay):
    s = scenario(lay)
    s["joint_vel"][0, 2] = np.nan
    o, f = lay.build(s[0])
    assert f & 0x2 and np.isfinite(o).all()
    s = scenario(lay)
    s["ee_pos"][0, 0] = 1e300
    o, f = lay.build(s[0])
    assert f & 0x4 and np.isfinite(o).all()
    assert lay.check(o) == 0  # clamped into range
    o[0] = np.inf
    assert lay.check(o) & 0x2


def test_ctypes_signatures_checked(lay):
    assert lay.lib.ffm_obs_field_name(-1) is None
    assert lay.lib.ffm_obs_build(None, None) == 0x1
    assert lay.lib.ffm_obs_build_batch(None, None, ctypes.c_size_t(0), None) == 0x1
