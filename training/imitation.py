"""Imitation of the resolved-rate teacher (training/baselines.py) by the runtime's actor, with DAgger.

Why: the paper-faithful DDPG on this 2-core machine has not entered the capture region after 200,000
steps (training/RESULTS.md). A teacher that captures and holds exists (resolved-rate control on the
generalized Jacobian), but it needs the true base attitude and the reference model, which the flight
runtime does not have. The actor, a 43-400-300-6 MLP on the observation alone, learns to do what the
teacher does; DAgger (Ross et al. 2011) labels the states the student itself visits, so it learns to
recover from its own mistakes. The result is an ordinary checkpoint (export/ffm_checkpoint.py) that
exports to the flight header. (Fine-tuning it with DDPG, warm-starting the actor, is the next step: not done yet.)

    python -m ffm.training.imitation --out runs/dagger-case1 [--config training/configs/case1.toml] [--iterations 6]
                                 [--episodes 16] [--seed 0] [--teacher resolved-rate|hold-avoid] [--paper-fraction F]

--teacher hold-avoid (training/baselines.py HoldAvoid, issue 15) is the teacher that holds and goes around the
obstacle; with a distribution config (training/configs/random.toml) --paper-fraction keeps the paper scenario
in the mix.

--teacher plan --plans DIR --scenarios DIR (training/plan_teacher.py, issue 15: plans as a teacher) labels with the
C plan tracker's law on ground-computed plans of training draws (`scenarios sample --out DIR`, then
`time_optimal --scenarios ... --plans DIR`); every episode flies one of the planned scenarios. --plan-index nearest
labels by the plan state nearest the measured one instead of the step counter (the observation has no clock), and
--plan-wn sets the law's gains, one or one per joint (docs/time_optimal.md, "Which interface a plan student can learn").
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ffm.export import ffm_checkpoint
from ffm.fileio import WriteError, atomic_write_json, ensure_dir
from ffm import sim as ffsim
from ffm.training.baselines import TEACHERS, TORQUE_BOUNDS
from ffm.training.env import obs_layout, _state_index


class Rollouts:
    """n simulators stepping in lockstep; observations from the runtime's builder (one implementation)."""

    def __init__(self, n, max_substep, noise_on):
        self.sims = [ffsim.Simulator(max_substep=max_substep, noise_on=int(noise_on)) for _ in range(n)]
        self.lay = obs_layout()
        self.dst, self.src = _state_index(self.lay)
        self.states = self.lay.new_states(n)
        self.flat = self.states.view(np.float64).reshape(n, -1)

    def observe(self):
        meas = [s.measured() for s in self.sims]
        for i, m in enumerate(meas):
            self.flat[i, self.dst] = m.data[self.src]
        obs, faults = self.lay.build_batch(self.states)
        return obs, faults, meas


class TorqueActuator:
    """The paper's action: normalized joint torques, torque = action * TORQUE_BOUNDS; the teacher's torque is the label."""
    kind = "torque"
    scale = TORQUE_BOUNDS

    def __init__(self, teacher):
        self.teacher = teacher

    def reset(self):
        pass

    def label(self, sim, measured):
        return self.teacher.torque(sim, measured) / TORQUE_BOUNDS

    def torques(self, measured, actions, faults):
        u = np.asarray(actions, float) * TORQUE_BOUNDS
        u[faults != 0] = 0.0       # the runtime's safe action, as in flight
        return u


