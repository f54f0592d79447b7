"""The int8 build of the actor: the quantizer the exporter uses (`ffm-export --int8`) and a numpy reference
of the C core's int8 forward pass (runtime/core/ffm_mlp_q8.c), operation for operation in float32, for the
tests and the deviation study. One definition of the scheme (runtime/README.md, "int8"):

- layer 1: fp32, exactly as the fp32 build;
- layer 2: l2.weight quantized per output row, symmetric: s_j = max_i |W_ji| / 127 (1 for an all-zero row),
  q_ji = rint(W_ji / s_j) in [-127, 127]; its input, the ReLU output h >= 0, quantized per vector:
  sx = max(h) / 255, hq = floor(h * (255 / max(h)) + 0.5) in 0..255; the int32 sum of hq * q is exact, then
  float(sum) * (sx * s_j) + b_j;
- layer 3 and tanh: fp32, exactly as the fp32 build.
"""
import sys

import numpy as np

Q8_VERSION = 1          # FFM_MLP_Q8_VERSION (runtime/core/ffm_mlp_q8.h)
HEADER_FORMAT_INT8 = 2  # FFM_POLICY_HEADER_FORMAT of an int8 header


def quantize_rows(w):
    """w [out][in] float32 (PyTorch's layout) -> (q int8 [out][in], scale float32 [out] > 0)."""
    w = np.asarray(w, dtype=np.float32)
    amax = np.abs(w).max(axis=1)
    s = (amax / np.float32(127.0)).astype(np.float32)
    s[~(s > 0)] = np.float32(1.0)
    q = np.clip(np.rint(w.astype(np.float64) / s[:, None].astype(np.float64)), -127, 127).astype(np.int8)
    return q, s


def int8_arrays(ck):
    """The int8 header's arrays, in header order = CRC order: (name, array, C type, doc)."""
    a = ck["actor"]
    f32 = lambda t: np.ascontiguousarray(t.detach().cpu().numpy(), dtype="<f4")  # noqa: E731
    q2, s2 = quantize_rows(f32(a["l2.weight"]))
    return [
        ("w1", f32(a["l1.weight"]).T.copy(), "float", "[obs_dim][hidden1], fp32, input-major (l1.weight transposed)"),
        ("b1", f32(a["l1.bias"]), "float", "[hidden1]"),
        ("w2q", np.ascontiguousarray(q2), "int8_t", "[hidden2][hidden1], output-major (l2.weight quantized per row, as PyTorch lays it)"),
        ("w2_scale", s2, "float", "[hidden2], w2[j][i] = w2q[j][i] * w2_scale[j]"),
        ("b2", f32(a["l2.bias"]), "float", "[hidden2]"),
        ("w3", f32(a["l3.weight"]).T.copy(), "float", "[hidden2][act_dim], fp32, input-major (l3.weight transposed)"),
        ("b3", f32(a["l3.bias"]), "float", "[act_dim]"),
        ("obs_mean", f32(ck["obs_mean"]), "float", "[obs_dim], x_norm = (obs - mean) / std"),
        ("obs_std", f32(ck["obs_std"]), "float", "[obs_dim]"),
        ("action_scale", f32(ck["action_scale"]), "float", "[act_dim], command = action * scale (Nm, or rad/s: FFM_POLICY_ACTION)"),
    ]


def crc32_of(arrays):
    import zlib
    c = 0
    for _, arr, ctype, _ in arrays:
        c = zlib.crc32(np.ascontiguousarray(arr, dtype="<f4" if ctype == "float" else "i1").tobytes(), c)
    return c & 0xFFFFFFFF


def _blocked_axpy(out, x, w):
    """out[N, d] += x[N, n] @ w[n, d] in ffm_linear's order: blocks of four inputs, each block summed left to
    right and then added, then the 0-3 last inputs one by one; every operation rounded to float32."""
    n = w.shape[0]
    i = 0
    while i + 4 <= n:
        blk = (x[:, i, None] * w[i]) + (x[:, i + 1, None] * w[i + 1])
        blk = blk + (x[:, i + 2, None] * w[i + 2])
        blk = blk + (x[:, i + 3, None] * w[i + 3])
        out = out + blk
        i += 4
    while i < n:
        out = out + x[:, i, None] * w[i]
        i += 1
    return out


