"""The graph update COMPILED (torch.compile with stacked.COMPILE_OPTIONS: the C++ wrapper), the route `make
bench-train` and the paper-faithful runs use, against the autograd update and the fp32 graph update.

test_stacked.py runs the same update function eagerly; what only exists compiled (inductor's fused loops, the
C++ wrapper, the Adam scalars handed in as tensors) is held here. Tolerances, stated:
- fp32 compiled against DDPG.update (autograd), 50 updates: 2e-4 of each tensor's largest magnitude
  (measured 6.0e-5, the same as before session 6's changes; eager is 1.3e-6: inductor's fused loops round
  differently from torch's kernels and Adam's first steps amplify the last bits).
- bf16 compiled against the fp32 graph update (eager), 20 updates: each tensor's difference under 30 % of
  its fp32 change (measured 21 %; 17 % before session 6, whose tiny output layers run in fp32 now; eager
  bf16 2-19 %).
Each compile takes 20 s to a few minutes here depending on the load (inductor's cache makes reruns fast).
"""

from ffm.training.ddpg import DDPG
from ffm.training.stacked import COMPILE_OPTIONS, GraphDDPG
from test_fused import assert_bf16_change_near_fp32, batches, make, worst


def test_compiled_fp32_graph_update_stays_near_autograd():
    ref, g = make(DDPG), make(GraphDDPG, compile=True)
    assert worst(ref, g) == 0.0
    for b in batches(50):
        l1, l2 = ref.update(b), g.update(b)
    assert worst(ref, g) <= 2e-4
    assert abs(l1["critic_loss"] - l2["critic_loss"]) <= 2e-4 * abs(l1["critic_loss"])
    assert g.stack.steps["critic"] == 50 and g.stack.steps["actor"] == 50


def test_compiled_bf16_graph_update_stays_near_fp32():
    assert COMPILE_OPTIONS.get("cpp_wrapper") is True      # what the bench measures is what this holds
    assert_bf16_change_near_fp32(make(GraphDDPG), make(GraphDDPG, gemm_dtype="bf16", compile=True))
