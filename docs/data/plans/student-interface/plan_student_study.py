"""Study (session 19, issue 15): which action interface can a plan student learn? Not product code.

Plans of training draws fly 100 % through the C plan tracker; a learned policy that did what they do would meet issue
15's bar. Session 16's torque student (57 plans) and session 17's plan-rate labels both failed. This script flies the
plan tracker's law, and DAgger students of it, in-process (ffm.sim, training substep 5e-4 unless --substep), through
one of four interfaces (IFACE):

    torque      tau = a * effort                                   (the paper's; ffm-flight mlp / mlp-hold)
    accel       tau = clamp(H*(q) (a * ACCEL_SCALE))               (a computed-torque loop in C)
    rate-plain  tau = clamp(8 H*(q) (a * RATE_RANGE - qd))         (a plain joint-rate loop: the tracker's Kd is 8)
    rate-vec    the same, the vector scaled into the bounds        (hold-avoid's execution without its dampers)
    rate        C's ffm_hold_avoid_execute (dampers, then rate-vec) (mlp-rate's execution, flyable today)
    ha          hold-avoid in C itself, its own rates                (the baseline: the action is unused)
    hybrid      hold-avoid's rates, but the HEAVY joints (0-based; default 1,2: joints 2 and 3) on goal's profiles
                toward the plan's last state, each on its own, through hold-avoid's execution
    pos         qd_ref = K_POS (a * POS_RANGE), then rate-vec        (session 20: a joint-offset set-point; the label is
                                                                     the plan state POS_LEAD steps past the nearest one)
    goal        qd_ref = the braking-limited rate along a * POS_RANGE (session 20: the label is the offset to the plan's
                (GOAL_EXEC=vec: then rate-vec; =damped: then C's     last joint state; the rate: straight in joint space,
                ffm_hold_avoid_execute)                              at most sqrt(2 BRAKE alpha |dq|) and 1 rad/s a joint)

The teacher (TimeFreeTeacher) is the C tracker's law, tau_k + H*(Kp e + Kd ed), with three changes found here:

- time-free: the plan is indexed by the plan state nearest the measured one (joint angles, and rates x QD_WEIGHT), not
  by the step counter, which the observation does not carry (--indexed: the counter, for comparison);
- after the plan's last state no feed-forward (the plan ends at rest: zero torque holds); holding the last torque
  drifts out of the region;
- per-joint gains (WN=wn1,...,wn6; default the tracker's 4 rad/s on every joint).

Hand-over to C's hold-avoid (at the 0.2 m assumed radius), sticky: --handover rate (mlp-rate's: within 0.2 m and 30 deg),
near (within NEAR=d,deg), near-slow (within NEAR and every joint below SLOW rad/s), none.

Knobs (environment, so one command line names a configuration): IFACE, WN, NEAR (default 0.06,6), SLOW (0.05),
SCALE_MARGIN (accel: ACCEL_SCALE = SCALE_MARGIN x the 99th percentile of |H*^-1 tau| on the plans; default 1.25),
RATE_RANGE (3 rad/s), MAX_SEED (only plans train-<seed> up to it), HIDDEN (the students' hidden sizes, default the header's 400,300), BIAS (a constant +-BIAS on every normalized action, random signs: sensitivity).

    python docs/data/plans/student-interface/plan_student_study.py teacher --n 48 [--action-noise S] [--indexed]
    python docs/data/plans/student-interface/plan_student_study.py dagger --out runs/x --plans-limit 16 [--holdout N]

The commands and results: students.md (each run's knobs in its heading), teacher_table.sh and kinematic_table.sh;
docs/time_optimal.md "Which interface a plan student can learn (session 19)" and "Why a plan student does not carry
to new scenarios (session 20)".
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

from ffm import sim as ffsim
from ffm.export import ffm_checkpoint
from ffm.training.baselines import TORQUE_BOUNDS
from ffm.training.env import obs_layout
from ffm.training.imitation import Rollouts, fit
from ffm.training.plan_teacher import PLAN_WN, PLAN_ZETA, _target_key, load_planned, wrap
from ffm.training.rate_loop import Handover, RateLoop

REPO = Path(__file__).resolve().parents[4]
SCEN = Path(os.environ.get("SCENARIOS", REPO / "runs/plans-train/scenarios"))    # docs/data/plans/train-r0.2 on a
PLANS = Path(os.environ.get("PLANS", REPO / "runs/plans-train/plans-r0.2"))      # fresh clone (scenarios and plans)
STRICT_NEAR = tuple(float(x) for x in os.environ.get("NEAR", "0.06,6").split(","))   # m, deg: the "near" hand-over
SCALE_MARGIN = float(os.environ.get("SCALE_MARGIN", "1.25"))
SLOW = float(os.environ.get("SLOW", "0.05"))   # rad/s: the "near-slow" hand-over
BIAS = float(os.environ.get("BIAS", "0"))
HIDDEN = tuple(int(x) for x in os.environ.get("HIDDEN", "400,300").split(","))   # the header's is 400, 300
QD_WEIGHT = float(os.environ.get("QD_WEIGHT", "0.5"))   # rad per rad/s in the nearest-state metric


def planned():
    """The planned draws of SCENARIOS/PLANS in name order; with MAX_SEED, only seeds up to it (train-<seed>)."""
    scs, plans = load_planned(SCEN, PLANS)
    if "MAX_SEED" in os.environ:
        keep = [i for i, p in enumerate(plans) if int(p.name.split("-")[1]) <= int(os.environ["MAX_SEED"])]
        scs, plans = [scs[i] for i in keep], [plans[i] for i in keep]
    return scs, plans


class TimeFreeTeacher:
    """The C tracker's law at the plan state nearest to the measured one, as an acceleration (rad/s^2)."""

    def __init__(self, plans, wn=PLAN_WN, zeta=PLAN_ZETA, lookahead=0, indexed=False):
        self.by_target = {_target_key(p.target_pos): p for p in plans}
        wn = np.array([float(x) for x in os.environ["WN"].split(",")]) if "WN" in os.environ \
            else np.full(6, wn)
        self.kp, self.kd = wn ** 2, 2 * zeta * wn
        self.lookahead = lookahead
        self.indexed = indexed      # True: by the step counter, as the C tracker (for comparison)

    def accel(self, sim, measured, m_free):
        p = self.by_target[_target_key(sim.state().target_pos)]
        q, qd = np.asarray(measured.joint_pos), np.asarray(measured.joint_vel)
        dist = np.sum(wrap(p.q - q) ** 2, axis=1) + QD_WEIGHT ** 2 * np.sum((p.qd - qd) ** 2, axis=1)
        k = int(sim.state().step) if self.indexed else int(np.argmin(dist)) + self.lookahead
        k = min(k, p.steps - 1)
        # the plan's end is at rest in the strict region: zero torque holds there (no feed-forward)
        ff = np.linalg.solve(m_free, p.tau[k]) if k < p.steps - 1 else np.zeros(6)
        return ff + self.kp * wrap(p.q[k] - q) + self.kd * (p.qd[k] - qd)

    def offset(self, sim, measured, lead=None):
        """pos interface: the joint offset (rad) from the measured angles to the plan state POS_LEAD steps past the
        nearest one (the plan's last state once past its end)."""
        p = self.by_target[_target_key(sim.state().target_pos)]
        q, qd = np.asarray(measured.joint_pos), np.asarray(measured.joint_vel)
        dist = np.sum(wrap(p.q - q) ** 2, axis=1) + QD_WEIGHT ** 2 * np.sum((p.qd - qd) ** 2, axis=1)
        k = min(int(np.argmin(dist)) + (POS_LEAD if lead is None else lead), p.steps - 1)
        return wrap(p.q[k] - q)

    def goal(self, sim, measured):
        """goal interface: the joint offset (rad) from the measured angles to the plan's last state."""
        if GOAL_LEAD is not None:      # a carrot on the plan instead: the state GOAL_LEAD steps past the nearest one
            return self.offset(sim, measured, GOAL_LEAD)
        p = self.by_target[_target_key(sim.state().target_pos)]
        return wrap(p.q[-1] - np.asarray(measured.joint_pos))


