"""Session 18 study (kept as run): hold-avoid through the joint-rate residual interface with a fixed residual added,
constant (random signs per scenario) or white, on the 50 validation scenarios, in-process, noise off.
Run from the repository root: python docs/data/rate/residual/sensitivity.py"""
import sys, numpy as np
from ffm.training import config as C
from ffm.training.train import validation_env, validation_pass
from ffm.training.rate_loop import RESIDUAL_SCALE
cfg = C.load("training/configs/random.toml", ["env.action=joint_rate_residual"])
env = validation_env(cfg, 1)
rng = np.random.default_rng(0)
for mode, mag in [("constant", 0.01), ("constant", 0.02), ("constant", 0.05), ("white", 0.05), ("white", 0.2)]:
    signs = rng.choice([-1.0, 1.0], size=(env.n, 6))
    class A:
        def act(self, obs):
            a = signs * mag if mode == "constant" else rng.normal(0, mag, (env.n, 6))
            return (a / RESIDUAL_SCALE).astype(np.float32)
    r = validation_pass(A(), env)
    print(mode, mag, "rad/s:", r["strict_success"], r["capture"], r["collision_episodes"], r["median_strict_capture_s"])
