"""Checkpoint format and exporter: round trip, determinism, refusals that name the mismatch, atomic output."""
import hashlib
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
import torch

from ffm.export import ffm_checkpoint
from ffm.export import ffm_export
from ffm import obs as ffm_obs

ROOT = Path(__file__).resolve().parents[2]
EXPORT = [sys.executable, str(ROOT / "export" / "ffm_export.py")]


@pytest.fixture(scope="module")
def lay():
    return ffm_obs.ObsLayout()


def make_ckpt(lay, seed=0, obs_dim=None, hidden=(400, 300), **kw):
    torch.manual_seed(seed)
    a = ffm_checkpoint.Actor(obs_dim or lay.dim, hidden)
    ck = ffm_checkpoint.make(a.mlp_state_dict(), torch.zeros(obs_dim or lay.dim), torch.ones(obs_dim or lay.dim),
                             kw.pop("version", lay.version), kw.pop("hash", lay.hash),
                             config={"case": 1, "lr": 1e-3}, provenance={"date": "2024-01-02T03:04:05Z"}, **kw)
    return ck


@pytest.fixture()
def ckpt(tmp_path, lay):
    p = tmp_path / "ck.pt"
    ffm_checkpoint.save(p, make_ckpt(lay))
    return p


def export(*args):
    return subprocess.run([*EXPORT, *map(str, args)], capture_output=True, text=True)


def test_round_trip_weights_only(ckpt, lay):
    raw = torch.load(ckpt, weights_only=True)  # no pickled code in the format
    ck = ffm_checkpoint.load(ckpt, expect_layout=(lay.version, lay.hash))
    assert raw["format"] == "ffm-checkpoint" and ck["hidden_sizes"] == [400, 300]
    assert ck["provenance"]["date"] == "2024-01-02T03:04:05Z" and ck["provenance"]["git_commit"]
    assert ck["config"] == {"case": 1, "lr": 0.001}
    assert torch.equal(ck["action_scale"], torch.tensor([6, 6, 6, 3, 3, 3], dtype=torch.float32))
    actor = ffm_checkpoint.actor_from_checkpoint(ck)
    assert actor(torch.zeros(1, lay.dim)).shape == (1, 6)


def test_save_is_deterministic(tmp_path, lay):
    ffm_checkpoint.save(tmp_path / "a.pt", make_ckpt(lay))
    ffm_checkpoint.save(tmp_path / "b.pt", make_ckpt(lay))
    assert (tmp_path / "a.pt").read_bytes() == (tmp_path / "b.pt").read_bytes()


def test_export_twice_identical_bytes(ckpt, tmp_path):
    copy = tmp_path / "elsewhere" / "renamed.pt"
    copy.parent.mkdir()
    shutil.copy(ckpt, copy)
    for src, out in ((ckpt, "a.h"), (ckpt, "b.h"), (copy, "c.h")):
        r = export(src, "-o", tmp_path / out)
        assert r.returncode == 0, r.stderr
    a, b, c = ((tmp_path / n).read_bytes() for n in ("a.h", "b.h", "c.h"))
    assert a == b == c
    text = a.decode()
    assert hashlib.sha256(ckpt.read_bytes()).hexdigest() in text
    assert "2024-01-02T03:04:05Z" in text and '"lr": 0.001' in text
    assert "#define FFM_POLICY_OBS_DIM 43" in text and "static const float ffm_policy_w1[43 * 400]" in text


def test_header_contents_match_checkpoint(ckpt, tmp_path):
    """Weights are stored input-major (transposed), as exact float32, with the CRC the C core recomputes."""
    out = tmp_path / "p.h"
    assert export(ckpt, "-o", out).returncode == 0
    text = out.read_text()
    ck = ffm_checkpoint.load(ckpt)

    def arr(name):
        body = text[text.index("ffm_policy_%s[" % name):]
        body = body[body.index("{") + 1:body.index("};")]
        return np.array([float(v.rstrip("f")) for v in body.replace(",", " ").split()], dtype=np.float32)

    w1 = arr("w1").reshape(43, 400)
    assert np.array_equal(w1, ck["actor"]["l1.weight"].numpy().T)
    assert np.array_equal(arr("w3").reshape(300, 6), ck["actor"]["l3.weight"].numpy().T)
    crc = int(text.split("#define FFM_POLICY_CRC32 ")[1].split()[0].rstrip("u"), 16)
    assert crc == ffm_export.crc32_of(ffm_export.export_arrays(ck))


