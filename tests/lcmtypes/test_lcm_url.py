"""One rule for LCM URLs in C and Python: ffm.lcmurl.check and lcmtypes/ffm_lcm_url.h agree on every URL of
the table (the C check compiled here into a 10-line harness), and the table's expectations hold."""
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from ffm import lcmurl

ROOT = Path(__file__).resolve().parents[2]
G = "udpm://239.255.76.67:7667"
TABLE = [  # (url, accepted)
    (f"{G}?ttl=0", True), ("udpm://?ttl=0", True), ("udpm://224.0.0.1:1?ttl=0", True),
    ("udpm://239.255.255.255:65535?ttl=0", True), ("memq://", True), ("file:///tmp/x.lcmlog", True),
    (f"{G}?ttl=05", False), (f"{G}?ttl=00", False), (f"{G}?ttl=0&ttl=1", False), (f"{G}?attl=0", False),
    (G, False), (f"{G}?ttl=0x", False), (f"{G}?ttl=1", False), (f"{G}?TTL=0", False), (f"{G}?ttl=+0", False),
    (f"{G}?ttl=", False), (f"{G}?ttl=0&recv_buf_size=1", False), (f"{G}?recv_buf_size=1&ttl=0", False),
    (f"{G}?ttl=0#x", False), (f"{G}?", False), (f"{G}?ttl=0 ", False), (f"{G}?ttl=-0", False),
    ("udpm://10.0.0.1:7667?ttl=0", False), ("udpm://239.255.76.067:7667?ttl=0", False),
    ("udpm://0xef.255.76.67:7667?ttl=0", False), ("udpm://239.255.76:7667?ttl=0", False),
    ("udpm://239.255.76.67?ttl=0", False), ("udpm://239.255.76.67:0?ttl=0", False),
    ("udpm://239.255.76.67:65536?ttl=0", False), ("udpm://239.255.76.67:07667?ttl=0", False),
    ("udpm://239.255.76.67:7667/x?ttl=0", False), ("udpm://240.0.0.1:7667?ttl=0", False),
    ("udpm://239.256.0.1:7667?ttl=0", False), ("tcpq://127.0.0.1:7700", False), ("udp://x?ttl=0", False),
    ("", False), ("file://", False), ("udpm:/239.255.76.67:7667?ttl=0", False),
    (f"{G}?ttl=0\n", False), (f"{G}?ttl=0\u00e9", False), ("UDPM://239.255.76.67:7667?ttl=0", False),
    (f"{G}?ttl=0&", False), (f"{G}?&ttl=0", False), ("udpm://" + "1" * 2000 + "?ttl=0", False),
]

HARNESS = r"""
#include <stdio.h>
#include "ffm_lcm_url.h"
int main(int argc, char **argv) {
    int k;
    char why[200];
    for (k = 1; k < argc; k++) printf("%d\n", ffm_lcm_url_check(argv[k], NULL, why, sizeof why) == 0);
    return 0;
}
"""


@pytest.mark.parametrize("url,ok", TABLE, ids=[repr(u)[:60] for u, _ in TABLE])
def test_python_check_matches_the_table(url, ok):
    assert lcmurl.accepted(url) is ok
    if not ok:
        with pytest.raises(lcmurl.BadURL) as e:
            lcmurl.check(url)
        assert str(e.value) and "\n" not in str(e.value)


@pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None, reason="needs a C compiler")
def test_c_and_python_agree_on_every_url(tmp_path):
    header = ROOT / "lcmtypes" / "ffm_lcm_url.h"
    if not header.exists():
        pytest.skip("lcmtypes/ffm_lcm_url.h not there yet")
    src = tmp_path / "h.c"
    src.write_text(HARNESS)
    exe = tmp_path / "h"
    subprocess.run([os.environ.get("CC", "cc"), "-std=c99", "-Wall", "-Werror", f"-I{header.parent}", str(src),
                    "-o", str(exe)], check=True)
    urls = [u for u, _ in TABLE if u and "\n" not in u]       # one per line of output: no empty, no newline
    out = subprocess.run([str(exe), *urls], capture_output=True, text=True, check=True).stdout.split()
    c = dict(zip(urls, (x == "1" for x in out)))
    diff = {u: (c[u], lcmurl.accepted(u)) for u in urls if c[u] != lcmurl.accepted(u)}
    assert not diff, f"C vs Python disagree (C, Python): {diff}"
    # the empty string and a newline travel through argv too
    out = subprocess.run([str(exe), "", f"{G}?ttl=0\n"], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["0", "0"] and not lcmurl.accepted("") and not lcmurl.accepted(f"{G}?ttl=0\n")


def test_fault_proxy_refuses_ttl_05():
    import subprocess as sp
    import sys
    p = sp.run([sys.executable, "-m", "ffm.flight.fault_proxy", "--report", "/nonexistent/r.json",
                "--lcm-url", f"{G}?ttl=05"], capture_output=True, text=True, timeout=60)
    assert p.returncode != 0 and "ttl must be exactly 0" in p.stderr and "Traceback" not in p.stderr
