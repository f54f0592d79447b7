"""Learning beside collection: the updates owed after an environment step run in a second thread while the
simulators take the next step (agent.overlap_updates), so the learner and the simulators each hold a core.

    learner = Learner(agent, buffer, batch_size, overlap)
    action = learner.act(obs)            # the behaviour actor
    ... env.step(action); buffer.add(...)
    learner.settle()                     # wait for the updates in flight, refresh the behaviour actor
    learner.run(n)                       # draw n batches now, update (inline, or in the thread)
    learner.settle()                     # before anything reads or writes the agent (checkpoint, eval)

What changes against the serial loop (overlap = False, which is exactly train.py's order): nothing in the
learner. The updates are the same updates on the same batches, drawn from the buffer at the same moment
(after the step's transitions were added), in the same order. Only the behaviour policy lags: the actions
of step t+1 come from the actor as it was before step t's updates (a copy, refreshed at every settle()),
because those updates are still running while step t+1 is simulated. The lag is one vector step (n_envs
updates at UTD 1): the "actor weights refreshed every few updates" of asynchronous collectors, but
deterministic: no timing decides which weights act, so a run and its --resume give the same actor bit for
bit (tests/training/test_fused.py). torch runs one intra-op thread (run.torch_threads = 1); the
simulators' ctypes calls and torch's kernels release the GIL, so the two threads overlap.
"""
from __future__ import annotations

import copy
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch


class Learner:
    def __init__(self, agent, buffer, batch_size: int, overlap: bool):
        self.agent, self.buffer, self.batch_size, self.overlap = agent, buffer, batch_size, overlap
        self.last_losses = {"critic_loss": float("nan"), "actor_loss": float("nan")}
        self.pending = None
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="ffm-learner") if overlap else None
        self.behaviour = copy.deepcopy(agent.actor).requires_grad_(False) if overlap else None

    def _updates(self, batches):
        out = self.last_losses
        for b in batches:
            out = self.agent.update(b)
        return out

    def run(self, n: int):
        """n updates on n batches drawn now (the buffer as it is at this call)."""
        if n <= 0:
            return
        batches = [self.buffer.sample(self.batch_size) for _ in range(n)]
        if self.pool is not None:
            self.settle()
        # agent.update = "native": the n updates laid out here and run in one library call (prepare_updates)
        prepared = self.agent.prepare_updates(batches) if hasattr(self.agent, "prepare_updates") else None
        work = prepared if prepared is not None else (lambda: self._updates(batches))
        if self.pool is None:
            self.last_losses = work()
        else:
            self.pending = self.pool.submit(work)

    def settle(self):
        """Wait for the updates in flight; the behaviour actor becomes the learner's actor."""
        if self.pending is not None:
            self.last_losses = self.pending.result()
            self.pending = None
        if self.behaviour is not None:
            self.refresh()

    def refresh(self):
        """The behaviour actor <- the agent's actor (weights and normalization). Call after set_normalization
        and after loading a state."""
        if self.behaviour is not None:
            with torch.no_grad():
                for d, s in zip(self.behaviour.state_dict().values(), self.agent.actor.state_dict().values()):
                    d.copy_(s)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        if self.behaviour is None:
            return self.agent.act(obs)
        return self.behaviour(torch.from_numpy(np.asarray(obs, np.float32))).numpy()

    def close(self):
        self.settle()
        if self.pool is not None:
            self.pool.shutdown()
