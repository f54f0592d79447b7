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
    # no fast route has captured and held yet (docs/training.md, the diagnosis): mark one only with that run
    assert [s.name for s in bench.SETTINGS if s.learns and not s.paper_faithful] == []
