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


def pytest_sessionstart(session):
    if os.environ.get("FFM_IN_NETNS") != "1":
        raise pytest.UsageError("tests/e2e must run inside a private network namespace: `make test-e2e` "
                                "(tools/netns_run.sh) does that")


def publish_state(lc, seq, episode=0, **override):
    """A hand-made robot state (the paper's start pose and scenario) on FFM_STATE; override sets fields."""
    from ffm.lcmtypes import robot_state_t
    m = robot_state_t()
    m.seq, m.episode, m.sim_time = seq, episode, 0.025 * seq
    m.ee_pos = [0.0, 0.0, 2.675]
    m.ee_quat = [1.0, 0.0, 0.0, 0.0]
    m.base_quat = [1.0, 0.0, 0.0, 0.0]
    m.target_pos = [0.8, 0.0, 1.6]
    m.target_quat = [0.7071067811865476, 0.0, 0.7071067811865476, 0.0]
    m.obstacle_pos = [1.5, 0.0, 1.0]
    for k, v in override.items():
        setattr(m, k, v)
    lc.publish("FFM_STATE", m.encode())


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
        from ffm.flight.launcher import raise_logger_priority
        raise_logger_priority(p.pid)   # a starved logger drops datagrams on a loaded machine
        time.sleep(0.3)
        return p

    def finish(self, logger, log_path, *running):
        """SIGTERM the processes still running (clean exit, summary), then close the log and read it."""
        from ffm.logtools import flightlog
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
