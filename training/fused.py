"""The DDPG update of training/ddpg.py, fused: the same algorithm, fewer passes over memory.

    FusedDDPG(obs_dim, act_dim, cfg)         a DDPG whose update() is the fused one (cfg.update = "fused")

What is fused, against DDPG.update (autograd over nn.Modules, torch's Adam per parameter tensor):
  - each network's parameters live in ONE flat fp32 buffer; the nn.Module parameters are views into it, so
    the modules stay the source of the weights: act(), state_dict(), checkpoints (ffm_checkpoint) and the
    exporter see ordinary nn.Linear weights and do not change;
  - the backward is written by hand (three-layer MLPs: addmm forward, mm for the weight gradients written
    straight into a flat gradient buffer, ReLU masks by threshold_backward): no autograd graph, no
    .grad tensors to zero, and the actor's backward through the critic computes no critic weight gradients;
  - one fused Adam call per network (torch._fused_adam_ over the flat buffer, the kernel torch's
    Adam(fused=True) runs) and one lerp per network for the soft targets.

In fp32 (gemm_dtype = "fp32") every operation is the one autograd runs for the module update (addmm /
mm(grad.t(), x) / sum(0) / threshold_backward / tanh_backward / the same scalar order), so the fused update
gives the same parameters as DDPG.update: tests/training/test_fused.py holds them equal.

gemm_dtype = "bf16": the GEMMs run in bfloat16 (oneDNN's AMX kernels on this CPU) with fp32 master weights,
fp32 Adam state and fp32 gradients (the bf16 products are accumulated in fp32 inside the GEMM and cast to
fp32 as they are written into the flat gradient buffer); the TD target, the losses and the tanh derivative
are computed in fp32. Not bit-equal to fp32 (bf16 has an 8-bit mantissa): a numeric change, not an
algorithmic one.

compile = true: the two gradient computations (critic, actor) are torch.compile'd (inductor); measured in
`make bench-train` (docs/training.md "Training speed").

The optimizer state is kept in torch's Adam format for the module parameters (state_dict/load_state_dict
go through the DDPG's own torch.optim.Adam objects), so a resume file of the autograd update loads into the
fused one and back.
"""
from __future__ import annotations

import torch

from ffm.training.ddpg import DDPG, DDPGConfig

BETA1, BETA2, EPS = 0.9, 0.999, 1e-8   # torch.optim.Adam's defaults, as DDPG's adam() uses them
ALIGN = 16                              # floats: 64 bytes


