import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

CONFIGS = ROOT / "training" / "configs"


@pytest.fixture(scope="session")
def case1():
    from ffm.training import config
    return config.load(CONFIGS / "case1.toml")


@pytest.fixture(autouse=True)
def _one_torch_thread():
    import torch
    torch.set_num_threads(1)  # the tests share 2 cores with everything else


@pytest.fixture(autouse=True)
def _private_jit_cache(tmp_path_factory, monkeypatch):
    """CasADi's jit objects (training/jit_cache.py) go to a cache of this test session, not the user's."""
    monkeypatch.setenv("FFM_JIT_CACHE", str(tmp_path_factory.getbasetemp() / "jit-cache"))
