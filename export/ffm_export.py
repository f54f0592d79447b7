#!/usr/bin/env python3
"""ffm-export: checkpoint (.pt, docs/checkpoint_format.md) -> one C header the runtime compiles in.

Knows the checkpoint format (ffm_checkpoint.py) and the header format, nothing else. The runtime's
observation layout (version, hash, dim) is read from libffm_obs.so, the one place the layout is defined, so a
checkpoint trained on another layout is refused here rather than flown. Same checkpoint -> same bytes: the
header's date is the checkpoint's provenance date, never the wall clock.

Exit status: 0 ok, 1 invalid checkpoint (message names the mismatch), 2 usage or environment error.
"""
import argparse
import hashlib
import json
import sys
import zlib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

from ffm.export import ffm_checkpoint  # noqa: E402
from ffm.export import ffm_quant  # noqa: E402
from ffm.fileio import WriteError, atomic_write_bytes  # noqa: E402

HEADER_FORMAT_VERSION = 1
RUNTIME_HIDDEN = (400, 300)   # the core's FFM_HIDDEN1/2 (runtime/core/ffm_policy.h)
RUNTIME_ACT_DIM = 6


def runtime_layout(obs_lib=None):
    """(version, hash, dim) of the runtime's observation layout, from libffm_obs.so."""
    from ffm import obs as ffm_obs
    lay = ffm_obs.ObsLayout(obs_lib)
    return lay.version, lay.hash, lay.dim


def export_arrays(ck):
    """The header's arrays, in header order = CRC order. Weights are input-major (torch W transposed):
    the runtime's axpy loop reads them sequentially."""
    a = ck["actor"]
    f32 = lambda t: np.ascontiguousarray(t.detach().cpu().numpy(), dtype="<f4")  # noqa: E731
    return [
        ("w1", f32(a["l1.weight"]).T.copy(), "[obs_dim][hidden1], input-major (l1.weight transposed)"),
        ("b1", f32(a["l1.bias"]), "[hidden1]"),
        ("w2", f32(a["l2.weight"]).T.copy(), "[hidden1][hidden2], input-major (l2.weight transposed)"),
        ("b2", f32(a["l2.bias"]), "[hidden2]"),
        ("w3", f32(a["l3.weight"]).T.copy(), "[hidden2][act_dim], input-major (l3.weight transposed)"),
        ("b3", f32(a["l3.bias"]), "[act_dim]"),
        ("obs_mean", f32(ck["obs_mean"]), "[obs_dim], x_norm = (obs - mean) / std"),
        ("obs_std", f32(ck["obs_std"]), "[obs_dim]"),
        ("action_scale", f32(ck["action_scale"]), "[act_dim], command = action * scale (Nm, or rad/s: FFM_POLICY_ACTION)"),
    ]


def crc32_of(arrays, action="torque"):
    c = 0
    for _, arr, _ in arrays:
        c = zlib.crc32(np.ascontiguousarray(arr, dtype="<f4").tobytes(), c)
    return with_action(c, action)


def with_action(crc, action):
    """The CRC with the action kind after the arrays (ffm_policy_crc32): a joint-rate policy's covers its kind as 4
    little-endian bytes; a torque policy's is the arrays' alone (what every header before the kind existed had)."""
    kind = ffm_checkpoint.ACTIONS[action]
    if kind != 0:
        crc = zlib.crc32(int(kind).to_bytes(4, "little"), crc)
    return crc & 0xFFFFFFFF