def accel_scale(plans):
    """Per-joint rad/s^2 per unit action: 1.25 x the 99th percentile of |H*^-1 tau| along the plans' own states."""
    sim = ffsim.Simulator(max_substep=5e-4)
    acc = []
    for p in plans[:40]:
        for k in range(0, p.steps, 5):
            acc.append(_ff_at(sim, p, k))
    a = np.abs(np.array(acc))
    return SCALE_MARGIN * np.percentile(a, 99, axis=0)


def _ff_at(sim, p, k):
    """H*^-1 tau_k at plan state k (H*(q) depends on the joint angles only: a reset there gives it)."""
    sc = ffsim.default_scenario().set(initial_joint_pos=p.q[k])
    sim.reset(sc, seed=0)
    m_free, _ = sim.reference_joint_inertia()
    return np.linalg.solve(m_free, p.tau[k])


IFACE = os.environ.get("IFACE", "accel")
RATE_RANGE = float(os.environ.get("RATE_RANGE", "3.0"))   # rad/s per unit action (rate interfaces)
K_VEL = 8.0     # 1/s: hold-avoid's joint-rate loop gain, = the tracker's Kd (2 zeta wn)
POS_RANGE = float(os.environ.get("POS_RANGE", "1.0"))   # rad per unit action (pos)
K_POS = float(os.environ.get("K_POS", "2.0"))           # 1/s: pos's outer loop, qd_ref = K_POS offset
POS_LEAD = int(os.environ.get("POS_LEAD", "20"))        # steps of 25 ms: how far ahead on the plan the set-point is
BRAKE = float(os.environ.get("BRAKE", "0.5"))           # goal: the share of the coupled bound the profile brakes with
GOAL_EXEC = os.environ.get("GOAL_EXEC", "vec")          # goal: vec (no dampers) or damped (hold-avoid's execution)
GOAL_LEAD = int(os.environ["GOAL_LEAD"]) if "GOAL_LEAD" in os.environ else None   # goal: a carrot (steps) not the end
GOAL_SYNC = os.environ.get("GOAL_SYNC", "1") == "1"    # goal: all joints along one line (1) or each on its own (0)
HEAVY = [int(j) for j in os.environ.get("HEAVY", "1,2").split(",")]   # hybrid: the joints on their own profiles
HYBRID_TRACK = int(os.environ["HYBRID_TRACK"]) if "HYBRID_TRACK" in os.environ else None   # hybrid: lead, steps
HYBRID_TWIST = os.environ.get("HYBRID_TWIST", "1") == "1"   # hybrid: light joints re-solved for hold-avoid's twist
GOAL_VMAX = 1.0                                         # rad/s a joint: the plans' own rate bound