class FlatNet:
    """One network's parameters in one flat fp32 buffer; the module's parameters become views into it."""

    def __init__(self, module: torch.nn.Module, trainable: bool, low_dtype=None):
        self.module = module
        self.params = list(module.parameters())
        # Each tensor starts on a 64-byte boundary (16 floats; the allocator aligns the buffer itself), as a
        # separately allocated parameter does: the GEMM kernels' results can depend on the alignment of their
        # operands (unaligned views gave last-bit differences after a few updates). The padding stays 0.
        self.slices, off = [], 0
        for p in self.params:
            self.slices.append((off, p.numel(), tuple(p.shape)))
            off += -(-p.numel() // ALIGN) * ALIGN
        self.flat = torch.zeros(off)
        for p, (o, n, s) in zip(self.params, self.slices):
            self.flat[o:o + n].copy_(p.detach().reshape(-1))
            p.data = self.flat[o:o + n].view(s)
        self.layers = self.views(self.flat)
        if trainable:
            self.grad = torch.zeros_like(self.flat)
            self.exp_avg = torch.zeros_like(self.flat)
            self.exp_avg_sq = torch.zeros_like(self.flat)
            self.step = torch.zeros((), dtype=torch.float32)
            self.grad_layers = self.views(self.grad)
            # Adam and the target lerp run over the per-tensor views (one fused call each): the CPU kernels
            # vectorize each tensor and treat its tail apart, so one call over the whole flat buffer rounds
            # the tails differently from torch's per-parameter Adam (last-bit differences after 2 updates).
            self.tensors = [t for l in self.layers for t in l]
            self.grad_tensors = [t for l in self.grad_layers for t in l]
            self.m_tensors = [t for l in self.views(self.exp_avg) for t in l]
            self.v_tensors = [t for l in self.views(self.exp_avg_sq) for t in l]
            self.steps = [self.step] * len(self.tensors)
        else:
            self.tensors = [t for l in self.layers for t in l]
        self.low = None
        if low_dtype is not None:
            self.low = torch.zeros(self.flat.numel(), dtype=low_dtype)
            self.low_layers = self.views(self.low)

    def views(self, buf):
        """[(W, b), ...] per layer: views of buf with the parameters' shapes."""
        v = [buf[o:o + n].view(s) for o, n, s in self.slices]
        return list(zip(v[0::2], v[1::2]))

    def check_bound(self):
        """The module's parameters still are views of the flat buffer (nobody replaced a .data)."""
        for p, (o, _, _) in zip(self.params, self.slices):
            if p.data_ptr() != self.flat[o:].data_ptr():
                raise RuntimeError("a parameter of the fused network was re-bound: its weights left the flat buffer")

    def refresh_low(self):
        self.low.copy_(self.flat)

    # torch.optim.Adam's state format, through the DDPG's own optimizer object
    def opt_state_dict(self, opt: torch.optim.Optimizer) -> dict:
        opt.state.clear()
        for p, (o, n, s) in zip(self.params, self.slices):
            opt.state[p] = {"step": self.step.clone(), "exp_avg": self.exp_avg[o:o + n].view(s).clone(),
                            "exp_avg_sq": self.exp_avg_sq[o:o + n].view(s).clone()}
        out = opt.state_dict()
        opt.state.clear()
        return out

    def opt_load_state_dict(self, opt: torch.optim.Optimizer, sd: dict):
        opt.load_state_dict(sd)
        steps = set()
        for p, (o, n, s) in zip(self.params, self.slices):
            st = opt.state.get(p)
            if not st:            # a fresh optimizer (no step taken yet)
                self.exp_avg[o:o + n].zero_()
                self.exp_avg_sq[o:o + n].zero_()
                steps.add(0.0)
                continue
            self.exp_avg[o:o + n].copy_(st["exp_avg"].reshape(-1))
            self.exp_avg_sq[o:o + n].copy_(st["exp_avg_sq"].reshape(-1))
            steps.add(float(st["step"]))
        if len(steps) != 1:
            raise ValueError(f"optimizer state has different step counts per parameter ({sorted(steps)}): "
                             "not one written by DDPG's Adam")
        self.step.fill_(steps.pop())
        opt.state.clear()


def _lin(x, W, b):
    return torch.addmm(b, x, W.t())     # what F.linear runs for a 2-D input with a bias


def _grads_into(gW, gb, d, x):
    """Weight and bias gradients of y = x W^T + b for upstream d, written into gW, gb: autograd's
    mm(grad.t(), input) and grad.sum(0) (addmm's backward for a column-major mat2)."""
    torch.mm(d.t(), x, out=gW)
    torch.sum(d, 0, out=gb)


def critic_grads(obs, act, rew, next_obs, done, gamma, mean, std, A_t, C_t, C, gC, low):
    """Critic TD loss and its gradients into gC (list of (gW, gb)). A_t, C_t: target actor and critic
    layers (bf16 copies when low), C: critic layers (bf16 when low), mean/std the normalization."""
    dt = C[0][0].dtype
    with torch.no_grad():
        nn_obs = (next_obs - mean) / std
        z = torch.relu(_lin(nn_obs.to(dt), *A_t[0]))
        z = torch.relu(_lin(z, *A_t[1]))
        a_next = torch.tanh(_lin(z, *A_t[2]))
        h = torch.relu(_lin(torch.cat([nn_obs.to(dt), a_next], dim=1), *C_t[0]))
        h = torch.relu(_lin(h, *C_t[1]))
        q_next = _lin(h, *C_t[2]).squeeze(1).float()
        y = rew + gamma * (1.0 - done) * q_next
        x1 = torch.cat([(obs - mean) / std, act], dim=1).to(dt)
        h1 = torch.relu(_lin(x1, *C[0]))
        h2 = torch.relu(_lin(h1, *C[1]))
        q = _lin(h2, *C[2]).squeeze(1).float()
        diff = q - y
        loss = (diff ** 2).mean()
        dq = ((2.0 * diff) * (1.0 / diff.numel())).unsqueeze(1).to(dt)      # pow and mean backward
        g3 = torch.mm(dq, C[2][0])
        if low:
            # bf16 GEMMs, fp32 gradient buffer: products in bf16, the cast on the way into gC
            gC[2][0].copy_(torch.mm(dq.t(), h2)); gC[2][1].copy_(dq.float().sum(0))
            d2 = torch.ops.aten.threshold_backward(g3, h2, 0)
            gC[1][0].copy_(torch.mm(d2.t(), h1)); gC[1][1].copy_(d2.float().sum(0))
            d1 = torch.ops.aten.threshold_backward(torch.mm(d2, C[1][0]), h1, 0)
            gC[0][0].copy_(torch.mm(d1.t(), x1)); gC[0][1].copy_(d1.float().sum(0))
        else:
            _grads_into(*gC[2], dq, h2)
            d2 = torch.ops.aten.threshold_backward(g3, h2, 0)
            _grads_into(*gC[1], d2, h1)
            d1 = torch.ops.aten.threshold_backward(torch.mm(d2, C[1][0]), h1, 0)
            _grads_into(*gC[0], d1, x1)
    return loss


def actor_grads(obs, mean_a, std_a, mean_c, std_c, A, C, gA, low):
    """-mean Q(s, mu(s)) and the actor's gradients into gA; the critic C only passes the action gradient."""
    dt = A[0][0].dtype
    with torch.no_grad():
        x = ((obs - mean_a) / std_a).to(dt)
        z1 = torch.relu(_lin(x, *A[0]))
        z2 = torch.relu(_lin(z1, *A[1]))
        a = torch.tanh(_lin(z2, *A[2]).float())
        xc = torch.cat([(obs - mean_c) / std_c, a], dim=1).to(dt)
        h1 = torch.relu(_lin(xc, *C[0]))
        h2 = torch.relu(_lin(h1, *C[1]))
        q = _lin(h2, *C[2]).squeeze(1).float()
        loss = -q.mean()
        n = q.numel()
        dq = torch.full((n, 1), -1.0 / n, dtype=torch.float32).to(dt)       # neg and mean backward
        d2 = torch.ops.aten.threshold_backward(torch.mm(dq, C[2][0]), h2, 0)
        d1 = torch.ops.aten.threshold_backward(torch.mm(d2, C[1][0]), h1, 0)
        dx = torch.mm(d1, C[0][0])
        da = dx[:, dx.shape[1] - a.shape[1]:].float()
        du3 = torch.ops.aten.tanh_backward(da, a).to(dt)
        if low:
            gA[2][0].copy_(torch.mm(du3.t(), z2)); gA[2][1].copy_(du3.float().sum(0))
            dz2 = torch.ops.aten.threshold_backward(torch.mm(du3, A[2][0]), z2, 0)
            gA[1][0].copy_(torch.mm(dz2.t(), z1)); gA[1][1].copy_(dz2.float().sum(0))
            dz1 = torch.ops.aten.threshold_backward(torch.mm(dz2, A[1][0]), z1, 0)
            gA[0][0].copy_(torch.mm(dz1.t(), x)); gA[0][1].copy_(dz1.float().sum(0))
        else:
            _grads_into(*gA[2], du3, z2)
            dz2 = torch.ops.aten.threshold_backward(torch.mm(du3, A[2][0]), z2, 0)
            _grads_into(*gA[1], dz2, z1)
            dz1 = torch.ops.aten.threshold_backward(torch.mm(dz2, A[1][0]), z1, 0)
            _grads_into(*gA[0], dz1, x)
    return loss


def adam_step(net: FlatNet, lr: float):
    """torch.optim.Adam(fused=True).step() on the one flat buffer."""
    net.step.add_(1)
    torch._fused_adam_(net.tensors, net.grad_tensors, net.m_tensors, net.v_tensors, [], net.steps, amsgrad=False,
                       lr=lr, beta1=BETA1, beta2=BETA2, weight_decay=0.0, eps=EPS, maximize=False,
                       grad_scale=None, found_inf=None)


class FusedDDPG(DDPG):
    """DDPG (training/ddpg.py) with the fused update. Same construction (same RNG draws: same initial
    weights for the same torch seed), same act(), same state_dict format."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: DDPGConfig):
        super().__init__(obs_dim, act_dim, cfg)
        if cfg.anchor_weight != 0.0:
            raise ValueError("the fused update has no anchor term: use agent.update = \"autograd\" with anchor_weight")
        self.low = cfg.gemm_dtype == "bf16"
        ld = torch.bfloat16 if self.low else None
        self.f_actor = FlatNet(self.actor, True, ld)
        self.f_critic = FlatNet(self.critic, True, ld)
        self.f_actor_t = FlatNet(self.actor_target, False, ld)
        self.f_critic_t = FlatNet(self.critic_target, False, ld)
        self._critic_grads, self._actor_grads = critic_grads, actor_grads
        if cfg.compile:
            self._critic_grads = torch.compile(critic_grads, dynamic=False, fullgraph=True)
            self._actor_grads = torch.compile(actor_grads, dynamic=False, fullgraph=True)

    def flat_nets(self):
        return (self.f_actor, self.f_critic, self.f_actor_t, self.f_critic_t)

    def _layers(self, net: FlatNet):
        return net.low_layers if self.low else net.layers

    def update(self, batch) -> dict:
        obs, act, rew, next_obs, done = batch
        c = self.cfg
        fa, fc, fat, fct = self.flat_nets()
        if self.low:
            for f in (fat, fct, fc):
                f.refresh_low()
        critic_loss = self._critic_grads(obs, act, rew, next_obs, done, c.gamma, self.critic.obs_mean,
                                         self.critic.obs_std, self._layers(fat), self._layers(fct),
                                         self._layers(fc), fc.grad_layers, self.low)
        adam_step(fc, c.critic_lr)
        if self.updates < c.critic_warmup_updates:
            torch._foreach_lerp_(fct.tensors, fc.tensors, c.tau)
            self.updates += 1
            return {"critic_loss": critic_loss.item(), "actor_loss": float("nan")}
        if self.low:
            fa.refresh_low()
            fc.refresh_low()      # the actor ascends the critic just updated, as in DDPG.update
        actor_loss = self._actor_grads(obs, self.actor.obs_mean, self.actor.obs_std, self.critic.obs_mean,
                                       self.critic.obs_std, self._layers(fa), self._layers(fc), fa.grad_layers,
                                       self.low)
        adam_step(fa, c.actor_lr)
        torch._foreach_lerp_(fat.tensors, fa.tensors, c.tau)
        torch._foreach_lerp_(fct.tensors, fc.tensors, c.tau)
        self.updates += 1
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item()}

    def state_dict(self) -> dict:
        for f in self.flat_nets():
            f.check_bound()
        out = {k: {n: t.detach().clone() for n, t in v.state_dict().items()} for k, v in self.networks().items()}
        out.update(actor_opt=self.f_actor.opt_state_dict(self.actor_opt),
                   critic_opt=self.f_critic.opt_state_dict(self.critic_opt), updates=self.updates)
        return out

    def load_state_dict(self, s: dict):
        for k, net in self.networks().items():
            net.load_state_dict(s[k])        # copies into the flat buffers (the parameters are views)
        for f in self.flat_nets():
            f.check_bound()
        self.f_actor.opt_load_state_dict(self.actor_opt, s["actor_opt"])
        self.f_critic.opt_load_state_dict(self.critic_opt, s["critic_opt"])
        self.updates = s["updates"]
        if "anchor" in s:
            raise ValueError("resume file has an anchor actor: the fused update has none (agent.update = \"autograd\")")


def make_agent(algo: str, obs_dim: int, act_dim: int, cfg: DDPGConfig):
    """The agent a config asks for: DDPG (autograd), FusedDDPG (agent.update = "fused"), GraphDDPG
    (agent.update = "graph", training/stacked.py) or TD3."""
    if algo == "td3":
        if cfg.update != "autograd":
            raise ValueError(f"agent.update = \"{cfg.update}\" is DDPG only (TD3 keeps the autograd update)")
        from ffm.training.td3 import TD3
        return TD3(obs_dim, act_dim, cfg)
    if cfg.update in ("graph", "native"):
        from ffm.training.stacked import GraphDDPG
        return GraphDDPG(obs_dim, act_dim, cfg)
    return FusedDDPG(obs_dim, act_dim, cfg) if cfg.update == "fused" else DDPG(obs_dim, act_dim, cfg)