# Untrusted text (provenance, config: whatever the checkpoint holds) reaches the header in exactly two forms,
# both built byte by byte from an allow-list, so no checkpoint string can become C code:
# - c_string(): a C string literal. Printable ASCII is kept except the characters that can end or bend a
#   literal or a line (backslash, double quote), start a trigraph (?: "??/" is a backslash under -std=c99),
#   or spell a marker a text reader looks for (# of "#define NAME", [ and { of "ffm_policy_w1[" ... {",
#   runtime/tools/policy_file.c reads headers with strstr), and *; every other byte (control characters,
#   newlines, non-ASCII as UTF-8 bytes) is a 3-digit octal escape, which never runs into the next character.
# - comment_safe(): text inside the /* */ block. Printable ASCII less * \ ? # [ %, every other byte as %XX:
#   without * and \ and ? nothing can close the comment ("*/", "*\<newline>/", "*??/<newline>/") or open a
#   nested one ("/*", an error under -Werror), and without a newline nothing lands on a line of its own.
_LITERAL_UNSAFE = set(b'\\"?*#[{')
_COMMENT_UNSAFE = set(b"*\\?#[%")


def _text_bytes(s) -> bytes:
    return (s if isinstance(s, str) else str(s)).encode("utf-8", "surrogateescape")


def c_string(s) -> str:
    """A C string literal whose bytes are exactly s's UTF-8 bytes (see above)."""
    return '"' + "".join(chr(b) if 0x20 <= b < 0x7F and b not in _LITERAL_UNSAFE else "\\%03o" % b
                         for b in _text_bytes(s)) + '"'


def comment_safe(s) -> str:
    """s for the header's comment block: the allow-listed characters as they are, every other byte as %XX."""
    return "".join(chr(b) if 0x20 <= b < 0x7F and b not in _COMMENT_UNSAFE else "%%%02X" % b
                   for b in _text_bytes(s))