def goal_rate(delta, m_free, sync=None):
    """The joint-rate reference along delta (rad): straight in joint space, at the speed from which the torque bounds
    (the share BRAKE of them, along that direction through H*) stop the arm at the goal; at most GOAL_VMAX a joint."""
    if not (GOAL_SYNC if sync is None else sync):     # each joint on its own profile, its diagonal inertia against its bound
        a_j = BRAKE * TORQUE_BOUNDS / np.diag(m_free)
        return np.sign(delta) * np.minimum(np.sqrt(2.0 * a_j * np.abs(delta)), GOAL_VMAX)
    n = float(np.linalg.norm(delta))
    if n < 1e-9:
        return np.zeros(6)
    d = delta / n
    alpha = float(np.min(TORQUE_BOUNDS / np.maximum(np.abs(m_free @ d), 1e-12)))   # rad/s^2 along d
    v = min(np.sqrt(2.0 * BRAKE * alpha * n), GOAL_VMAX / float(np.max(np.abs(d))))
    return v * d


def label(teacher, sim, m, M, scale):
    if IFACE == "pos":
        return np.clip(teacher.offset(sim, m) / POS_RANGE, -1, 1)
    if IFACE in ("goal", "hybrid"):
        return np.clip(teacher.goal(sim, m) / POS_RANGE, -1, 1)
    if IFACE == "ha":
        return np.zeros(6)
    a = teacher.accel(sim, m, M)
    if IFACE == "accel":
        return np.clip(a / scale, -1, 1)
    if IFACE == "torque":
        return np.clip(M @ a / TORQUE_BOUNDS, -1, 1)
    # the tracker's law as a rate reference through a K_VEL loop: K_VEL (qd_ref - qd) = a
    return np.clip((np.asarray(m.joint_vel) + a / K_VEL) / RATE_RANGE, -1, 1)


