"""training/scenarios.py: the task distribution's validation, the seeded sampler, the held-out sets'
separation from anything training can draw, and the target-contact rule of the env and reward."""
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from ffm import sim as ffsim
from ffm.training import config, scenarios as S
from ffm.training.env import FFMBatchEnv

ROOT = Path(__file__).resolve().parents[2]
PAPER_GOAL = [0.0, -0.24, 0.0, 0.98, 0.96, -0.13]   # the paper target's IK solution (reachability study)


@pytest.fixture(scope="module")
def kin():
    return S.Kinematics()


@pytest.fixture(scope="module")
def draw():
    return S.TaskSampler().sample(11)


def _copy(sc, **kw):
    out = ffsim.default_scenario()
    for name, _ in ffsim.Scenario._fields_:
        setattr(out, name, getattr(sc, name))
    return out.set(**kw)


def _fails(kin, sc, goal, field, cfg=None):
    with pytest.raises(S.ScenarioError) as e:
        S.validate_draw(kin, cfg or S.TaskConfig(), sc, goal, "draw")
    assert e.value.field == field, str(e.value)
    assert f"{field}:" in str(e.value) or f"scenario {field}" in str(e.value)
    return str(e.value)


def test_a_draw_passes_and_every_bad_field_is_named(kin, draw):
    sc, goal = draw.scenario, draw.goal_joint_pos
    assert S.validate_draw(kin, S.TaskConfig(), sc, goal).time_estimate_s <= 7.0
    p_t = np.array(sc.target_pos[:])
    assert "base" in _fails(kin, _copy(sc, target_pos=[0.0, 0.0, 0.3]), goal, "target_pos")
    assert "target sphere" in _fails(kin, _copy(sc, obstacle_pos=p_t + [0.15, 0, 0]), goal, "obstacle_pos")
    assert "at the start" in _fails(kin, _copy(sc, obstacle_pos=[0.0, 0.0, 1.5]), goal, "obstacle_pos")
    assert "at the start" in _fails(kin, _copy(sc, target_pos=[0.0, 0.0, 2.2], obstacle_pos=[1.5, 1.5, 1.0]),
                                    goal, "target_pos")
    assert "not reachable" in _fails(kin, _copy(sc, target_pos=p_t + [0.3, 0.0, 0.0]), goal, "target_pos")
    assert "at rest" in _fails(kin, _copy(sc, target_lin_vel=[0.01, 0, 0]), goal, "target_lin_vel")
    assert "at rest" in _fails(kin, _copy(sc, target_ang_vel=[0, 0, 0.1]), goal, "target_ang_vel")
    assert "not finite" in _fails(kin, _copy(sc, obstacle_radius=float("nan")), goal, "obstacle_radius")
    assert "self-collision" in _fails(kin, sc, goal, "target_pos", S.TaskConfig(min_self_clearance_goal=5.0))
    assert "at the goal" in _fails(kin, sc, goal, "obstacle_pos", S.TaskConfig(min_obstacle_clearance_goal=5.0))
    assert "too" not in _fails(kin, sc, goal, "target_pos", S.TaskConfig(min_target_distance=5.0))
    # the paper's own target: reachable, but its estimate (7.5 s, joint 4) leaves no margin in 10 s
    paper = ffsim.default_scenario()
    q_paper, err = kin.ik(PAPER_GOAL, np.array(paper.target_pos[:]), np.array(paper.target_quat[:]))
    assert err < 1e-9
    msg = _fails(kin, paper, q_paper, "target_pos")
    assert "time estimate" in msg and "max_capture_time_s" in msg
    assert S.validate_draw(kin, S.TaskConfig(max_capture_time_s=8.0), paper, q_paper).time_estimate_s > 7.0


def test_scenario_files_fail_naming_the_field(tmp_path, kin, draw):
    good = S.format_scenario(draw.scenario, ["t"], draw.goal_joint_pos)
    cases = {
        "target_pos": good.replace("target_pos        =", "target_pos        = nan 0 1 #"),
        "obstacle_colour": good + "obstacle_colour = 1\n",
        "target_quat": re.sub(r"target_quat .*", "target_quat = 1 2 3 4", good),
        S.GOAL_COMMENT: good.replace(f"# {S.GOAL_COMMENT} = ", f"# {S.GOAL_COMMENT} = 1 2 "),
        "obstacle_pos": re.sub(r"obstacle_pos .*", "obstacle_pos = 0 0 1.5", good),
    }
    for field, text in cases.items():
        p = tmp_path / f"{field}.scenario"
        p.write_text(text)
        with pytest.raises(S.ScenarioError) as e:
            S.check_file(p, kin=kin)
        assert field in str(e.value) and str(p) in str(e.value), (field, str(e.value))
    # without the IK comment the check searches (and finds) an IK solution itself
    p = tmp_path / "no_ik.scenario"
    p.write_text("\n".join(line for line in good.splitlines() if S.GOAL_COMMENT not in line) + "\n")
    assert S.check_file(p, kin=kin).time_estimate_s <= 7.0
    far = tmp_path / "far.scenario"
    far.write_text(re.sub(r"target_pos .*", "target_pos = 2.6 0 1.2", p.read_text()))
    with pytest.raises(S.ScenarioError, match="target_pos: not reachable"):
        S.check_file(far, kin=kin, ik_starts=3)
    assert S.main(["check", str(far)]) == 1