def render_header(ck, source_sha256, int8=False):
    """The header's bytes. int8: header format 2 (ffm_quant: int8 layer 2, fp32 layers 1 and 3), with its own
    FFM_POLICY_Q8_VERSION, which the core checks at compile time and at start-up."""
    if int8:
        arrays = ffm_quant.int8_arrays(ck)
        crc = with_action(ffm_quant.crc32_of(arrays), ffm_checkpoint.action_of(ck))
        fmt = ffm_quant.HEADER_FORMAT_INT8
    else:
        arrays = [(name, arr, "float", doc) for name, arr, doc in export_arrays(ck)]
        crc = crc32_of(export_arrays(ck), ffm_checkpoint.action_of(ck))
        fmt = HEADER_FORMAT_VERSION
    prov = ck["provenance"]
    cfg = json.dumps(ck["config"], sort_keys=True, indent=2, ensure_ascii=True)
    h1, h2 = ck["hidden_sizes"]
    out = []
    w = out.append
    w("/* Generated by export/ffm_export.py from an ffm checkpoint. Do not edit: re-export instead.")
    w(" * Format: docs/checkpoint_format.md (header format v%d%s)." %
      (fmt, ", int8: layer 2 int8 with per-row scales and 8-bit activations, layers 1 and 3 fp32" if int8 else ""))
    w(" *")
    w(" * source checkpoint sha256: %s" % source_sha256)
    w(" * checkpoint date:          %s" % comment_safe(prov["date"]))
    w(" * checkpoint git commit:    %s" % comment_safe(prov["git_commit"]))
    w(" * checkpoint source:        %s" % comment_safe(prov["source"]))
    w(" * (text from the checkpoint is shown with every byte outside a safe set as %XX; the exact date,")
    w(" *  commit and source are the string literals FFM_POLICY_DATE, FFM_POLICY_GIT_COMMIT, FFM_POLICY_SOURCE)")
    w(" * config:")
    for line in cfg.splitlines():
        w(" *   " + comment_safe(line))
    w(" */")
    w("#ifndef FFM_POLICY_HEADER_H")
    w("#define FFM_POLICY_HEADER_H")
    w("")
    if int8:
        w("#include <stdint.h>")
        w("")
    w("#define FFM_POLICY_HEADER_FORMAT %d" % fmt)
    if int8:
        w("#define FFM_POLICY_Q8_VERSION %d" % ffm_quant.Q8_VERSION)
    w("#define FFM_POLICY_LAYOUT_VERSION %d" % ck["layout_version"])
    w("#define FFM_POLICY_LAYOUT_HASH 0x%08xu" % ck["layout_hash"])
    w("#define FFM_POLICY_OBS_DIM %d" % ck["obs_dim"])
    w("#define FFM_POLICY_HIDDEN1 %d" % h1)
    w("#define FFM_POLICY_HIDDEN2 %d" % h2)
    w("#define FFM_POLICY_ACT_DIM %d" % ck["act_dim"])
    w("/* What the outputs command: 0 joint torques (Nm), 1 a joint-rate reference (rad/s) for ffm-flight's mlp-rate. */")
    w("#define FFM_POLICY_ACTION %d" % ffm_checkpoint.ACTIONS[ffm_checkpoint.action_of(ck)])
    if int8:
        w("/* CRC-32 (zlib) over the bytes of the arrays below, in this order: int8 arrays as they are, float")
        w(" * arrays as little-endian IEEE-754. */")
    else:
        w("/* CRC-32 (zlib) over the little-endian float bytes of the arrays below, in this order. */")
    w("#define FFM_POLICY_CRC32 0x%08xu" % crc)
    w("#define FFM_POLICY_SOURCE_SHA256 %s" % c_string(source_sha256))
    w("#define FFM_POLICY_DATE %s" % c_string(prov["date"]))
    w("#define FFM_POLICY_GIT_COMMIT %s" % c_string(prov["git_commit"]))
    w("#define FFM_POLICY_SOURCE %s" % c_string(prov["source"]))
    w("#define FFM_POLICY_CONFIG_SHA256 %s" % c_string(hashlib.sha256(cfg.encode()).hexdigest()))
    od, ad = ck["obs_dim"], ck["act_dim"]
    dims = {"w1": "[%d * %d]" % (od, h1), "w2": "[%d * %d]" % (h1, h2), "w3": "[%d * %d]" % (h2, ad),
            "w2q": "[%d * %d]" % (h2, h1)}
    for name, arr, ctype, doc in arrays:
        flat = arr.reshape(-1)
        w("")
        w("/* %s %s */" % (name, doc))
        w("static const %s ffm_policy_%s%s = {" % (ctype, name, dims.get(name, "[%d]" % flat.size)))
        if ctype == "int8_t":
            for i in range(0, flat.size, 20):
                w("    " + " ".join("%d," % int(v) for v in flat[i:i + 20]))
        else:
            # %.8e: 9 significant digits round-trip every float32 exactly, and always is a valid C float literal.
            for i in range(0, flat.size, 8):
                w("    " + " ".join("%.8ef," % float(v) for v in flat[i:i + 8]))
        w("};")
    w("")
    w("#endif")
    return ("\n".join(out) + "\n").encode("ascii"), crc


