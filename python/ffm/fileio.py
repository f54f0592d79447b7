"""The one way ffm writes a file: whole or not at all, every write checked.

    atomic_write_bytes(path, data)          bytes
    atomic_write_text(path, text)           UTF-8 text
    atomic_write_json(path, obj)            JSON (finite numbers only: NaN is not JSON)
    atomic_write_via(path, write, suffix)   a writer that needs a file name (savefig, np.savez, torch.save)
    ensure_dir(path)                        an output folder: created, or refused when it is not a folder

Each writes a temporary file in the target's folder, flushes and fsyncs it, then renames it over the
target, so a reader (or a crash, or a full disk) sees the old file or the new one, never half of one. A
target that exists and is not a regular file (a device, a FIFO, a directory) is refused before anything is
written: renaming over /dev/null as root would replace the device. On any failure the temporary file is
removed and WriteError names the path and the reason; nothing is left under the final name or beside it.
"""
from __future__ import annotations

import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Callable


class WriteError(OSError):
    """A write that did not happen: the message names the file and why (no traceback needed)."""


def _check_target(path: Path) -> None:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    except OSError as e:
        raise WriteError(f"{path}: cannot check the target: {e.strerror}") from e
    if not stat.S_ISREG(st.st_mode):
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise WriteError(f"{path}: refusing to replace it: it is {kind}")


def atomic_write_via(path, write: Callable[[Path], None], suffix: str = "", mode: int = 0o644) -> Path:
    """Call write(tmp_path), then fsync and rename tmp_path over path. suffix: the temporary file's ending,
    for writers that pick the format from the name (".png", ".npz")."""
    path = Path(path)
    _check_target(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp" + suffix, dir=path.parent)
    except OSError as e:
        raise WriteError(f"{path}: cannot create a file in {path.parent}: {e.strerror or e}") from e
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except OSError as e:
        raise WriteError(f"{path}: write failed: {e.strerror or e}") from e
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def ensure_dir(path) -> Path:
    """Create the output folder path (and its parents); WriteError when it exists as something else (a
    device, a FIFO, a file) or cannot be made."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise WriteError(f"{path}: cannot check the output folder: {e.strerror}") from e
    if st is not None:
        if not stat.S_ISDIR(st.st_mode):
            raise WriteError(f"{path}: refusing to use it as the output folder: it is not a directory")
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise WriteError(f"{path}: cannot create the output folder: {e.strerror or e}") from e
    return path


def atomic_write_bytes(path, data: bytes, mode: int = 0o644) -> Path:
    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()   # a full disk shows here or in close(), both raise
    return atomic_write_via(path, write, mode=mode)


def atomic_write_text(path, text: str, mode: int = 0o644) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"), mode=mode)


def atomic_write_json(path, obj, indent: int = 1) -> Path:
    """allow_nan=False: a NaN metric is a lie in JSON (it is not JSON), so it fails here, loudly."""
    try:
        text = json.dumps(obj, indent=indent, allow_nan=False) + "\n"
    except ValueError as e:
        raise WriteError(f"{path}: not written: {e} (non-finite numbers are not JSON)") from e
    return atomic_write_text(path, text)
