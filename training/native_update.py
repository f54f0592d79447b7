"""agent.update = "native": the DDPG update of training/stacked.py (make_update) in C++ over oneDNN.

    fn = native_update_fn(sl_a, n_a, sl_c, n_c, obs_dim, act_dim, hidden, gamma, tau, low_dtype, pre_tanh_l2)
    critic_loss, actor_loss = fn(actor_step, *make_update's arguments)

The buffers are StackedDDPG's (flat fp32 rows, Adam's m and v, the bf16 copies): nothing is copied in or out, the
library reads and writes them in place through their data pointers, one learner (row) at a time. So the
nn.Modules, checkpoints, the exporter and --resume files are those of the graph update; only who computes the
update changes. Why: inside the compiled graph a GEMM call cost about twice oneDNN's own execution time
(docs/training.md, session 6's profile); the library calls primitives created once per shape.

The library is found at $FFM_UPDATE_LIB, else <repo>/build/lib/libffm_update.so (`make` builds it; it links
Debian's libdnnl, tools/deps.sh). Its ctypes mirror below is checked field by field against the library's own
offsets at load, so a header change that is not mirrored here fails loudly instead of corrupting memory.
"""
from __future__ import annotations

import ctypes
import os
import threading
from pathlib import Path

import torch

_REPO = Path(__file__).resolve().parents[1]
DEFAULT_LIB = _REPO / "build" / "lib" / "libffm_update.so"
ABI_VERSION = 1

_i32, _f32, _pf, _pu16 = ctypes.c_int32, ctypes.c_float, ctypes.POINTER(ctypes.c_float), ctypes.c_void_p


class Shape(ctypes.Structure):
    _fields_ = [("abi_version", _i32), ("obs_dim", _i32), ("act_dim", _i32), ("hidden1", _i32), ("hidden2", _i32),
                ("batch", _i32), ("bf16", _i32), ("actor_offsets", _i32 * 6), ("actor_row", _i32),
                ("critic_offsets", _i32 * 6), ("critic_row", _i32), ("gamma", _f32), ("tau", _f32),
                ("pre_tanh_l2", _f32)]


_PTRS = ("obs", "act", "rew", "next_obs", "done", "mean_a", "std_a", "mean_c", "std_c")
_SCALARS = ("actor_step_size", "actor_bc2_sqrt", "critic_step_size", "critic_bc2_sqrt")
_ROWS = ("actor", "critic", "actor_target", "critic_target", "actor_m", "actor_v", "critic_m", "critic_v")
_LOW = ("actor_low", "critic_low", "actor_target_low", "critic_target_low")


class IO(ctypes.Structure):
    _fields_ = ([(n, ctypes.c_void_p) for n in _PTRS] + [(n, _f32) for n in _SCALARS]
                + [(n, ctypes.c_void_p) for n in _ROWS] + [(n, ctypes.c_void_p) for n in _LOW]
                + [("actor_step", _i32), ("critic_loss", _f32), ("actor_loss", _f32)])


_lib_cache: dict = {}


def load(path=None):
    """The library (cached per path), its ctypes signatures set and its struct layout checked against ours."""
    path = Path(path or os.environ.get("FFM_UPDATE_LIB") or DEFAULT_LIB)
    if path in _lib_cache:
        return _lib_cache[path]
    if not path.exists():
        raise FileNotFoundError(f"native update library {path} not found: run `make` (or set FFM_UPDATE_LIB)")
    lib = ctypes.CDLL(str(path))       # CDLL: the GIL is released during each call (the simulators run beside it)
    vp, c_size, c_long, c_int = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_long, ctypes.c_int
    sig = {"ffm_update_create": (vp, [ctypes.POINTER(Shape), ctypes.c_char_p, c_size]),
           "ffm_update_destroy": (None, [vp]), "ffm_update_step": (c_int, [vp, ctypes.POINTER(IO)]),
           "ffm_update_steps": (c_int, [vp, ctypes.POINTER(IO), c_int]),
           "ffm_update_error": (ctypes.c_char_p, [vp]), "ffm_update_gemm_impl": (ctypes.c_char_p, [vp]),
           "ffm_update_abi_version": (c_int, []), "ffm_update_shape_size": (c_size, []),
           "ffm_update_io_size": (c_size, []), "ffm_update_shape_offset": (c_long, [c_int]),
           "ffm_update_io_offset": (c_long, [c_int])}
    for name, (res, args) in sig.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    if lib.ffm_update_abi_version() != ABI_VERSION:
        raise RuntimeError(f"{path}: ABI version {lib.ffm_update_abi_version()}, this module speaks {ABI_VERSION}: "
                           "rebuild it (make)")
    for struct, size_fn, off_fn in ((Shape, lib.ffm_update_shape_size, lib.ffm_update_shape_offset),
                                    (IO, lib.ffm_update_io_size, lib.ffm_update_io_offset)):
        ours = [getattr(struct, f[0]).offset for f in struct._fields_]
        theirs = [off_fn(i) for i in range(len(ours) + 1)]
        if size_fn() != ctypes.sizeof(struct) or theirs[:-1] != ours or theirs[-1] != -1:
            raise RuntimeError(f"{path}: {struct.__name__} layout differs from training/native_update.py's mirror "
                               f"(size {size_fn()} vs {ctypes.sizeof(struct)}, offsets {theirs} vs {ours})")
    _lib_cache[path] = lib
    return lib


