#!/usr/bin/env python3
"""`make bench-runtime`: one run, one core. C forward pass (core layout and PyTorch's layout), PyTorch eager
and ONNX Runtime (single thread) on the same actor, as ratios; FLOPs and a roofline estimate for this machine;
weights, other static and stack bytes of the core. Numbers vary between runs; the ratios are the point."""
import argparse
import glob
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
from ffm.export import ffm_checkpoint  # noqa: E402
from ffm.export import ffm_export  # noqa: E402


def timeit(fn, calls=5000, warmup=500):
    for _ in range(warmup):
        fn()
    t = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter_ns()
        fn()
        t[i] = time.perf_counter_ns() - t0
    return float(np.median(t)) / 1e3, float(np.percentile(t, 99)) / 1e3


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--bench-bin", required=True)
    p.add_argument("--ckpt", required=True, help="the checkpoint the bench binary's header was exported from")
    p.add_argument("--obj-dir", required=True, help="where the core's objects and .su files are")
    p.add_argument("--int8-bin", help="bench_int8 (the shipped policy's fp32 and int8 builds in one binary)")
    p.add_argument("--int8-states", help="the states file bench_int8 measures the int8 deviation on")
    a = p.parse_args()
    if bool(a.int8_bin) != bool(a.int8_states):
        p.error("--int8-bin and --int8-states go together")
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core for everything, children too
    torch.set_num_threads(1)

    c = {}
    for line in subprocess.run([a.bench_bin], capture_output=True, text=True, check=True).stdout.splitlines():
        k, v = line.split("=")
        c[k] = float(v)

    ck = ffm_checkpoint.load(a.ckpt)
    actor = ffm_checkpoint.actor_from_checkpoint(ck)
    x = torch.zeros(1, ck["obs_dim"])
    with torch.inference_mode():
        t_torch = timeit(lambda: actor(x))
    t_ort = None
    try:
        import onnxruntime as ort
        so = ort.SessionOptions()
        so.intra_op_num_threads = 1
        so.inter_op_num_threads = 1
        so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        sess = ort.InferenceSession(ffm_export.onnx_model(ck), so, providers=["CPUExecutionProvider"])
        xn = np.zeros((1, ck["obs_dim"]), dtype=np.float32)
        t_ort = timeit(lambda: sess.run(["action"], {"obs": xn}))
    except ImportError as e:
        ort_missing = str(e)

    base = c["c_axpy_median_us"]
    rows = [("C, input-major axpy (the core)", c["c_axpy_median_us"], c["c_axpy_p99_us"]),
            ("C, row-major dot (PyTorch layout)", c["c_rowmajor_median_us"], c["c_rowmajor_p99_us"]),
            ("C, full tick: guards+builder+forward", c["c_act_median_us"], c["c_act_p99_us"]),
            ("PyTorch eager, 1 thread", *t_torch)]
    if t_ort:
        rows.append(("ONNX Runtime, 1 thread", *t_ort))
    print("forward pass 43-400-300-6, batch 1, one core (median and p99 over 20000 C calls, the core's forward and "
          "tick alternating call by call, / 5000 Python calls):")
    print(f"  {'':40s} {'median us':>10s} {'p99 us':>10s} {'x core':>8s}")
    for name, med, p99 in rows:
        print(f"  {name:40s} {med:10.2f} {p99:10.2f} {med / base:8.2f}")
    if not t_ort:
        print(f"  ONNX Runtime: not measured ({ort_missing}); pip install onnx onnxruntime")
    if a.int8_bin:
        n_states = Path(a.int8_states).stat().st_size // (41 * 8)
        n_dev = min(n_states, 10000)   # the deviation set: the first 10,000 recorded states
        if n_dev < 10000:
            print(f"bench_runtime: warning: {a.int8_states} holds {n_states} states, fewer than 10,000 (recorded by an "
                  f"older rule?): delete it and rerun to record 25 flights", file=sys.stderr)
        q = {}
        for line in subprocess.run([a.int8_bin, a.int8_states, str(n_dev)], capture_output=True,
                                   text=True, check=True).stdout.splitlines():
            k, v = line.split("=")
            q[k] = float(v)
        print(f"\nthe shipped policy, fp32 and int8 builds in one binary, calls alternating (median and p99 over "
              f"20000 calls each):")
        print(f"  {'':8s} {'weights B':>10s} {'forward us':>11s} {'p99':>8s} {'tick us':>9s} {'p99':>8s} "
              f"{'x fp32':>7s} {'mean|da|':>9s} {'max|da|':>8s}")
        for nm in ("fp32", "int8"):
            dev = (f"{q['dev_mean']:9.5f} {q['dev_max']:8.4f}" if nm == "int8" else f"{'-':>9s} {'-':>8s}")
            print(f"  {nm:8s} {q[nm + '_weights_bytes']:10.0f} {q[nm + '_forward_median_us']:11.2f} "
                  f"{q[nm + '_forward_p99_us']:8.2f} {q[nm + '_act_median_us']:9.2f} {q[nm + '_act_p99_us']:8.2f} "
                  f"{q[nm + '_forward_median_us'] / q['fp32_forward_median_us']:7.2f} {dev}")
        print(f"  deviation: int8 action against fp32 over the {q['dev_states']:.0f} states both builds accept of the "
              f"first {n_dev} of {a.int8_states}; ffm_runtime {q['runtime_bytes']:.0f} B for either build")
    flops = c["flops_per_call"]
    wb = c["weights_bytes"]
    t_compute = flops / (c["peak_gflops"] * 1e3)  # us
    t_cache = wb / (c["bw_weights_gbs"] * 1e3)
    t_dram = wb / (c["bw_dram_gbs"] * 1e3)
    print(f"\nroofline (ceilings measured here with the same compiler flags):")
    print(f"  FLOPs per call {flops:.0f}; weights {wb:.0f} bytes read once per call: {flops / wb:.2f} FLOP/byte")
    print(f"  compute ceiling {c['peak_gflops']:.1f} GFLOP/s -> {t_compute:.2f} us")
    print(f"  weights-sized streaming read {c['bw_weights_gbs']:.1f} GB/s -> {t_cache:.2f} us (weights cache-resident)")
    print(f"  DRAM streaming read {c['bw_dram_gbs']:.1f} GB/s -> {t_dram:.2f} us (cold weights)")
    bound = max(t_compute, t_cache)
    print(f"  bound {bound:.2f} us; the core reaches {100 * bound / base:.0f}% of it "
          f"({flops / (base * 1e3):.2f} GFLOP/s)")

    core = [f for f in glob.glob(os.path.join(a.obj_dir, "ffm_*.o"))]
    out = subprocess.run(["size", *core], capture_output=True, text=True, check=True).stdout.splitlines()[1:]
    text = sum(int(ln.split()[0]) for ln in out)
    data = sum(int(ln.split()[1]) for ln in out)
    bss = sum(int(ln.split()[2]) for ln in out)
    frames = []
    for su in glob.glob(os.path.join(a.obj_dir, "ffm_*.su")):
        for ln in Path(su).read_text().splitlines():
            loc, n, kind = ln.rsplit(None, 2)
            frames.append((int(n), loc.split(":")[-1], kind))
    frames.sort(reverse=True)
    print(f"\nsizes of the core (x86-64, this build; `make cross` gives Cortex-M7 figures):")
    print(f"  weights and constants (const, in the policy object): {wb:.0f} bytes")
    print(f"  other static: text+rodata {text} bytes, data {data}, bss {bss} (no mutable globals)")
    print(f"  caller-owned ffm_runtime (workspace): {c['workspace_bytes']:.0f} bytes")
    print(f"  stack: largest frames " + ", ".join(f"{f[1]} {f[0]} B ({f[2]})" for f in frames[:4]) +
          f"; all core frames summed (upper bound of any call chain) {sum(f[0] for f in frames)} bytes")


if __name__ == "__main__":
    main()