def collect(student, actuator, n_episodes, rng, beta, action_noise, max_substep, noise_fraction, steps=400, batch=4,
            delay_fraction=0.0, scenario_fn=None, actuator_fn=None):
    """Roll out (teacher with probability beta per episode, else the student), label every visited state
    with the teacher's action. Returns observations (N, 43) and normalized actions (N, 6). In a
    delay_fraction of the episodes the executed action is the previous step's, as when the real-time
    runtime's tick falls just before the node publishes: the student then sees that latency too.
    scenario_fn(seed) -> ffsim.Scenario gives each episode's scenario (None: the paper's). actuator labels states and
    turns actions into torques (TorqueActuator, or training/rate_loop.py RateActuator); actuator_fn(n) makes one for a
    batch of n simulators when it keeps per-simulator state (the rate loop's hand-over)."""
    obs_all, act_all = [], []
    for start in range(0, n_episodes, batch):
        n = min(batch, n_episodes - start)
        noise_on = rng.random() < noise_fraction
        ro = Rollouts(n, max_substep, noise_on)
        for s in ro.sims:
            seed = int(rng.integers(2**31))
            s.reset(scenario_fn(seed) if scenario_fn else None, seed=seed)
        use_teacher = rng.random(n) < beta
        delayed = rng.random(n) < delay_fraction
        previous = np.zeros((n, 6))
        act_for = actuator_fn(n) if actuator_fn else actuator
        act_for.reset()
        for _ in range(steps):
            obs, faults, meas = ro.observe()
            label = np.stack([act_for.label(s, m) for s, m in zip(ro.sims, meas)])
            obs_all.append(obs)
            act_all.append(label)
            if student is None:
                act = label.copy()
            else:
                with torch.no_grad():
                    act = student(torch.from_numpy(obs)).numpy().astype(np.float64)
                act[use_teacher] = label[use_teacher]
            act = np.clip(act + action_noise * rng.standard_normal(act.shape), -1, 1)
            act[faults != 0] = 0.0        # the runtime's safe action, as in flight
            executed = np.where(delayed[:, None], previous, act)
            previous = act
            ffsim.step_many(ro.sims, act_for.torques(meas, executed, faults), 2)
    return np.concatenate(obs_all).astype(np.float32), np.clip(np.concatenate(act_all), -1, 1).astype(np.float32)


def fit(actor, obs, act, steps, lr, batch, rng):
    opt = torch.optim.Adam(actor.parameters(), lr=lr)
    X, Y = torch.from_numpy(obs), torch.from_numpy(act)
    losses = []
    for _ in range(steps):
        idx = torch.from_numpy(rng.integers(0, len(X), batch))
        loss = torch.mean((actor(X[idx]) - Y[idx]) ** 2)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return float(np.mean(losses[-100:]))