def _base(t: torch.Tensor, dtype: torch.dtype, k: int, per_row: int, name: str) -> tuple[int, int]:
    """(address of row 0, bytes per row) of a contiguous CPU tensor of k rows of per_row values, else ValueError:
    the library trusts these sizes, so nothing reaches it unchecked."""
    if t.dtype != dtype or t.device.type != "cpu" or not t.is_contiguous() or t.dim() < 1 or t.shape[0] != k \
            or t.numel() != k * per_row:
        raise ValueError(f"native update: {name} must be a contiguous CPU {dtype} tensor of {k} rows of {per_row} "
                         f"values, got {t.dtype} {t.device} shape {tuple(t.shape)} contiguous={t.is_contiguous()}")
    return t.data_ptr(), per_row * t.element_size()


def bf16_supported(lib_path=None) -> bool:
    """Whether this CPU gives oneDNN bf16 matmul primitives (AVX-512 BF16 or AMX; an AVX2 CPU has none): the
    library is asked to create a small bf16 update, the answer cached per library."""
    lib = load(lib_path)
    key = ("bf16", id(lib))
    if key not in _lib_cache:
        # a one-layer-wide shape (obs 1, act 1, hidden 1): the rows hold each tensor back to back
        shape = Shape(abi_version=ABI_VERSION, obs_dim=1, act_dim=1, hidden1=1, hidden2=1, batch=1, bf16=1,
                      actor_row=8, critic_row=8, gamma=0.9, tau=0.1, pre_tanh_l2=0.0)
        shape.actor_offsets[:] = [0, 1, 2, 3, 4, 5]
        shape.critic_offsets[:] = [0, 2, 3, 4, 5, 6]
        err = ctypes.create_string_buffer(512)
        h = lib.ffm_update_create(ctypes.byref(shape), err, len(err))
        if h:
            lib.ffm_update_destroy(h)
        elif b"oneDNN" not in err.value:
            raise RuntimeError(f"bf16 probe: {err.value.decode(errors='replace')}")   # the probe's shape is wrong
        _lib_cache[key] = bool(h)
    return _lib_cache[key]


