"""Torque profiles for physics checks: bounded, deterministic, held per 0.025 s control step."""
import numpy as np

BOUNDS = np.array([6.0, 6.0, 6.0, 3.0, 3.0, 3.0])
CONTROL_DT = 0.025


def sinusoids(n_steps: int = 400, fraction: float = 0.8) -> np.ndarray:
    """`fraction` of each bound, a different frequency and phase per joint (the study's 'aggressive' case)."""
    t = np.arange(n_steps)[:, None] * CONTROL_DT
    freq = np.array([0.13, 0.21, 0.17, 0.29, 0.23, 0.37])  # Hz, mutually incommensurate
    return fraction * BOUNDS * np.sin(2 * np.pi * freq * t + np.arange(6))


def random_bounded(n_steps: int = 400, seed: int = 0, fraction: float = 1.0) -> np.ndarray:
    """Uniform random torques within `fraction` of the bounds, new every control step."""
    rng = np.random.default_rng(seed)
    return fraction * BOUNDS * rng.uniform(-1.0, 1.0, size=(n_steps, 6))
