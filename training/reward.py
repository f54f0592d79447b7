"""The paper's reward, Eq. 20-28 (SPEC section 6), computed from the simulator's TRUTH.

    R = -K_d d - K_theta theta + r_d + r_theta - p_l - p_Ob - p_j sum(qdot^2)  [- p_fault]

d = |p_T - p_e| (m, Eq. 21); theta = 2 acos(|Re(q_T conj(q_e))|) (Eq. 23-24), in DEGREES inside the
reward (K_theta = 0.001 per degree, as the paper's coefficients only make sense that way: 90 deg costs
0.09 per step, as much as 0.9 m of distance). Re(q_T conj(q_e)) = <q_T, q_e>, and |.| makes q and -q the
same orientation.

Values the paper leaves open (documented in docs/training.md):
- p_l (self-collision penalty) = 1.0 per step, the size of r_d, so a colliding pose never pays in the
  capture region; its distance r0 = self_safety_distance = 0.02 m of GEOMETRIC clearance (capsules, from
  ffsim clearances), not link-centre distance: the arm's links are 0.2-0.75 m long and adjacent-but-one
  links 1-3 and 3-5 are only 0.08 m apart at the straight start, so a centre-distance rule would either
  never fire or fire at the start. The paper's p_l also covers links against the target: with
  p_l_includes_target, a CONTACT body (TARGET_CONTACT_BODIES: the base or links 1-4) closer than
  target_safety_distance to the target sphere's surface costs p_l too (once per step, not twice).
  Reaching the target is not a contact: at the paper's goal pose the EE sits inside the sphere and the
  wrist (link 5, which carries the gripper's link 6) overlaps it by 0.013 m, so links 5 and 6 are the
  arm's reaching end and never count (target_contact_clearance).
- p_Ob: the paper measures from link centres of mass (obstacle_distance = "com", ffsim link_com of links
  1-6) against d_Ob = 0.3 m; "capsule" uses the geometric clearance to the sphere instead. Either way,
  the safety metric evaluation reports is the geometric clearance.

One term beyond the paper, p_fault (per step, default 1.0; 0 gives the paper's reward exactly): charged
while the observation builder flags a fault (a state outside the runtime layout's plausible range, e.g.
a joint faster than 20 rad/s), i.e. while the flight runtime would command its safe action (zero torque)
and the environment does too. Without it the safe mode is an absorbing state that costs no more than
any other (the arm drifts at zero torque), so the agent gets no signal to stay inside the envelope the
runtime flies; the first case 1 attempt spent 95 % of its greedy episodes there after 100 episodes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class RewardConfig:
    """Every coefficient of Eq. 20-28. Defaults are the paper's case 1 (p_j = 0)."""
    K_d: float = 0.1
    """Weight of the position error d (per metre, per step)."""
    K_theta: float = 0.001
    """Weight of the orientation error theta (per DEGREE, per step)."""
    d0: float = 0.2
    """Capture region: position threshold (m)."""
    theta0_deg: float = 30.0
    """Capture region: orientation threshold (deg)."""
    r1: float = 1.0
    """r_d: bonus when d < d0."""
    r2: float = 2.0
    """r_theta: bonus when theta < theta0 AND d < d0."""
    p_l: float = 1.0
    """Self-collision penalty (paper: "large", value not given)."""
    self_safety_distance: float = 0.02
    """r0 of Eq. 26 as geometric clearance (m) between non-adjacent links (base included)."""
    p_l_includes_target: bool = True
    """Also apply p_l when a contact body (the base or links 1-4) comes within target_safety_distance of the
    target sphere (target_contact_clearance)."""
    target_safety_distance: float = 0.02
    """Clearance (m) from the target sphere below which a non-gripper body counts as colliding."""
    p_Ob: float = 0.5
    """Obstacle penalty."""
    d_Ob: float = 0.3
    """Obstacle safety range (m)."""
    obstacle_distance: str = "com"
    """"com": centre-of-mass distance of links 1-6 to the obstacle centre (paper); "capsule": geometric
    clearance of any body to the obstacle sphere."""
    p_j: float = 0.0
    """Joint-velocity penalty weight on sum(qdot^2) (rad^2/s^2); paper: 0.005 in cases 2 and 3."""
    p_fault: float = 1.0
    """Not in the paper: penalty per step while the observation has a fault bit (the runtime's safe mode)."""
    progress_d: float = 0.0
    """Not in the paper (0 = the paper's reward): potential-based shaping (Ng, Harada and Russell 1999) with
    Phi(s) = -(progress_d d + progress_theta theta_deg): the term shaping_gamma Phi(s') - Phi(s) is added
    per step. With shaping_gamma equal to the agent's gamma it leaves the optimal policy unchanged and pays
    progress towards the target on the step it is made (per metre of d), instead of through 1/(1 - gamma)
    steps of the K_d term."""
    progress_theta: float = 0.0
    """The same for the orientation error (per degree)."""
    shaping_gamma: float = 0.99
    """The gamma of the shaping term; the config check holds it equal to [agent] gamma when shaping is on."""

    def check(self):
        if self.obstacle_distance not in ("com", "capsule"):
            raise ValueError(f"obstacle_distance = {self.obstacle_distance!r}: must be \"com\" or \"capsule\"")
        for k in ("K_d", "K_theta", "d0", "theta0_deg", "p_l", "p_Ob", "d_Ob", "p_j", "p_fault", "progress_d",
                  "progress_theta"):
            if getattr(self, k) < 0:
                raise ValueError(f"{k} = {getattr(self, k)} must be >= 0")


