"""training/jit_cache.py: CasADi's jit objects served from a private content-addressed cache."""
import os
import subprocess
import sys

import pytest

from ffm.training import jit_cache

TOY = r"""
import casadi as ca, sys, tempfile
from ffm.training import jit_cache
x = ca.SX.sym("x", 3); u = ca.SX.sym("u", 1)
e = ca.vertcat(x[1], -ca.sin(x[0]) * x[2] + u, x[0] * x[1])
work = tempfile.mkdtemp()
f = ca.Function("f", [x, u], [e], {"jit": True, "compiler": "shell",
                "jit_options": {"flags": ["-O1"], "directory": work + "/", "compiler": jit_cache.wrapper_script(work)}})
g = f.reverse(1)
print(float(f([0.3, 2, 3], [4])[1]), float(g([0.3, 2, 3], [4], 0, [0, 1, 0])[0][0]))
"""


def _run(env):
    return subprocess.run([sys.executable, "-c", TOY], capture_output=True, text=True, env={**os.environ, **env})


def test_a_second_process_takes_the_objects_from_the_cache_and_computes_the_same(tmp_path):
    cache = tmp_path / "cache"
    log = tmp_path / "cc.log"
    cc = tmp_path / "cc"                         # gcc that logs each call: the number of compiles
    cc.write_text(f"#!/bin/sh\necho \"$@\" >> {log}\nexec gcc \"$@\"\n")
    cc.chmod(0o700)
    first = _run({"FFM_JIT_CACHE": str(cache), "FFM_JIT_CC": str(cc)})
    assert first.returncode == 0, first.stderr
    compiles = [ln for ln in log.read_text().splitlines() if " -c " in f" {ln} "]
    assert len(compiles) == 2                    # f and its reverse derivative
    assert len(list(cache.glob("*.o"))) == 2
    assert (os.stat(cache).st_mode & 0o777) == 0o700
    # the same compiler (path and --version are part of the key) now cannot compile, only link: only the cache
    # can serve the objects
    cc.write_text("#!/bin/sh\nfor a in \"$@\"; do [ \"$a\" = -c ] && exit 1; done\nexec gcc \"$@\"\n")
    broken = cc
    again = _run({"FFM_JIT_CACHE": str(cache), "FFM_JIT_CC": str(cc)})
    assert again.returncode == 0, again.stderr
    assert again.stdout == first.stdout
    off = _run({"FFM_JIT_CACHE": "off", "FFM_JIT_CC": str(broken)})      # and off means off
    assert off.returncode != 0


def test_a_cache_others_can_write_is_not_used(tmp_path, capsys):
    d = tmp_path / "shared"
    d.mkdir()
    d.chmod(0o777)
    assert "writable by group or others" in jit_cache.private_dir(d)
    src = tmp_path / "a.c"
    src.write_text("int a(void) { return 1; }\n")
    os.environ["FFM_JIT_CACHE"] = str(d)
    try:
        rc = jit_cache.main(["-O1", "-fPIC", "-c", str(src), "-o", str(tmp_path / "a.o")])
    finally:
        del os.environ["FFM_JIT_CACHE"]
    assert rc == 0 and (tmp_path / "a.o").exists()      # compiled, uncached
    assert list(d.iterdir()) == []
    assert "not caching" in capsys.readouterr().err


@pytest.mark.parametrize("change", ["-O2", "src"])
def test_the_key_changes_with_the_flags_and_the_source(change):
    base = jit_cache.key("gcc", ["-O1", "-fPIC", "-c"], b"int a;")
    other = (jit_cache.key("gcc", ["-O2", "-fPIC", "-c"], b"int a;") if change == "-O2"
             else jit_cache.key("gcc", ["-O1", "-fPIC", "-c"], b"int b;"))
    assert other != base