class AccelFlight:
    """n simulators on planned (or any) scenarios, flying normalized accelerations with the hand-over."""

    def __init__(self, scenarios, noise_on, substep, scale, handover="rate"):
        self.ro = Rollouts(len(scenarios), substep, noise_on)
        for i, (s, sc) in enumerate(zip(self.ro.sims, scenarios)):
            s.reset(sc, seed=i)
        self.loop = RateLoop(0.2)
        self.mode = handover
        self.hand = [Handover(self.loop.lib) for _ in scenarios] if handover == "rate" else None
        for h in self.hand or ():
            h.reset()
        self.sticky = np.zeros(len(scenarios), bool)
        self.scale = scale

    def torques(self, meas, actions, faults, inertias, obs):
        out = np.zeros((len(meas), 6))
        held = np.zeros(len(meas), bool)
        if self.mode in ("near", "near-slow"):   # hold-avoid from the first state within 0.06 m and 6 deg (sticky)
            near = (obs[:, 41] <= STRICT_NEAR[0]) & (obs[:, 42] <= np.radians(STRICT_NEAR[1]))
            if self.mode == "near-slow":         # ... and at rest: every joint below SLOW rad/s
                near &= np.max(np.abs(obs[:, 6:12]), axis=1) <= SLOW
            self.sticky |= near
        for i, m in enumerate(meas):
            if faults[i]:
                continue
            if (self.hand is not None and self.hand[i].holding(m)) or self.sticky[i]:
                out[i], _ = self.loop.hold(m)
                held[i] = True
            elif IFACE == "accel":
                out[i] = np.clip(inertias[i] @ (np.asarray(actions[i]) * self.scale), -TORQUE_BOUNDS, TORQUE_BOUNDS)
            elif IFACE == "torque":
                out[i] = np.clip(np.asarray(actions[i]) * TORQUE_BOUNDS, -TORQUE_BOUNDS, TORQUE_BOUNDS)
            elif IFACE == "rate":
                out[i], _ = self.loop.execute(m, np.asarray(actions[i]) * RATE_RANGE)
            elif IFACE == "ha":                  # hold-avoid in C itself (the baseline; the action is unused)
                out[i], _ = self.loop.execute(m, self.loop.rates(m)[0])
            elif IFACE == "hybrid":              # heavy joints on their own braking profiles, the rest hold-avoid's
                qd_ref = np.array(self.loop.rates(m)[0])
                heavy = goal_rate(np.asarray(actions[i]) * POS_RANGE, inertias[i], sync=False)
                if HYBRID_TRACK is not None:     # the heavy joints on the plan's own time course instead (an oracle)
                    p = self.track_plans[i]
                    k = min(int(self.ro.sims[i].state().step) + HYBRID_TRACK, p.steps - 1)
                    heavy = p.qd[k] + 2.0 * wrap(p.q[k] - np.asarray(m.joint_pos))
                if HYBRID_TWIST:       # the light joints make hold-avoid's EE twist given the heavy joints' rates
                    J = self.ro.sims[i].reference_jacobian()
                    light = [j for j in range(6) if j not in HEAVY]
                    v = J @ qd_ref - J[:, HEAVY] @ heavy[HEAVY]
                    JL = J[:, light]
                    qd_ref[light] = JL.T @ np.linalg.solve(JL @ JL.T + 1e-3 * np.eye(6), v)
                qd_ref[HEAVY] = heavy[HEAVY]
                out[i], _ = self.loop.execute(m, qd_ref)
            elif IFACE == "goal" and GOAL_EXEC == "damped":
                out[i], _ = self.loop.execute(m, goal_rate(np.asarray(actions[i]) * POS_RANGE, inertias[i]))
            else:
                if IFACE == "goal":
                    qd_ref = goal_rate(np.asarray(actions[i]) * POS_RANGE, inertias[i])
                else:
                    qd_ref = np.asarray(actions[i]) * (K_POS * POS_RANGE if IFACE == "pos" else RATE_RANGE)
                u = K_VEL * inertias[i] @ (qd_ref - np.asarray(m.joint_vel))
                if IFACE in ("rate-vec", "pos", "goal"):   # hold-avoid's execution without its dampers: scaled into the bounds
                    u = u / max(1.0, float(np.max(np.abs(u) / TORQUE_BOUNDS)))
                out[i] = np.clip(u, -TORQUE_BOUNDS, TORQUE_BOUNDS)
        return out, held


