"""End-to-end tests run inside a private network namespace (tools/netns_run.sh, see e2e.mk): every
process here shares it, and no LCM datagram can leave it."""
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("FFM_BIN", REPO / "build" / "bin"))
URL = "udpm://239.255.76.67:7667?ttl=0"
sys.path.insert(0, str(REPO))


def pytest_sessionstart(session):
    if os.environ.get("FFM_IN_NETNS") != "1":
        raise pytest.UsageError("tests/e2e must run inside a private network namespace: `make test-e2e` "
                                "(tools/netns_run.sh) does that")


class Procs:
    def __init__(self, tmp: Path):
        self.tmp = tmp
        self.procs = []

    def start(self, name, *args):
        out = open(self.tmp / f"{name}.out", "w")
        p = subprocess.Popen([*map(str, args)], stdout=out, stderr=subprocess.STDOUT)
        self.procs.append((name, p))
        return p

    def logger(self, path):
        p = self.start("logger", "lcm-logger", f"--lcm-url={URL}", "-f", path)
        time.sleep(0.3)
        return p

    def finish(self, logger, log_path, *running):
        """SIGTERM the processes still running (clean exit, summary), then close the log and read it."""
        from logtools import flightlog
        for p in running:
            if p.poll() is None:
                p.send_signal(15)
            p.wait(10)
        time.sleep(0.3)                     # the last messages reach the logger
        logger.send_signal(2)
        logger.wait(5)
        return flightlog.read(log_path)

    def output(self, name):
        return (self.tmp / f"{name}.out").read_text()

    def stop_all(self):
        for _, p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(2)
                try:
                    p.wait(5)
                except subprocess.TimeoutExpired:
                    p.kill()


@pytest.fixture
def procs(tmp_path):
    pr = Procs(tmp_path)
    yield pr
    pr.stop_all()
