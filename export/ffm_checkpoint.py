"""The ffm checkpoint format: the one implementation of save / load / validate (docs/checkpoint_format.md).

Training saves with save(), the exporter reads with load(); both go through validate(), so a checkpoint that
loads is one the exporter can turn into a header. A checkpoint is a plain dict of tensors, numbers, strings,
lists and dicts, so torch.load(path, weights_only=True) reads it without unpickling code.
"""
import datetime
import io
import json
import subprocess
from pathlib import Path

import torch
from torch import nn

from ffm.fileio import atomic_write_bytes  # noqa: F401 - the one checked writer (train.py uses it too)

FORMAT = "ffm-checkpoint"
FORMAT_VERSION = 1
ACTOR_KEYS = ("l1.weight", "l1.bias", "l2.weight", "l2.bias", "l3.weight", "l3.bias")
DEFAULT_HIDDEN = (400, 300)
ACT_DIM = 6
# Torque bounds (SPEC section 4): the action scale of every policy flown on this arm.
DEFAULT_ACTION_SCALE = (6.0, 6.0, 6.0, 3.0, 3.0, 3.0)
# What the six outputs command (the header's FFM_POLICY_ACTION, runtime/core/ffm_policy.h): joint torques (Nm, the
# paper's) or a joint-rate reference (rad/s) that the C rate loop executes (training/rate_loop.py, ffm-flight
# --controller mlp-rate), or a residual (rad/s) added to hold-avoid's own task rates before that loop
# (training/rate_loop.py ResidualRateActuator). A checkpoint without the key is a torque one (every checkpoint before
# the key existed).
ACTIONS = {"torque": 0, "joint_rate": 1, "joint_rate_residual": 2}


def action_of(ck) -> str:
    return ck.get("action", "torque")


class CheckpointError(ValueError):
    """A checkpoint that does not follow the format; the message names every mismatch found."""


class Actor(nn.Module):
    """Reference actor: normalize -> Linear-ReLU-Linear-ReLU-Linear -> tanh. forward() gives the action in
    [-1, 1]; torque = action * action_scale. The C runtime computes exactly this (runtime/core/ffm_mlp.c)."""

    def __init__(self, obs_dim, hidden=DEFAULT_HIDDEN, act_dim=ACT_DIM):
        super().__init__()
        self.l1 = nn.Linear(obs_dim, hidden[0])
        self.l2 = nn.Linear(hidden[0], hidden[1])
        self.l3 = nn.Linear(hidden[1], act_dim)
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_std", torch.ones(obs_dim))

    def forward(self, obs):
        x = (obs - self.obs_mean) / self.obs_std
        return torch.tanh(self.l3(torch.relu(self.l2(torch.relu(self.l1(x))))))

    def mlp_state_dict(self):
        """The actor part of a checkpoint: only l1..l3 (normalization is stored beside it)."""
        return {k: v.detach().clone().contiguous() for k, v in self.state_dict().items() if k in ACTOR_KEYS}


def git_commit(repo=None):
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _f32(x, name):
    t = torch.as_tensor(x, dtype=torch.float32).detach().clone().contiguous()
    if t.dim() != 1:
        raise CheckpointError(f"{name} must be 1-D, got shape {tuple(t.shape)}")
    return t


def make(actor_state, obs_mean, obs_std, layout_version, layout_hash, config=None, action_scale=DEFAULT_ACTION_SCALE,
         provenance=None, training_state=None, action="torque"):
    """Assemble (and validate) a checkpoint dict. provenance may override git_commit, date, source."""
    sd = {k: torch.as_tensor(actor_state[k], dtype=torch.float32).detach().clone().contiguous()
          for k in ACTOR_KEYS if k in actor_state}
    prov = {"git_commit": git_commit(), "source": "training",
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")}
    prov.update(provenance or {})
    w1, w2 = sd.get("l1.weight"), sd.get("l2.weight")
    ck = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "obs_dim": int(w1.shape[1]) if w1 is not None else -1,
        "act_dim": ACT_DIM,
        "hidden_sizes": [int(w1.shape[0]) if w1 is not None else -1, int(w2.shape[0]) if w2 is not None else -1],
        "layout_version": int(layout_version),
        "layout_hash": int(layout_hash),
        "actor": sd,
        "obs_mean": _f32(obs_mean, "obs_mean"),
        "obs_std": _f32(obs_std, "obs_std"),
        "action_scale": _f32(action_scale, "action_scale"),
        "action": action,
        # JSON round trip: only plain types survive, which is what weights_only loading accepts.
        "config": json.loads(json.dumps(config or {}, sort_keys=True)),
        "provenance": {k: str(v) for k, v in prov.items()},
    }
    if training_state is not None:
        ck["training_state"] = training_state
    validate(ck)
    return ck


def save(path, ckpt):
    """Validate, then write atomically (temp file + rename): a crash never leaves a half checkpoint.
    Serialized through memory: torch names the zip's root folder after the file, so saving straight to the
    temp file would make two saves of the same checkpoint differ in bytes (and in sha256)."""
    validate(ckpt)
    path = Path(path)
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    atomic_write_bytes(path, buf.getvalue())


