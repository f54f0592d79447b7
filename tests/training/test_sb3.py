"""Users bring their own algorithms: the environment runs under stable-baselines3's TD3."""
import dataclasses

from ffm.training.env import FFMEnv


def test_stable_baselines3_td3_runs_a_few_hundred_steps(case1, tmp_path, monkeypatch):
    from stable_baselines3 import TD3
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3"))   # its logger's folder, else a new /tmp/SB3-<time> per run
    cfg = dataclasses.replace(case1, env=dataclasses.replace(case1.env, max_substep=1e-3, episode_steps=100))
    model = TD3("MlpPolicy", FFMEnv(cfg), learning_starts=100, batch_size=32, policy_kwargs={"net_arch": [64, 64]},
                seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300
