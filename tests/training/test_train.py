"""Training end to end: metrics, curve, an exportable checkpoint, resume, evaluation, refusals."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from ffm.export import ffm_checkpoint
from conftest import CONFIGS, ROOT
from ffm.training import evaluate, train

FAST = ["--set", "env.max_substep=1e-3", "--set", "run.n_envs=2", "--set", "agent.learning_starts=200",
        "--set", "agent.batch_size=32", "--no-progress"]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A few thousand steps of case 1 (coarse substep), checkpoint every 4 episodes."""
    out = tmp_path_factory.mktemp("run") / "case1"
    rc = train.main(["--config", str(CONFIGS / "case1.toml"), "--out", str(out), "--total-steps", "3200",
                     "--set", "run.checkpoint_every_episodes=4", "--set", "run.eval_every_episodes=8",
                     "--set", "agent.learning_starts=800", "--set", "run.n_envs=4", "--set", "env.max_substep=1e-3",
                     "--no-progress"])
    assert rc == 0
    return out


def test_short_run_writes_metrics_curve_and_checkpoints(short_run):
    rows = list(csv.DictReader(open(short_run / "metrics.csv")))
    assert [int(r["episode"]) for r in rows] == list(range(8))
    for k in ("return", "min_d", "min_theta_deg", "time_in_capture_s", "collision_steps", "wall_s"):
        assert all(r[k] != "" for r in rows), k
    assert int(rows[-1]["global_step"]) == 3200
    assert (short_run / "curve.png").stat().st_size > 10_000
    ev = list(csv.DictReader(open(short_run / "eval.csv")))
    assert len(ev) == 1 and int(ev[0]["episode"]) == 8
    summary = json.loads((short_run / "summary.json").read_text())
    assert summary["env_steps"] == 3200 and summary["eval_substep_s"] == 2.5e-5
    for name in ("checkpoint.pt", "best.pt"):
        ck = ffm_checkpoint.load(short_run / name)
        assert ck["obs_dim"] == 43 and ck["hidden_sizes"] == [400, 300]
        assert ck["config"]["reward"]["K_d"] == 0.1 and ck["provenance"]["env_steps"] in ("3200", "1600")


