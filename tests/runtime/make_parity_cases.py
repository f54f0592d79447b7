#!/usr/bin/env python3
"""Parity fixture: states and observation vectors with the actions PyTorch computes for them.

States (random within realistic ranges + structured cases around the paper's scenario) go through the
runtime's own observation builder (libffm_obs.so), then through the reference torch Actor. Observation
vectors are also drawn directly over the layout's plausible ranges. Simulator-recorded states can be appended
with --recorded FILE.npy (an array of ffm_state records or of shape (N, 41)) once the simulator logs them.
"""
import argparse
import struct
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
from ffm.export import ffm_checkpoint  # noqa: E402
from ffm import obs as ffm_obs  # noqa: E402


def unit_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)  # both signs: the builder must fix them


def random_states(lay, rng, n):
    s = lay.new_states(n)
    s["joint_pos"] = rng.uniform(-np.pi, np.pi, (n, 6))
    s["joint_vel"] = np.clip(rng.normal(0, 1.5, (n, 6)), -10, 10)
    s["ee_pos"] = np.array([0, 0, 1.8]) + rng.uniform(-1.2, 1.2, (n, 3))
    s["ee_quat"] = unit_quats(rng, n)
    s["ee_lin_vel"] = rng.normal(0, 0.3, (n, 3))
    s["ee_ang_vel"] = rng.normal(0, 0.5, (n, 3))
    s["target_pos"] = np.array([0.8, 0, 1.6]) + rng.uniform(-0.5, 0.5, (n, 3))
    s["target_quat"] = unit_quats(rng, n)
    s["target_lin_vel"] = rng.normal(0, 0.02, (n, 3))
    s["target_ang_vel"] = rng.normal(0, 0.05, (n, 3))
    s["obstacle_pos"] = np.array([1.5, 0, 1.0]) + rng.uniform(-0.3, 0.3, (n, 3))
    return s


def structured_states(lay, rng):
    """The paper's scenario and its neighbourhood: start pose, near-capture, quaternion corner cases,
    states at the edges of the plausible ranges."""
    base = lay.new_states(1)[0]
    base["ee_pos"] = [0, 0, 2.675]
    base["ee_quat"] = [1, 0, 0, 0]
    base["target_pos"] = [0.8, 0, 1.6]
    base["target_quat"] = [0.70710678, 0, 0.70710678, 0]
    base["obstacle_pos"] = [1.5, 0, 1.0]
    out = [base.copy()]
    for t in np.linspace(0, 1, 200):  # EE sliding from the start to the target, orientation slerp-ish
        s = base.copy()
        s["ee_pos"] = (1 - t) * np.array([0, 0, 2.675]) + t * np.array([0.8, 0, 1.6])
        q = (1 - t) * np.array([1, 0, 0, 0]) + t * np.array([0.70710678, 0, 0.70710678, 0])
        s["ee_quat"] = q / np.linalg.norm(q)
        s["joint_pos"] = t * np.array([0.3, 1.2, -0.4, 0.9, 0.2, -0.6])
        s["joint_vel"] = np.sin(np.pi * t) * np.array([1, 2, -1, 1.5, 0.5, -0.5])
        out.append(s)
    for q in ([0, 1, 0, 0], [0, 0, 0, -1], [-0.0, -0.6, 0.8, 0], [-1, 0, 0, 0], [1e-9, 0, 1, 0]):
        s = base.copy()
        s["ee_quat"] = q
        out.append(s)
        s = base.copy()
        s["target_quat"] = q
        s["ee_quat"] = q
        out.append(s)
    for f in lay.fields:  # each component at its range edge
        name, _, n, soff, isq, lo, hi = f
        if soff < 0 or isq:
            continue
        for k in range(n):
            for v in (lo, hi):
                s = base.copy()
                s[name][k] = v
                out.append(s)
    return np.array(out, dtype=lay.state_dtype)


def random_obs(lay, rng, n):
    o = np.empty((n, lay.dim), dtype=np.float64)
    for name, off, size, _, isq, lo, hi in lay.fields:
        if isq:
            q = unit_quats(rng, n)
            q *= np.where(q[:, :1] < 0, -1, 1)
            o[:, off:off + size] = q
        elif lay.kinds[name] == "angle":
            o[:, off:off + size] = rng.uniform(-np.pi, np.pi, (n, size))
        else:
            o[:, off:off + size] = rng.uniform(lo, hi, (n, size))
    return o.astype(np.float32)


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--ckpt", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--n-states", type=int, default=10000)
    p.add_argument("--n-obs", type=int, default=10000)
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--recorded", help="optional .npy of simulator-recorded states to include")
    a = p.parse_args()
    lay = ffm_obs.ObsLayout()
    rng = np.random.default_rng(a.seed)
    states = np.concatenate([structured_states(lay, rng), random_states(lay, rng, a.n_states)])
    if a.recorded:
        rec = np.load(a.recorded)
        if rec.dtype != lay.state_dtype:
            rec = np.ascontiguousarray(rec, dtype=np.float64).reshape(-1, 41).view(lay.state_dtype).reshape(-1)
        states = np.concatenate([states, rec])
    obs_s, faults = lay.build_batch(states)
    if faults.any():
        bad = np.nonzero(faults)[0]
        raise SystemExit(f"parity fixture: {len(bad)} states fault in the builder (first {bad[0]}: "
                         f"0x{faults[bad[0]]:x})")
    obs_r = random_obs(lay, rng, a.n_obs)
    actor = ffm_checkpoint.actor_from_checkpoint(ffm_checkpoint.load(a.ckpt))
    with torch.no_grad():
        act_s = actor(torch.from_numpy(obs_s)).numpy().astype("<f4")
        act_r = actor(torch.from_numpy(obs_r)).numpy().astype("<f4")
    sat = float(np.mean(np.abs(np.concatenate([act_s, act_r])) > 0.9))
    raw = np.ascontiguousarray(states).view(np.float64).reshape(len(states), -1)
    assert raw.shape[1] == 41
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    with open(a.out, "wb") as f:
        f.write(b"FFMPAR01" + struct.pack("<ii", len(states), len(obs_r)))
        f.write(raw.astype("<f8").tobytes())
        f.write(act_s.tobytes())
        f.write(obs_r.astype("<f4").tobytes())
        f.write(act_r.tobytes())
    print(f"parity fixture: {len(states)} states + {len(obs_r)} observations -> {a.out} "
          f"(|action| > 0.9 in {100 * sat:.0f}% of outputs)")


if __name__ == "__main__":
    main()
