"""A full disk for ffm.fileio, in process: every file it opens for writing fails with ENOSPC."""
import builtins
import errno
import os


class _Full:
    def __init__(self, f):
        self.f = f

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.f.close()

    def write(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def flush(self):
        pass

    def fileno(self):
        return self.f.fileno()


def fill_disk(monkeypatch):
    from ffm import fileio

    def full_open(file, mode="r", *a, **k):
        f = builtins.open(file, mode, *a, **k)
        return _Full(f) if "w" in mode else f
    monkeypatch.setattr(fileio, "open", full_open, raising=False)
