"""Hostile and bad inputs to the training CLIs (issue 13): nothing unpickles, bad values fail fast with
one line naming the field and nothing written, a full disk is one line naming the file."""
import errno
import io
import json
import os
import pickle
import subprocess
import sys

import pytest
import torch

from conftest import CONFIGS, ROOT
from ffm.training import train

FAST = ["--set", "env.max_substep=1e-3", "--set", "run.n_envs=2", "--set", "agent.learning_starts=200",
        "--set", "agent.batch_size=32", "--no-progress", "--set", "env.episode_steps=50",
        "--set", "run.eval_every_episodes=0"]


class Payload:
    """Unpickling this calls exec(), which writes a marker file: what a crafted resume file would do."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('pwned')",))


def test_pickle_payload_in_resume_is_refused_and_never_runs(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    marker = tmp_path / "PWNED"
    (out / "config.json").write_text("original\n")
    torch.save({"config": {}, "agent": Payload(marker)}, out / "resume.pt")
    # The payload is live: plain pickle (what weights_only=False did) would write the marker.
    with pytest.raises(SystemExit) as e:
        train.main(["--out", str(out), "--resume", "--no-progress"])
    msg = str(e.value)
    assert "--resume" in msg and "resume.pt" in msg and "refused" in msg and "not a plain-data resume file" in msg
    assert not marker.exists(), "the pickle ran"
    assert (out / "config.json").read_text() == "original\n"   # nothing rewritten
    # Same through the CLI: one line, no traceback, non-zero.
    p = subprocess.run([sys.executable, "-m", "ffm.training.train", "--out", str(out), "--resume"],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode != 0 and "Traceback" not in p.stderr and "refused" in p.stderr
    assert not marker.exists()
    # and the control: the same file through plain pickle does run (so the test above tests something)
    raw = io.BytesIO()
    pickle.dump(Payload(marker), raw)
    pickle.loads(raw.getvalue())
    assert marker.exists()


def test_resume_file_is_plain_data_and_round_trips(tmp_path):
    out = tmp_path / "r"
    assert train.main(["--config", str(CONFIGS / "case1.toml"), "--total-steps", "100", "--out", str(out)]
                      + FAST) == 0
    raw = torch.load(out / "resume.pt", weights_only=True)     # loads without unpickling any object
    assert set(train.RESUME_KEYS) <= set(raw)
    res = train.load_resume(out / "resume.pt")
    import numpy as np
    assert res["numpy_rng"][0] == "MT19937" and res["numpy_rng"][1].dtype == np.uint32
    assert isinstance(res["python_rng"], tuple) and res["buffer"]["obs"].dtype == np.float32
    x = {"a": (1, np.arange(5, dtype=np.uint32), [np.float64(0.5), None]), "b": np.zeros((2, 3), np.float32)}
    y = train.from_plain(train.to_plain(x))
    assert y["a"][0] == 1 and y["a"][1].dtype == np.uint32 and list(y["a"][1]) == [0, 1, 2, 3, 4]
    assert y["a"][2] == [0.5, None] and y["b"].shape == (2, 3)


@pytest.mark.parametrize("override,needle", [
    ("agent.actor_lr=nan", "[agent].actor_lr = nan: must be a finite number"),
    ("agent.critic_lr=inf", "[agent].critic_lr = inf: must be a finite number"),
    ("agent.actor_lr=-0.1", "[agent].actor_lr = -0.1: must be in (0, 1]"),
    ("agent.gamma=nan", "[agent].gamma = nan: must be a finite number"),
    ("reward.d0=0", "[reward].d0 = 0: must be in (0, inf)"),
    ("run.seed=-3", "[run].seed = -3: must be in [0, 4294967295]"),
    ("env.noise_amplitude=-1", "[env].noise_amplitude = -1: must be in [0, 1]"),
    ("random_scenario.obstacle_offset=[0.7, nan, 0]", "[random_scenario].obstacle_offset"),
    ("agent.nonsense=1", "unknown key(s) 'nonsense'"),
    ("noequals", "expected section.key=value"),
])
def test_bad_value_is_one_line_naming_the_field_and_nothing_is_written(tmp_path, override, needle):
    out = tmp_path / "r"
    p = subprocess.run([sys.executable, "-m", "ffm.training.train", "--config", str(CONFIGS / "case1.toml"),
                        "--out", str(out), "--set", override], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode != 0 and "Traceback" not in p.stderr, p.stderr
    assert needle in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert not out.exists()


def test_resume_with_a_bad_override_rewrites_nothing(tmp_path):
    out = tmp_path / "r"
    assert train.main(["--config", str(CONFIGS / "case1.toml"), "--total-steps", "100", "--out", str(out)]
                      + FAST) == 0
    before = {f.name: f.read_bytes() for f in out.iterdir()}
    for bad in ("agent.actor_lr=nan", "run.total_steps=0", "nosuch.key=1"):
        with pytest.raises(SystemExit, match="config error"):
            train.main(["--out", str(out), "--resume", "--set", bad, "--no-progress"])
        assert {f.name: f.read_bytes() for f in out.iterdir()} == before, bad


def test_full_disk_is_one_line_naming_the_file(tmp_path, monkeypatch):
    """ENOSPC at the first write: train exits non-zero naming the file, leaving no temporary file."""
    from full_disk import fill_disk
    fill_disk(monkeypatch)
    out = tmp_path / "r"
    with pytest.raises(SystemExit) as e:
        train.main(["--config", str(CONFIGS / "case1.toml"), "--total-steps", "100", "--out", str(out)] + FAST)
    assert "config.json" in str(e.value) and "No space left on device" in str(e.value)
    assert sorted(os.listdir(out)) == []


def test_out_onto_a_device_is_refused(tmp_path):
    """config.json as a character device (made with mknod, as root): refused, the device is untouched."""
    if os.geteuid() != 0:
        pytest.skip("mknod needs root")
    out = tmp_path / "r"
    out.mkdir()
    dev = out / "config.json"
    os.mknod(dev, 0o600 | 0o020000, os.makedev(1, 3))     # a /dev/null twin
    with pytest.raises(SystemExit) as e:
        train.main(["--config", str(CONFIGS / "case1.toml"), "--total-steps", "100", "--out", str(out)] + FAST)
    assert "config.json" in str(e.value) and "not a regular file" in str(e.value)
    import stat
    assert stat.S_ISCHR(os.stat(dev).st_mode)


SHIPPED = ROOT / "runtime" / "policy" / "paper_policy.pt"    # a train.py checkpoint: its config is a training config


CLI_ARGS = {"imitation": [], "evaluate": [str(SHIPPED)]}   # each CLI's own arguments, before --out


@pytest.mark.parametrize("cli,args,needle", [
    ("imitation", ["--substep", "nan"], "--substep must be a finite number"),
    ("imitation", ["--noise-fraction", "inf"], "--noise-fraction must be a finite number"),
    ("imitation", ["--action-noise", "-1"], "--action-noise must be a finite number"),
    ("imitation", ["--delay-fraction", "nan"], "--delay-fraction"),
    ("imitation", ["--episodes", "0"], "--episodes"),
    ("imitation", ["--seed", "-1"], "--seed"),
    ("imitation", ["--paper-fraction", "nan"], "--paper-fraction must be a finite number"),
    ("imitation", ["--paper-fraction", "1.5"], "--paper-fraction must be a finite number"),
    ("imitation", ["--teacher", "oracle"], "--teacher: invalid choice: 'oracle'"),
    ("evaluate", ["--seeds", "0"], "--seeds 0: must be in"),
    ("evaluate", ["--threads", "0"], "--threads 0: must be in"),
    ("evaluate", ["--set", "reward.d0=nan"], "[reward].d0 = nan: must be a finite number"),
    ("evaluate", ["--set", "env.max_substep=inf"], "[env].max_substep = inf: must be a finite number"),
    ("evaluate", ["--set", "oops"], "expected section.key=value"),
])
def test_training_cli_refuses_bad_input_before_any_work(tmp_path, cli, args, needle):
    """The imitation CLI exits 2 on a bad number; evaluate exits non-zero. One line, no traceback, no --out."""
    out = tmp_path / cli
    p = subprocess.run([sys.executable, "-m", f"ffm.training.{cli}", *CLI_ARGS[cli], "--out", str(out), *args],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    if cli == "imitation":
        assert p.returncode == 2, p.stderr
    assert p.returncode != 0 and needle in p.stderr and "Traceback" not in p.stderr, p.stderr
    assert not out.exists()


def test_evaluate_out_onto_a_device_is_refused_before_the_episodes(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("mknod needs root")
    dev = tmp_path / "dev"
    os.mknod(dev, 0o600 | 0o020000, os.makedev(1, 3))
    p = subprocess.run([sys.executable, "-m", "ffm.training.evaluate", str(SHIPPED), "--out", str(dev),
                        "--seeds", "1"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode != 0 and str(dev) in p.stderr and "not a directory" in p.stderr, p.stderr
    import stat
    assert stat.S_ISCHR(os.stat(dev).st_mode)