def onnx_model(ck):
    """The same actor as ONNX (opset 17): inputs obs[N,43]; outputs action[N,6] in [-1,1] and the command, action *
    action_scale, named by what it commands (the checkpoint's action: torque[N,6] in Nm, joint_rate[N,6] or
    joint_rate_residual[N,6] in rad/s), so a consumer cannot read rates as torques."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper
    a = ck["actor"]
    command = ffm_checkpoint.action_of(ck)      # "torque", "joint_rate" or "joint_rate_residual"
    t = lambda name, x: numpy_helper.from_array(np.ascontiguousarray(x.detach().cpu().numpy(), "<f4"), name)  # noqa
    inits = [t("obs_mean", ck["obs_mean"]), t("obs_std", ck["obs_std"]), t("action_scale", ck["action_scale"])]
    inits += [t(k.replace(".", "_"), a[k]) for k in ffm_checkpoint.ACTOR_KEYS]
    nodes = [
        helper.make_node("Sub", ["obs", "obs_mean"], ["xc"]),
        helper.make_node("Div", ["xc", "obs_std"], ["x"]),
        helper.make_node("Gemm", ["x", "l1_weight", "l1_bias"], ["z1"], transB=1),
        helper.make_node("Relu", ["z1"], ["h1"]),
        helper.make_node("Gemm", ["h1", "l2_weight", "l2_bias"], ["z2"], transB=1),
        helper.make_node("Relu", ["z2"], ["h2"]),
        helper.make_node("Gemm", ["h2", "l3_weight", "l3_bias"], ["z3"], transB=1),
        helper.make_node("Tanh", ["z3"], ["action"]),
        helper.make_node("Mul", ["action", "action_scale"], [command]),
    ]
    graph = helper.make_graph(
        nodes, "ffm_actor",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", ck["obs_dim"]])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["N", ck["act_dim"]]),
         helper.make_tensor_value_info(command, TensorProto.FLOAT, ["N", ck["act_dim"]])],
        inits)
    model = helper.make_model(graph, producer_name="ffm_export", producer_version=str(HEADER_FORMAT_VERSION),
                              opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8  # readable by every onnxruntime since 1.10
    onnx.checker.check_model(model)
    return model.SerializeToString()


def main(argv=None):
    p = argparse.ArgumentParser(
        prog="ffm-export", description=__doc__.split("\n\n")[0],
        epilog="Example: make export CKPT=runs/x/actor.pt OUT=runtime/policy/default_policy.h")
    p.add_argument("checkpoint", help="checkpoint file written by ffm_checkpoint.save()")
    p.add_argument("-o", "--out", required=True, help="C header to write (replaced atomically; a target that is not a regular file is refused)")
    p.add_argument("--int8", action="store_true",
                   help="write the int8 build (header format 2: layer 2 int8 with per-row scales, layers 1 and 3 fp32; "
                        "runtime/README.md, int8) instead of the fp32 one")
    p.add_argument("--onnx", metavar="FILE", help="also write the actor as ONNX (needs the onnx package)")
    p.add_argument("--obs-lib", metavar="SO", help="libffm_obs.so to read the runtime layout from "
                   "(default $FFM_OBS_LIB or build/lib/libffm_obs.so)")
    args = p.parse_args(argv)

    try:
        version, lhash, dim = runtime_layout(args.obs_lib)
    except (OSError, FileNotFoundError) as e:
        print(f"ffm-export: cannot read the runtime's observation layout: {e}", file=sys.stderr)
        return 2
    try:
        raw = Path(args.checkpoint).read_bytes()
    except OSError as e:
        print(f"ffm-export: {e}", file=sys.stderr)
        return 2
    try:
        ck = ffm_checkpoint.load(args.checkpoint, expect_layout=(version, lhash), expect_hidden=RUNTIME_HIDDEN,
                                 expect_dims=(dim, RUNTIME_ACT_DIM))
    except ffm_checkpoint.CheckpointError as e:
        print(f"ffm-export: {args.checkpoint}: {e}", file=sys.stderr)
        return 1
    onnx_bytes = None
    if args.onnx:
        try:
            import onnx  # noqa: F401
        except ImportError:
            print("ffm-export: --onnx needs the Python package 'onnx' (pip install onnx); nothing written",
                  file=sys.stderr)
            return 2
        onnx_bytes = onnx_model(ck)
    if args.int8 and args.onnx:
        print("ffm-export: --onnx writes the fp32 actor only; not with --int8", file=sys.stderr)
        return 2
    header, crc = render_header(ck, hashlib.sha256(raw).hexdigest(), int8=args.int8)
    try:
        atomic_write_bytes(args.out, header)
        if onnx_bytes is not None:
            atomic_write_bytes(args.onnx, onnx_bytes)
    except WriteError as e:
        print(f"ffm-export: {e}", file=sys.stderr)
        return 2
    print(f"ffm-export: wrote {args.out} ({'int8, ' if args.int8 else ''}crc32 0x{crc:08x}, layout v{version} "
          f"0x{lhash:08x})" + (f" and {args.onnx}" if onnx_bytes is not None else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
