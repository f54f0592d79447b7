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


def _scale_into_bounds(u, bounds=TORQUE_BOUNDS):
    """The whole torque vector scaled down until every joint is within its bound: the direction the
    controller asked for is kept (per-joint clipping rotates it, and on the coupled joints 4/5 that is
    what made ResolvedRate chatter between the bounds at the goal)."""
    r = float(np.max(np.abs(u) / bounds))
    return u / r if r > 1.0 else u


class _KinematicCopy:
    """The arm at the measured joint angles, base fixed at the origin (scenarios.Kinematics: a reset of a
    simulator, 0.1 ms), with the obstacle placed where it is relative to the true base: the clearances of a
    configuration, and by finite differences their gradient in the joint angles, the base's reaction to
    the joint motion included (reference_base_twist)."""

    def __init__(self):
        from ffm.training.scenarios import Kinematics
        self.kin = Kinematics()

    def clearances(self, q, obstacle_in_base, radius):
        q = (np.asarray(q, dtype=float) + np.pi) % (2 * np.pi) - np.pi   # continuous joints: a wound-up wrist is legal
        sim = self.kin.reset(q, obstacle_pos=obstacle_in_base, obstacle_radius=radius)
        c = sim.clearances()
        return np.array(c.obstacle_per_link[:])[1:], float(np.min(np.array(c.self_pairs[:])))

    def gradients(self, sim, st, radius, eps=1e-4):
        """(obstacle clearance per link 1..6, its gradient (6 links, 6 joints), min self clearance, its
        gradient (6,)); clearances in m, gradients in m/rad, all from the true state."""
        rb = ffsim.quat_to_matrix(np.asarray(st.base_quat))
        pb = np.asarray(st.base_pos)
        o_w = np.asarray(st.obstacle_pos)
        o_b = rb.T @ (o_w - pb)
        q = np.asarray(st.joint_pos, dtype=float)
        c0, s0 = self.clearances(q, o_b, radius)
        g_ob, g_self = np.zeros((6, 6)), np.zeros(6)
        for j in range(6):
            e = np.zeros(6)
            e[j] = 1.0
            tw = sim.reference_base_twist(e)            # base (v, w) per unit rate of joint j, inertial
            do_w = -(tw[:3] + np.cross(tw[3:], o_w - pb))
            c1, s1 = self.clearances(q + eps * e, o_b + eps * (rb.T @ do_w), radius)
            g_ob[:, j] = (c1 - c0) / eps
            g_self[j] = (s1 - s0) / eps
        return c0, g_ob, s0, g_self


