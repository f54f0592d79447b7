"""Configs: shipped cases carry the paper's values; bad files get an error naming the key."""
import pytest

from ffm.training import config
from conftest import CONFIGS


@pytest.mark.parametrize("case,p_j,noise", [(1, 0.0, False), (2, 0.005, False), (3, 0.005, True)])
def test_shipped_cases(case, p_j, noise):
    c = config.load(CONFIGS / f"case{case}.toml")
    r = c.reward
    assert (r.K_d, r.K_theta, r.d0, r.theta0_deg, r.r1, r.r2, r.p_Ob, r.d_Ob) == (0.1, 0.001, 0.2, 30.0, 1, 2, 0.5, 0.3)
    assert r.p_j == p_j and c.env.noise_on is noise
    a = c.agent
    assert (a.hidden_sizes, a.actor_lr, a.critic_lr, a.buffer_size, a.gamma, a.batch_size) == \
        ([400, 300], 1e-3, 1e-3, 50_000, 0.99, 128)
    assert c.env.episode_steps == 400 and c.env.scenario == "paper"


def write(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


def test_unknown_key_is_named(tmp_path):
    with pytest.raises(config.ConfigError, match=r"\[reward\].*unknown key\(s\) 'K_dd'"):
        config.load(write(tmp_path, "[reward]\nK_dd = 0.1\n"))


def test_unknown_section_is_named(tmp_path):
    with pytest.raises(config.ConfigError, match="unknown section.*'rewards'"):
        config.load(write(tmp_path, "[rewards]\nK_d = 0.1\n"))


def test_wrong_type_is_named(tmp_path):
    with pytest.raises(config.ConfigError, match=r"\[reward\]\.d0 = '0.2': expected float, got str"):
        config.load(write(tmp_path, "[reward]\nd0 = \"0.2\"\n"))
    with pytest.raises(config.ConfigError, match=r"\[env\]\.noise_on = 1: expected bool"):
        config.load(write(tmp_path, "[env]\nnoise_on = 1\n"))
    with pytest.raises(config.ConfigError, match=r"\[agent\]\.batch_size = 12.5: expected int"):
        config.load(write(tmp_path, "[agent]\nbatch_size = 12.5\n"))
    with pytest.raises(config.ConfigError, match=r"\[agent\].*hidden_sizes needs 2 values"):
        config.load(write(tmp_path, "[agent]\nhidden_sizes = [400, 300, 1]\n"))


def test_values_are_checked(tmp_path):
    with pytest.raises(config.ConfigError, match="obstacle_distance"):
        config.load(write(tmp_path, "[reward]\nobstacle_distance = \"centre\"\n"))
    with pytest.raises(config.ConfigError, match="max_substep"):
        config.load(write(tmp_path, "[env]\nmax_substep = 0.01\n"))
    with pytest.raises(config.ConfigError, match="algo"):
        config.load(write(tmp_path, "[run]\nalgo = \"sac\"\n"))
    with pytest.raises(config.ConfigError, match="not valid TOML"):
        config.load(write(tmp_path, "[run\n"))
    with pytest.raises(config.ConfigError, match="not found"):
        config.load(tmp_path / "missing.toml")


def test_td3_keys_only_with_td3(tmp_path):
    with pytest.raises(config.ConfigError, match="policy_delay"):
        config.load(write(tmp_path, "[agent]\npolicy_delay = 2\n"))
    c = config.load(write(tmp_path, "[run]\nalgo = \"td3\"\n[agent]\npolicy_delay = 3\n"))
    assert c.agent.policy_delay == 3


def test_overrides_and_round_trip(tmp_path):
    c = config.load(CONFIGS / "case1.toml", ["run.total_steps=1000", "env.scenario=\"random\"", "run.algo=td3"])
    assert c.run.total_steps == 1000 and c.env.scenario == "random" and c.run.algo == "td3"
    again = config.from_checkpoint_dict(c.to_dict())
    assert again.to_dict() == c.to_dict()
    with pytest.raises(config.ConfigError, match="override"):
        config.load(CONFIGS / "case1.toml", ["total_steps=5"])
