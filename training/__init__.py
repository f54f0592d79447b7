"""ffm training: a Gymnasium environment over the simulator's C ABI, the paper's reward (Eq. 20-28),
DDPG (paper-faithful, Table 3/5) and TD3, training with checkpoints/resume, and evaluation.

Modules: config (strict TOML configs), reward (Eq. 20-28), env (FFMBatchEnv, FFMEnv), ddpg, td3,
train (CLI), evaluate (CLI), bench (time breakdown), plots. See docs/training.md.
"""