def forward(arrays, obs):
    """obs [N, 43] float32 -> (action [N, 6] float32, pre-tanh [N, 6]) as runtime/core/ffm_mlp_q8.c computes
    them (tanh in float64, rounded once: ffm_tanhf is correctly rounded)."""
    A = {name: arr for name, arr, _, _ in arrays}
    f = np.float32
    obs = np.asarray(obs, dtype=f)
    x = ((obs - A["obs_mean"]) / A["obs_std"]).astype(f)
    n = len(x)
    h1 = np.maximum(_blocked_axpy(np.broadcast_to(A["b1"], (n, A["b1"].size)).astype(f), x, A["w1"]), f(0))
    m = h1.max(axis=1)
    with np.errstate(divide="ignore"):
        inv = np.where(m > 0, f(255.0) / np.where(m > 0, m, f(1)), f(0)).astype(f)
    v = (h1 * inv[:, None]) + f(0.5)
    hq = np.clip(np.floor(v), 0, 255).astype(np.int64)
    sx = np.where(m > 0, m / f(255.0), f(0)).astype(f)
    isum = hq @ A["w2q"].astype(np.int64).T
    h2 = np.maximum((isum.astype(f) * (sx[:, None] * A["w2_scale"])) + A["b2"], f(0))
    z = _blocked_axpy(np.broadcast_to(A["b3"], (n, A["b3"].size)).astype(f), h2, A["w3"])
    return np.tanh(z.astype(np.float64)).astype(f), z


def l1_weight_only(ck):
    """The layer-1 int8 study (runtime/README.md, "int8"; not a shipped build): a copy of the checkpoint whose
    l1.weight is replaced by its int8 weight-only dequantization, one symmetric scale per input (per row of the
    header's input-major w1): w[j][i] = q[j][i] * s[i], s[i] = max_j |w[j][i]| / 127. Exported with --int8, it
    flies through the C loop the function a layer-1 int8 kernel with fp32 activations computes (up to the
    rounding order of x * s * q). Returns (checkpoint, max |dw|)."""
    import copy
    import torch
    out = copy.deepcopy(ck)
    w = np.ascontiguousarray(ck["actor"]["l1.weight"].detach().cpu().numpy(), dtype=np.float32)
    q, s = quantize_rows(w.T)                      # rows of w.T: one per input
    wq = (q.astype(np.float32) * s[:, None]).T.astype(np.float32)
    out["actor"]["l1.weight"] = torch.from_numpy(np.ascontiguousarray(wq))
    return out, float(np.abs(wq - w).max())


def main(argv=None):
    import argparse
    from ffm.export import ffm_checkpoint
    ap = argparse.ArgumentParser(prog="python -m ffm.export.ffm_quant", description=(
        "The layer-1 int8 study checkpoint (runtime/README.md, \"int8\"): CKPT with l1.weight replaced by its int8 "
        "weight-only dequantization, one scale per input. Export it with `ffm_export OUT.pt -o OUT.h --int8` and "
        "fly it (`make run POLICY=OUT.h MODE=lockstep`). Not a shipped build."))
    ap.add_argument("ckpt", help="the checkpoint (e.g. runtime/policy/default_policy.pt)")
    ap.add_argument("-o", "--out", required=True, help="the study checkpoint to write")
    a = ap.parse_args(argv)
    try:
        ck = ffm_checkpoint.load(a.ckpt)
    except (OSError, ValueError, RuntimeError) as e:      # CheckpointError is a ValueError
        print(f"ffm_quant: ckpt: {e}", file=sys.stderr)
        return 2
    out, dw = l1_weight_only(ck)
    ffm_checkpoint.save(a.out, out)
    print(f"ffm_quant: wrote {a.out} (l1.weight int8 weight-only per input, max |dw| {dw:.3g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
