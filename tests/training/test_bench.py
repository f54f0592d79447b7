"""make bench-train's command: the rows it runs and its last line (a smoke test, no timing asserted)."""
import re

from conftest import CONFIGS
from ffm.training import bench


def test_bench_prints_its_summary_line(capsys):
    assert bench.main(["--config", str(CONFIGS / "case1.toml"), "--no-compile", "--steps", "16", "--rounds", "1"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert re.fullmatch(r"bench-train: baseline \d+ steps/s, paper-faithful \d+ steps/s \(\d+\.\d\dx\), "
                        r"fastest \d+ steps/s \(\d+\.\d\dx\)", out[-1]), out[-1]
    rows = [l for l in out if l.startswith(("baseline", "fused fp32"))]
    assert len(rows) == 2            # --no-compile leaves out every compiled row


def test_only_routes_shown_to_capture_count_as_fastest():
    assert all(s.learns for s in bench.SETTINGS if s.paper_faithful)     # the paper's algorithm
    # a fast route counts only with a case-1 run of it that captured and held in a greedy evaluation: UTD 0.125
    # with a 10^6 buffer did, at 1,952,000 steps (runs/h14-fast-buf1m, docs/training.md session 8); with
    # Table 5's 50,000 it never did (2M steps, docs/training.md "The fast route at 2M steps")
    fast = [s for s in bench.SETTINGS if s.learns and not s.paper_faithful]
    assert [(s.utd, s.n_envs, s.buffer_size) for s in fast] == [(0.125, 8, 1_000_000)]
    assert not any(s.learns for s in bench.SETTINGS if not s.paper_faithful and s.buffer_size is None)


def test_bf16_rows_are_left_out_where_bf16_is_emulated():
    ok, why = bench.bf16_rows_possible(48e9, 0.8e9)            # Zen 3's measured 512^3 figures
    assert not ok and "emulated" in why and "0.8 GFLOPS" in why