class NativeUpdate:
    """make_update's function, computed by libffm_update.so. One library object per batch size (made on first
    use), the K learners' rows stepped one after the other (every row's update is the single learner's).
    __call__ is one update; prepare() lays out n of them for one library call."""

    def __init__(self, sl_a, n_a, sl_c, n_c, obs_dim, act_dim, hidden, gamma, tau, low_dtype, pre_tanh_l2=0.0,
                 lib_path=None, threads=1):
        if low_dtype not in (None, torch.bfloat16):
            raise ValueError(f"native update: low_dtype {low_dtype}: None (fp32) or torch.bfloat16")
        if threads not in (1, 2):
            raise ValueError(f"native update: threads {threads!r}: 1 or 2")
        self.threads = threads
        if len(sl_a) != 6 or len(sl_c) != 6:
            raise ValueError("native update: the actor and the critic must have 3 linear layers each")
        self.lib = load(lib_path)
        self.bf16 = low_dtype is not None
        if self.bf16 and not bf16_supported(lib_path):
            raise ValueError("native update: this CPU has no bf16 GEMMs (oneDNN needs AVX-512 BF16 or AMX): set "
                             "agent.gemm_dtype = \"fp32\"")
        self.shape = Shape(abi_version=ABI_VERSION, obs_dim=obs_dim, act_dim=act_dim, hidden1=hidden[0],
                           hidden2=hidden[1], batch=0, bf16=int(self.bf16), actor_row=n_a, critic_row=n_c,
                           gamma=gamma, tau=tau, pre_tanh_l2=pre_tanh_l2)
        self.shape.actor_offsets[:] = [o for o, _, _ in sl_a]
        self.shape.critic_offsets[:] = [o for o, _, _ in sl_c]
        self._handles: dict[tuple[int, int], int] = {}

    def handle(self, batch: int, thread: int = 0) -> int:
        """The library object for this batch size and calling thread (its scratch buffers are its own)."""
        h = self._handles.get((batch, thread))
        if h is None:
            self.shape.batch = batch
            err = ctypes.create_string_buffer(512)
            h = self.lib.ffm_update_create(ctypes.byref(self.shape), err, len(err))
            if not h:
                raise RuntimeError(err.value.decode(errors="replace"))
            self._handles[(batch, thread)] = h
        return h

    def gemm_impl(self, batch: int = 128) -> str:
        return self.lib.ffm_update_gemm_impl(self.handle(batch)).decode()

    def __del__(self):
        for h in getattr(self, "_handles", {}).values():
            self.lib.ffm_update_destroy(h)

    def __call__(self, actor_step, obs, act, rew, next_obs, done, mean_a, std_a, mean_c, std_c, adam_a, adam_c,
                 *buffers):
        """One update of every row: make_update's signature (actor_step first); returns (critic_loss, actor_loss),
        (K,) tensors."""
        return self.prepare([actor_step], [adam_a], [adam_c], [(obs, act, rew, next_obs, done)],
                            (mean_a, std_a, mean_c, std_c), buffers)()

    def prepare(self, actor_steps, adams_a, adams_c, batches, normalization, buffers):
        """n updates of every row, checked and laid out now (the caller's thread), run later by the returned
        function in one library call (in the learner thread: it needs the GIL once, to return the last
        update's losses as (K,) tensors). batches[i]: update i's (obs, act, rew, next_obs, done), K rows each;
        adams_a[i], adams_c[i]: adam_scalars() of update i; normalization: (mean_a, std_a, mean_c, std_c);
        buffers: (Pa, Pc, Pat, Pct, Ma, Va, Mc, Vc, La, Lc, Lat, Lct). The tensors must stay as they are
        until the function has run (the caller holds them: the buffers are the agent's, the batches are kept
        alive by the returned function)."""
        n = len(batches)
        if not (n == len(actor_steps) == len(adams_a) == len(adams_c)) or n == 0:
            raise ValueError("native update: one actor_step flag and one pair of Adam scalars per batch, at least one")
        k, bsz = batches[0][0].shape[0], batches[0][0].shape[1]
        # rows [0, split) on the calling thread, [split, k) on a second one (threads = 2 and k >= 2): each row's
        # n updates stay in order on one thread, and rows share nothing, so the result is that of one thread
        split = (k + 1) // 2 if self.threads == 2 and k >= 2 else k
        parts = [(0, split), (split, k)] if split < k else [(0, k)]
        handles = [self.handle(bsz, t) for t in range(len(parts))]
        sh = self.shape
        o, a, na, nc = sh.obs_dim, sh.act_dim, sh.actor_row, sh.critic_row
        f32, low = torch.float32, torch.bfloat16
        mean_a, std_a, mean_c, std_c = normalization
        Pa, Pc, Pat, Pct, Ma, Va, Mc, Vc, La, Lc, Lat, Lct = buffers
        fixed = [("mean_a", mean_a, f32, o), ("std_a", std_a, f32, o), ("mean_c", mean_c, f32, o),
                 ("std_c", std_c, f32, o), ("actor", Pa, f32, na), ("critic", Pc, f32, nc),
                 ("actor_target", Pat, f32, na), ("critic_target", Pct, f32, nc), ("actor_m", Ma, f32, na),
                 ("actor_v", Va, f32, na), ("critic_m", Mc, f32, nc), ("critic_v", Vc, f32, nc)]
        if self.bf16:
            fixed += [("actor_low", La, low, na), ("critic_low", Lc, low, nc), ("actor_target_low", Lat, low, na),
                      ("critic_target_low", Lct, low, nc)]
        fixed = [(name, *_base(t, dtype, k, m, name)) for name, t, dtype, m in fixed]
        ios = [(IO * (n * (hi - lo)))() for lo, hi in parts]   # per part: update i's rows lo..hi-1, then i + 1's
        for i, (batch, flag, sa, sc) in enumerate(zip(batches, actor_steps, adams_a, adams_c)):
            obs, act, rew, next_obs, done = batch
            if obs.shape[:2] != (k, bsz):
                raise ValueError(f"native update: batch {i} has shape {tuple(obs.shape)}, batch 0 {(k, bsz)}")
            rows = [(name, *_base(t, f32, k, m, name)) for name, t, m in
                    (("obs", obs, bsz * o), ("act", act, bsz * a), ("rew", rew, bsz), ("next_obs", next_obs, bsz * o),
                     ("done", done, bsz))] + fixed
            scalars = (float(sa[0]), float(sa[1]), float(sc[0]), float(sc[1]), int(bool(flag)))
            for r in range(k):
                part = 0 if r < split else 1
                lo, hi = parts[part]
                io = ios[part][i * (hi - lo) + r - lo]
                for name, base, row_bytes in rows:
                    setattr(io, name, base + r * row_bytes)
                io.actor_step_size, io.actor_bc2_sqrt, io.critic_step_size, io.critic_bc2_sqrt, io.actor_step = scalars
        lib = self.lib

        def run_part(t):
            lo, hi = parts[t]
            if lib.ffm_update_steps(handles[t], ios[t], n * (hi - lo)) != 0:
                return lib.ffm_update_error(handles[t]).decode(errors="replace")
            return None

        def run(_keep=batches):
            if len(parts) == 1:
                errors = [run_part(0)]
            else:   # the second part in a thread of its own; ctypes releases the GIL during each library call
                second: list = []
                worker = threading.Thread(target=lambda: second.append(run_part(1)), name="ffm-update-1")
                worker.start()
                first = run_part(0)
                worker.join()
                errors = [first] + second
            for e in errors:
                if e is not None:
                    raise RuntimeError(e)
            last = [io for t, (lo, hi) in enumerate(parts) for io in ios[t][(n - 1) * (hi - lo):]]
            return (torch.tensor([io.critic_loss for io in last]), torch.tensor([io.actor_loss for io in last]))
        return run
