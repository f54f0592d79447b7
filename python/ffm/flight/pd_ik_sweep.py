"""pd-ik's loop gains against what they do: the paper's scenario flown in-process (ffsim at the flight
substep, the C controller from libffm_baselines.so, the same code ffm-flight links), one row per (wn, zeta).

    .venv/bin/python -m ffm.flight.pd_ik_sweep [--wn 0.6,0.8,1.0,1.2,1.6] [--zeta 1,1.5,2] [--substep S]

docs/baselines.md shows the table and why the shipped gains (1.2 rad/s, critically damped) stay.
"""
import argparse
import ctypes as C
import os
import sys
from pathlib import Path

import numpy as np

from ffm import sim as ffsim

REPO = Path(__file__).resolve().parents[3]
INPUT_FIELDS = ("base_pos", "base_quat", "joint_pos", "joint_vel", "ee_pos", "ee_quat", "target_pos", "target_quat")
PD_IK = 1


def load(path=None):
    lib = C.CDLL(str(path or os.environ.get("FFM_BASELINES_LIB") or REPO / "build/lib/libffm_baselines.so"))
    d = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    lib.ffm_robot_model_urdf.restype = C.c_void_p
    lib.ffm_baseline_size.restype = C.c_size_t
    lib.ffm_baseline_init.restype, lib.ffm_baseline_init.argtypes = C.c_uint32, [C.c_void_p, C.c_int, C.c_void_p]
    lib.ffm_pd_ik_set_gains.restype, lib.ffm_pd_ik_set_gains.argtypes = C.c_uint32, [C.c_void_p, C.c_double, C.c_double]
    lib.ffm_baseline_act.restype, lib.ffm_baseline_act.argtypes = C.c_uint32, [d, C.c_void_p, d]
    return lib


def fly(lib, wn, zeta, substep=None, noise=False, seed=1):
    mem = (C.c_double * ((lib.ffm_baseline_size() + 7) // 8))()
    if lib.ffm_baseline_init(mem, PD_IK, lib.ffm_robot_model_urdf()) or lib.ffm_pd_ik_set_gains(mem, wn, zeta):
        raise ValueError(f"bad gains wn={wn} zeta={zeta}")
    sim = ffsim.Simulator(noise_on=int(noise), **({"max_substep": substep} if substep else {}))
    sim.reset(seed=seed)
    u = np.zeros(6)
    for _ in range(400):
        m = sim.measured()
        faults = lib.ffm_baseline_act(u, mem, np.concatenate([np.asarray(getattr(m, f), float) for f in INPUT_FIELDS]))
        if faults:
            raise RuntimeError(f"fault 0x{faults:04x}")
        sim.step(u.copy())
    return sim.episode_result()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--wn", default="0.6,0.8,1.0,1.2,1.6", help="natural frequencies, rad/s (comma-separated)")
    ap.add_argument("--zeta", default="1,1.5,2", help="damping ratios (comma-separated)")
    ap.add_argument("--substep", type=float, help="ODE substep bound, s (default: the flight default)")
    args = ap.parse_args()
    lib = load()
    print("| wn (rad/s) | zeta | enters capture (s) | min d (m) | min theta (deg) | held | final d (m) | final theta (deg) | peak sum qd^2 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for zeta in [float(z) for z in args.zeta.split(",")]:
        for wn in [float(w) for w in args.wn.split(",")]:
            r = fly(lib, wn, zeta, args.substep)
            tc = "never" if r.time_to_capture_s < 0 else f"{r.time_to_capture_s:.2f}"
            print(f"| {wn:g} | {zeta:g} | {tc} | {r.min_distance_m:.3f} | {r.min_orientation_error_deg:.2f} | "
                  f"{r.capture_hold_fraction:.0%} | {r.final_distance_m:.3f} | {r.final_orientation_error_deg:.1f} | "
                  f"{r.peak_joint_speed_sq:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
