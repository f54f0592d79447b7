"""The LCM message classes generated from lcmtypes/*.lcm (`make` runs lcm-gen into build/gen/lcm/python).

    from ffm.lcmtypes import robot_state_t, joint_command_t

lcm-gen names its Python package after the .lcm package, `ffm`, which is this package's name too, so the
generated modules are loaded here by file (each is self-contained) instead of being put on sys.path.
$FFM_LCM_PY overrides the folder (a sanitizer build, another build tree).
"""
from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from ffm import REPO

GEN_PY = Path(os.environ.get("FFM_LCM_PY") or REPO / "build" / "gen" / "lcm" / "python") / "ffm"
TYPES = ("episode_event_t", "joint_command_t", "robot_state_t", "runtime_event_t", "runtime_health_t")


def _load(name: str):
    path = GEN_PY / f"{name}.py"
    if not path.is_file():
        raise ImportError(f"generated LCM type {path} not found: run `make` first (or set FFM_LCM_PY)")
    spec = importlib.util.spec_from_file_location(f"{__name__}.{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return getattr(module, name)


episode_event_t = _load("episode_event_t")
joint_command_t = _load("joint_command_t")
robot_state_t = _load("robot_state_t")
runtime_event_t = _load("runtime_event_t")
runtime_health_t = _load("runtime_health_t")