def evaluate(actor, seeds, noise_on, max_substep=None, scenario_fn=None, actuator_fn=None):
    """Greedy episodes at the flight-default substep (unless given): the simulator's own episode result.
    actuator_fn(n): how actions fly (default: torques, as controller mlp; rate_loop.RateActuator as mlp-rate)."""
    out = []
    ro = Rollouts(len(seeds), max_substep or ffsim.default_substep(), noise_on)
    for s, seed in zip(ro.sims, seeds):
        s.reset(scenario_fn(seed) if scenario_fn else None, seed=seed)
    actuator = actuator_fn(len(seeds)) if actuator_fn else TorqueActuator(None)
    actuator.reset()
    for _ in range(400):
        obs, faults, meas = ro.observe()
        with torch.no_grad():
            act = actor(torch.from_numpy(obs)).numpy().astype(np.float64)
        act[faults != 0] = 0.0
        ffsim.step_many(ro.sims, actuator.torques(meas, act, faults), 2)
    for s in ro.sims:
        out.append(s.episode_result().as_dict())
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path, help="run folder (checkpoint.pt, metrics.json)")
    ap.add_argument("--iterations", type=int, default=6, help="DAgger iterations after the teacher's (default 6)")
    ap.add_argument("--episodes", type=int, default=16, help="episodes collected per iteration (default 16)")
    ap.add_argument("--fit-steps", type=int, default=3000, help="gradient steps per iteration (default 3000)")
    ap.add_argument("--config", type=Path, default=None,
                    help="a case config (training/configs/caseN.toml): its env.noise_on sets the default --noise-fraction "
                         "(1 with noise, 0 without); with env.scenario = \"distribution\" (training/configs/random.toml) "
                         "every episode is a new draw of its [task] (training/scenarios.py, training seed domain); "
                         "the reward does not enter imitation")
    ap.add_argument("--noise-fraction", type=float, default=None,
                    help="share of episodes with sensor noise on (default 0.5, or from --config)")
    ap.add_argument("--action-noise", type=float, default=0.1, help="Gaussian exploration on the executed action (default 0.1)")
    ap.add_argument("--delay-fraction", type=float, default=0.0,
                    help="share of episodes whose actions act one step late, like a real-time loop out of phase (default 0)")
    ap.add_argument("--substep", type=float, default=5e-4, help="collection substep, s (evaluation: the flight default)")
    ap.add_argument("--teacher", choices=sorted(TEACHERS) + ["plan"], default="resolved-rate",
                    help="the privileged teacher (training/baselines.py): resolved-rate (ResolvedRate, the shipped "
                         "policy's) or hold-avoid (HoldAvoid: braking-aware, full-inertia joint loop, obstacle and "
                         "self-clearance dampers), or plan (training/plan_teacher.py: the C plan tracker's law on "
                         "ground-computed plans, --plans and --scenarios); default resolved-rate")
    ap.add_argument("--plans", type=Path, default=None,
                    help="with --teacher plan: the plan files (time_optimal --plans) of the scenarios in --scenarios")
    ap.add_argument("--scenarios", type=Path, default=None,
                    help="with --teacher plan: the folder of training-draw scenario files (scenarios sample --out) the "
                         "plans were made for; each episode flies one that has a plan")
    ap.add_argument("--plan-index", choices=["step", "nearest"], default="step",
                    help="with --teacher plan: which plan step labels a state: step (the C tracker's, by the step counter; "
                         "the default, session 16's) or nearest (the plan state nearest the measured one: the observation "
                         "has no clock, so only this label is a function of what the student sees; training/plan_teacher.py)")
    ap.add_argument("--plan-wn", default=None,
                    help="with --teacher plan: the law's natural frequency, rad/s, one value or six comma-separated (one per "
                         "joint; default the C tracker's 4). Softer heavy joints (e.g. 2,1,1,2,2,2) keep off-plan labels inside "
                         "the bounds (docs/time_optimal.md, \"Which interface a plan student can learn\")")
    ap.add_argument("--paper-fraction", type=float, default=0.0,
                    help="with a distribution config: share of episodes that fly the paper scenario instead of a "
                         "draw (default 0)")
    ap.add_argument("--action", choices=["torque", "joint-rate"], default="torque",
                    help="what the actor commands: torque (the paper's; flown by ffm-flight --controller mlp) or "
                         "joint-rate (training/rate_loop.py: a joint-rate reference that C's hold-avoid execution keeps "
                         "clear and turns into torques, hold-avoid holding within 0.2 m and 30 deg; flown by "
                         "--controller mlp-rate; needs --teacher hold-avoid, whose C task rates are the labels)")
    ap.add_argument("--obstacle-radius", type=float, default=0.2,
                    help="with --action joint-rate: the obstacle radius the C execution assumes, m (default 0.2, "
                         "ffm-flight's default: the bus carries the centre only)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.noise_fraction is None:
        args.noise_fraction = 0.5
        if args.config is not None:
            from ffm.training import config as config_mod
            try:
                args.noise_fraction = 1.0 if config_mod.load(args.config).env.noise_on else 0.0
            except (OSError, config_mod.ConfigError) as e:
                ap.error(f"--config {args.config}: {e}")
    # Every number is checked (finite, in range) before any work: argparse's float() takes "nan" and "inf".
    for name, v, lo, hi in (("--noise-fraction", args.noise_fraction, 0.0, 1.0),
                            ("--paper-fraction", args.paper_fraction, 0.0, 1.0),
                            ("--delay-fraction", args.delay_fraction, 0.0, 1.0),
                            ("--action-noise", args.action_noise, 0.0, 10.0),
                            ("--substep", args.substep, 1e-6, 1e-3),
                            ("--obstacle-radius", args.obstacle_radius, 0.0, 10.0),
                            ("--iterations", args.iterations, 0, 1000), ("--episodes", args.episodes, 1, 100_000),
                            ("--fit-steps", args.fit_steps, 1, 10_000_000), ("--seed", args.seed, 0, 2**32 - 1)):
        if not (math.isfinite(v) and lo <= v <= hi):
            ap.error(f"{name} must be a finite number in [{lo:g}, {hi:g}], got {v}")
    if (args.teacher == "plan") != (args.plans is not None and args.scenarios is not None) or \
            (args.teacher != "plan" and (args.plans is not None or args.scenarios is not None)):
        ap.error("--teacher plan needs --plans DIR and --scenarios DIR, and they mean nothing to another teacher")
    if args.teacher != "plan" and (args.plan_index != "step" or args.plan_wn is not None):
        ap.error("--plan-index and --plan-wn are options of --teacher plan")
    if args.plan_wn is not None:
        try:
            plan_wn = [float(x) for x in args.plan_wn.split(",")]
        except ValueError:
            ap.error(f"--plan-wn {args.plan_wn!r}: one number or six, comma-separated")
        if len(plan_wn) not in (1, 6) or not all(math.isfinite(w) and 0 < w <= 100 for w in plan_wn):
            ap.error(f"--plan-wn {args.plan_wn!r}: one value or six, each finite in (0, 100] rad/s")
        args.plan_wn = plan_wn[0] if len(plan_wn) == 1 else plan_wn
    if args.action == "joint-rate" and args.teacher != "hold-avoid":
        ap.error("--action joint-rate imitates hold-avoid's task rates: it needs --teacher hold-avoid")
    if args.teacher == "plan" and args.config is not None:
        ap.error("--teacher plan flies the planned scenarios of --scenarios: --config's scenarios do not apply")
    try:
        ensure_dir(args.out)
        return _imitate(args)
    except WriteError as e:
        sys.exit(f"imitation: {e}")


def _imitate(args):
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    lay = obs_layout()
    t0 = time.time()
    scenario_fn, task = None, None
    if args.teacher == "plan":
        from ffm.training.plan_teacher import PlanTeacher, PlanTeacherError, load_planned
        try:
            planned, plans = load_planned(args.scenarios, args.plans)
        except (OSError, PlanTeacherError) as e:
            sys.exit(f"imitation: {e}")
        teacher = PlanTeacher(plans, index=args.plan_index,
                              **({"wn": args.plan_wn} if args.plan_wn is not None else {}))
        print(f"imitation: {len(plans)} planned scenarios of {args.scenarios}", file=sys.stderr)

        def scenario_fn(seed):
            return planned[int(np.random.default_rng([seed, 11]).integers(len(planned)))]
    else:
        teacher = TEACHERS[args.teacher]()
    if args.config is not None:
        from ffm.training import config as config_mod
        try:
            cfg = config_mod.load(args.config)
        except (OSError, config_mod.ConfigError) as e:
            sys.exit(f"imitation: --config {args.config}: {e}")
        if cfg.env.scenario == "distribution":   # goal-conditioned: a new validated draw every episode
            from ffm.training.scenarios import TaskSampler
            sampler, task = TaskSampler(cfg.task), cfg.task

            def scenario_fn(seed):
                # the paper's scenario in the mix, decided by the seed (so evaluation seeds are reproducible)
                if args.paper_fraction > 0 and np.random.default_rng([seed, 7]).random() < args.paper_fraction:
                    return None
                return sampler.sample(seed).scenario
        elif cfg.env.scenario != "paper":
            sys.exit(f"imitation: [env].scenario = {cfg.env.scenario!r}: only \"paper\" and \"distribution\"")
    if args.action == "joint-rate":
        from ffm.training.rate_loop import RateActuator

        def actuator_fn(n):
            return RateActuator(n, obstacle_radius=args.obstacle_radius)
        actuator, action_scale = None, RateActuator.scale
    else:
        actuator_fn, actuator, action_scale = None, TorqueActuator(teacher), TORQUE_BOUNDS
    obs, act = collect(None, actuator, args.episodes, rng, 1.0, args.action_noise, args.substep, args.noise_fraction,
                       delay_fraction=args.delay_fraction, scenario_fn=scenario_fn, actuator_fn=actuator_fn)
    mean = obs.mean(axis=0)
    std = np.maximum(obs.std(axis=0), 0.05)   # constant features (the fixed target) must not blow up noise
    actor = ffm_checkpoint.Actor(lay.dim)
    actor.obs_mean.copy_(torch.from_numpy(mean))
    actor.obs_std.copy_(torch.from_numpy(std))
    history = []
    bar = tqdm(range(args.iterations + 1), desc="dagger", file=sys.stderr)
    for it in bar:
        if it > 0:
            beta = 0.5 ** it
            o, a = collect(actor, actuator, args.episodes, rng, beta, args.action_noise * 0.5, args.substep, args.noise_fraction,
                           delay_fraction=args.delay_fraction, scenario_fn=scenario_fn, actuator_fn=actuator_fn)
            obs, act = np.concatenate([obs, o]), np.concatenate([act, a])
        loss = fit(actor, obs, act, args.fit_steps, 1e-3 if it < 3 else 3e-4, 256, rng)
        ev = evaluate(actor, [1000 + it], noise_on=False, max_substep=args.substep, scenario_fn=scenario_fn,
                      actuator_fn=actuator_fn)[0]
        row = {"iteration": it, "samples": len(obs), "loss": loss, "wall_s": time.time() - t0,
               "min_d": ev["min_distance_m"], "min_theta_deg": ev["min_orientation_error_deg"],
               "time_to_capture_s": ev["time_to_capture_s"], "hold": ev["capture_hold_fraction"],
               "self_collisions": ev["self_collisions"]}
        history.append(row)
        bar.set_postfix(loss=f"{loss:.3g}", min_d=f"{row['min_d']:.3f}", hold=f"{row['hold']:.2f}")
        teacher_cfg = ({"name": "plan", "plans": len(teacher.plans), "wn": teacher.wn, "zeta": teacher.zeta,
                        "index": teacher.index}
                       if args.teacher == "plan" else {"name": args.teacher, **dataclasses.asdict(teacher)})
        config = {"algo": "dagger", "action": actuator_fn(1).kind if actuator_fn else "torque", "teacher": teacher_cfg, "args": {k: str(v) for k, v in vars(args).items()},
                  "iteration": it, "task": dataclasses.asdict(task) if task is not None else None}
        ck = ffm_checkpoint.make(actor.mlp_state_dict(), actor.obs_mean, actor.obs_std, lay.version, lay.hash,
                                 config=config, action_scale=action_scale, action=config["action"],
                                 provenance={"source": "training.imitation"})
        ffm_checkpoint.save(args.out / "checkpoint.pt", ck)
        atomic_write_json(args.out / "history.json", _json_safe(history))
    final = {"noise_off": evaluate(actor, [1, 2, 3], noise_on=False, scenario_fn=scenario_fn, actuator_fn=actuator_fn),
             "noise_on": evaluate(actor, [1, 2, 3], noise_on=True, scenario_fn=scenario_fn, actuator_fn=actuator_fn)}
    atomic_write_json(args.out / "evaluation.json", _json_safe(final))
    for k, rs in final.items():
        for r in rs:
            print(f"{k}: min d {r['min_distance_m']:.3f} m, min theta {r['min_orientation_error_deg']:.2f} deg, "
                  f"capture {r['time_to_capture_s']}, hold {r['capture_hold_fraction']:.2f}, self-collisions {r['self_collisions']}")
    print(f"wall time {time.time() - t0:.0f} s, {len(obs)} labelled states -> {args.out / 'checkpoint.pt'}")
    return 0


def _json_safe(x):
    """NaN/inf (a loss that diverged, a metric that is not there) as null: JSON has no NaN."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


if __name__ == "__main__":
    sys.exit(main())
