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
from ffm.flight.launcher import LOGGER_LCM_URL  # noqa: E402  (the logger's big receive buffer)


def pytest_sessionstart(session):
    if os.environ.get("FFM_IN_NETNS") != "1":
        raise pytest.UsageError("tests/e2e must run inside a private network namespace: `make test-e2e` "
                                "(tools/netns_run.sh) does that")
    if os.environ.get("PYTEST_XDIST_WORKER"):
        own_network_namespace()


def own_network_namespace():
    """Under pytest-xdist (make's PYTEST_PAR) each worker flies in a namespace of its own, nested in the
    one make test-e2e made: two workers' flights on the same multicast group would hear each other. The
    worker is single-threaded here (xdist's main-thread execution), and a namespace is per thread, so the
    check below reads the calling thread's namespace, which is what its children inherit."""
    import ctypes
    from ffm.flight.launcher import setup_loopback
    before = os.readlink("/proc/thread-self/ns/net")
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(0x40000000) != 0:   # CLONE_NEWNET
        raise pytest.UsageError(f"tests/e2e worker: unshare(CLONE_NEWNET): {os.strerror(ctypes.get_errno())}")
    setup_loopback()
    os.environ["FFM_E2E_SHARED_NETNS"] = before    # for the test that this worker left it
    if os.readlink("/proc/thread-self/ns/net") == before:
        raise pytest.UsageError("tests/e2e worker: still in the shared network namespace after unshare")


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


def lockstep_flight(procs, tmp_path, noise=0, seed=0, runtime_args=("--episodes", "1")):
    """One lockstep episode: lcm-logger, ffm-flight with runtime_args, then ffsim-node --episodes 1 to its end;
    the log, read."""
    log = tmp_path / "flight.lcmlog"
    logger = procs.logger(log)
    runtime = procs.start("runtime", BIN / "ffm-flight", *runtime_args)
    time.sleep(0.3)
    # A lockstep step waits for its answer; the node's 500 ms give-up (then zero torque) is a liveness
    # rule, and on a loaded machine an answer can take longer: here it waits 60 s, so load never changes
    # what is flown (the tests compare bit for bit).
    return procs.fly_node(logger, log, runtime, "--episodes", "1", "--noise", str(noise), "--seed", str(seed),
                          "--command-timeout-ms", "60000")


def commanded_runtime(procs, *runtime_args):
    """ffm-flight started with runtime_args and an LCM subscribed to its commands: (runtime, lc, cmds), cmds
    filled as lc handles messages (publish_state, collect)."""
    import lcm
    from ffm.lcmtypes import joint_command_t
    runtime = procs.start("runtime", BIN / "ffm-flight", *runtime_args)
    time.sleep(0.3)
    lc = lcm.LCM(URL)
    cmds = []
    lc.subscribe("FFM_COMMAND", lambda ch, data: cmds.append(joint_command_t.decode(data)))
    return runtime, lc, cmds


def collect(lc, cmds, n, timeout=2.0):
    """Handle lc until cmds holds n commands or timeout (s) has passed."""
    deadline = time.time() + timeout
    while len(cmds) < n and time.time() < deadline:
        lc.handle_timeout(50)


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
        p = self.start("logger", "lcm-logger", f"--lcm-url={LOGGER_LCM_URL}", "-f", path)
        from ffm.flight.launcher import raise_logger_priority
        raise_logger_priority(p.pid)   # a starved logger drops datagrams on a loaded machine
        time.sleep(0.3)
        return p

    def finish(self, logger, log_path, *running):
        """SIGTERM the processes still running (clean exit, summary), then close the log and read it."""
        for p in running:
            if p.poll() is None:
                p.send_signal(15)
            p.wait(10)
        return self.close_log(logger, log_path)

    def fly_node(self, logger, log_path, runtime, *node_args, timeout=120, runtime_timeout=20):
        """ffsim-node with node_args (and --quiet) to its end, which must be exit 0; then the runtime's own end
        (its episodes are done), and the log, closed and read."""
        node = subprocess.run([BIN / "ffsim-node", *node_args, "--quiet"], capture_output=True, text=True, timeout=timeout)
        assert node.returncode == 0, node.stderr
        runtime.wait(runtime_timeout)
        return self.close_log(logger, log_path)

    def close_log(self, logger, log_path):
        """Stop lcm-logger once the last messages have reached it, and read its log."""
        from ffm.logtools import flightlog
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