def test_checkpoint_exports_to_a_c_header(short_run, tmp_path):
    out = tmp_path / "policy.h"
    r = subprocess.run([sys.executable, str(ROOT / "export" / "ffm_export.py"), str(short_run / "checkpoint.pt"),
                        "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    assert "FFM_POLICY_LAYOUT_HASH" in text and "ffm_policy_w1" in text


def test_exported_actor_equals_the_trained_one(short_run):
    """The checkpoint's actor (normalization included) reproduces the training actor's actions."""
    ck = ffm_checkpoint.load(short_run / "checkpoint.pt")
    resume = train.load_resume(short_run / "resume.pt")
    from ffm.training.ddpg import DDPG
    from ffm.training import config
    cfg = config.from_checkpoint_dict(ck["config"])
    agent = DDPG(43, 6, cfg.agent)
    agent.load_state_dict(resume["agent"])
    obs = torch.from_numpy(resume["buffer"]["obs"][:64])
    a1 = ffm_checkpoint.actor_from_checkpoint(ck)(obs)
    assert torch.equal(a1, agent.actor(obs))


def test_evaluate_cli(short_run, tmp_path, capsys):
    rc = evaluate.main([str(short_run / "checkpoint.pt"), "--seeds", "2", "--out", str(tmp_path), "--plots", "1",
                        "--noise", "on", "--compare-train-substep"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "substep 0.025 ms" in printed and "min d" in printed
    rep = json.loads((tmp_path / "eval.json").read_text())
    assert rep["substep_s"] == 2.5e-5 and rep["noise_on"] is True and len(rep["episodes"]) == 2
    for k in ("min_d", "min_theta_deg", "time_to_capture_s", "capture_fraction_after_entry", "peak_qdot_sq",
              "min_obstacle_clearance", "self_collision_steps"):
        assert k in rep["episodes"][0] and k in rep["aggregate"]
    assert (tmp_path / "episode_0.png").exists() and (tmp_path / "trace_0.npz").exists()
    cmp = rep["train_substep_comparison"]
    assert len(cmp["episodes"]) == 2 and "max_abs_min_d_difference_m" in cmp["mean"]
    assert "at the training substep 1 ms" in printed


def test_wrong_shape_checkpoint_is_refused(short_run, tmp_path, capsys):
    ck = ffm_checkpoint.load(short_run / "checkpoint.pt")
    ck["actor"]["l1.weight"] = ck["actor"]["l1.weight"][:, :40].clone()
    bad = tmp_path / "bad.pt"
    torch.save(ck, bad)
    with pytest.raises(SystemExit, match=r"actor.l1.weight has shape \(400, 40\), expected \(400, 43\)"):
        evaluate.main([str(bad), "--seeds", "1", "--out", str(tmp_path)])
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(SystemExit, match="not a loadable checkpoint"):
        evaluate.main([str(tmp_path / "junk.pt"), "--seeds", "1"])


def test_bad_config_is_refused(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((CONFIGS / "case1.toml").read_text().replace("K_theta = 0.001", "K_theta = \"small\""))
    with pytest.raises(SystemExit, match=r"\[reward\]\.K_theta = 'small': expected float"):
        train.main(["--config", str(bad), "--out", str(tmp_path / "r")])
    assert not (tmp_path / "r").exists()


def final_weights(out):
    ck = ffm_checkpoint.load(out / "checkpoint.pt")
    return {k: v for k, v in ck["actor"].items()}, ck


@pytest.mark.parametrize("algo", ["ddpg", "td3"])
def test_resume_continues_exactly_from_the_checkpoint(tmp_path, algo):
    """Interrupted after episode 6 (last checkpoint at 4) and resumed == never interrupted: the same
    weights, the same metrics rows (the 2 episodes after the checkpoint are replayed)."""
    common = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "400", "--set", "env.episode_steps=50",
              "--set", "run.checkpoint_every_episodes=4", "--set", "run.eval_every_episodes=0",
              "--set", f"run.algo={algo}"] + FAST
    straight, broken = tmp_path / "straight", tmp_path / "broken"
    assert train.main(common + ["--out", str(straight)]) == 0
    assert train.main(common + ["--out", str(broken), "--stop-after-episodes", "6"]) == 0
    rows = list(csv.DictReader(open(broken / "metrics.csv")))
    assert len(rows) == 4  # written at the checkpoint (episode 4); episodes 4-5 are lost with the interruption
    assert train.main(["--out", str(broken), "--resume", "--no-progress"]) == 0
    w1, ck1 = final_weights(straight)
    w2, ck2 = final_weights(broken)
    for k in w1:
        assert torch.equal(w1[k], w2[k]), k
    assert ck1["training_state"] == ck2["training_state"] == {"episode": 8, "global_step": 400, "algo": algo}
    r1 = list(csv.DictReader(open(straight / "metrics.csv")))
    r2 = list(csv.DictReader(open(broken / "metrics.csv")))
    drop = ("wall_s",)
    assert [{k: v for k, v in r.items() if k not in drop} for r in r1] == \
        [{k: v for k, v in r.items() if k not in drop} for r in r2]


def test_resume_refuses_without_a_run_and_training_refuses_to_overwrite(tmp_path):
    with pytest.raises(SystemExit, match="resume.pt not found"):
        train.main(["--out", str(tmp_path / "nothing"), "--resume"])
    common = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "100", "--set", "env.episode_steps=50",
              "--set", "run.eval_every_episodes=0", "--out", str(tmp_path / "r")] + FAST
    assert train.main(common) == 0
    with pytest.raises(SystemExit, match="already holds a run"):
        train.main(common)


def test_same_seed_same_training(tmp_path):
    common = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "200", "--set", "env.episode_steps=50",
              "--set", "run.eval_every_episodes=0", "--set", "env.noise_on=true"] + FAST
    assert train.main(common + ["--out", str(tmp_path / "a")]) == 0
    assert train.main(common + ["--out", str(tmp_path / "b")]) == 0
    wa, _ = final_weights(tmp_path / "a")
    wb, _ = final_weights(tmp_path / "b")
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_resume_can_extend_a_finished_run(tmp_path):
    common = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "200", "--set", "env.episode_steps=50",
              "--set", "run.eval_every_episodes=0", "--out", str(tmp_path / "r")] + FAST
    assert train.main(common) == 0
    assert train.main(["--out", str(tmp_path / "r"), "--resume", "--total-steps", "400", "--no-progress"]) == 0
    _, ck = final_weights(tmp_path / "r")
    assert ck["training_state"]["global_step"] == 400
    assert len(list(csv.DictReader(open(tmp_path / "r" / "metrics.csv")))) == 8


def test_init_actor_warm_starts_and_critic_warmup_holds_the_actor(short_run, tmp_path):
    src = ffm_checkpoint.load(short_run / "checkpoint.pt")
    common = ["--config", str(CONFIGS / "case1.toml"), "--total-steps", "400", "--set", "env.episode_steps=50",
              "--set", "run.eval_every_episodes=0", "--set", "run.checkpoint_every_episodes=4",
              "--init-actor", str(short_run / "checkpoint.pt")] + FAST
    held = tmp_path / "held"
    assert train.main(common + ["--out", str(held), "--set", "agent.critic_warmup_updates=100000"]) == 0
    got = ffm_checkpoint.load(held / "checkpoint.pt")
    for k, v in src["actor"].items():       # the critic learned, the actor did not move
        assert torch.equal(got["actor"][k], v), k
    assert torch.equal(got["obs_mean"], src["obs_mean"]) and torch.equal(got["obs_std"], src["obs_std"])
    moved = tmp_path / "moved"
    assert train.main(common + ["--out", str(moved)]) == 0
    got = ffm_checkpoint.load(moved / "checkpoint.pt")
    assert not torch.equal(got["actor"]["l3.weight"], src["actor"]["l3.weight"])
    assert torch.equal(got["obs_std"], src["obs_std"])  # the warm start's normalization is kept


def test_init_actor_of_the_wrong_layout_is_refused(tmp_path, capsys):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(SystemExit) as e:
        train.main(["--config", str(CONFIGS / "case1.toml"), "--out", str(tmp_path / "r"), "--init-actor", str(bad)] + FAST)
    assert "--init-actor" in str(e.value) and "not a loadable checkpoint" in str(e.value)


def test_validation_pass_flies_the_validation_set(tmp_path):
    """run.validation_every_episodes: validation.csv gets one row per pass over the 50 held-out scenarios (kept
    across a resume), and a pass flies exactly those files: a zero-torque actor captures nothing and its
    median min d is the median start distance of the validation files."""
    from ffm import sim as ffsim
    from ffm.training import config as config_mod
    from ffm.training import scenarios
    common = ["--config", str(CONFIGS / "random.toml"), "--total-steps", "400", "--set", "env.episode_steps=50",
              "--set", "run.checkpoint_every_episodes=4", "--set", "run.eval_every_episodes=0",
              "--set", "run.validation_every_episodes=4", "--set", "run.algo=ddpg"] + FAST
    out = tmp_path / "v"
    assert train.main(common + ["--out", str(out), "--stop-after-episodes", "4"]) == 0
    assert train.main(["--out", str(out), "--resume", "--no-progress"]) == 0
    rows = list(csv.DictReader(open(out / "validation.csv")))
    files = scenarios.set_files("validation")
    assert [int(r["episode"]) for r in rows] == [4, 8] and {int(r["n"]) for r in rows} == {len(files)} == {50}
    assert (out / "validation.png").stat().st_size > 0
    rank = [(float(r["strict_success"]), float(r["capture"]), -int(r["collision_episodes"])) for r in rows]
    best = int(rows[rank.index(max(rank))]["episode"])          # the first of the best passes
    assert ffm_checkpoint.load(out / "best_validation.pt")["training_state"]["episode"] == best
    cfg = config_mod.load(str(CONFIGS / "random.toml"), ["env.episode_steps=20"])
    env = train.validation_env(cfg, sim_threads=1)

    class Still:
        def act(self, obs):
            return np.zeros((len(obs), 6), np.float32)
    v = train.validation_pass(Still(), env)
    assert v["strict_success"] == 0 and v["capture"] == 0 and v["n"] == 50
    start_d = []
    for f in files:
        sim = ffsim.Simulator()
        sim.reset(ffsim.load_scenario_file(str(f)), seed=0)
        st = sim.state()
        start_d.append(np.linalg.norm(np.array(st.target_pos[:]) - np.array(st.ee_pos[:])))
        sim.close()
    assert abs(v["median_min_d"] - np.median(start_d)) < 1e-3


def test_validation_capture_times_are_the_verdicts_whatever_the_reward_region():
    """A reward with another bonus region (reward.d0 / theta0_deg) changes what the env's own statistics call a
    capture, not the pass's median capture time: that is the verdict's paper region (hold-avoid through the residual
    interface, zero residual, the 50 validation scenarios)."""
    from ffm.training import config as config_mod
    paper, strict_region = (config_mod.load(str(CONFIGS / "random.toml"), ["env.action=joint_rate_residual", *extra])
                            for extra in ([], ["reward.d0=0.05", "reward.theta0_deg=5.0"]))

    class Still:
        def act(self, obs):
            return np.zeros((len(obs), 6), np.float32)
    got = []
    for cfg in (paper, strict_region):
        got.append(train.validation_pass(Still(), train.validation_env(cfg, sim_threads=1)))
    assert got[0]["capture"] > 0 and np.isfinite(got[0]["median_capture_s"])
    assert got[1]["median_capture_s"] == got[0]["median_capture_s"]
