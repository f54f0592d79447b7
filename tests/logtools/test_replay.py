"""logtools replay in a real headless browser: Debian's chromium driven by playwright-core (node), from
$(BUILD)/replay where `make replay-js` installs it. The page loads with no console error and no network
request, its 3D view is not blank, and moving the time slider moves the arm (two screenshots differ where
the arm is); playing advances the frame. A hostile flight label stays text."""
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from conftest import cli
from ffm.logtools import flightlog, replay

CHROMIUM = Path(os.environ.get("FFM_CHROMIUM", "/usr/bin/chromium"))
HOSTILE = 'run </script><img src=x onerror="alert(1)"> & <!-- "q"'


def check_script() -> Path:
    js = replay.bundle_path()
    chk = js.parent / "check.mjs"
    for p, how in ((js, "make replay-js"), (chk, "make replay-js"), (CHROMIUM, "make deps (Debian's chromium)")):
        if not p.exists():
            pytest.fail(f"{p} missing: run `{how}` (`make test-logtools` builds and installs what it needs)")
    if shutil.which("node") is None:
        pytest.fail("node missing: run `make deps`")
    return chk


@pytest.fixture(scope="module")
def page(flight, tmp_path_factory):
    chk = check_script()
    d = tmp_path_factory.mktemp("replay")
    html = d / "replay.html"
    cli("replay", flight[0], "-o", html, "--label", HOSTILE, check=0)
    p = subprocess.run(["node", str(chk), str(html), str(d), str(CHROMIUM)], capture_output=True, text=True,
                       timeout=300, cwd=chk.parent)
    assert p.returncode == 0, f"check.mjs exit {p.returncode}\n{p.stdout}\n{p.stderr}"
    return json.loads(p.stdout.strip().splitlines()[-1]), d, html


def test_loads_offline_with_no_console_error(page):
    rep, _, html = page
    assert rep["pageErrors"] == []
    assert [m for m in rep["console"] if m["type"] in ("error", "warning")] == []
    assert rep["requests"] == [] and rep["failedRequests"] == []
    text = html.read_text()
    assert "<script src" not in text and "<link" not in text


def test_view_is_not_blank_and_the_slider_moves_the_arm(page):
    rep, d, _ = page
    a = imread(d / "view_start.png")[..., :3]
    b = imread(d / "view_moved.png")[..., :3]
    assert a.shape == b.shape and a.shape[0] > 200
    # not blank: many colours, not one background
    colours = np.unique((a * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 200 and a.std() > 0.02
    assert rep["frameStart"] == 0 and rep["frameMoved"] == int(rep["frames"] * 0.6)
    changed = np.abs(a - b).max(axis=2) > 0.1
    assert changed.mean() > 0.005, f"only {changed.mean():.4%} of the view changed"
    # and the change is the arm's (blue capsules): blue pixels moved
    blue = lambda im: (im[..., 2] > 0.55) & (im[..., 0] < 0.35) & (im[..., 1] < 0.6)
    assert blue(a).sum() > 300 and (blue(a) ^ blue(b)).sum() > 100
    assert rep["framePlayed"] > 0


def test_hostile_label_stays_text(page):
    rep, _, html = page
    assert rep["title"] == f"ffm replay: {HOSTILE}" and rep["documentTitle"] == f"ffm replay: {HOSTILE}"
    assert rep["scripts"] == 2 and rep["images"] == 0
    assert HOSTILE not in html.read_text()


def test_display_is_decimated_never_the_data(flight, tmp_path):
    log = flightlog.read(flight[0])
    d = replay.data(log, max_frames=50)
    n = len(log.records["FFM_STATE"])
    assert d["meta"]["states"] == n and len(d["frames"]["t"]) <= 51 and d["meta"]["stride"] == -(-n // 50)
    assert d["frames"]["t"][-1] == pytest.approx(log.records["FFM_STATE"][-1].msg.sim_time, abs=1e-4)
    t = np.linspace(0, 1, 100_000)
    y = np.sin(40 * t)
    y[12345] = 7.0
    keep = replay.minmax_decimate(t, y, 600)
    assert len(keep) <= 700 and 12345 in keep and y[keep].min() == y.min()


def test_replay_without_states_or_bundle_is_one_clear_error(tmp_path, monkeypatch):
    from conftest import write_log
    log = tmp_path / "l.lcmlog"
    write_log(log)
    p = cli("replay", log, "-o", tmp_path / "r.html", check=0)
    assert (tmp_path / "r.html").exists()
    env_js = tmp_path / "nope.js"
    monkeypatch.setenv("FFM_REPLAY_JS", str(env_js))
    p = cli("replay", log, "-o", tmp_path / "r2.html")
    assert p.returncode == 2 and "make replay-js" in p.stderr and not (tmp_path / "r2.html").exists()
    assert len(p.stderr.strip().splitlines()) == 1