@dataclass
class HoldAvoid:
    """Privileged teacher that reaches, holds and goes around the obstacle (issue 15).

    Task: the resolved-rate twist (kp e, speed-limited) through damped least squares on the generalized
    Jacobian J_g gives joint rates qd_task. Avoidance: for every link whose obstacle clearance c is below
    c_act, a velocity damper (Faverjon-Tournassoud) asks dc/dt >= -xi (c - c_safe) / (c_act - c_safe); the
    same for the smallest self clearance; qd_task is projected onto those half-spaces (the task keeps every
    component that does not close in on the obstacle: the arm slides around it). Execution: a joint-rate
    loop through the full free-floating joint inertia, u = k_vel M (qd_des - qd), the whole vector scaled into
    the torque bounds (no integrator, so nothing winds up). It uses the true state, the reference model and
    the true obstacle radius (or assumed_radius, so that its action is a function of what the runtime's
    observation carries)."""
    kp_lin: float = 1.5
    kp_ang: float = 1.0
    v_max: float = 0.2
    w_max: float = 0.4
    damping: float = 0.05
    k_vel: float = 8.0
    c_act: float = 0.25          # m: the damper acts below this clearance (0.12 let 2 of 20 hit: too late to brake)
    c_safe: float = 0.03         # m: approach speed zero here
    xi: float = 0.1              # m/s: the approach speed allowed at c_act
    self_act: float = 0.04
    self_safe: float = 0.01
    assumed_radius: float | None = None
    brake: float = 0.8           # share of the torque-limited deceleration the speed limit counts on
    # the same for joints 4-6 (None: brake): 0.8 let the wrist overshoot (joint 4 at its 3 Nm bound for 1.5 s,
    # theta 3 -> 15 deg after arrival); validation 0-19 at 5e-4: 0.8 65 %, 0.4 70 % strict
    brake_wrist: float | None = 0.4

    def __post_init__(self):
        self._copy = None

    def torque(self, sim: ffsim.Simulator, measured: ffsim.State) -> np.ndarray:
        e_p = np.asarray(measured.target_pos) - np.asarray(measured.ee_pos)
        e_r = ffsim.rotation_error(np.asarray(measured.target_quat), np.asarray(measured.ee_quat))
        twist = np.concatenate([_limit(self.kp_lin * e_p, self.v_max), _limit(self.kp_ang * e_r, self.w_max)])
        J = sim.reference_jacobian()
        dls = J.T @ np.linalg.inv(J @ J.T + self.damping ** 2 * np.eye(6))
        qd = dls @ twist
        m_free, _ = sim.reference_joint_inertia()
        if self.brake > 0:
            # no faster than the torque bounds can stop before the goal: |qd_j| <= sqrt(2 brake a_j |dq_j|),
            # dq the joint motion left (J_g^+ e), a_j the joint's torque-limited deceleration; the whole
            # vector scaled, so the EE keeps its direction
            dq = dls @ np.concatenate([e_p, e_r])
            a = TORQUE_BOUNDS / np.diag(m_free)
            with np.errstate(divide="ignore", invalid="ignore"):
                share = np.full(6, self.brake)
                if self.brake_wrist is not None:
                    share[3:] = self.brake_wrist
                ratio = np.sqrt(2.0 * share * a * np.abs(dq)) / np.abs(qd)
            ratio = ratio[np.isfinite(ratio)]
            if ratio.size:
                qd = qd * min(1.0, float(ratio.min()))
        qd = self._avoid(sim, qd)
        u = self.k_vel * m_free @ (qd - np.asarray(measured.joint_vel))
        return _scale_into_bounds(u)

    def _avoid(self, sim, qd):
        if self._copy is None:
            self._copy = _KinematicCopy()
        st = sim.state()
        c_ref, g, s, gs = self._copy.gradients(sim, st, _COPY_RADIUS)
        tc = sim.clearances()
        c = np.array(tc.obstacle_per_link[:])[1:]         # the truth: its own obstacle radius
        if self.assumed_radius is not None:               # the radius the observation does not carry
            c = c + (c_ref - _COPY_RADIUS - c) + _COPY_RADIUS - self.assumed_radius
        rows, lows = [], []
        for l in range(6):
            if c[l] < self.c_act and np.linalg.norm(g[l]) > 1e-6:
                rows.append(g[l])
                lows.append(-self.xi * (c[l] - self.c_safe) / (self.c_act - self.c_safe))
        s = float(tc.self_min)
        if s < self.self_act and np.linalg.norm(gs) > 1e-6:
            rows.append(gs)
            lows.append(-self.xi * (s - self.self_safe) / (self.self_act - self.self_safe))
        for _ in range(10):                      # cyclic projection onto the violated half-spaces
            worst = 0.0
            for a, b in zip(rows, lows):
                v = b - a @ qd
                if v > 1e-9:
                    qd = qd + a * (v / (a @ a))
                    worst = max(worst, v)
            if worst < 1e-6:
                break
        return qd


_COPY_RADIUS = 0.1   # the kinematic copy's obstacle radius: the gradients do not depend on it


TEACHERS = {"resolved-rate": ResolvedRate, "hold-avoid": HoldAvoid}
