"""training.sweep: grid validation, and one real tiny sweep on a local Ray (DAgger, flown through the C loop)."""
import csv
import json
import logging
import os
import subprocess
from pathlib import Path

import pytest

from ffm.training import sweep

REPO = Path(__file__).resolve().parents[2]
SWEEPS = REPO / "training" / "sweeps"

TINY = """
algo = "dagger"
cases = [1]
seeds = [0, 1]
[train]
iterations = 0
episodes = 4
fit_steps = 200
[grid.set]
noise_fraction = [0.0, 2.0]     # 2.0: imitation refuses it, so those two tasks fail
[evaluation]
noise = ["off"]
seeds = [1]
"""

VALID = """
algo = "ddpg"
cases = [1, 3]
seeds = [0]
[train]
total_steps = 1000
[grid.set]
"reward.p_j" = [0.0, 0.005]
[evaluation]
noise = ["off", "on"]
seeds = [1, 2]
"""


def write(tmp_path, text, name="grid.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


# ------------------------------------------------------------------------------------ grid validation


def test_a_valid_grid_and_its_points(tmp_path):
    g = sweep.load_grid(write(tmp_path, VALID))
    pts = sweep.points(g)
    assert [(p["case"], p["seed"], p["set"]["reward.p_j"]) for p in pts] == [(1, 0, 0.0), (1, 0, 0.005), (3, 0, 0.0), (3, 0, 0.005)]
    assert pts[1]["name"] == "p001-case1-seed0-reward.p_j=0.005"
    assert g["evaluation"] == {"noise": [False, True], "seeds": [1, 2], "mode": "lockstep", "checkpoint": "best"}
    cmd = sweep.training_command(pts[1], Path("/x/train"), "python")
    assert cmd[:3] == ["python", "-m", "ffm.training.train"] and "--no-progress" in cmd
    assert cmd[cmd.index("--total-steps") + 1] == "1000" and cmd[cmd.index("--seed") + 1] == "0"
    sets = [cmd[i + 1] for i, a in enumerate(cmd) if a == "--set"]
    assert sets == ['run.algo="ddpg"', "reward.p_j=0.005"]


def test_a_single_valued_override_is_in_every_point_but_not_in_the_names(tmp_path):
    g = sweep.load_grid(write(tmp_path, VALID.replace('"reward.p_j" = [0.0, 0.005]',
                                                      '"reward.p_j" = [0.0, 0.005]\n"run.sim_threads" = [1]')))
    pts = sweep.points(g)
    assert len(pts) == 4 and all(p["set"]["run.sim_threads"] == 1 for p in pts)
    assert pts[1]["name"] == "p001-case1-seed0-reward.p_j=0.005"
    assert "run.sim_threads=1" in sweep.training_command(pts[1], Path("/x/train"), "python")


def test_dagger_budget_and_options_become_imitation_flags(tmp_path):
    pts = sweep.points(sweep.load_grid(write(tmp_path, TINY)))
    cmd = sweep.training_command(pts[1], Path("/x/train"), "python")
    assert cmd[:3] == ["python", "-m", "ffm.training.imitation"]
    flags = dict(zip(cmd[3::2], cmd[4::2]))
    assert flags["--config"].endswith("training/configs/case1.toml")
    assert flags["--iterations"] == "0" and flags["--episodes"] == "4" and flags["--fit-steps"] == "200"
    assert flags["--noise-fraction"] == "2.0" and flags["--seed"] == "0"


@pytest.mark.parametrize("path", sorted(SWEEPS.glob("*.toml")), ids=lambda p: p.name)
def test_shipped_grids_are_valid(path):
    g = sweep.load_grid(path)
    assert sweep.points(g)


def test_the_default_grid_is_dagger_cases_by_seeds():
    g = sweep.load_grid(SWEEPS / "cases_seeds.toml")
    assert g["algo"] == "dagger" and g["cases"] == [1, 2, 3] and g["seeds"] == [0, 1, 2]
    assert g["evaluation"]["noise"] == [False, True] and g["evaluation"]["seeds"] == [1, 2]
    assert len(sweep.points(g)) == 9
    d = sweep.load_grid(SWEEPS / "ddpg_cases.toml")
    assert d["algo"] == "ddpg" and d["train"] == {"total_steps": 200_000} and len(sweep.points(d)) == 9


BAD = [
    # (change to VALID, a string the message must contain)
    (("seeds = [0]", "seeds = [0]\nsteps = 3"), "unknown key 'steps'"),
    (('algo = "ddpg"', 'algo = "ppo"'), "algo = 'ppo'"),
    (("cases = [1, 3]", "cases = [1, 4]"), "cases[1] = 4: unknown case"),
    (("cases = [1, 3]", "cases = []"), "cases: empty list"),
    (("cases = [1, 3]", 'cases = "1"'), "cases: expected a list"),
    (("seeds = [0]", 'seeds = [0, "1"]'), "seeds[1] = '1': expected int"),
    (("seeds = [0]", "seeds = [0, true]"), "seeds[1] = True: expected int"),
    (("seeds = [0]", "seeds = [0, 0]"), "seeds[1] = 0: listed twice"),
    (("total_steps = 1000", "total_steps = 1000.5"), "[train].total_steps = 1000.5: expected int"),
    (("total_steps = 1000", "iterations = 3"), "[train].iterations: not a ddpg budget key"),
    (('"reward.p_j" = [0.0, 0.005]', '"reward.p_j" = []'), "[grid.set].'reward.p_j': empty list"),
    (('"reward.p_j" = [0.0, 0.005]', '"reward.p_j" = ["big"]'), "[reward].p_j"),
    (('"reward.p_j" = [0.0, 0.005]', '"reward.nope" = [1.0]'), "nope"),
    (('"reward.p_j" = [0.0, 0.005]', '"run.seed" = [1, 2]'), "[grid.set].'run.seed': set by the seeds list"),
    (('"reward.p_j" = [0.0, 0.005]', 'p_j = [1.0]'), "[grid.set].p_j: expected a config key section.key"),
    (('noise = ["off", "on"]', 'noise = ["off", "loud"]'), "[evaluation].noise[1] = 'loud'"),
    (('noise = ["off", "on"]', 'noise = []'), "[evaluation].noise: empty list"),
    (("seeds = [1, 2]", "seeds = [1, 2]\nrepeats = 2"), "[evaluation]: unknown key 'repeats'"),
    (('[evaluation]', '[evaluation]\nmode = "fast"'), "[evaluation].mode = 'fast'"),
    (('[grid.set]', '[grid]\nsweep = 1\n[grid.set]'), "[grid]: unknown key 'sweep'"),
]


@pytest.mark.parametrize("change,message", BAD, ids=[m for _, m in BAD])
def test_a_malformed_grid_is_refused_naming_the_file_and_key(tmp_path, change, message):
    text = VALID.replace(*change)
    assert text != VALID
    p = write(tmp_path, text, "bad.toml")
    with pytest.raises(sweep.GridError) as e:
        sweep.load_grid(p)
    assert str(p) in str(e.value) and message in str(e.value), str(e.value)


def test_dagger_grid_errors(tmp_path):
    for change, message in [(("fit_steps = 200", "fit_steps = 0"), "[train].fit_steps = 0: must be >= 1"),
                            (("fit_steps = 200", "total_steps = 9"), "[train].total_steps: not a dagger budget key"),
                            (("noise_fraction = [0.0, 2.0]", 'noise_fraction = ["half"]'), "[grid.set].noise_fraction[0] = 'half': expected float"),
                            (("noise_fraction = [0.0, 2.0]", "lr = [0.1]"), "[grid.set].lr: not an imitation option"),
                            (("noise_fraction = [0.0, 2.0]", "episodes = [4, 8]"), "[grid.set].episodes: also set in [train]")]:
        p = write(tmp_path, TINY.replace(*change), "bad.toml")
        with pytest.raises(sweep.GridError) as e:
            sweep.load_grid(p)
        assert str(p) in str(e.value) and message in str(e.value), str(e.value)


def test_missing_and_invalid_grid_files(tmp_path):
    with pytest.raises(sweep.GridError, match="not found"):
        sweep.load_grid(tmp_path / "none.toml")
    with pytest.raises(sweep.GridError, match="not valid TOML"):
        sweep.load_grid(write(tmp_path, "algo = ", "broken.toml"))
    with pytest.raises(sweep.GridError, match="missing key 'evaluation'"):
        sweep.load_grid(write(tmp_path, VALID.split("[evaluation]")[0], "short.toml"))


def _no_ray(*a, **k):
    raise AssertionError("Ray must not start")


def test_bad_input_stops_before_ray(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sweep, "start_ray", _no_ray)
    p = write(tmp_path, VALID.replace("cases = [1, 3]", "cases = [7]"), "bad.toml")
    assert sweep.main([str(p), "--out", str(tmp_path / "out")]) == 2
    assert "cases[0] = 7: unknown case" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_an_out_with_an_earlier_sweep_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sweep, "start_ray", _no_ray)
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.jsonl").write_text("earlier\n")
    assert sweep.main([str(write(tmp_path, TINY)), "--out", str(out)]) == 2
    assert "holds an earlier sweep (results.jsonl)" in capsys.readouterr().err
    assert (out / "results.jsonl").read_text() == "earlier\n" and sorted(os.listdir(out)) == ["results.jsonl"]


