"""The whole DDPG update as ONE compiled graph, for K learners stacked into batched GEMMs (agent.update = "graph").

    StackedDDPG(obs_dim, act_dim, cfg, k)   K independent DDPG learners (K seeds), one update call for all
    GraphDDPG(obs_dim, act_dim, cfg)        K = 1: a DDPG (same act(), state_dict, checkpoints) for train.py

One update of all K learners is one function: the critic's TD step (target actor and critic forward,
critic forward, the backward by hand), the critic's Adam, the actor step against the JUST-UPDATED critic
(Table 3's order, as DDPG.update), the actor's Adam, both soft target updates, and the refresh of the bf16
weight copies the next update's GEMMs read. torch.compile(fullgraph=True) turns it into one graph
(inductor's C++ backend fuses the elementwise work: normalization, ReLU masks, tanh', the TD error, Adam, the
target lerp and the bf16 casts run as a few loops over the flat buffers; the GEMMs are oneDNN calls).
There is no per-op Python dispatch, no per-tensor Adam call, no cast pass of its own.

Layout: each network's parameters for all K learners live in one flat fp32 buffer of shape (K, N), each
tensor at a 16-float boundary (the padding stays 0: its gradient is 0, so Adam leaves it 0). Learner k's
nn.Modules (actor, critic and their targets: ffm_checkpoint.Actor and ddpg.Critic) are views of row k, so
act(), checkpoints, the exporter and resume files of learner k are those of a plain DDPG. Adam's state (m,
v) is kept flat too, and handed out in torch.optim.Adam's format (a resume file of any update loads into any
other: autograd, fused, graph).

Learner k is exactly the learner it would be alone, given its batches: every operation of the graph is
batched over k (bmm over (K, ., .) weights, reductions over the batch axis only), no value crosses rows. In
fp32 (gemm_dtype = "fp32") tests/training/test_stacked.py holds a stacked K = 2 update's row k equal to the
K = 1 update of the same learner, and the K = 1 graph update near the autograd update (not bit-equal: the
compiled Adam and the fused casts round differently from torch's kernels; the bound is stated there).

gemm_dtype = "bf16": GEMM operands are the bf16 copies (cached: written by the update pass that changed the
fp32 master, never cast at use), products accumulate in fp32 inside oneDNN, the TD target, losses, tanh'
and all of Adam in fp32. The layers with few outputs (the actor's 6, on its fp32 masters; the critic's 1, on
its bf16 copy) are fp32 products and sums, not GEMMs: a oneDNN call took 34-46 us inside the update against 10-14 us of
oneDNN exec there (docs/training.md "Training speed", session 6, has the profile).
"""
from __future__ import annotations

import copy
import functools

import numpy as np
import torch
import torch.nn.functional as F

from ffm.export import ffm_checkpoint
from ffm.training.ddpg import Critic, DDPGConfig, adam, init_final_layer

BETA1, BETA2, EPS = 0.9, 0.999, 1e-8   # torch.optim.Adam's defaults
ALIGN = 16                              # floats: 64 bytes
# inductor options of the compiled update: the C++ wrapper calls the ~40 kernels and GEMMs of one update
# without the Python wrapper's per-call work (docs/training.md "Training speed", session 6)
COMPILE_OPTIONS = {"cpp_wrapper": True}


