"""Python view of the runtime's observation builder, through libffm_obs.so's C ABI.

Nothing about the layout is written here: field names, sizes, offsets, the state struct, the version and the
hash all come from the shared library, which is compiled from runtime/core/ffm_obs_layout.h. Training builds
its observations with build()/build_batch(), i.e. with the very code the flight runtime runs.

The library is found at $FFM_OBS_LIB, else <repo>/build/lib/libffm_obs.so (`make` builds it).
"""
import ctypes
import os
from pathlib import Path

import numpy as np

_REPO = Path(__file__).resolve().parents[2]
DEFAULT_LIB = _REPO / "build" / "lib" / "libffm_obs.so"


def _load(path=None):
    path = Path(path or os.environ.get("FFM_OBS_LIB") or DEFAULT_LIB)
    if not path.exists():
        raise FileNotFoundError(f"observation library {path} not found: run `make` (or set FFM_OBS_LIB)")
    lib = ctypes.CDLL(str(path))
    c_int, c_u32, c_size, c_dbl = ctypes.c_int, ctypes.c_uint32, ctypes.c_size_t, ctypes.c_double
    sig = {
        "ffm_obs_dim": (c_int, []), "ffm_obs_layout_version": (c_int, []), "ffm_obs_layout_hash": (c_u32, []),
        "ffm_obs_field_count": (c_int, []), "ffm_obs_field_name": (ctypes.c_char_p, [c_int]),
        "ffm_obs_field_offset": (c_int, [c_int]), "ffm_obs_field_size": (c_int, [c_int]),
        "ffm_obs_field_state_offset": (c_int, [c_int]), "ffm_obs_field_is_quat": (c_int, [c_int]),
        "ffm_obs_field_kind": (c_int, [c_int]),
        "ffm_obs_field_lo": (c_dbl, [c_int]), "ffm_obs_field_hi": (c_dbl, [c_int]),
        "ffm_state_size": (c_size, []), "ffm_obs_layout_string": (c_size, [ctypes.c_char_p, c_size]),
        "ffm_obs_build": (c_u32, [ctypes.c_void_p, ctypes.c_void_p]),
        "ffm_obs_build_batch": (c_u32, [ctypes.c_void_p, ctypes.c_void_p, c_size, ctypes.c_void_p]),
        "ffm_obs_check": (c_u32, [ctypes.c_void_p]),
    }
    for name, (res, args) in sig.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib, path


class ObsLayout:
    """The layout as the library reports it. fields: list of (name, obs_offset, size, state_offset, is_quat, lo, hi)."""

    def __init__(self, lib_path=None):
        self.lib, self.path = _load(lib_path)
        L = self.lib
        self.dim = L.ffm_obs_dim()
        self.version = L.ffm_obs_layout_version()
        self.hash = L.ffm_obs_layout_hash()
        n = L.ffm_obs_layout_string(None, 0)
        buf = ctypes.create_string_buffer(n + 1)
        L.ffm_obs_layout_string(buf, n + 1)
        self.canonical = buf.value.decode()
        self.fields = [
            (L.ffm_obs_field_name(i).decode(), L.ffm_obs_field_offset(i), L.ffm_obs_field_size(i),
             L.ffm_obs_field_state_offset(i), bool(L.ffm_obs_field_is_quat(i)),
             L.ffm_obs_field_lo(i), L.ffm_obs_field_hi(i))
            for i in range(L.ffm_obs_field_count())
        ]
        state = [f for f in self.fields if f[3] >= 0]
        # The C struct ffm_state, as a numpy dtype: fill it by field name, pass its bytes to the builder.
        self.state_dtype = np.dtype({
            "names": [f[0] for f in state],
            "formats": [("<f8", (f[2],)) for f in state],
            "offsets": [f[3] for f in state],
            "itemsize": L.ffm_state_size(),
        })
        self.field_names = [f[0] for f in self.fields]
        # "plain", "quat" or "angle" (an angle field is observed wrapped into [-pi, pi), whatever lo/hi allow)
        self.kinds = {f[0]: ("plain", "quat", "angle")[L.ffm_obs_field_kind(i)] for i, f in enumerate(self.fields)}
        self.slices = {f[0]: slice(f[1], f[1] + f[2]) for f in self.fields}

    def new_states(self, n=1):
        """Zeroed state records (quaternions must then be set: zero quaternions are a fault)."""
        return np.zeros(n, dtype=self.state_dtype)

    def build_batch(self, states):
        """states: array of state_dtype, shape (N,) -> (obs float32 (N, dim), faults uint32 (N,))."""
        states = np.ascontiguousarray(states, dtype=self.state_dtype)
        n = states.shape[0]
        obs = np.empty((n, self.dim), dtype=np.float32)
        faults = np.empty(n, dtype=np.uint32)
        self.lib.ffm_obs_build_batch(obs.ctypes.data, states.ctypes.data, n, faults.ctypes.data)
        return obs, faults

    def build(self, state):
        """One state record (or dict of field -> values) -> (obs float32 (dim,), fault bits)."""
        if isinstance(state, dict):
            rec = self.new_states(1)
            for k, v in state.items():
                rec[k][0] = v
            state = rec
        obs, faults = self.build_batch(np.atleast_1d(state))
        return obs[0], int(faults[0])

    def check(self, obs):
        obs = np.ascontiguousarray(obs, dtype=np.float32)
        if obs.shape != (self.dim,):
            raise ValueError(f"observation must have shape ({self.dim},), got {obs.shape}")
        return int(self.lib.ffm_obs_check(obs.ctypes.data))


def fnv1a32(data: bytes) -> int:
    """The hash function of the layout hash (only to cross-check the library, never to define a layout)."""
    h = 2166136261
    for b in data:
        h = ((h ^ b) * 16777619) & 0xFFFFFFFF
    return h
