"""A content-addressed cache of the objects CasADi's jit compiles, so that gcc runs once per machine, not
once per process (training/time_optimal.py compile_dynamics: 8 functions, 63 MB of C, 20-30 min of gcc).

CasADi's "shell" jit compiles each generated function with `COMPILER FLAGS -fPIC -c SRC.c -o OUT.o`, then
links it. compile_dynamics names this module as that COMPILER (through a two-line wrapper script in its
private directory):

    python -m ffm.training.jit_cache -O1 -fPIC -c /tmp/.../jit_tmpXXXX.c -o /tmp/.../obj.o

The generated C is the same bytes for the same expression in every process (only its file name is random),
so the object is looked up by SHA-256 of: the compiler's identity (`gcc --version`), the arguments other
than the two paths, and the source's bytes. A hit copies the object; a miss runs gcc and keeps its object.

Objects are code that gets loaded into the optimiser: the cache directory must be the user's own and
writable by nobody else (created 0700; a directory of another owner or with group/other write is refused
and gcc runs uncached, with a warning). Objects enter it by atomic rename of a complete file only.
FFM_JIT_CACHE=DIR chooses the directory (default ~/.cache/ffm/casadi-jit); FFM_JIT_CACHE=off disables it.
FFM_JIT_CC names the compiler (default gcc).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

DEFAULT_DIR = Path.home() / ".cache" / "ffm" / "casadi-jit"


def cache_dir() -> Path | None:
    v = os.environ.get("FFM_JIT_CACHE", "")
    if v == "off":
        return None
    return Path(v) if v else DEFAULT_DIR


def private_dir(d: Path) -> str | None:
    """Create d (0700) if missing; None when it is fit to load code from, else why not."""
    try:
        d.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = os.stat(d, follow_symlinks=False)
    except OSError as e:
        return f"{d}: {e.strerror or e}"
    if not stat.S_ISDIR(st.st_mode):
        return f"{d}: not a directory"
    if st.st_uid != os.getuid():
        return f"{d}: owned by uid {st.st_uid}, not this user"
    if st.st_mode & 0o022:
        return f"{d}: writable by group or others (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def _paths(args: list[str]) -> tuple[int, int] | None:
    """Indices of the source (the one *.c argument) and of the output (after -o), or None."""
    srcs = [i for i, a in enumerate(args) if a.endswith(".c")]
    outs = [i + 1 for i, a in enumerate(args[:-1]) if a == "-o"]
    if len(srcs) != 1 or len(outs) != 1 or "-c" not in args:
        return None
    return srcs[0], outs[0]


def key(cc: str, args: list[str], src: bytes) -> str:
    """The object's name: SHA-256 of the compiler's identity, the other arguments and the source."""
    ver = subprocess.run([cc, "--version"], capture_output=True, text=True, check=True).stdout.splitlines()[:1]
    h = hashlib.sha256()
    for part in (cc, *ver, *args):
        h.update(part.encode() + b"\0")
    h.update(src)
    return h.hexdigest()


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    cc = os.environ.get("FFM_JIT_CC", "gcc")
    where = _paths(args)
    d = cache_dir()
    why = None if d is None or where is None else private_dir(d)
    if why is not None:
        print(f"jit_cache: not caching: {why}", file=sys.stderr)
    if d is None or where is None or why is not None:
        return subprocess.call([cc, *args])
    i_src, i_out = where
    src, out = Path(args[i_src]), Path(args[i_out])
    rest = [a for i, a in enumerate(args) if i not in (i_src, i_out)]
    try:
        k = key(cc, rest, src.read_bytes())
    except (OSError, subprocess.CalledProcessError) as e:
        print(f"jit_cache: not caching: {e}", file=sys.stderr)
        return subprocess.call([cc, *args])
    hit = d / f"{k}.o"
    if hit.is_file():
        shutil.copyfile(hit, out)
        return 0
    rc = subprocess.call([cc, *args])
    if rc == 0:
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".", suffix=".o.tmp")
        os.close(fd)
        try:
            shutil.copyfile(out, tmp)
            os.replace(tmp, hit)
        except OSError as e:
            print(f"jit_cache: could not keep {hit}: {e.strerror or e}", file=sys.stderr)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return rc


def wrapper_script(directory: str) -> str:
    """An executable in directory (the caller's private one) that CasADi can name as its compiler: it runs
    this module with this interpreter. The path of it."""
    import shlex
    path = os.path.join(directory, "ffm-jit-cc")
    with open(path, "w") as f:
        f.write(f"#!/bin/sh\nexec {shlex.quote(sys.executable)} -m ffm.training.jit_cache \"$@\"\n")
    os.chmod(path, 0o700)
    return path


if __name__ == "__main__":
    sys.exit(main())