def layout(module: torch.nn.Module):
    """[(offset, numel, shape)] of the module's parameters in a flat row, each at a 16-float boundary; the
    row length."""
    out, off = [], 0
    for p in module.parameters():
        out.append((off, p.numel(), tuple(p.shape)))
        off += -(-p.numel() // ALIGN) * ALIGN
    return out, off


def _views(flat, sl):
    """[(W, b), ...] of a (K, N) buffer: (K, *shape) views per tensor."""
    k = flat.shape[0]
    v = [flat[:, o:o + n].view(k, *s) for o, n, s in sl]
    return list(zip(v[0::2], v[1::2]))


def _lin(x, W, b):
    """(K, B, in) @ (K, out, in)^T + b: one batched GEMM for the K learners. The bias is added after the GEMM,
    not by baddbmm: compiled, the add fuses into the ReLU/cast loop that reads the product anyway, where
    baddbmm first copies the broadcast bias into the output (one more pass) and hands oneDNN a sum post-op."""
    return torch.bmm(x, W.transpose(1, 2)) + b.unsqueeze(1)


def _small_out(x, W, b):
    """A layer with few outputs (the actor's 6), (K, B, in) -> (K, B, out), in fp32 as products and sums over
    the last axis: a oneDNN call took 34-46 us inside the update here (10-14 us of oneDNN exec), and
    compiled this is one vectorized reduction loop. Row-wise, so every learner's row is the same whatever K."""
    prod = (x.float().unsqueeze(2) * W.float().unsqueeze(1)).sum(3)
    return prod if isinstance(b, float) else prod + b.float().unsqueeze(1)


def _small_in(g, W):
    """(K, B, out) @ (K, out, in) for a small out (the input gradient through a 6-output layer): a sum of
    out outer products, fp32, one pointwise-and-reduce loop compiled (no oneDNN call)."""
    return (g.float().unsqueeze(3) * W.float().unsqueeze(1)).sum(2)


def _small_wgrad(g, x):
    """(K, out, B) @ (K, B, in) for a small out (a 6-output layer's weight gradient), fp32 as a reduction over
    the batch axis: (K, out, in)."""
    return (g.float().unsqueeze(3) * x.float().unsqueeze(2)).sum(1)


def _lin1(x, W, b):
    """The critic's one-output layer, (K, B, in) -> (K, B), as a product and a sum over the last axis in fp32:
    as a GEMM it is a matrix-vector product, which MKL computes differently for one learner and for several
    (row 0 of a K = 2 baddbmm differs in the last bits from the K = 1 one); this way every row is the same
    reduction whatever K."""
    return (x.float() * W.float()).sum(2) + b


def _flatten(pieces, sl, n_row):
    """Per-tensor (K, *shape) gradients -> one (K, N) row with the layout's zero padding."""
    k = pieces[0].shape[0]
    parts = []
    for g, (o, n, _) in zip(pieces, sl):
        pad = (-(-n // ALIGN) * ALIGN) - n
        parts.append(F.pad(g.reshape(k, n).float(), (0, pad)))
    return torch.cat(parts, dim=1)


def adam_scalars(step: float, lr: float):
    """Adam's step size lr / (1 - beta1^t) and sqrt(1 - beta2^t) for step t, in float64 (Python floats, as
    torch.optim.Adam computes its bias corrections: in fp32, 1 - 0.999 carries a relative error of 5e-5 by
    cancellation, and Adam's step inherits it), handed to the update as fp32 0-d tensors: computed inside
    the compiled graph they were fused into the Adam loop and evaluated (two pow, a sqrt) per vector."""
    return (torch.tensor(lr / (1.0 - BETA1 ** step), dtype=torch.float32),
            torch.tensor((1.0 - BETA2 ** step) ** 0.5, dtype=torch.float32))


def _adam(p, m, v, g, step_size, bc2_sqrt):
    """Adam (torch.optim.Adam's math, bias-corrected, eps outside the sqrt) on flat buffers; returns new p, m, v.
    step_size, bc2_sqrt: adam_scalars() of this step."""
    m_new = m + (1.0 - BETA1) * (g - m)
    v_new = v * BETA2 + (1.0 - BETA2) * g * g
    denom = v_new.sqrt() / bc2_sqrt + EPS
    return p - step_size * m_new / denom, m_new, v_new


def make_update(sl_a, n_a, sl_c, n_c, obs_dim, gamma, tau, low_dtype, actor_step=True, pre_tanh_l2=0.0):
    """The update of K stacked learners as one function (mutates its buffers); compile it once per process.
    low_dtype None: GEMMs on the fp32 masters; torch.bfloat16: on the cached bf16 copies. pre_tanh_l2 > 0 adds
    pre_tanh_l2 * mean over the batch and the joints of the actor's pre-tanh output squared to the actor's
    loss (DDPGConfig.pre_tanh_l2); 0 leaves the graph as it was."""

    def update(obs, act, rew, next_obs, done, mean_a, std_a, mean_c, std_c, adam_a, adam_c,
               Pa, Pc, Pat, Pct, Ma, Va, Mc, Vc, La, Lc, Lat, Lct):
        # adam_a, adam_c: adam_scalars() of the actor's and the critic's coming step (the steps differ by the
        # critic warm-up); rows of Pa..Lct: the K learners
        dt = low_dtype if low_dtype is not None else torch.float32
        src = (La, Lc, Lat, Lct) if low_dtype is not None else (Pa, Pc, Pat, Pct)
        A, C, At, Ct = _views(src[0], sl_a), _views(src[1], sl_c), _views(src[2], sl_a), _views(src[3], sl_c)
        A32, At32 = _views(Pa, sl_a), _views(Pat, sl_a)      # fp32 masters: the actor's small output layer
        bsz = obs.shape[1]
        # --- critic: one TD step towards y = r + gamma (1 - done) Q'(s', mu'(s'))
        z = torch.relu(_lin(((next_obs - mean_a) / std_a).to(dt), *At[0]))
        z = torch.relu(_lin(z, *At[1]))
        a_next = torch.tanh(_small_out(z, *At32[2]))
        h = torch.relu(_lin(torch.cat([((next_obs - mean_c) / std_c).to(dt), a_next.to(dt)], dim=2), *Ct[0]))
        h = torch.relu(_lin(h, *Ct[1]))
        y = rew + gamma * (1.0 - done) * _lin1(h, *Ct[2])
        x1 = torch.cat([(obs - mean_c) / std_c, act], dim=2).to(dt)
        h1 = torch.relu(_lin(x1, *C[0]))
        h2 = torch.relu(_lin(h1, *C[1]))
        diff = _lin1(h2, *C[2]) - y
        critic_loss = (diff * diff).mean(1)
        dq = (diff * (2.0 / bsz)).unsqueeze(2)                                      # (K, B, 1) fp32
        d2 = torch.where(h2 > 0, dq * C[2][0].float(), 0.0).to(dt)                  # outer product
        d1 = torch.where(h1 > 0, torch.bmm(d2, C[1][0]), 0.0).to(dt)
        # weight gradients: the first layer's as (x^T d)^T, so no transposed copy of d is made for oneDNN
        gc = [torch.bmm(x1.transpose(1, 2), d1).transpose(1, 2), d1.float().sum(1),
              torch.bmm(d2.transpose(1, 2), h1), d2.float().sum(1), (dq * h2.float()).sum(1, keepdim=True),
              dq.sum(1)]
        Pc_new, Mc_new, Vc_new = _adam(Pc, Mc, Vc, _flatten(gc, sl_c, n_c), *adam_c)
        Pc.copy_(Pc_new), Mc.copy_(Mc_new), Vc.copy_(Vc_new)
        if not actor_step:     # critic warm-up: the actor and its target are held, the critic's target follows
            Pct_new = Pct + tau * (Pc_new - Pct)
            Pct.copy_(Pct_new)
            if low_dtype is not None:
                Lc.copy_(Pc_new.to(dt)), Lct.copy_(Pct_new.to(dt))
            return critic_loss, torch.full_like(critic_loss, float("nan"))
        Lc_new = Pc_new.to(dt)
        if low_dtype is not None:
            Lc.copy_(Lc_new)
        # the actor ascends the critic just updated (Table 3): in bf16 its cached copy, just written
        Cn = _views(Lc if low_dtype is not None else Lc_new, sl_c)
        # --- actor: ascend Q(s, mu(s)); the critic only passes the action gradient (no critic weight grads)
        x = ((obs - mean_a) / std_a).to(dt)
        z1 = torch.relu(_lin(x, *A[0]))
        z2 = torch.relu(_lin(z1, *A[1]))
        u3 = _small_out(z2, *A32[2])                                                 # pre-tanh, fp32
        a = torch.tanh(u3)
        xc = torch.cat([(obs - mean_c) / std_c, a], dim=2).to(dt)
        g1 = torch.relu(_lin(xc, *Cn[0]))
        g2 = torch.relu(_lin(g1, *Cn[1]))
        actor_loss = -_lin1(g2, *Cn[2]).mean(1)
        if pre_tanh_l2 > 0.0:
            actor_loss = actor_loss + pre_tanh_l2 * (u3 * u3).mean((1, 2))
        # d(-mean q)/dq = -1/B for every sample: the first backward GEMM is an outer product
        e2 = torch.where(g2 > 0, (-1.0 / bsz) * Cn[2][0].float(), 0.0).to(dt)      # (K, B, 300)
        e1 = torch.where(g1 > 0, torch.bmm(e2, Cn[1][0]), 0.0).to(dt)
        # the input gradient over all 49 columns, the action columns kept: one GEMM on the contiguous weight
        # (as a reduction over the 6 strided columns inductor's loop cost 0.9 ms; the 6-column GEMM needs a copy)
        da = torch.bmm(e1, Cn[0][0])[:, :, obs_dim:].float()
        du3 = da * (1.0 - a * a)                                                     # fp32
        if pre_tanh_l2 > 0.0:        # d/du of pre_tanh_l2 * mean_{b,j} u^2
            du3 = du3 + (2.0 * pre_tanh_l2 / (bsz * u3.shape[2])) * u3
        dz2 = torch.where(z2 > 0, _small_in(du3, A32[2][0]), 0.0).to(dt)
        dz1 = torch.where(z1 > 0, torch.bmm(dz2, A[1][0]), 0.0).to(dt)
        ga = [torch.bmm(x.transpose(1, 2), dz1).transpose(1, 2), dz1.float().sum(1),
              torch.bmm(dz2.transpose(1, 2), z1), dz2.float().sum(1), _small_wgrad(du3, z2), du3.sum(1)]
        Pa_new, Ma_new, Va_new = _adam(Pa, Ma, Va, _flatten(ga, sl_a, n_a), *adam_a)
        Pat_new = Pat + tau * (Pa_new - Pat)
        Pct_new = Pct + tau * (Pc_new - Pct)
        Pa.copy_(Pa_new), Ma.copy_(Ma_new), Va.copy_(Va_new), Pat.copy_(Pat_new), Pct.copy_(Pct_new)
        if low_dtype is not None:
            La.copy_(Pa_new.to(dt)), Lat.copy_(Pat_new.to(dt)), Lct.copy_(Pct_new.to(dt))
        return critic_loss, actor_loss

    return update


class StackedDDPG:
    """K DDPG learners (one per seed) updated together; learner k's networks are ordinary modules
    (self.learners[k].actor, ...) viewing row k of the flat buffers. update(batches): one batch per learner,
    stacked along a new first axis."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: DDPGConfig, k: int, seeds=None):
        """seeds: torch seed of each learner's initial weights (torch.manual_seed(seed) then the DDPG
        construction order: the same initial weights a single-seed DDPG of that seed gets); None: draw them
        from the current torch RNG in turn (what GraphDDPG does for K = 1)."""
        if cfg.anchor_weight != 0.0:
            raise ValueError("the graph update has no anchor term: use agent.update = \"autograd\" with anchor_weight")
        if k < 1:
            raise ValueError(f"k = {k}: need at least one learner")
        self.cfg, self.k, self.obs_dim, self.act_dim = cfg, k, obs_dim, act_dim
        hidden = tuple(cfg.hidden_sizes)
        self.learners = []
        for i in range(k):
            if seeds is not None:
                torch.manual_seed(int(seeds[i]))
            self.learners.append(_Learner(obs_dim, act_dim, hidden, cfg))
        l0 = self.learners[0]
        self.sl_a, self.n_a = layout(l0.actor)
        self.sl_c, self.n_c = layout(l0.critic)
        self.low_dtype = torch.bfloat16 if cfg.gemm_dtype == "bf16" else None
        f = lambda n: torch.zeros(k, n)  # noqa: E731
        self.P = {"actor": f(self.n_a), "critic": f(self.n_c), "actor_target": f(self.n_a),
                  "critic_target": f(self.n_c)}
        self.M = {"actor": f(self.n_a), "critic": f(self.n_c)}
        self.V = {"actor": f(self.n_a), "critic": f(self.n_c)}
        ld = self.low_dtype or torch.float32
        self.L = {n: torch.zeros(k, p.shape[1], dtype=ld) for n, p in self.P.items()} if self.low_dtype \
            else {n: torch.zeros(1, 1) for n in self.P}
        self.mean_a, self.std_a = torch.zeros(k, 1, obs_dim), torch.ones(k, 1, obs_dim)
        self.mean_c, self.std_c = torch.zeros(k, 1, obs_dim), torch.ones(k, 1, obs_dim)
        for i, lr in enumerate(self.learners):
            for name, net in lr.networks().items():
                self._bind(net, self.P[name][i], self.sl_a if "actor" in name else self.sl_c)
        self.steps = {"actor": torch.zeros((), dtype=torch.float64), "critic": torch.zeros((), dtype=torch.float64)}
        self.updates = 0
        self.refresh_low()
        args = (self.sl_a, self.n_a, self.sl_c, self.n_c, obs_dim, cfg.gamma, cfg.tau, self.low_dtype)
        if cfg.update == "native":       # the same function, computed by libffm_update.so (training/native_update.py)
            from ffm.training.native_update import NativeUpdate
            native = NativeUpdate(self.sl_a, self.n_a, self.sl_c, self.n_c, obs_dim, act_dim, hidden, cfg.gamma,
                                  cfg.tau, self.low_dtype, cfg.pre_tanh_l2, threads=cfg.update_threads)
            self._fn = {s: functools.partial(native, s) for s in (True, False)}
        else:
            self._fn = {s: make_update(*args, actor_step=s, pre_tanh_l2=cfg.pre_tanh_l2) for s in (True, False)}
        if cfg.compile and cfg.update != "native":
            self._fn = {s: torch.compile(fn, dynamic=False, fullgraph=True, options=dict(COMPILE_OPTIONS))
                        for s, fn in self._fn.items()}

    @staticmethod
    def _bind(net, row, sl):
        with torch.no_grad():
            for p, (o, n, s) in zip(net.parameters(), sl):
                row[o:o + n].copy_(p.detach().reshape(-1))
                p.data = row[o:o + n].view(s)

    def check_bound(self):
        for i, lr in enumerate(self.learners):
            for name, net in lr.networks().items():
                sl = self.sl_a if "actor" in name else self.sl_c
                for p, (o, _, _) in zip(net.parameters(), sl):
                    if p.data_ptr() != self.P[name][i, o:].data_ptr():
                        raise RuntimeError(f"learner {i} {name}: a parameter was re-bound: its weights left the "
                                           "stacked buffer")

    def refresh_low(self):
        """bf16 copies <- fp32 masters (after anything but the update changed the weights)."""
        if self.low_dtype is not None:
            for n, p in self.P.items():
                self.L[n].copy_(p)

    def sync_normalization(self):
        """The stacked normalization <- each learner's actor/critic buffers (after set_normalization)."""
        for i, lr in enumerate(self.learners):
            self.mean_a[i, 0].copy_(lr.actor.obs_mean), self.std_a[i, 0].copy_(lr.actor.obs_std)
            self.mean_c[i, 0].copy_(lr.critic.obs_mean), self.std_c[i, 0].copy_(lr.critic.obs_std)

    def update(self, batch) -> dict:
        """batch: (obs (K, B, obs_dim), act (K, B, act_dim), rew (K, B), next_obs, done): learner k's batch
        in row k. Returns the losses, (K,) tensors."""
        c = self.cfg
        actor = self.updates >= c.critic_warmup_updates
        adam_a = adam_scalars(float(self.steps["actor"]) + 1.0, c.actor_lr)
        adam_c = adam_scalars(float(self.steps["critic"]) + 1.0, c.critic_lr)
        closs, aloss = self._fn[actor](*batch, self.mean_a, self.std_a, self.mean_c, self.std_c, adam_a, adam_c,
                                       self.P["actor"], self.P["critic"], self.P["actor_target"],
                                       self.P["critic_target"], self.M["actor"], self.V["actor"], self.M["critic"],
                                       self.V["critic"], self.L["actor"], self.L["critic"], self.L["actor_target"],
                                       self.L["critic_target"])
        self.steps["critic"] += 1.0
        if actor:
            self.steps["actor"] += 1.0
        self.updates += 1
        return {"critic_loss": closs, "actor_loss": aloss}

    def prepare_updates(self, batches):
        """agent.update = "native" only (else None): len(batches) updates laid out now, in this thread, and run
        by the returned function in one library call (training/collect.py runs it in the learner thread).
        The update counters advance now; nothing may read or write the learners until the function has run.
        The same updates as calling update() on each batch in turn."""
        if self.cfg.update != "native":
            return None
        c = self.cfg
        flags, adams_a, adams_c = [], [], []
        for _ in batches:
            actor = self.updates >= c.critic_warmup_updates
            flags.append(actor)
            adams_a.append(adam_scalars(float(self.steps["actor"]) + 1.0, c.actor_lr))
            adams_c.append(adam_scalars(float(self.steps["critic"]) + 1.0, c.critic_lr))
            self.steps["critic"] += 1.0
            if actor:
                self.steps["actor"] += 1.0
            self.updates += 1
        native = self._fn[True].func
        P, M, V, L = self.P, self.M, self.V, self.L
        run = native.prepare(flags, adams_a, adams_c, batches, (self.mean_a, self.std_a, self.mean_c, self.std_c),
                             (P["actor"], P["critic"], P["actor_target"], P["critic_target"], M["actor"], V["actor"],
                              M["critic"], V["critic"], L["actor"], L["critic"], L["actor_target"], L["critic_target"]))

        def finish():
            closs, aloss = run()
            return {"critic_loss": closs, "actor_loss": aloss}
        return finish

    # --- learner k in torch.optim.Adam's state format (resume files of any update cross)
    def opt_state_dict(self, i: int, name: str) -> dict:
        lr = self.learners[i]
        opt, net = (lr.actor_opt, lr.actor) if name == "actor" else (lr.critic_opt, lr.critic)
        sl = self.sl_a if name == "actor" else self.sl_c
        opt.state.clear()
        if float(self.steps[name]) > 0:
            for p, (o, n, s) in zip(net.parameters(), sl):
                opt.state[p] = {"step": self.steps[name].float(), "exp_avg": self.M[name][i, o:o + n].view(s).clone(),
                                "exp_avg_sq": self.V[name][i, o:o + n].view(s).clone()}
        out = opt.state_dict()
        opt.state.clear()
        return out

    def opt_load_state_dict(self, i: int, name: str, sd: dict) -> float:
        lr = self.learners[i]
        opt, net = (lr.actor_opt, lr.actor) if name == "actor" else (lr.critic_opt, lr.critic)
        sl = self.sl_a if name == "actor" else self.sl_c
        opt.load_state_dict(sd)
        steps = set()
        for p, (o, n, s) in zip(net.parameters(), sl):
            st = opt.state.get(p)
            if not st:
                self.M[name][i, o:o + n].zero_(), self.V[name][i, o:o + n].zero_()
                steps.add(0.0)
                continue
            self.M[name][i, o:o + n].copy_(st["exp_avg"].reshape(-1))
            self.V[name][i, o:o + n].copy_(st["exp_avg_sq"].reshape(-1))
            steps.add(float(st["step"]))
        opt.state.clear()
        if len(steps) != 1:
            raise ValueError(f"optimizer state has different step counts per parameter ({sorted(steps)}): "
                             "not one written by DDPG's Adam")
        return steps.pop()

    def learner_state_dict(self, i: int) -> dict:
        self.check_bound()
        lr = self.learners[i]
        out = {k: {n: t.detach().clone() for n, t in v.state_dict().items()} for k, v in lr.networks().items()}
        out.update(actor_opt=self.opt_state_dict(i, "actor"), critic_opt=self.opt_state_dict(i, "critic"),
                   updates=self.updates)
        return out

    def load_learner_state_dict(self, i: int, s: dict):
        """Learner i <- a DDPG state_dict (any update's). All learners share the update count (they step
        together): a state whose count differs from the others' is refused once all are loaded (check_steps)."""
        if "anchor" in s:
            raise ValueError("resume file has an anchor actor: the graph update has none (agent.update = \"autograd\")")
        lr = self.learners[i]
        for k, net in lr.networks().items():
            net.load_state_dict(s[k])          # copies into row i (the parameters are views)
        self.check_bound()
        sa = self.opt_load_state_dict(i, "actor", s["actor_opt"])
        sc = self.opt_load_state_dict(i, "critic", s["critic_opt"])
        if sc != float(s["updates"]) or sa > sc:
            raise ValueError(f"learner {i}: optimizer steps (critic {sc:g}, actor {sa:g}) do not match updates = "
                             f"{s['updates']}: not a state of the DDPG update")
        if i > 0 and (sa, sc) != (float(self.steps["actor"]), float(self.steps["critic"])):
            raise ValueError(f"learner {i}: {sc:g} updates, learner 0 has {float(self.steps['critic']):g}: "
                             "stacked learners update together")
        self.steps["actor"].fill_(sa), self.steps["critic"].fill_(sc)
        self.updates = int(s["updates"])
        self.sync_normalization()
        self.refresh_low()


class _Learner:
    """One learner's modules, built in DDPG.__init__'s order (same RNG draws: same initial weights)."""

    def __init__(self, obs_dim, act_dim, hidden, cfg):
        self.actor = ffm_checkpoint.Actor(obs_dim, hidden, act_dim)
        self.critic = Critic(obs_dim, act_dim, hidden)
        init_final_layer(self.actor.l3, cfg.init_final_layer)
        init_final_layer(self.critic.l3, cfg.init_final_layer)
        self.actor_target = copy.deepcopy(self.actor)
        self.critic_target = copy.deepcopy(self.critic)
        # torch.optim.Adam objects only as the format of the optimizer state (never stepped)
        self.actor_opt = adam(self.actor.parameters(), cfg.actor_lr)
        self.critic_opt = adam(self.critic.parameters(), cfg.critic_lr)

    def networks(self) -> dict:
        return {"actor": self.actor, "critic": self.critic, "actor_target": self.actor_target,
                "critic_target": self.critic_target}

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions of this learner's actor (DDPG.act)."""
        return self.actor(torch.from_numpy(np.asarray(obs, np.float32))).numpy()


class GraphDDPG:
    """DDPG with the one-graph update (agent.update = "graph"): StackedDDPG with K = 1, behind DDPG's interface
    (actor, critic, networks(), set_normalization, act, update(batch) on a (B, ...) batch, state_dict)."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: DDPGConfig):
        self.cfg = cfg
        self.stack = StackedDDPG(obs_dim, act_dim, cfg, 1)
        lr = self.stack.learners[0]
        self.actor, self.critic = lr.actor, lr.critic
        self.actor_target, self.critic_target = lr.actor_target, lr.critic_target
        self.anchor = None

    @property
    def updates(self) -> int:
        return self.stack.updates

    def networks(self) -> dict:
        return self.stack.learners[0].networks()

    def set_anchor(self):
        """train.py --init-actor loaded weights into the modules: the bf16 copies follow (anchor_weight is 0
        here, DDPGConfig.check refuses the graph update with an anchor)."""
        self.stack.refresh_low()

    def set_normalization(self, mean: np.ndarray, std: np.ndarray):
        m, s = torch.as_tensor(mean, dtype=torch.float32), torch.as_tensor(std, dtype=torch.float32)
        for net in self.networks().values():
            net.obs_mean.copy_(m)
            net.obs_std.copy_(s)
        self.stack.sync_normalization()
        self.stack.refresh_low()

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.actor(torch.from_numpy(np.asarray(obs, np.float32))).numpy()

    def update(self, batch) -> dict:
        out = self.stack.update(tuple(t.unsqueeze(0) for t in batch))
        return {"critic_loss": out["critic_loss"].item(), "actor_loss": out["actor_loss"].item()}

    def prepare_updates(self, batches):
        """StackedDDPG.prepare_updates on (B, ...) batches; the function returns update()'s dict of floats."""
        run = self.stack.prepare_updates([tuple(t.unsqueeze(0) for t in b) for b in batches])
        if run is None:
            return None

        def finish():
            out = run()
            return {"critic_loss": out["critic_loss"].item(), "actor_loss": out["actor_loss"].item()}
        return finish

    def state_dict(self) -> dict:
        return self.stack.learner_state_dict(0)

    def load_state_dict(self, s: dict):
        self.stack.load_learner_state_dict(0, s)