def test_dry_run_lists_the_points(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sweep, "start_ray", _no_ray)
    assert sweep.main([str(write(tmp_path, VALID)), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "4 grid points, 16 flights" in out and "p003-case3-seed0-reward.p_j=0.005: python -m ffm.training.train" in out


def test_toml_values():
    assert [sweep.toml_value(v) for v in (True, 3, 0.005, 1e-5, "td3", [400, 300])] == \
        ["true", "3", "0.005", "1e-05", '"td3"', "[400, 300]"]


# ----------------------------------------------------------------------------- a real sweep on local Ray


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module (its start-up is several seconds on 2 cores); sweep.main uses it."""
    import ray   # a declared dependency (tools/deps.sh): missing is a failure, not a skip
    # The flights need the simulator node and the flight runtime (make test-training builds only the libraries).
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    subprocess.run(["make", "-s", "build/bin/ffsim-node", "build/bin/ffm-flight"], cwd=REPO, env=env, check=True)
    # the workers at the suite's priority, not Ray's nice 15 (under make test-loaded's hogs a nice-15 point
    # got 3-4 % of a core and the module took most of the suite's time), as sweep.py's own local Ray does
    os.environ.setdefault("RAY_worker_niceness", "0")
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.ERROR, log_to_driver=False,
             object_store_memory=200 * 2**20)
    @ray.remote
    def niceness():
        return os.nice(0)
    assert ray.get(niceness.remote()) == 0, "Ray workers niced: the sweep would starve on a busy machine"
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def tiny_sweep(local_ray, tmp_path_factory):
    """2 x 2 grid points of DAgger with a minimal budget, each flown once (lockstep, noise off); the two
    with noise_fraction = 2.0 fail in imitation's argument check."""
    d = tmp_path_factory.mktemp("sweep")
    grid = write(d, TINY)
    out = d / "out"
    rc = sweep.main([str(grid), "--out", str(out), "--no-progress"])
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    return rc, out, rows


def test_tiny_sweep_rows(tiny_sweep):
    rc, out, rows = tiny_sweep
    assert len(rows) == 4 and sorted(r["index"] for r in rows) == [0, 1, 2, 3]
    ok = sorted((r for r in rows if not r["error"]), key=lambda r: r["index"])
    assert [(r["index"], r["seed"], r["set"]) for r in ok] == [(0, 0, {"noise_fraction": 0.0}), (2, 1, {"noise_fraction": 0.0})]
    for r in ok:
        assert r["algo"] == "dagger" and r["case"] == 1 and r["eval_noise"] == "off" and r["eval_seed"] == 1
        assert r["train_env_steps"] == 1600 and r["train_episodes"] == 4 and r["train_wall_s"] > 0
        assert 0 <= r["min_distance_m"] < 2 and 0 <= r["min_orientation_error_deg"] <= 180
        assert isinstance(r["success"], bool) and r["self_collisions"] is not None and r["cycle_slips"] is not None
        assert r["peak_joint_speed_sq"] >= 0 and r["checkpoint"].endswith("train/checkpoint.pt")
        flight = Path(r["flight_dir"])
        assert (flight / "flight.lcmlog").is_file() and json.loads((flight / "summary.json").read_text())["steps"] > 0
        assert Path(r["checkpoint"]).is_file()


def test_a_failed_task_is_an_error_row_and_exit_1(tiny_sweep):
    rc, out, rows = tiny_sweep
    assert rc == 1
    bad = sorted((r for r in rows if r["error"]), key=lambda r: r["index"])
    assert [r["index"] for r in bad] == [1, 3]
    for r in bad:
        assert r["error"].startswith("training exited with status 2: ") and "--noise-fraction must be a finite number in [0, 1]" in r["error"]
        assert "eval_noise" not in r and r["set"] == {"noise_fraction": 2.0}


def test_tiny_sweep_table_csv_and_metadata(tiny_sweep):
    rc, out, rows = tiny_sweep
    md = (out / "table.md").read_text()
    lines = [ln for ln in md.splitlines() if ln.startswith("| p0")]
    assert len(lines) == 4, md
    assert lines[0].startswith("| p000-case1-seed0-noise_fraction=0.0 | 1 | 0 | noise_fraction=0.0 | off | 1 | ")
    assert "| 1600 |" in lines[0] and "training exited with status 2" in lines[1]
    assert "Over the training seeds:" in md and "| 1 | noise_fraction=0.0 | off | 2 | 2 |" in md
    with open(out / "results.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 4 and table[0]["set.noise_fraction"] == "0.0" and table[0]["eval_noise"] == "off"
    meta = json.loads((out / "sweep.json").read_text())
    assert len(meta["points"]) == 4 and meta["grid"]["algo"] == "dagger" and meta["ray"]["resources"]["CPU"] == 2
    assert (out / "points" / rows[0]["point"] / "train.log").is_file()
