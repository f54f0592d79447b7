"""Session 18 experiment, kept as run (not product code; run from the repository root): a residual in task space. qd_ref = hold-avoid's task rates + DLS(J_g) (a * TWIST_SCALE),
then hold-avoid's execution and hand-over, as the joint-rate residual. Registered in place of joint_rate_residual's
actuator for this process only (the checkpoint's kind label is then wrong: runs/ only, never flown by C).
  python docs/data/rate/residual/twist_residual.py sens            the sensitivity of hold-avoid to a constant twist bias
  python docs/data/rate/residual/twist_residual.py train ARGS...   train.main(ARGS) with the twist actuator"""
import ctypes as C, sys, numpy as np
from ffm.training import rate_loop
from ffm.training.rate_loop import ResidualRateActuator, baseline_input

TWIST_SCALE = np.array([0.1, 0.1, 0.1, 0.2, 0.2, 0.2])   # m/s, rad/s per unit action

class TwistResidual(ResidualRateActuator):
    def __init__(self, n, obstacle_radius=0.2, handover=True, scale=None):
        super().__init__(n, obstacle_radius, handover)
        lib = self.loop.lib
        d = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        lib.ffm_kin_free_floating.restype = C.c_int
        lib.ffm_kin_free_floating.argtypes = [d, d, d, C.c_void_p, d, d, d]
        self.model = lib.ffm_robot_model_urdf()
        self.lib = lib

    def reference(self, measured, action):
        qd, faults = self.loop.rates(measured)
        if faults != 0:
            return np.full(6, np.nan)
        jg, hf, hx = np.zeros(36), np.zeros(36), np.zeros(36)
        if self.lib.ffm_kin_free_floating(jg, hf, hx, self.model, np.ascontiguousarray(measured.base_pos, float),
                                          np.ascontiguousarray(measured.base_quat, float),
                                          np.ascontiguousarray(measured.joint_pos, float)) != 0:
            return np.full(6, np.nan)
        J = jg.reshape(6, 6)
        dls = J.T @ np.linalg.inv(J @ J.T + 0.05 ** 2 * np.eye(6))
        return qd + dls @ (np.asarray(action, float) * TWIST_SCALE)

def install():
    orig = rate_loop.actuator_for
    def actuator_for(env_cfg, n):
        if env_cfg.action == "joint_rate_residual":
            return TwistResidual(n)
        return orig(env_cfg, n)
    rate_loop.actuator_for = actuator_for

if __name__ == "__main__":
    install()
    if sys.argv[1] == "sens":
        from ffm.training import config as Cm
        from ffm.training.train import validation_env, validation_pass
        cfg = Cm.load("training/configs/random.toml", ["env.action=joint_rate_residual"])
        env = validation_env(cfg, 1)
        rng = np.random.default_rng(0)
        for mag in (0.0, 0.1, 0.25, 0.5):
            dirs = rng.normal(size=(env.n, 6)); dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            class A:
                def act(self, obs): return (dirs * mag).astype(np.float32)
            r = validation_pass(A(), env)
            print("constant twist residual |a|", mag, "(x 0.1 m/s, 0.2 rad/s):", r["strict_success"], r["capture"], r["collision_episodes"], r["median_strict_capture_s"])
    else:
        from ffm.training import train
        sys.exit(train.main(sys.argv[2:]))