def test_task_config_rejects_bad_values_naming_them():
    for kw, name in [({"obstacle_radius_range": [0.3, 0.1]}, "obstacle_radius_range"),
                     ({"goal_joint_low": [0.0] * 5}, "goal_joint_low"),
                     ({"max_capture_time_s": 0.0}, "max_capture_time_s"),
                     ({"start_joint_jitter": -1.0}, "start_joint_jitter"),
                     ({"obstacle_path_fraction": [0.2, 1.5]}, "obstacle_path_fraction")]:
        with pytest.raises(S.ScenarioError, match=name):
            S.TaskConfig(**kw).check()
    with pytest.raises(config.ConfigError, match=r"\[task\].*obstacle_radius_range"):
        config.load(ROOT / "training/configs/random.toml", ["task.obstacle_radius_range=[0.3,0.1]"])
    with pytest.raises(config.ConfigError, match="unknown"):
        config.load(ROOT / "training/configs/random.toml", ["task.obstacle_colour=1"])


def test_sampler_is_seeded_and_deterministic_and_the_env_uses_it():
    a, b = S.TaskSampler(), S.TaskSampler()
    keys = [S.scenario_key(a.sample(s).scenario) for s in range(5)]
    assert keys == [S.scenario_key(b.sample(s).scenario) for s in range(5)]
    assert len(set(keys)) == 5
    radii = [a.sample(s).scenario.obstacle_radius for s in range(20)]
    lo, hi = S.TaskConfig().obstacle_radius_range
    assert all(lo <= r <= hi for r in radii) and max(radii) - min(radii) > 0.03   # the radius varies
    cfg = config.load(ROOT / "training/configs/random.toml")
    assert cfg.env.scenario == "distribution" and cfg.task == S.TaskConfig()
    env = FFMBatchEnv.from_config(cfg, n=2, max_substep=1e-3)
    env.reset([3, 4])
    assert [S.scenario_key(s) for s in env.scenarios] == [S.scenario_key(a.sample(s).scenario) for s in (3, 4)]
    with pytest.raises(ValueError, match="task"):
        FFMBatchEnv(cfg.env, cfg.reward, cfg.random_scenario, n=1)


def _set_keys(name):
    files = S.set_files(name)
    return files, {S.scenario_key(ffsim.load_scenario_file(f)) for f in files}


def test_held_out_sets_are_disjoint_from_training_draws():
    bench_files, bench = _set_keys("benchmark")
    val_files, val = _set_keys("validation")
    assert len(bench_files) >= 200 and len(val_files) >= 50
    assert len(bench) == len(bench_files) and len(val) == len(val_files) and not bench & val
    # structurally: training draws only ever come from spawn key (TRAINING,), the sets from (domain, i)
    assert S.TRAINING not in S.DOMAINS.values() and len(set(S.DOMAINS.values())) == len(S.DOMAINS)
    for seed in (0, 1, S.SET_SEEDS["benchmark"], S.SET_SEEDS["validation"], 2**40 + 7):
        assert S.training_rng(seed).bit_generator.seed_seq.spawn_key == (S.TRAINING,)
    for name, files in (("benchmark", bench_files), ("validation", val_files)):
        seed = S.SET_SEEDS[name]
        assert f"Seed: **{seed}**" in (S.SET_DIRS[name] / "README.md").read_text()
        for i, f in enumerate(files):
            assert f.name == f"{i:03d}.scenario"
            assert f"SeedSequence({seed}, spawn_key=({S.DOMAINS[name]}, {i}))" in f.read_text()
        # ... and no training seed's stream starts like a set's stream
        held = {tuple(S.rng_for(S.DOMAINS[name], seed, i).integers(0, 2**62, 4)) for i in range(len(files))}
        train = {tuple(S.training_rng(s).integers(0, 2**62, 4)) for s in list(range(2000)) + [seed]}
        assert not held & train
    # by draws: many training seeds (including the sets' own seeds and indices), none equals a held-out one
    sampler = S.TaskSampler()
    seeds = list(range(250)) + [S.SET_SEEDS["benchmark"] + k for k in range(25)] + \
        [S.SET_SEEDS["validation"] + k for k in range(25)]
    drawn = {S.scenario_key(sampler.sample(s).scenario) for s in seeds}
    assert len(drawn) == len(set(seeds))
    assert not drawn & bench and not drawn & val