TARGET_CONTACT_BODIES = (0, 1, 2, 3, 4)
"""Bodies (ffsim_clearances.target_per_link index: 0 base, 1-6 links) whose touching the target sphere is a
contact. Links 5 and 6 carry the gripper to the target: reaching it is the task, not a contact."""


def target_contact_clearance(target_per_link) -> np.ndarray:
    """Min clearance (m) of the contact bodies (base, links 1-4) to the target sphere; < 0 is a contact.
    target_per_link: (..., 7), ffsim clearances().target_per_link."""
    return np.min(np.asarray(target_per_link, float)[..., list(TARGET_CONTACT_BODIES)], axis=-1)


def pose_error(p_target, q_target, p_ee, q_ee):
    """(d in m, theta in rad), batched over leading axes; quaternions (w, x, y, z)."""
    d = np.linalg.norm(np.asarray(p_target) - np.asarray(p_ee), axis=-1)
    qt, qe = np.asarray(q_target, dtype=float), np.asarray(q_ee, dtype=float)
    dot = np.abs(np.sum(qt * qe, axis=-1)) / (np.linalg.norm(qt, axis=-1) * np.linalg.norm(qe, axis=-1))
    theta = 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))
    return d, theta


def goal_terms(cfg: RewardConfig, d, theta_deg) -> dict:
    """The terms of Eq. 20-28 that depend on the target (distance, orientation, r_d, r_theta), as amounts added
    to the reward; reward_terms' first four, and what hindsight relabelling recomputes (training/her.py)."""
    d, theta_deg = np.asarray(d, float), np.asarray(theta_deg, float)
    in_d = d < cfg.d0
    return {"distance": -cfg.K_d * d, "orientation": -cfg.K_theta * theta_deg, "r_d": np.where(in_d, cfg.r1, 0.0),
            "r_theta": np.where(in_d & (theta_deg < cfg.theta0_deg), cfg.r2, 0.0)}


def shaping_potential(cfg: RewardConfig, d, theta_deg):
    """Phi(s) of the progress shaping (RewardConfig.progress_d): minus the weighted pose error."""
    return -(cfg.progress_d * np.asarray(d, float) + cfg.progress_theta * np.asarray(theta_deg, float))


def shaping_on(cfg: RewardConfig) -> bool:
    return cfg.progress_d > 0 or cfg.progress_theta > 0


def reward_terms(cfg: RewardConfig, d, theta_deg, self_clearance, target_clearance, obstacle_com_distance,
                 obstacle_clearance, qdot_sq_sum, obs_fault=False, prev_potential=None) -> dict:
    """Every term of Eq. 28 (as the amount ADDED to the reward, signs included) and their sum "reward".
    Arguments are numpy arrays (or scalars) of equal shape; obstacle_com_distance is the minimum over links
    1-6 of |com_i - p_Ob|, obstacle_clearance the geometric one, target_clearance the contact bodies'
    (target_contact_clearance: base and links 1-4, not the reaching links 5-6), obs_fault whether the
    observation of this state has a fault bit (the runtime's safe mode), prev_potential Phi of the state the
    step started from (needed when shaping_on(cfg): the term "progress" = shaping_gamma Phi(s') - Phi(s))."""
    d, theta_deg = np.asarray(d, float), np.asarray(theta_deg, float)
    in_d = d < cfg.d0
    in_capture = in_d & (theta_deg < cfg.theta0_deg)
    self_close = np.asarray(self_clearance) < cfg.self_safety_distance
    if cfg.p_l_includes_target:
        self_close = self_close | (np.asarray(target_clearance) < cfg.target_safety_distance)
    obstacle_measure = obstacle_com_distance if cfg.obstacle_distance == "com" else obstacle_clearance
    obstacle_close = np.asarray(obstacle_measure) < cfg.d_Ob
    terms = {
        **goal_terms(cfg, d, theta_deg),
        "p_l": np.where(self_close, -cfg.p_l, 0.0),
        "p_Ob": np.where(obstacle_close, -cfg.p_Ob, 0.0),
        "p_j": -cfg.p_j * np.asarray(qdot_sq_sum, float),
        "p_fault": np.where(np.asarray(obs_fault, bool), -cfg.p_fault, 0.0),
    }
    if shaping_on(cfg):       # only then, so that the paper's reward stays bit for bit the sum above
        if prev_potential is None:
            raise ValueError("progress shaping needs the previous state's potential (prev_potential)")
        terms["progress"] = cfg.shaping_gamma * shaping_potential(cfg, d, theta_deg) - np.asarray(prev_potential)
    terms["reward"] = sum(terms.values())
    terms["in_capture"] = in_capture
    return terms
