"""Classical controllers of the free-floating arm, for comparison with RL and as the teacher of
training/imitation.py.

ResolvedRate: resolved-rate control on the generalized Jacobian of Eq. 9 (base motion accounted for).
Each step: the EE pose error e = [p_T - p_e; rotvec(q_T q_e^-1)] (from the measured target) asks for an EE
twist (proportional, speed-limited), damped least squares through J_g gives joint rates, and a velocity
loop scaled by the free-floating joint inertia turns them into torques, clamped to the bounds. It needs
J_g and the joint inertia, which it takes from the simulator's reference model at the true joint angles
and base attitude: a privileged teacher, not a policy that flies on the observation alone.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ffm import sim as ffsim

TORQUE_BOUNDS = np.array([6.0, 6.0, 6.0, 3.0, 3.0, 3.0])


def _limit(v, vmax):
    n = np.linalg.norm(v)
    return v if n <= vmax else v * (vmax / n)


@dataclass
class ResolvedRate:
    # Gains measured on the paper scenario at the flight substep (seed 1; noise on, seeds 1-3, alike):
    # kp 0.6/0.6 ends the episode still closing in exponentially (min d 0.054 m at t = 10 s); 1.5/1.0
    # gives min d 0.006 m, theta 0.1 deg, capture 8.4 s, the same peak sum qdot^2 (0.90). The capture time
    # hardly moves with v_max (0.3: 8.1 s; 0.4: 8.9 s and theta 9.8 deg): the torque bounds set it
    # (docs/physics.md, reachability: 7.9 s bang-bang).
    kp_lin: float = 1.5       # 1/s, EE position error -> EE velocity
    kp_ang: float = 1.0       # 1/s, EE rotation error -> EE angular velocity
    v_max: float = 0.2        # m/s; faster gains fold links 3 and 5 into each other on the way (measured)
    w_max: float = 0.4        # rad/s
    damping: float = 0.05     # damped least squares lambda: bounded joint rates near singularities
    k_vel: float = 8.0        # 1/s, joint-rate loop bandwidth (times the joint inertia)

    def torque(self, sim: ffsim.Simulator, measured: ffsim.State) -> np.ndarray:
        e_p = np.asarray(measured.target_pos) - np.asarray(measured.ee_pos)
        e_r = ffsim.rotation_error(np.asarray(measured.target_quat), np.asarray(measured.ee_quat))
        twist = np.concatenate([_limit(self.kp_lin * e_p, self.v_max), _limit(self.kp_ang * e_r, self.w_max)])
        J = sim.reference_jacobian()
        qd_des = J.T @ np.linalg.solve(J @ J.T + self.damping ** 2 * np.eye(6), twist)
        m_free, _ = sim.reference_joint_inertia()
        u = self.k_vel * np.diag(m_free) * (qd_des - np.asarray(measured.joint_vel))
        return np.clip(u, -TORQUE_BOUNDS, TORQUE_BOUNDS)