def run_episodes(scenarios, policy, teacher, scale, noise_on, substep, beta=0.0, action_noise=0.0, rng=None,
                 handover="rate", record=True, steps=400):
    """policy: torch actor or None (the teacher flies). Labels every reaching state with the teacher's action."""
    fl = AccelFlight(scenarios, noise_on, substep, scale, handover)
    if hasattr(teacher, "by_target"):       # hybrid with HYBRID_TRACK: each flight's own plan
        fl.track_plans = [teacher.by_target[_target_key(s.state().target_pos)] for s in fl.ro.sims]
    n = len(scenarios)
    rng = rng or np.random.default_rng(0)
    use_teacher = rng.random(n) < beta
    bias = BIAS * rng.choice([-1.0, 1.0], size=(n, 6))      # a constant error per episode and joint (sensitivity)
    obs_all, lab_all = [], []
    for _ in range(steps):
        obs, faults, meas = fl.ro.observe()
        inert = [s.reference_joint_inertia()[0] for s in fl.ro.sims]
        lab = np.stack([label(teacher, s, m, M, scale) for s, m, M in zip(fl.ro.sims, meas, inert)])
        if policy is None:
            act = lab.copy()
        else:
            with torch.no_grad():
                act = policy(torch.from_numpy(obs)).numpy().astype(np.float64)
            act[use_teacher] = lab[use_teacher]
        if action_noise:
            act = np.clip(act + action_noise * rng.standard_normal(act.shape), -1, 1)
        if BIAS:
            act = np.clip(act + bias, -1, 1)
        u, held = fl.torques(meas, act, faults, inert, obs)
        if record:
            keep = ~held & (faults == 0)
            obs_all.append(obs[keep])
            lab_all.append(lab[keep])
        ffsim.step_many(fl.ro.sims, u, 1)
    res = [s.episode_result().as_dict() for s in fl.ro.sims]
    if record:
        return res, np.concatenate(obs_all).astype(np.float32), np.concatenate(lab_all).astype(np.float32)
    return res


def summary(res):
    n = len(res)
    strict = sum(r["strict_success"] for r in res)
    cap = sum(r["paper_success"] for r in res)
    col = sum(r["collision"] for r in res)
    ent = [r["strict_time_to_capture_s"] for r in res if r["strict_success"]]
    return {"n": n, "strict": strict / n, "capture": cap / n, "collisions": col,
            "median_strict_entry_s": float(np.median(ent)) if ent else None}


