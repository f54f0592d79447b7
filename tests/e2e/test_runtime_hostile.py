"""The bus is not an authority (issue 13), runtime side: forged, replayed and absurd-sequence states
published beside the real stream never take the runtime over, are never answered, and the runtime
recovers to NOMINAL when real states continue."""
import time

import numpy as np

from conftest import collect, commanded_runtime, publish_state


def test_forged_states_are_never_answered_and_never_lock_the_runtime_out(procs, tmp_path):
    runtime, lc, cmds = commanded_runtime(procs, "--mode", "lockstep")
    forged = [(0, 10**12), (0, 2**62), (0, -1), (-1, 3), (0, 5000), (7, 3), (2**31 - 1, 0), (0, 10**6 + 1)]
    real = 0
    for seq in range(12):
        publish_state(lc, seq)
        real += 1
        collect(lc, cmds, real)
        if seq in (3, 7):
            for episode, fseq in forged:                       # a burst of forgeries between real states
                publish_state(lc, fseq, episode)
            time.sleep(0.1)
            lc.handle_timeout(50)
    collect(lc, cmds, real)
    time.sleep(0.2)
    while lc.handle_timeout(20) > 0:
        pass
    seqs = [c.state_seq for c in cmds]
    assert all(0 <= s < 12 and c.episode == 0 for s, c in zip(seqs, cmds)), seqs   # no forged seq answered
    assert sorted(set(seqs)) == list(range(12)), seqs             # every real state answered
    # the answer to each real state (its first command; stale ticks after it repeat its seq in SAFE) is NOMINAL,
    # the ones right after a burst included: the runtime recovered
    answer = {}
    for c in cmds:
        answer.setdefault(c.state_seq, c)
    assert all(answer[s].mode == 0 for s in range(12)), [(c.state_seq, c.mode) for c in cmds]
    for c in cmds:
        assert np.all(np.isfinite(c.torque))
    runtime.send_signal(15)
    runtime.wait(5)
    out = procs.output("runtime")
    assert f"rejected states       {2 * len(forged)} (of which undecodable 0)" in out, out
    assert "accepted 12" in out, out
