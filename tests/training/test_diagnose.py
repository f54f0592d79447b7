"""training/diagnose.py: its numbers are what they claim, on a tiny run made here."""
import math

import numpy as np
import pytest
import torch

from ffm.training import diagnose, train
from conftest import CONFIGS


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """One vector episode of 4 simulators (1,600 steps, coarse substep), a few hundred updates: a resume.pt."""
    out = tmp_path_factory.mktemp("diag") / "run"
    rc = train.main(["--config", str(CONFIGS / "case1.toml"), "--out", str(out), "--total-steps", "1600",
                     "--set", "run.checkpoint_every_episodes=4", "--set", "run.eval_every_episodes=0",
                     "--set", "agent.learning_starts=800", "--set", "agent.updates_per_step=0.25",
                     "--set", "run.n_envs=4", "--set", "env.max_substep=1e-3", "--set", "env.episode_steps=400",
                     "--no-progress"])
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def report(tiny_run):
    run = diagnose.load_run(tiny_run)
    return run, diagnose.diagnose(run, episodes=2, n_step=10, buffer_samples=256, progress=False)


def test_return_to_go_is_the_discounted_sum_of_the_logged_rewards(report):
    run, rep = report
    gamma, tr, blk = run.cfg.agent.gamma, rep["_noisy"], rep["noisy"]
    r = tr["reward"][:, 1]
    T = len(r)
    for t in (0, 17, T - 1):
        plain = sum(gamma ** (k - t) * r[k] for k in range(t, T))
        assert blk["_g_plain"][t, 1] == pytest.approx(plain, rel=1e-9, abs=1e-9)
        boot = plain + gamma ** (T - t) * float(tr["q_last"][1])
        assert blk["_g_boot"][t, 1] == pytest.approx(boot, rel=1e-9, abs=1e-9)
    # the logged reward is the sum of the logged terms (reward.reward_terms, as the env computed them)
    terms = sum(tr[k] for k in diagnose.TERMS)
    np.testing.assert_allclose(terms, tr["reward"], atol=1e-12)
    # the per-episode term sums are what the report says
    assert blk["terms_per_episode"]["distance"] == pytest.approx(tr["distance"].sum(axis=0).mean())
    # the plain comparison covers exactly the steps whose cut tail weighs <= 0.05
    h = math.ceil(math.log(0.05) / math.log(gamma))
    assert blk["plain_window"] == T - h and blk["q_vs_g_plain"]["n"] == (T - h) * 2


def test_q_comparison_is_bias_and_correlation():
    q, g = np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.0, 1.0, 2.0, 3.0])
    c = diagnose.compare(q, g)
    assert c["bias"] == pytest.approx(1.0) and c["corr"] == pytest.approx(1.0) and c["rmse"] == pytest.approx(1.0)
    assert diagnose.compare(-q, g)["corr"] == pytest.approx(-1.0)


def test_saturation_of_a_policy_forced_to_the_bound_is_100_percent(tiny_run):
    run = diagnose.load_run(tiny_run)
    with torch.no_grad():
        run.actor.l3.weight.zero_()
        run.actor.l3.bias.copy_(torch.tensor([10.0, -10.0, 10.0, -10.0, 10.0, -10.0]))
    rep = diagnose.diagnose(run, episodes=1, n_step=5, buffer_samples=16, progress=False)
    assert rep["greedy"]["saturation_mu"] == [1.0] * 6
    assert rep["replay"]["saturation_mu"] == [1.0] * 6
    assert rep["greedy"]["u_abs_median"] == pytest.approx([10.0] * 6)
    assert rep["greedy"]["tanh_grad"] < 1e-6
    # executed torques sit at the limit except where the runtime's safe action (zero torque) took over
    safe = np.all(rep["_greedy"]["executed"] == 0, axis=-1).mean()
    assert np.allclose(rep["greedy"]["saturation_executed"], 1.0 - safe)
    with torch.no_grad():
        run.actor.l3.bias.zero_()
    rep = diagnose.diagnose(run, episodes=1, n_step=5, buffer_samples=16, progress=False)
    assert rep["greedy"]["saturation_mu"] == [0.0] * 6 and rep["greedy"]["u_abs_p95"] == [0.0] * 6


def test_noise_is_the_runs_noise_at_its_step(report):
    run, rep = report
    no, blk = rep["noise"], rep["noisy"]
    assert no["sigma_now"] == pytest.approx(run.cfg.agent.exploration_sigma + 1600 / 300_000 * (
        run.cfg.agent.exploration_sigma_final - run.cfg.agent.exploration_sigma))
    th = run.cfg.agent.ou_theta
    assert no["stationary_std"] == pytest.approx(no["sigma_now"] / math.sqrt(2 * th - th * th))
    assert no["correlation_steps"] == pytest.approx(-1 / math.log(1 - th))
    # measured over 2 x 400 x 6 OU samples (each episode starts at 0): near the stationary std, 1 - theta lag-1
    assert 0.7 * no["stationary_std"] < np.mean(blk["noise_std"]) < 1.2 * no["stationary_std"]
    assert blk["noise_lag1"] == pytest.approx(1 - th, abs=0.05)
    assert rep["greedy"]["noise_std"] == [0.0] * 6