def batched(items, size):
    for i in range(0, len(items), size):
        yield items[i:i + size]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["teacher", "dagger"])
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--action-noise", type=float, default=0.0, help="teacher mode: white noise on its actions")
    ap.add_argument("--out", type=Path, default=Path("runs/accel-dagger"))
    ap.add_argument("--plans-limit", type=int, default=10_000)
    ap.add_argument("--holdout", type=int, default=0, help="last N planned draws kept out of training (evaluated)")
    ap.add_argument("--iterations", type=int, default=8)
    ap.add_argument("--episodes", type=int, default=64)
    ap.add_argument("--fit-steps", type=int, default=4000)
    ap.add_argument("--lookahead", type=int, default=0)
    ap.add_argument("--indexed", action="store_true", help="teacher indexed by time (the C tracker's way)")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--noise", type=int, default=0)
    ap.add_argument("--handover", choices=["rate", "near", "near-slow", "none"], default="rate")
    ap.add_argument("--substep", type=float, default=5e-4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    scs, plans = planned()
    scs, plans = scs[:args.plans_limit], plans[:args.plans_limit]
    teacher = TimeFreeTeacher(plans, lookahead=args.lookahead, indexed=args.indexed)
    scale = accel_scale(plans)
    print("accel scale (rad/s^2):", np.round(scale, 3).tolist(), file=sys.stderr)
    t0 = time.time()
    if args.mode == "teacher":
        res = []
        for b in batched(scs[:args.n], 8):
            res += run_episodes(b, None, teacher, scale, bool(args.noise), args.substep, action_noise=args.action_noise,
                                handover=args.handover, record=False)
        if args.verbose:
            for p, r in zip(plans, res):
                print(p.name, r["verdict_name"], round(r["min_distance_m"], 3), round(r["min_orientation_error_deg"], 1),
                      r["strict_time_to_capture_s"], round(r["strict_longest_hold_s"], 2), r["self_collisions"],
                      r["obstacle_collisions"], round(r["final_distance_m"], 3))
        print(json.dumps(summary(res)), f"{time.time() - t0:.0f} s")
        return 0
    rng = np.random.default_rng(args.seed)
    train_sc = scs[:len(scs) - args.holdout]
    held_sc = scs[len(scs) - args.holdout:]
    val = [ffsim.load_scenario_file(f) for f in sorted((REPO / "sim_ode/scenarios/validation").glob("*.scenario"))]
    lay = obs_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    obs, lab = [], []
    pick = lambda k: [train_sc[i] for i in rng.integers(len(train_sc), size=k)]
    for b in batched(pick(args.episodes), 8):
        _, o, a = run_episodes(b, None, teacher, scale, False, args.substep, action_noise=0.05, rng=rng, handover=args.handover)
        obs.append(o); lab.append(a)
    O, A = np.concatenate(obs), np.concatenate(lab)
    actor = ffm_checkpoint.Actor(lay.dim, hidden=HIDDEN)
    actor.obs_mean.copy_(torch.from_numpy(O.mean(0)))
    actor.obs_std.copy_(torch.from_numpy(np.maximum(O.std(0), 0.05)))
    hist = [{"plans": [p.name for p in plans], "train": len(train_sc), "heldout": len(held_sc),
             "knobs": {k: os.environ[k] for k in ("IFACE", "WN", "NEAR", "SLOW", "SCALE_MARGIN", "RATE_RANGE", "HIDDEN",
                                                 "POS_RANGE", "K_POS", "POS_LEAD", "BRAKE", "GOAL_EXEC")
                           if k in os.environ},
             "args": {k: str(v) for k, v in vars(args).items()}}]
    for it in range(args.iterations + 1):
        if it > 0:
            for b in batched(pick(args.episodes), 8):
                _, o, a = run_episodes(b, actor, teacher, scale, rng.random() < 0.5, args.substep,
                                       beta=0.5 ** it, action_noise=0.03, rng=rng, handover=args.handover)
                O, A = np.concatenate([O, o]), np.concatenate([A, a])
        loss = fit(actor, O, A, args.fit_steps, 1e-3 if it < 4 else 3e-4, 256, rng)
        ev_train = []
        for b in batched(train_sc[:16], 8):
            ev_train += run_episodes(b, actor, teacher, scale, False, args.substep, record=False, handover=args.handover)
        row = {"iteration": it, "samples": len(O), "loss": loss, "wall_s": round(time.time() - t0),
               "train16": summary(ev_train)}
        if held_sc and (it == args.iterations or it % 2 == 0):
            ev = []
            for b in batched(held_sc, 8):
                ev += run_episodes(b, actor, teacher, scale, False, args.substep, record=False, handover=args.handover)
            row["heldout_planned"] = summary(ev)
        hist.append(row)
        print(json.dumps(row), flush=True)
        torch.save({"actor": actor.state_dict(), "scale": scale.tolist()}, args.out / "actor.pt")
        (args.out / "history.json").write_text(json.dumps(hist, indent=1))
    # validation: no plans there, so the teacher is not asked (label unused): a dummy teacher
    ev = []

    class NoTeacher:
        def accel(self, sim, measured, m_free):
            return np.zeros(6)

        def offset(self, sim, measured):
            return np.zeros(6)

        goal = offset
    for b in batched(val, 8):
        ev += run_episodes(b, actor, NoTeacher(), scale, False, ffsim.default_substep(), record=False, handover=args.handover)
    hist.append({"validation": summary(ev)})
    print(json.dumps(hist[-1]), f"{time.time() - t0:.0f} s")
    (args.out / "history.json").write_text(json.dumps(hist, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
