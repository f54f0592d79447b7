"""Training speed, side by side: `python -m ffm.training.bench` (make bench-train).

Runs the training loop of train.py (actor + exploration noise, FFMBatchEnv.step on n simulators, replay add,
the owed updates through training/collect.py's Learner) for each configuration below, a fixed number of
environment steps each after an untimed warm-up (buffer fill, first updates, torch.compile), in rounds:
each configuration runs a chunk in turn, so load from other work on this shared machine spreads over all
of them. Everything is measured in this one run: compare the ratios, not numbers across runs.

Columns: env steps/s end to end; ms per update (time inside agent.update, in whichever thread ran it);
the share of the wall time the main thread spent in env.step, waiting for or running updates, and the rest
(actor forward, noise, replay, Python); the update's GEMM rate as a fraction of the machine's peak, which
the bench measures itself (a 2048^3 matmul, one thread, fp32 and bf16). One update of 400-300 networks at
batch 128 is 347.5 MFLOP of matmul (critic step: target actor and critic forward, critic forward and
backward; actor step: actor and critic forward, the critic's input gradient, the actor's backward).

"Paper-faithful" rows keep the paper's algorithm (Table 3/5: one update of batch 128 per env step,
400-300 networks, Adam 1e-3, ...); "fast" rows trade sample efficiency for wall time (UTD < 1); "fastest" is the fastest row whose
route was shown to learn (Setting.learns). The last line: `bench-train: baseline X steps/s, paper-faithful Y steps/s (Y/X x), fastest Z steps/s (Z/X x)`.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import time

import numpy as np
import torch

from ffm.training import config as config_mod
from ffm.training.collect import Learner
from ffm.training.ddpg import ExplorationNoise, ReplayBuffer
from ffm.training.env import FFMBatchEnv
from ffm.training.fused import make_agent


def update_flop(obs_dim=43, act_dim=6, h=(400, 300), batch=128):
    a = obs_dim * h[0] + h[0] * h[1] + h[1] * act_dim            # actor MACs per sample, one pass
    c = (obs_dim + act_dim) * h[0] + h[0] * h[1] + h[1]         # critic
    critic_step = a + c + c + c + (h[1] + h[0] * h[1])          # targets fwd, fwd, weight grads, input grads l3, l2
    actor_step = a + c + c + a + (act_dim * h[1] + h[0] * h[1])  # fwd a, fwd c, critic input grads, weight grads, l3/l2 input grads
    return 2 * batch * (critic_step + actor_step)


def gemm_peak(dtype, n=2048, reps=4):
    a, b = torch.randn(n, n).to(dtype), torch.randn(n, n).to(dtype)
    torch.mm(a, b)
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - t)
    return 2 * n ** 3 / best


@dataclasses.dataclass
class Setting:
    name: str
    paper_faithful: bool
    update: str = "autograd"
    gemm_dtype: str = "fp32"
    compile: bool = False
    overlap: bool = False
    utd: float = 1.0
    n_envs: int = 4
    sim_threads: int = 2
    batch: int = 128
    buffer_size: int | None = None
    """Replay capacity; None: the config's (Table 5's 50,000 in case1.toml)."""
    learns: bool = True
    """A route that learns the task: the candidates for "fastest". The paper-faithful rows are the paper's
    algorithm; a fast row counts once a case-1 run of that route has captured and held the target in a
    greedy evaluation. A return curve that rises out of the penalties is not enough: the 50,000-buffer fast
    routes have one and never captured (docs/training.md "Why it plateaus: a diagnosis"). The UTD 0.125 route
    with a 10^6 buffer captured and held at 1,952,000 steps (runs/h14-fast-buf1m, docs/training.md, session 8):
    once in 125 greedy evaluations, entering at 9.0 s, and the same actor through the C loop does not capture
    (0.13 m at best). It meets the rule; it is the beginning of learning, not a policy."""


GRAPH = dict(update="graph", gemm_dtype="bf16", compile=True, overlap=True, sim_threads=1)
NATIVE = dict(update="native", gemm_dtype="bf16", overlap=True, sim_threads=1)
NATIVE_FP32 = dict(NATIVE, gemm_dtype="fp32")
SETTINGS = [
    Setting("baseline: today's loop (autograd, 4 envs, 2 sim threads)", True),
    Setting("fused fp32 (bit-equal to autograd)", True, "fused"),
    Setting("fused bf16 + compile + overlap (session 3's best)", True, "fused", "bf16", True, True, sim_threads=1),
    Setting("graph fp32 + compile + overlap", True, "graph", "fp32", True, True, sim_threads=1),
    Setting("graph bf16 + compile (2 sim threads)", True, "graph", "bf16", True),
    Setting("graph bf16 + compile + overlap", True, **GRAPH),
    Setting("native bf16 + overlap (C++ over oneDNN)", True, **NATIVE),
    Setting("native fp32 + overlap (C++ over oneDNN)", True, **NATIVE_FP32),
    Setting("fast: graph bf16 + overlap, 8 envs, UTD 0.25", False, utd=0.25, n_envs=8, learns=False, **GRAPH),
    Setting("fast: graph bf16 + overlap, 8 envs, UTD 0.125", False, utd=0.125, n_envs=8, learns=False, **GRAPH),
    Setting("fast: graph bf16 + overlap, 8 envs, UTD 0.125, buffer 10^6", False, utd=0.125, n_envs=8,
            buffer_size=1_000_000, learns=True, **GRAPH),
    Setting("fast: native bf16 + overlap, 8 envs, UTD 0.125, buffer 10^6", False, utd=0.125, n_envs=8,
            buffer_size=1_000_000, learns=False, **NATIVE),
    Setting("fast: native fp32 + overlap, 8 envs, UTD 0.125, buffer 10^6", False, utd=0.125, n_envs=8,
            buffer_size=1_000_000, learns=False, **NATIVE_FP32),
]


def bf16_rows_possible(peak_fp32_small: float, peak_bf16_small: float) -> tuple[bool, str]:
    """Whether the bf16 rows can run here, and why not. On a CPU without bf16 arithmetic (AVX2: Zen 3 measured
    under 1 GFLOPS bf16 against 48 fp32) torch emulates bf16 matmuls and oneDNN has no bf16 primitives at all:
    a bf16 row would take hours and show nothing about the method."""
    from ffm.training import native_update
    if peak_bf16_small < peak_fp32_small:
        return False, (f"bf16 GEMMs are emulated on this CPU ({peak_bf16_small / 1e9:.1f} GFLOPS bf16 against "
                       f"{peak_fp32_small / 1e9:.0f} fp32 at 512^3): every bf16 row is left out")
    if not native_update.bf16_supported():
        return False, "oneDNN has no bf16 matmul on this CPU: every bf16 row is left out"
    return True, ""


class Run:
    """One setting's training loop, resumable chunk by chunk."""

    def __init__(self, cfg, s: Setting, seed=0):
        self.s = s
        acfg = dataclasses.replace(copy.deepcopy(cfg.agent), update=s.update, gemm_dtype=s.gemm_dtype,
                                   compile=s.compile, updates_per_step=s.utd, batch_size=s.batch,
                                   buffer_size=s.buffer_size or cfg.agent.buffer_size)
        acfg.check()
        torch.manual_seed(seed)
        self.env = FFMBatchEnv.from_config(cfg, n=s.n_envs, sim_threads=s.sim_threads)
        self.agent = make_agent("ddpg", self.env.lay.dim, 6, acfg)
        self.buffer = ReplayBuffer(acfg.buffer_size, self.env.lay.dim, 6, seed=seed)
        self.noise = ExplorationNoise(acfg, s.n_envs, 6, seed=seed)
        self.learner = Learner(self.agent, self.buffer, acfg.batch_size, overlap=s.overlap)
        self.update_s, self.n_updates = 0.0, 0
        inner = self.agent.update

        def timed(batch):
            t = time.perf_counter()
            out = inner(batch)
            self.update_s += time.perf_counter() - t
            self.n_updates += 1
            return out
        self.agent.update = timed
        prepare = getattr(self.agent, "prepare_updates", None)

        def timed_prepare(batches):          # the native route's n updates in one call: timed as n updates
            run = prepare(batches)
            if run is None:
                return None

            def timed_run():
                t = time.perf_counter()
                out = run()
                self.update_s += time.perf_counter() - t
                self.n_updates += len(batches)
                return out
            return timed_run
        if prepare is not None:
            self.agent.prepare_updates = timed_prepare
        self.obs, self.debt, self.batch = self.env.reset(list(range(s.n_envs))), 0.0, acfg.batch_size
        self.t = {"env": 0.0, "update": 0.0, "total": 0.0}
        self.steps = 0
        self.step_loop(max(2, 512 // s.n_envs), timed_run=False)      # fill the buffer
        self.learner.run(3)                                           # first updates (compile, allocator)
        self.learner.settle()
        self.update_s, self.n_updates = 0.0, 0

    def step_loop(self, n_vec, timed_run=True):
        s, env, learner = self.s, self.env, self.learner
        t_env = t_upd = 0.0
        t0 = time.perf_counter()
        for _ in range(n_vec):
            a = np.clip(learner.act(self.obs) + self.noise.sample(0), -1, 1).astype(np.float32)
            t1 = time.perf_counter()
            nobs, r, done, info = env.step(a)
            t2 = time.perf_counter()
            t_env += t2 - t1
            self.buffer.add(self.obs, info["executed_action"], r, nobs, np.zeros(s.n_envs, np.float32))
            self.obs = nobs
            if timed_run:
                self.debt += s.n_envs * s.utd
                n = 0
                while self.debt >= 1.0:
                    n += 1
                    self.debt -= 1.0
                t3 = time.perf_counter()
                learner.run(n)
                t_upd += time.perf_counter() - t3
            if done:
                t3 = time.perf_counter()
                learner.settle()
                t_upd += time.perf_counter() - t3
                self.obs = env.reset(list(range(s.n_envs)))
                self.noise.reset()
        t3 = time.perf_counter()
        learner.settle()
        t_end = time.perf_counter()
        t_upd += t_end - t3
        if timed_run:
            self.t["env"] += t_env
            self.t["update"] += t_upd
            self.t["total"] += t_end - t0
            self.steps += n_vec * s.n_envs

    def result(self):
        tot = self.t["total"]
        return {"steps_per_s": self.steps / tot, "ms_per_update": 1e3 * self.update_s / max(1, self.n_updates),
                "env": self.t["env"] / tot, "update": self.t["update"] / tot,
                "overhead": 1 - (self.t["env"] + self.t["update"]) / tot, "updates": self.n_updates}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ffm.training.bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="training/configs/case1.toml")
    p.add_argument("--steps", type=int, default=1200, help="timed env steps per setting (default 1200)")
    p.add_argument("--rounds", type=int, default=3, help="chunks per setting, interleaved (default 3)")
    p.add_argument("--no-compile", action="store_true", help="leave out the torch.compile settings")
    p.add_argument("--only", nargs="+", metavar="TEXT",
                   help="run only the settings whose name contains one of these (the baseline always runs)")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    cfg = config_mod.load(a.config)
    # a 512^3 probe first: where bf16 is emulated, the 2048^3 bf16 peak alone would take minutes
    bf16_ok, why_not = bf16_rows_possible(gemm_peak(torch.float32, 512), gemm_peak(torch.bfloat16, 512, reps=1))
    peak = {"fp32": gemm_peak(torch.float32), "bf16": gemm_peak(torch.bfloat16) if bf16_ok else float("nan")}
    flop = update_flop(h=tuple(cfg.agent.hidden_sizes), batch=cfg.agent.batch_size)
    print(f"bench-train: config {a.config}, training substep {cfg.env.max_substep * 1e3:g} ms, torch 1 thread, "
          f"{a.steps} timed env steps per setting in {a.rounds} interleaved rounds")
    print(f"GEMM peak (2048^3, one thread): fp32 {peak['fp32'] / 1e9:.0f} GFLOPS, bf16 {peak['bf16'] / 1e9:.0f} "
          f"GFLOPS; one update = {flop / 1e6:.1f} MFLOP", flush=True)
    settings = [s for s in SETTINGS if not (a.no_compile and s.compile) and (bf16_ok or s.gemm_dtype != "bf16")]
    if not bf16_ok:
        print(f"bench-train: {why_not}", flush=True)
    if a.only:
        settings = [settings[0]] + [s for s in settings[1:] if any(t in s.name for t in a.only)]
    runs = []
    for s in settings:
        t = time.perf_counter()
        runs.append(Run(cfg, s))
        print(f"  set up {s.name} ({time.perf_counter() - t:.1f} s, untimed)", flush=True)
    for _ in range(a.rounds):
        for r in runs:
            r.step_loop(max(1, a.steps // a.rounds // r.s.n_envs))
    head = f"{'setting':<58}{'faithful':>9}{'steps/s':>9}{'x base':>8}{'ms/upd':>8}{'env':>6}{'update':>8}" \
           f"{'other':>7}{'% peak':>8}"
    print(head)
    res = [(r.s, r.result()) for r in runs]
    base = res[0][1]["steps_per_s"]
    for s, r in res:
        frac = flop / (r["ms_per_update"] * 1e-3) / peak[s.gemm_dtype]
        print(f"{s.name:<58}{'yes' if s.paper_faithful else 'no':>9}{r['steps_per_s']:>9.0f}"
              f"{r['steps_per_s'] / base:>7.2f}x{r['ms_per_update']:>8.2f}{r['env']:>6.0%}{r['update']:>8.0%}"
              f"{r['overhead']:>7.0%}{frac:>8.0%}")
    faithful = max((x for x in res if x[0].paper_faithful), key=lambda x: x[1]["steps_per_s"])
    fastest = max((x for x in res if x[0].learns), key=lambda x: x[1]["steps_per_s"])
    top = max(res, key=lambda x: x[1]["steps_per_s"])
    if top is not fastest:
        print(f"(faster still, not yet shown to capture: {top[0].name}, {top[1]['steps_per_s']:.0f} steps/s)")
    for r in runs:
        r.learner.close()
    print(f"paper-faithful: {faithful[0].name}; fastest: {fastest[0].name}")
    y, z = faithful[1]["steps_per_s"], fastest[1]["steps_per_s"]
    print(f"bench-train: baseline {base:.0f} steps/s, paper-faithful {y:.0f} steps/s ({y / base:.2f}x), "
          f"fastest {z:.0f} steps/s ({z / base:.2f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