def test_replay_chains_follow_one_episode_and_stop_at_its_end():
    """2 simulators interleaved, episodes of 3 steps: chains never cross a reset, and a full ring starts at pos."""
    n_envs, steps, eps = 2, 3, 2
    obs, nxt = [], []
    for e in range(eps):
        for t in range(steps):
            for i in range(n_envs):
                obs.append([100 * e + 10 * i + t])
                nxt.append([100 * e + 10 * i + t + 1])
    buf = {"obs": np.array(obs, np.float32), "next_obs": np.array(nxt, np.float32), "size": len(obs), "pos": 0}
    order, starts = diagnose.replay_chains(buf, n_envs, 2, capacity=100)
    assert list(order) == list(range(12))
    # 2-step chains start at t = 0 or 1 of each episode, each simulator: 2 x 2 x 2
    assert sorted(starts) == [0, 1, 2, 3, 6, 7, 8, 9]
    _, starts3 = diagnose.replay_chains(buf, n_envs, 3, capacity=100)
    assert sorted(starts3) == [0, 1, 6, 7]
    # the same transitions in a full ring rotated by pos = 4: the chronological order is recovered
    rot = {k: np.roll(buf[k], 4, axis=0) for k in ("obs", "next_obs")}
    order, starts = diagnose.replay_chains({**rot, "size": 12, "pos": 4}, n_envs, 3, capacity=12)
    np.testing.assert_array_equal(rot["obs"][order], buf["obs"])
    assert sorted(starts) == [0, 1, 6, 7]


def test_replay_numbers(report):
    run, rep = report
    rp = rep["replay"]
    rew = run.buffer["rew"]
    assert rp["size"] == 1600 and rp["bonus_transitions"] == int((rew > 0).sum())
    assert rp["reward_max"] == pytest.approx(float(rew.max()))
    assert rp["q_vs_nstep"]["n"] == 256 and rp["chains"] == 4 * (400 - 9)


def test_cli_writes_report_figure_and_json(tiny_run, tmp_path, capsys):
    out = tmp_path / "d"
    assert diagnose.main([str(tiny_run), "--episodes", "1", "--out", str(out), "--n-step", "5",
                          "--buffer-samples", "64", "--no-progress"]) == 0
    text = (out / "report.md").read_text()
    for head in ("Q scale against returns", "Actor saturation", "Exploration noise scale", "Reward terms"):
        assert "## " + head in text
    assert (out / "diagnosis.png").stat().st_size > 20_000
    assert '"replay"' in (out / "diagnosis.json").read_text()
    assert "diagnose: wrote" in capsys.readouterr().out


@pytest.mark.parametrize("case", ["missing", "empty", "garbage"])
def test_a_bad_run_dir_is_one_clear_error(tmp_path, case, capsys):
    d = tmp_path / "r"
    if case != "missing":
        d.mkdir()
    if case == "garbage":
        (d / "resume.pt").write_bytes(b"not a torch file")
    with pytest.raises(SystemExit) as e:
        diagnose.main([str(d), "--no-progress"])
    msg = str(e.value.code)
    assert msg.startswith("diagnose: ") and "\n" not in msg
    assert {"missing": "not a directory", "empty": "resume.pt: not found", "garbage": "refused"}[case] in msg
    assert not (d / "diagnosis").exists()


def test_bad_numbers_are_refused(tiny_run):
    for argv, what in ((["--episodes", "0"], "--episodes 0"), (["--buffer-samples", "0"], "--buffer-samples 0")):
        with pytest.raises(SystemExit) as e:
            diagnose.main([str(tiny_run), *argv, "--no-progress"])
        assert what in str(e.value.code)


def _fake_arm(d, mins, held):
    d.mkdir()
    ev = [{"episode": 40 * (i + 1), "global_step": 16000 * (i + 1), "wall_s": 60.0 * (i + 1), "min_d": m,
           "time_in_capture_s": 1.0 if m < 0.2 else 0.0, "captured_and_held": h} for i, (m, h) in enumerate(zip(mins, held))]
    train.write_csv(d / "eval.csv", train.EVAL_FIELDS, ev)
    train.write_csv(d / "metrics.csv", train.METRIC_FIELDS, [{"episode": i, "global_step": 400 * (i + 1), "wall_s": i,
                                                              "min_d": 0.1 if i == 3 else 0.5, "time_in_capture_s": 0}
                                                             for i in range(8)])


def test_ab_counts_and_figure(tmp_path, capsys):
    _fake_arm(tmp_path / "a", [0.9, 0.5, 0.3], [False, False, False])
    _fake_arm(tmp_path / "b", [0.9, 0.15, 0.05], [False, False, True])
    b = diagnose.ab_summary(tmp_path / "b")
    assert (b["best_eval_min_d"], b["evals_d_below_d0"], b["evals_held"], b["first_held_step"]) == (0.05, 2, 1, 48000)
    assert b["train_episodes_d_below_d0"] == 1 and b["steps"] == 3200
    assert diagnose.ab_summary(tmp_path / "a")["first_held_step"] is None
    assert diagnose.main(["--ab", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "ab.png").stat().st_size > 20_000
    assert "b: 3,200 env steps" in capsys.readouterr().out


def test_ab_of_a_run_without_evaluations_is_one_clear_error(tiny_run, tmp_path):
    with pytest.raises(SystemExit) as e:
        diagnose.main(["--ab", str(tiny_run), "--out", str(tmp_path / "o")])
    assert "no eval.csv or metrics.csv rows" in str(e.value.code) and "\n" not in str(e.value.code)


def test_q_ceiling_is_the_largest_stored_reward_over_one_minus_gamma(report):
    run, rep = report
    rp, gamma = rep["replay"], run.cfg.agent.gamma
    assert rp["q_ceiling"] == pytest.approx(float(run.buffer["rew"].max()) / (1 - gamma))
    q, _ = rp["scatter"]
    assert rp["q_above_ceiling"] == pytest.approx(np.mean(np.array(q) > rp["q_ceiling"]))
    assert rep["greedy"]["q_above_ceiling"] == pytest.approx(np.mean(rep["_greedy"]["q_mu"] > rp["q_ceiling"]))