def load(path, expect_layout=None, expect_hidden=None, expect_dims=None):
    """torch.load(weights_only=True) + validate(). Raises CheckpointError naming the mismatches."""
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises several types for a bad file
        raise CheckpointError(f"{path}: not a loadable checkpoint ({type(e).__name__}: {e})") from None
    validate(ck, expect_layout=expect_layout, expect_hidden=expect_hidden, expect_dims=expect_dims)
    return ck


def validate(ck, expect_layout=None, expect_hidden=None, expect_dims=None):
    """Check the format. expect_layout=(version, hash), expect_hidden=(h1, h2) and expect_dims=(obs_dim, act_dim)
    add the runtime's contract."""
    errs = []
    if not isinstance(ck, dict):
        raise CheckpointError(f"checkpoint must be a dict, got {type(ck).__name__}")
    if ck.get("format") != FORMAT:
        errs.append(f"format is {ck.get('format')!r}, expected {FORMAT!r}")
    if ck.get("format_version") != FORMAT_VERSION:
        errs.append(f"format_version is {ck.get('format_version')!r}, expected {FORMAT_VERSION}")
    for k in ("obs_dim", "act_dim", "layout_version", "layout_hash"):
        if not isinstance(ck.get(k), int):
            errs.append(f"{k} missing or not an int")
    hidden = ck.get("hidden_sizes")
    if not (isinstance(hidden, (list, tuple)) and len(hidden) == 2 and all(isinstance(h, int) for h in hidden)):
        errs.append("hidden_sizes must be a list of two ints")
        hidden = None
    if errs:
        raise CheckpointError("; ".join(errs))
    n_in, n_out = ck["obs_dim"], ck["act_dim"]
    want = {"l1.weight": (hidden[0], n_in), "l1.bias": (hidden[0],), "l2.weight": (hidden[1], hidden[0]),
            "l2.bias": (hidden[1],), "l3.weight": (n_out, hidden[1]), "l3.bias": (n_out,),
            "obs_mean": (n_in,), "obs_std": (n_in,), "action_scale": (n_out,)}
    actor = ck.get("actor")
    if not isinstance(actor, dict):
        errs.append("actor state_dict missing")
        actor = {}
    for k, shape in want.items():
        t = actor.get(k) if k.startswith("l") else ck.get(k)
        where = f"actor.{k}" if k.startswith("l") else k
        if not isinstance(t, torch.Tensor):
            errs.append(f"{where} missing")
            continue
        if tuple(t.shape) != shape:
            errs.append(f"{where} has shape {tuple(t.shape)}, expected {shape} "
                        f"(obs_dim={n_in}, hidden_sizes={list(hidden)}, act_dim={n_out})")
            continue
        if t.dtype != torch.float32:
            errs.append(f"{where} has dtype {t.dtype}, expected torch.float32")
        elif not bool(torch.isfinite(t).all()):
            errs.append(f"{where} has non-finite values")
    for k in ("obs_std", "action_scale"):
        t = ck.get(k)
        if isinstance(t, torch.Tensor) and t.dtype == torch.float32 and bool(torch.isfinite(t).all()) \
                and not bool((t > 0).all()):
            errs.append(f"{k} must be > 0 everywhere")
    if action_of(ck) not in ACTIONS:
        errs.append(f"action is {ck.get('action')!r}, expected one of {sorted(ACTIONS)}")
    extra = set(actor) - set(ACTOR_KEYS)
    if extra:
        errs.append(f"actor has unexpected keys {sorted(extra)}")
    if not isinstance(ck.get("config"), dict):
        errs.append("config must be a dict")
    prov = ck.get("provenance")
    if not (isinstance(prov, dict) and all(isinstance(prov.get(k), str) for k in ("git_commit", "date", "source"))):
        errs.append("provenance must be a dict with string git_commit, date, source")
    if expect_layout is not None:
        v, h = expect_layout
        if ck["layout_version"] != v or ck["layout_hash"] != h:
            errs.append(f"observation layout mismatch: checkpoint has version {ck['layout_version']} hash "
                        f"0x{ck['layout_hash']:08x}, runtime has version {v} hash 0x{h:08x}")
    if expect_dims is not None and (n_in, n_out) != tuple(expect_dims):
        errs.append(f"obs_dim/act_dim {n_in}/{n_out} differ from the runtime's {expect_dims[0]}/{expect_dims[1]}")
    if expect_hidden is not None and hidden is not None and tuple(hidden) != tuple(expect_hidden):
        errs.append(f"hidden_sizes {list(hidden)} differ from the runtime's {list(expect_hidden)}")
    if errs:
        raise CheckpointError("; ".join(errs))
    return ck


def actor_from_checkpoint(ck):
    """A torch Actor (eval mode, float32) holding the checkpoint's weights and normalization."""
    validate(ck)
    a = Actor(ck["obs_dim"], tuple(ck["hidden_sizes"]), ck["act_dim"])
    a.load_state_dict(dict(ck["actor"], obs_mean=ck["obs_mean"], obs_std=ck["obs_std"]))
    return a.eval()