def test_committed_sets_are_what_the_generator_writes(tmp_path):
    S.generate("benchmark", 3, tmp_path / "b", progress=False)
    S.generate("validation", 2, tmp_path / "v", progress=False)
    for name, d, n in (("benchmark", "b", 3), ("validation", "v", 2)):
        for i in range(n):
            committed = S.SET_DIRS[name] / f"{i:03d}.scenario"
            ours = (tmp_path / d / f"{i:03d}.scenario").read_text()
            # the committed header names --count of the whole set. The numbers agree to 1e-12 relative, not bit
            # for bit: numpy's kernels differ per CPU in the last bit (-0.44129463175733485 on Sapphire Rapids,
            # -0.4412946317573348 on Zen 3); a different draw differs in the first digits
            strip = lambda t: [l for l in t.splitlines() if not l.startswith("# benchmark") and not l.startswith("# validation")]  # noqa: E731
            ours_lines, theirs_lines = strip(ours), strip(committed.read_text())
            assert len(ours_lines) == len(theirs_lines), committed
            for mine, theirs in zip(ours_lines, theirs_lines):
                a, b = _words_and_numbers(mine), _words_and_numbers(theirs)
                assert [w for w, _ in a] == [w for w, _ in b], (committed, mine, theirs)
                for (w, x), (_, y) in zip(a, b):
                    assert w != "<n>" or x == pytest.approx(y, rel=1e-12, abs=1e-300), (committed, mine, theirs)


def _words_and_numbers(line):
    """A line as (word, number) pairs: each token's text where it is not a number (word, None), else
    ("<n>", value): so two lines compare word for word and number by number."""
    out = []
    for tok in line.replace(",", " , ").split():
        try:
            out.append(("<n>", float(tok)))
        except ValueError:
            out.append((tok, None))
    return out


def test_every_committed_scenario_loads_and_validates(kin):
    files = S.set_files("benchmark") + S.set_files("validation")
    times = [S.check_file(f, kin=kin).time_estimate_s for f in files]
    assert max(times) <= 7.0
    assert all(S.goal_from_file(f) is not None for f in files)


def test_reaching_into_the_target_is_not_a_contact(case1):
    """At the paper's goal pose link 5 overlaps the target sphere and the EE is inside it: no collision, no p_l."""
    env = FFMBatchEnv(dataclasses.replace(case1.env, max_substep=1e-3), case1.reward, n=1)
    env.scenarios = [ffsim.default_scenario(initial_joint_pos=PAPER_GOAL)]
    env.reset([0])
    c = env.sims[0].clearances()
    assert c.target_per_link[5] < 0 < min(c.target_per_link[:5])   # the wrist overlaps the sphere
    _, _, _, info = env.step(np.zeros((1, 6)))
    assert info["target_clearance"][0] > 0 and info["p_l"][0] == 0.0
    assert env.stats["collision_steps"][0] == 0
    # a contact body (link 3 of a folded arm here) in the sphere is still one
    from ffm.training.reward import target_contact_clearance
    assert target_contact_clearance([0.5, 0.4, 0.3, -0.01, 0.2, -0.5, -0.6]) == pytest.approx(-0.01)
    assert target_contact_clearance([0.5, 0.4, 0.3, 0.2, 0.2, -0.5, -0.6]) == pytest.approx(0.2)


def test_training_draws_written_to_files_are_the_samplers_and_pass_the_file_check(tmp_path):
    """`scenarios sample --out DIR` (the scenarios a teacher plans on) writes the training sampler's own draws:
    each file loads to the draw of its seed, passes check_file, and is none of the held-out scenarios."""
    assert S.main(["sample", "--seed", "40", "--count", "3", "--out", str(tmp_path / "t")]) == 0
    files = sorted((tmp_path / "t").glob("*.scenario"))
    assert [f.name for f in files] == ["train-40.scenario", "train-41.scenario", "train-42.scenario"]
    sampler, kin = S.TaskSampler(), S.Kinematics()
    held = {S.scenario_key(ffsim.load_scenario_file(f)) for n in ("benchmark", "validation") for f in S.set_files(n)}
    for seed, f in zip((40, 41, 42), files):
        d = S.check_file(f, kin=kin)
        assert S.scenario_key(d.scenario, 6) == S.scenario_key(sampler.sample(seed).scenario, 6)
        assert S.scenario_key(d.scenario) not in held
        assert f"SeedSequence({seed}, spawn_key=({S.TRAINING},))" in f.read_text()
    assert S.main(["sample", "--count", "0", "--out", str(tmp_path / "u")]) == 2
    assert not (tmp_path / "u").exists()


def test_sample_out_onto_a_file_is_refused_with_the_path(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    assert S.main(["sample", "--count", "1", "--out", str(tmp_path / "f")]) == 2
    assert "not a directory" in capsys.readouterr().err and (tmp_path / "f").read_text() == "x"