@pytest.mark.parametrize("case,needle", [
    ("obs42", "obs_dim/act_dim 42/6 differ from the runtime's 43/6"),
    ("hidden", "hidden_sizes [256, 256] differ from the runtime's [400, 300]"),
    ("inconsistent", "actor.l2.weight has shape (300, 399), expected (300, 400)"),
    ("layout", "observation layout mismatch: checkpoint has version {version} hash 0x12345678"),
    ("version", "checkpoint has version {other}"),
    ("action", "action is 'velocity', expected one of ['joint_rate', 'joint_rate_residual', 'torque']"),
])
def test_wrong_checkpoint_refused_and_output_kept(tmp_path, lay, case, needle):
    if case == "obs42":
        ck = make_ckpt(lay, obs_dim=42)
    elif case == "hidden":
        ck = make_ckpt(lay, hidden=(256, 256))
    elif case == "layout":
        ck = make_ckpt(lay, hash=0x12345678)
    elif case == "version":
        ck = make_ckpt(lay, version=lay.version + 1)
    elif case == "action":
        ck = make_ckpt(lay)
        ck["action"] = "velocity"
    else:
        ck = make_ckpt(lay)
        ck["actor"]["l2.weight"] = torch.zeros(300, 399)
    p = tmp_path / "bad.pt"
    torch.save(ck, p)  # bypass save()'s validation: this is what a broken trainer could leave
    out = tmp_path / "existing.h"
    out.write_text("previous good header\n")
    r = export(p, "-o", out)
    assert r.returncode == 1, r.stdout + r.stderr
    needle = needle.format(version=lay.version, other=lay.version + 1)
    assert needle in r.stderr, r.stderr
    assert out.read_text() == "previous good header\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["bad.pt", "existing.h"]  # no temp file left


@pytest.mark.parametrize("action,kind", [(None, 0), ("torque", 0), ("joint_rate", 1), ("joint_rate_residual", 2)])
def test_header_says_what_the_outputs_command(tmp_path, lay, action, kind):
    """FFM_POLICY_ACTION is the checkpoint's action (absent: torque, every checkpoint before the key); a joint-rate
    header's CRC covers its kind (4 little-endian bytes after the arrays), a torque header's is the arrays' alone."""
    ck = make_ckpt(lay, action_scale=(1.0,) * 6)
    if action is None:
        del ck["action"]
    else:
        ck["action"] = action
    p, out = tmp_path / "ck.pt", tmp_path / "p.h"
    ffm_checkpoint.save(p, ck)
    assert export(p, "-o", out).returncode == 0
    text = out.read_text()
    assert "#define FFM_POLICY_ACTION %d\n" % kind in text
    crc = int(text.split("#define FFM_POLICY_CRC32 ")[1].split()[0].rstrip("u"), 16)
    arrays = ffm_export.crc32_of(ffm_export.export_arrays(ck))
    assert crc == (arrays if kind == 0 else zlib.crc32(bytes([kind, 0, 0, 0]), arrays))


def test_save_refuses_invalid(tmp_path, lay):
    ck = make_ckpt(lay)
    ck["obs_std"][3] = 0.0
    with pytest.raises(ffm_checkpoint.CheckpointError, match="obs_std must be > 0"):
        ffm_checkpoint.save(tmp_path / "x.pt", ck)
    assert not (tmp_path / "x.pt").exists()


def test_not_a_checkpoint(tmp_path):
    p = tmp_path / "junk.pt"
    p.write_bytes(b"not a zip")
    r = export(p, "-o", tmp_path / "o.h")
    assert r.returncode == 1 and "not a loadable checkpoint" in r.stderr


def test_help():
    r = export("--help")
    assert r.returncode == 0 and "checkpoint" in r.stdout and "--onnx" in r.stdout


def test_onnx(ckpt, tmp_path, lay):
    r = export(ckpt, "-o", tmp_path / "p.h", "--onnx", tmp_path / "a.onnx")
    try:
        import onnx  # noqa: F401
    except ImportError:
        assert r.returncode == 2 and "needs the Python package 'onnx'" in r.stderr
        assert not (tmp_path / "p.h").exists()
        return
    assert r.returncode == 0, r.stderr
    r2 = export(ckpt, "-o", tmp_path / "q.h", "--onnx", tmp_path / "b.onnx")
    assert r2.returncode == 0 and (tmp_path / "a.onnx").read_bytes() == (tmp_path / "b.onnx").read_bytes()
    ort = pytest.importorskip("onnxruntime")
    sess = ort.InferenceSession(str(tmp_path / "a.onnx"), providers=["CPUExecutionProvider"])
    x = np.random.default_rng(0).normal(size=(64, lay.dim)).astype(np.float32)
    act, torque = sess.run(None, {"obs": x})
    with torch.no_grad():
        ref = ffm_checkpoint.actor_from_checkpoint(ffm_checkpoint.load(ckpt))(torch.from_numpy(x)).numpy()
    assert np.abs(act - ref).max() <= 1e-5
    assert np.allclose(torque, ref * np.array([6, 6, 6, 3, 3, 3]), atol=1e-4)
    assert [o.name for o in sess.get_outputs()] == ["action", "torque"]
    rate = ffm_checkpoint.load(ckpt)                   # a joint-rate checkpoint names its command so
    rate["action"] = "joint_rate"
    ffm_checkpoint.save(tmp_path / "rate.pt", rate)
    assert export(tmp_path / "rate.pt", "-o", tmp_path / "r.h", "--onnx", tmp_path / "r.onnx").returncode == 0
    names = [o.name for o in ort.InferenceSession(str(tmp_path / "r.onnx"), providers=["CPUExecutionProvider"]).get_outputs()]
    assert names == ["action", "joint_rate"]
