"""ffm-fly: one flight of the flight loop, from options to verdict (`make run` calls this).

    python -m ffm.flight.launcher [--mode lockstep] [--controller pd-ik] [--policy ckpt.pt] [--run-dir DIR]
    python -m ffm.flight.launcher --netns-exec CMD [ARGS...]     # CMD inside a private network namespace

What one flight does, in order (each step waits on a readiness signal, never on a sleep):

 1. validates every option once; a bad one is one line naming it and exit 2, before anything starts
    (a --scenario file: training/scenarios.py check_file, the task distribution's rules, naming the field);
 2. claims RUN_DIR (a new folder, or an existing empty one: a non-empty one is refused untouched);
 3. builds the policy into RUN_DIR: a checkpoint (.pt) is exported by ffm.export.ffm_export into
    RUN_DIR/policy.h (never a header found beside the checkpoint), a header (.h) is copied there; then
    `make flight-policy FLIGHT_POLICY_DIR=RUN_DIR/build` links RUN_DIR/build/ffm-flight;
 4. re-executes itself inside `unshare --net` (as root; otherwise `unshare --net --map-root-user`), where
    loopback is brought up with a multicast route: LCM (udpm://239.255.76.67:7667?ttl=0) cannot leave it,
    and two flights at once never hear each other;
 5. starts lcm-logger and waits until a probe it publishes (channel LCM_SELF_TEST) is in the log file;
    starts ffm-flight and waits for its start event on FFM_RUNTIME_EVENT; starts ffsim-node and waits for
    its --ready-fd line (or, for a node without that option, its first FFM_STATE);
 6. watches every child: one that exits non-zero or is killed, the logger exiting at all, or the runtime
    exiting before the episode's END, fails the flight with a line naming the process and its status;
 7. after the node and the runtime have exited, a last probe through the logger proves the log holds
    everything they published; then the logger is stopped with SIGTERM (SIGINT may be blocked: Ray);
 8. writes RUN_DIR/summary.json (ffm.logtools.summary), prints the result table, writes verdict.json.

The verdict is the simulator's: the node's --result-json file (RUN_DIR/result.json) when the node has the
option, else the END event in the log. logtools' summary judges the same log by its own rule; if the two
disagree, that is said, and the flight is not a success.

Exit status: 0 the episode succeeded; 1 the episode failed (a result: no capture, left the region, a
collision); 2 the flight itself failed (a bad option, a child that died or exited non-zero, a timeout, a
stop by SIGINT/SIGTERM, a missing or non-finite result, readers that disagree about a success).

A --policy header (.h) is C code compiled into ffm-flight: it is trusted as the user vouches for it. A
checkpoint (.pt) is exported by the exporter into the run folder; its header is never taken from disk.
"""
from __future__ import annotations

import argparse
import ctypes
import datetime
import json
import math
import os
import re
import select
import shutil
import signal
import stat
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ffm import REPO

EXIT_SUCCESS = 0
EXIT_EPISODE_FAILED = 1
EXIT_FLIGHT_FAILED = 2

LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
# lcm-logger alone asks for a large receive buffer (4 MiB; the kernel caps it at net.core.rmem_max): the
# logger is the one reader that must not drop a datagram when the machine is busy. ttl=0 all the same.
LOGGER_LCM_URL = LCM_URL + "&recv_buf_size=4194304"
# The logger's readiness probe. LCM_SELF_TEST is the channel LCM's own tools use: flight-log readers skip
# it without a warning (logtools/flightlog.py LCM_INTERNAL), so the probes do not pollute the log.
PROBE_CHANNEL = "LCM_SELF_TEST"
MODES = ("realtime", "lockstep")
# who can fly: ffm-flight's table (runtime/flight/controller.c); every Python tool takes its list from here
CONTROLLERS = ("mlp", "pd-ik", "resolved-rate", "hold-avoid", "plan", "mlp-hold", "mlp-rate")
POLICY_CONTROLLERS = ("mlp", "mlp-hold", "mlp-rate")          # fly the compiled-in policy: --policy applies
RADIUS_CONTROLLERS = ("hold-avoid", "mlp-hold", "mlp-rate")   # take --obstacle-radius
NOISE_FRAMES = ("ee", "inertial")


def compiled_controller(bin_dir: str) -> str:
    """The controller ffm-flight flies its compiled-in policy with by default (mlp, or mlp-rate for a joint-rate
    policy): asked of the binary itself (`ffm-flight --check`), which knows its policy's kind. mlp when it cannot
    say (the flight then fails with ffm-flight's own message)."""
    try:
        p = subprocess.run([str(Path(bin_dir) / "ffm-flight"), "--check"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return "mlp"
    m = re.search(r"^ffm-flight: controller (\S+) and the compiled-in policy pass", p.stdout, re.MULTILINE)
    return m.group(1) if m and m.group(1) in CONTROLLERS else "mlp"


def policy_controller(path: str) -> str:
    """The controller that flies a policy file by what its outputs command: mlp for torques, mlp-rate for joint rates,
    absolute or a residual on hold-avoid's (a checkpoint's action, docs/checkpoint_format.md; a header's
    FFM_POLICY_ACTION, read as text, the number alone).
    A file that says neither is left to the exporter and ffm-flight, which refuse it by name: mlp here."""
    if path.endswith(".pt"):
        try:
            from ffm.export import ffm_checkpoint
            return "mlp" if ffm_checkpoint.action_of(ffm_checkpoint.load(path)) == "torque" else "mlp-rate"
        except Exception:   # noqa: BLE001 - not a checkpoint: the export step names what is wrong with it
            return "mlp"
    try:
        m = re.search(rb"^#define FFM_POLICY_ACTION ([0-9]+)$", Path(path).read_bytes(), re.MULTILINE)
    except OSError:
        return "mlp"
    return "mlp-rate" if m and m.group(1) in (b"1", b"2") else "mlp"
DEFAULT_TIMEOUT_S = 600.0
STOP_GRACE_S = 5.0                # TERM, then KILL after this
RUNTIME_EXIT_GRACE_S = 60.0      # after the node's end, the runtime must exit within this (safety net)
END_GRACE_S = 5.0                 # after the runtime's exit, the END it read must reach the launcher within this
STAGE_LIMIT_S = 120.0             # safety net for one readiness wait (a loaded machine is slow, not stuck)
# Paths reach make and the compiler's command line: only characters that need no quoting anywhere.
SAFE_PATH = re.compile(r"^[A-Za-z0-9._/+=@,:-]+$")
CHILD_NAMES = {"logger": "lcm-logger", "runtime": "ffm-flight", "node": "ffsim-node"}
_INSIDE_FLAG = "--_inside-netns"
_NETNS_CHILD_FLAG = "--_netns-child"
PR_SET_PDEATHSIG = 1


class LaunchError(Exception):
    """The flight could not run or did not complete: the message says what, naming the process."""

    def __init__(self, msg: str, code: int = EXIT_FLIGHT_FAILED):
        super().__init__(msg)
        self.code = code


class Stopped(Exception):
    """SIGINT/SIGTERM/SIGHUP arrived."""


# ------------------------------------------------------------------------------------------ options


@dataclass
class Plan:
    """Everything a flight needs, validated; written to RUN_DIR/launch.json and read back in the netns."""
    mode: str = "realtime"
    noise: int = 0
    noise_frame: str = "ee"
    seed: int = 0
    controller: str = "mlp"
    policy: str | None = None          # the file the user gave (absolute)
    scenario: str | None = None
    steps: int = 400
    run_dir: str = ""
    timeout_s: float = DEFAULT_TIMEOUT_S
    bin: str = ""
    quiet: bool = False
    rt_priority: int = 0               # SCHED_FIFO priority of the runtime (node one below, logger five below); 0: off
    compute_budget_ms: float = 5.0     # real time: how long the node waits for the command answering its state
    actuation_delay: str = "0"         # the node's plant delay model: ms in [0, 25) or "measured" (real time)
    obstacle_radius: float | None = None   # hold-avoid's --obstacle-radius (m); None: its default (0.2)
    plan_file: str | None = None       # --controller plan: the plan file (absolute), ffm-flight --plan
    # filled while preparing
    flight_bin: str = ""               # the ffm-flight that flies
    policy_header: str | None = None   # RUN_DIR/policy.h when a policy file was given
    expected_policy_crc: str | None = None
    deadline_mono: float = 0.0         # time.monotonic() (system-wide, survives exec)
    outer_netns: str = ""
    pid: int = 0
    children: dict = field(default_factory=dict)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="ffm-fly", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Options are checked before anything starts; the first bad one is named and the exit is 2.")
    ap.add_argument("--mode", default="realtime", help="realtime (40 Hz on the wall clock) | lockstep (default realtime)")
    ap.add_argument("--noise", default="0", help="0 | 1: the paper's sensor noise (default 0)")
    ap.add_argument("--noise-frame", default="ee", help="ee (on the EE-relative vectors, default) | inertial")
    ap.add_argument("--seed", default="0", help="simulator noise seed, 0 <= N < 2^62 (default 0)")
    ap.add_argument("--controller", default="",
                    help="mlp (the compiled-in policy) | " + " | ".join(CONTROLLERS[1:]) + " (default: the policy's "
                         "own, mlp for a torque policy and mlp-rate for a joint-rate one)")
    ap.add_argument("--obstacle-radius", default="", metavar="M|scenario",
                    help="hold-avoid and mlp-hold only: the obstacle radius they keep clear of, in m, or 'scenario' for the scenario "
                         "file's (what mission planning knows; the bus carries the centre only). Default: its own "
                         "0.2 m, the task distribution's largest")
    ap.add_argument("--plan", default="", metavar="FILE",
                    help="plan only (and required by it): a plan file for this scenario (python -m "
                         "ffm.training.time_optimal --plans DIR writes them; docs/baselines.md, plan), checked by "
                         "ffm-flight before anything flies")
    ap.add_argument("--policy", default="", metavar="FILE.h|FILE.pt",
                    help="mlp and mlp-hold only: a checkpoint (.pt), exported into RUN_DIR/policy.h, or an exported header "
                         "(.h). A header is C code compiled into ffm-flight: give only one you vouch for "
                         "(default: the shipped policy)")
    ap.add_argument("--scenario", default="", metavar="FILE",
                    help="scenario file for the node (default: the paper's); checked before anything starts by "
                         "the task distribution's rules (python -m ffm.training.scenarios check FILE): a "
                         "malformed, incomplete or impossible file is refused naming the field")
    ap.add_argument("--steps", default="400", help="control steps of the episode, 1..1000000 (default 400 = 10 s)")
    ap.add_argument("--run-dir", default="", metavar="DIR",
                    help="output folder: new, or existing and empty; a non-empty one is refused and left as it "
                         "is (default: a new runs/flight-<date>-<time>-<mode>-<controller>)")
    ap.add_argument("--timeout", default=str(DEFAULT_TIMEOUT_S), metavar="S",
                    help=f"the whole flight, build included, must end within S seconds (default {DEFAULT_TIMEOUT_S:.0f})")
    ap.add_argument("--bin", default="", metavar="DIR",
                    help="where ffsim-node and ffm-flight are (default $FFM_BIN or build/bin); a policy is "
                         "built against the tree above it (make BUILD=DIR/..)")
    ap.add_argument("--rt-priority", default="0", metavar="N",
                    help="real time: run ffm-flight at SCHED_FIFO N with memory locked, ffsim-node at N-1 and "
                         "lcm-logger at N-5 (chrt), 6..99; needs root or CAP_SYS_NICE; 0 = off (default)")
    ap.add_argument("--compute-budget-ms", default="5", metavar="MS",
                    help="real time: the node waits MS for the command answering each state, then steps with it; "
                         "later is a counted deadline miss and the previous command is held; 0 < MS < 25 (default 5)")
    ap.add_argument("--actuation-delay-ms", default="0", metavar="MS|measured",
                    help="the node models the plant's actuation delay: each command takes effect MS into its step, "
                         "the previous torque on until then, 0 <= MS < 25; 'measured' (real time only): each step's "
                         "own measured state->command latency. Shows what latency costs (default 0: off)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines on stderr (the result stays)")
    return ap


def _bad(option: str, why: str) -> LaunchError:
    return LaunchError(f"bad option {option}: {why}")


def _regular_file(option: str, text: str) -> Path:
    p = Path(text).expanduser()
    try:
        st = os.stat(p)
    except OSError as e:
        raise _bad(option, f"{text}: {e.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise _bad(option, f"{text}: not a regular file")
    return p.resolve()


def _safe_path(option: str, p: Path) -> None:
    if not SAFE_PATH.match(str(p)):
        raise _bad(option, f"{str(p)!r}: only letters, digits and ._/+=@,:- are accepted in this path "
                           "(it reaches make and the compiler)")


def check_scenario(path: str, bin_dir: Path) -> None:
    """The --scenario file through the one validation of scenarios (training/scenarios.py check_file: the
    simulator's loader, every key present, then the task distribution's rules: target reachable and not
    inside the base, the obstacle or the arm's start, obstacle clear of the arm at the start, torque-limited
    time estimate <= 7 s); LaunchError naming the field. The paper's own scenario (the node's built-in
    default, what a flight without --scenario flies) is accepted as it is: its target is outside the
    distribution (7.47 s) but it is the scenario this launcher flies by default. Starts and writes nothing."""
    lib = bin_dir.parent / "lib" / "libffsim.so"
    if "ffm.sim" not in sys.modules and "FFSIM_LIB" not in os.environ and lib.is_file():
        os.environ["FFSIM_LIB"] = str(lib)   # the node's own build judges the file
    from ffm.training import scenarios
    try:
        scenarios.check_file(path, allow_default=True)
    except scenarios.ScenarioError as e:
        raise _bad("--scenario", str(e)) from None


def actuation_delay(text: str, mode: str) -> str:
    """--actuation-delay-ms: milliseconds 0 <= MS < 25 (the node's plant delay model), returned as repr(float), or
    'measured' (real time only)."""
    if text == "measured":
        if mode != "realtime":
            raise _bad("--actuation-delay-ms", "'measured' needs --mode realtime (lockstep has no latency to measure)")
        return text
    try:
        delay = float(text)
    except ValueError:
        raise _bad("--actuation-delay-ms", f"{text!r}: expected milliseconds or 'measured'") from None
    if not (math.isfinite(delay) and 0.0 <= delay < 25.0):
        raise _bad("--actuation-delay-ms", f"{text!r}: expected 0 <= MS < 25 or 'measured'")
    return repr(delay)


def obstacle_radius(text: str, scenario: str | None) -> float:
    """--obstacle-radius: metres in [0, 10], or 'scenario' (the scenario file's radius; the paper's without one)."""
    if text == "scenario":
        from ffm import sim as ffsim
        sc = ffsim.load_scenario_file(scenario) if scenario else ffsim.default_scenario()
        return float(sc.obstacle_radius)
    try:
        r = float(text)
    except ValueError:
        raise _bad("--obstacle-radius", f"{text!r}: expected metres or 'scenario'") from None
    if not (math.isfinite(r) and 0.0 <= r <= 10.0):
        raise _bad("--obstacle-radius", f"{text!r}: expected 0 <= M <= 10")
    return r


def validate(args: argparse.Namespace) -> Plan:
    """The options -> a Plan, or LaunchError naming the first bad option. Starts and writes nothing."""
    plan = Plan()
    if args.mode not in MODES:
        raise _bad("--mode", f"{args.mode!r}: expected realtime or lockstep")
    plan.mode = args.mode
    if args.noise not in ("0", "1"):
        raise _bad("--noise", f"{args.noise!r}: expected 0 or 1")
    plan.noise = int(args.noise)
    if args.noise_frame not in NOISE_FRAMES:
        raise _bad("--noise-frame", f"{args.noise_frame!r}: expected ee or inertial")
    plan.noise_frame = args.noise_frame
    if not re.fullmatch(r"[0-9]+", args.seed) or int(args.seed) >= 1 << 62:
        raise _bad("--seed", f"{args.seed!r}: expected an integer 0 <= N < 2^62")
    plan.seed = int(args.seed)
    bin_dir = Path(args.bin or os.environ.get("FFM_BIN") or REPO / "build" / "bin").expanduser().resolve()
    for exe in ("ffsim-node", "ffm-flight"):
        if not os.access(bin_dir / exe, os.X_OK):
            raise _bad("--bin", f"{bin_dir / exe} is missing or not executable (run `make` first)")
    if args.controller and args.controller not in CONTROLLERS:
        raise _bad("--controller", f"{args.controller!r}: expected {', '.join(CONTROLLERS[:-1])} or {CONTROLLERS[-1]}")
    if args.policy and Path(args.policy).suffix not in (".h", ".pt"):
        raise _bad("--policy", f"{args.policy}: expected an exported header (.h) or a checkpoint (.pt)")
    plan.controller = args.controller or (policy_controller(str(_regular_file("--policy", args.policy)))
                                          if args.policy else compiled_controller(str(bin_dir)))
    if args.policy:
        if plan.controller not in POLICY_CONTROLLERS:
            raise _bad("--policy", f"a policy file applies to --controller {' or '.join(POLICY_CONTROLLERS)} only, "
                                   f"not {plan.controller!r}")
        plan.policy = str(_regular_file("--policy", args.policy))
    if args.scenario:
        plan.scenario = str(_regular_file("--scenario", args.scenario))
    if args.plan and plan.controller != "plan":
        raise _bad("--plan", f"a plan file applies to --controller plan only, not {plan.controller!r}")
    if plan.controller == "plan":
        if not args.plan:
            raise _bad("--plan", "--controller plan needs a plan file (--plan FILE)")
        plan.plan_file = str(_regular_file("--plan", args.plan))
    if args.obstacle_radius:
        if plan.controller not in RADIUS_CONTROLLERS:
            raise _bad("--obstacle-radius", f"applies to --controller {' or '.join(RADIUS_CONTROLLERS)} only, "
                                            f"not {plan.controller!r}")
        if args.obstacle_radius != "scenario":
            plan.obstacle_radius = obstacle_radius(args.obstacle_radius, None)
    if not re.fullmatch(r"[0-9]+", args.rt_priority) or not (int(args.rt_priority) == 0 or 6 <= int(args.rt_priority) <= 99):
        raise _bad("--rt-priority", f"{args.rt_priority!r}: expected 0 (off) or an integer 6..99")
    plan.rt_priority = int(args.rt_priority)
    try:
        plan.compute_budget_ms = float(args.compute_budget_ms)
    except ValueError:
        raise _bad("--compute-budget-ms", f"{args.compute_budget_ms!r}: expected milliseconds") from None
    if not (math.isfinite(plan.compute_budget_ms) and 0.0 < plan.compute_budget_ms < 25.0):
        raise _bad("--compute-budget-ms", f"{args.compute_budget_ms!r}: expected 0 < MS < 25 (the control period)")
    plan.actuation_delay = actuation_delay(args.actuation_delay_ms, plan.mode)
    if not re.fullmatch(r"[0-9]+", args.steps) or not 1 <= int(args.steps) <= 1_000_000:
        raise _bad("--steps", f"{args.steps!r}: expected an integer 1..1000000")
    plan.steps = int(args.steps)
    try:
        plan.timeout_s = float(args.timeout)
    except ValueError:
        raise _bad("--timeout", f"{args.timeout!r}: expected seconds") from None
    if not math.isfinite(plan.timeout_s) or plan.timeout_s <= 0:
        raise _bad("--timeout", f"{args.timeout!r}: expected a finite number of seconds > 0")
    if plan.policy:
        _safe_path("--bin", bin_dir.parent)
    plan.bin = str(bin_dir)
    if plan.scenario:
        check_scenario(plan.scenario, bin_dir)
    if args.obstacle_radius == "scenario":       # the file has passed its checks: its radius is a valid one
        plan.obstacle_radius = obstacle_radius("scenario", plan.scenario)
    for tool in ("lcm-logger", "unshare", "ip"):
        if shutil.which(tool) is None:
            raise LaunchError(f"{tool} not found on PATH (make deps installs it)")
    if args.run_dir:
        rd = Path(args.run_dir).expanduser().resolve()
        _safe_path("--run-dir", rd)
        if rd.exists() or rd.is_symlink():
            if not rd.is_dir():
                raise _bad("--run-dir", f"{rd} exists and is not a folder")
            if any(rd.iterdir()):
                raise _bad("--run-dir", f"{rd} exists and is not empty: nothing in it was touched; "
                                        "choose a new folder (or leave RUN_DIR unset for a fresh one)")
        plan.run_dir = str(rd)
    plan.quiet = bool(args.quiet)
    return plan


# ------------------------------------------------------------------------------------------ helpers


def _libc():
    return ctypes.CDLL(None, use_errno=True)


def _say(plan: Plan, msg: str) -> None:
    if not plan.quiet:
        print(f"ffm-fly: {msg}", file=sys.stderr, flush=True)


def raise_logger_priority(pid: int) -> None:
    """Let the logger run before busy processes: lcm-logger reads a UDP socket, and a logger starved of CPU
    by a loaded machine overflows that socket's buffer and drops datagrams (seen: 22 lockstep states lost
    under two CPU hogs). nice -10 when allowed (root or CAP_SYS_NICE); otherwise it stays as it is."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, -10)
    except OSError:
        pass


def _describe_status(rc: int) -> str:
    if rc < 0:
        try:
            name = signal.Signals(-rc).name
        except ValueError:
            name = f"signal {-rc}"
        return f"was killed by {name}"
    return f"exited with status {rc}"


def _remaining(plan: Plan) -> float:
    return plan.deadline_mono - time.monotonic()


_STOP: list[str] = []   # the signal that asked us to stop; checked by every wait (a handler never raises
                        # inside a C call: lcm_handle_timeout would turn that into an EINTR error)


def _on_signal(signum, frame):  # noqa: ARG001
    if not _STOP:
        _STOP.append(signal.Signals(signum).name)


def _check_stop() -> None:
    if _STOP:
        raise Stopped(_STOP[0])


def _install_signal_handlers() -> None:
    """SIGTERM and SIGHUP stop the flight; SIGINT too unless the caller started us with it ignored
    (nohup, some Ray setups): then it stays ignored. A blocked mask (a Ray worker blocks SIGINT) is undone
    for SIGTERM/SIGHUP, which is how such callers stop us."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM, signal.SIGHUP, signal.SIGINT})
    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGHUP, _on_signal)
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, _on_signal)


def _child_setup():
    """In each child between fork and exec: its own process group (stopped as a group), the signal mask
    and dispositions of a normal process (a blocked or ignored SIGINT/SIGTERM is not passed on), and
    SIGKILL when the launcher dies, so no child outlives it."""
    os.setpgid(0, 0)
    signal.pthread_sigmask(signal.SIG_SETMASK, [])
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)
    _libc().prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)


def _stop_group(p: subprocess.Popen, grace_s: float = STOP_GRACE_S) -> None:
    """SIGTERM to the child's process group, SIGKILL after grace_s; reaps the child."""
    if p.poll() is not None:
        return
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            pass
        try:
            p.wait(timeout=grace_s)
            return
        except subprocess.TimeoutExpired:
            continue
    p.wait()


def _run_step(plan: Plan, name: str, cmd: list[str], out: Path, cwd: Path = REPO) -> None:
    """A preparation step (export, make) in its own process group, output to `out`; bounded by the
    flight's deadline; stopped with its group on a signal."""
    with open(out, "ab") as f:
        f.write(("$ " + " ".join(cmd) + "\n").encode())
        f.flush()
        p = subprocess.Popen(cmd, cwd=cwd, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                             preexec_fn=_child_setup)
        try:
            while True:
                _check_stop()
                if _remaining(plan) <= 0:
                    raise LaunchError(f"{name} did not finish within the --timeout of {plan.timeout_s:g} s (see {out})")
                try:
                    rc = p.wait(timeout=min(0.2, max(_remaining(plan), 0.01)))
                    break
                except subprocess.TimeoutExpired:
                    continue
        except BaseException:
            _stop_group(p)
            raise
    if rc != 0:
        tail = out.read_text(errors="replace").strip().splitlines()[-5:]
        raise LaunchError(f"{name} {_describe_status(rc)} (see {out}):\n  " + "\n  ".join(tail))


def header_crc(header: Path) -> str | None:
    with open(header, "rb") as f:
        head = f.read(1 << 16).decode("ascii", "replace")
    m = re.search(r"#define FFM_POLICY_CRC32 (0x[0-9a-fA-F]+)u", head)
    return m.group(1).lower() if m else None


# ------------------------------------------------------------------------------------------ preparing


def _default_run_dir(plan: Plan) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return REPO / "runs" / f"flight-{stamp}-{plan.mode}-{plan.controller}"


def claim_run_dir(plan: Plan) -> Path:
    """Make RUN_DIR ours: a new folder (the default gets -2, -3, ... when its name is taken), or the empty
    folder the user named; RUN_DIR/launch.json is created exclusively, so two launchers never share one."""
    if plan.run_dir:
        rd = Path(plan.run_dir)
        rd.mkdir(parents=True, exist_ok=True)
    else:
        base = _default_run_dir(plan)
        base.parent.mkdir(parents=True, exist_ok=True)
        for k in range(1, 1000):
            rd = base if k == 1 else base.with_name(f"{base.name}-{k}")
            try:
                rd.mkdir()
                break
            except FileExistsError:
                continue
        else:
            raise LaunchError(f"no free run folder name beside {base}")
        plan.run_dir = str(rd)
    try:
        fd = os.open(rd / "launch.json", os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        raise _bad("--run-dir", f"{rd} was claimed by another launch meanwhile: nothing in it was touched") from None
    os.close(fd)
    if any(p.name != "launch.json" for p in rd.iterdir()):
        raise _bad("--run-dir", f"{rd} is no longer empty (someone else writes there)")
    return rd


def prepare_policy(plan: Plan, rd: Path) -> None:
    """The ffm-flight that flies: the shipped one, or one with this run's policy, built into RUN_DIR."""
    if not plan.policy:
        plan.flight_bin = str(Path(plan.bin) / "ffm-flight")
        return
    header = rd / "policy.h"
    src = Path(plan.policy)
    if src.suffix == ".pt":
        _say(plan, f"exporting {src} -> {header}")
        _run_step(plan, "the export (ffm.export.ffm_export)",
                  [sys.executable, "-m", "ffm.export.ffm_export", str(src), "-o", str(header)], rd / "export.out")
    else:
        # a header is code the user vouches for: copied, so what flew stays beside its log
        shutil.copyfile(src, header)
    plan.policy_header = str(header)
    plan.expected_policy_crc = header_crc(header)
    if plan.expected_policy_crc is None:
        raise LaunchError(f"{header}: no FFM_POLICY_CRC32 in it: not an exported policy header")
    out_dir = rd / "build"
    build = Path(plan.bin).parent
    _say(plan, f"building ffm-flight with {header.name} (crc {plan.expected_policy_crc}) into {out_dir}")
    _run_step(plan, "make flight-policy",
              ["make", "-s", "--no-print-directory", "flight-policy", f"BUILD={build}",
               f"POLICY_HEADER={header}", f"FLIGHT_POLICY_DIR={out_dir}"], rd / "build.out")
    exe = out_dir / "ffm-flight"
    if not os.access(exe, os.X_OK):
        raise LaunchError(f"make flight-policy left no {exe} (see {rd / 'build.out'})")
    plan.flight_bin = str(exe)


def _netns_id() -> str:
    return os.readlink("/proc/self/ns/net")


def _unshare_argv() -> list[str]:
    flags = ["--net"] if os.geteuid() == 0 else ["--net", "--map-root-user"]
    return ["unshare", *flags]


def setup_loopback() -> None:
    """Inside a fresh network namespace: loopback up, multicast on, 224.0.0.0/4 routed onto it (SPEC 9).
    The one implementation of that setup (tools/netns_run.sh calls --netns-exec)."""
    for cmd in (["ip", "link", "set", "lo", "up"], ["ip", "link", "set", "lo", "multicast", "on"],
                ["ip", "route", "add", "224.0.0.0/4", "dev", "lo"]):
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0 and "File exists" not in p.stderr:
            raise LaunchError(f"network namespace setup: `{' '.join(cmd)}` {_describe_status(p.returncode)}: "
                              f"{p.stderr.strip()}")


# ------------------------------------------------------------------------------------------ flying


class Flight:
    """The three children and the launcher's own LCM handle, inside the private namespace."""

    def __init__(self, plan: Plan):
        import lcm   # here: only the flight itself needs the bindings
        self.plan = plan
        self.rd = Path(plan.run_dir)
        self.log = self.rd / "flight.lcmlog"
        self.procs: dict[str, subprocess.Popen] = {}
        self.outs: list = []
        self.lc = lcm.LCM(LCM_URL)
        self.start_events: list[str] = []
        self.states = 0
        self.ends = 0
        self._log_pos = 0
        self._probe_n = 0
        self.lc.subscribe("FFM_RUNTIME_EVENT", self._on_runtime_event)
        self._state_sub = self.lc.subscribe("FFM_STATE", self._on_state)
        self.lc.subscribe("FFM_EPISODE", self._on_episode)

    # LCM handlers
    def _on_runtime_event(self, channel, data):  # noqa: ARG002
        from ffm.lcmtypes import runtime_event_t
        try:
            ev = runtime_event_t.decode(data)
        except ValueError:
            return
        raw = ev.text if isinstance(ev.text, (bytes, bytearray)) else bytes(int(b) & 0xFF for b in ev.text)
        text = bytes(raw).split(b"\0")[0].decode("ascii", "replace")
        if ev.reason & 16 or text.startswith("SAFE -> SAFE: start"):
            self.start_events.append(text)

    def _on_state(self, channel, data):  # noqa: ARG002
        self.states += 1

    def _on_episode(self, channel, data):  # noqa: ARG002
        from ffm.lcmtypes import episode_event_t
        try:
            if episode_event_t.decode(data).kind == episode_event_t.END:
                self.ends += 1
        except ValueError:
            pass

    # processes
    def start(self, key: str, cmd: list[str], **kw) -> subprocess.Popen:
        out = open(self.rd / f"{key}.out", "wb")
        self.outs.append(out)
        p = subprocess.Popen(cmd, cwd=self.rd, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                             preexec_fn=_child_setup, env=dict(os.environ, FFM_IN_NETNS="1"), **kw)
        self.procs[key] = p
        self.plan.children[key] = {"name": CHILD_NAMES[key], "pid": p.pid, "argv": cmd}
        return p

    def check_children(self, allowed_done=()) -> None:
        """Raise naming the first child that died, exited non-zero, or exited when it should still run."""
        for key, p in self.procs.items():
            rc = p.poll()
            if rc is None:
                continue
            name = f"{CHILD_NAMES[key]} (pid {p.pid})"
            if rc != 0:
                raise LaunchError(f"{name} {_describe_status(rc)}; see {self.rd / (key + '.out')}")
            if key not in allowed_done:
                raise LaunchError(f"{name} exited (status 0) before the flight was over; see {self.rd / (key + '.out')}")

    def pump(self, timeout_ms: int = 50) -> None:
        """Handle what LCM has for us, waiting at most timeout_ms (a bounded wait, not a synchronization)."""
        try:
            self.lc.handle_timeout(timeout_ms)
            while self.lc.handle_timeout(0) > 0:
                pass
        except OSError:
            _check_stop()   # EINTR from a stop signal: say so; anything else is a real failure
            raise LaunchError("the launcher's LCM handle failed (lcm_handle_timeout)") from None

    def wait_for(self, what: str, ready, allowed_done=(), limit_s: float = STAGE_LIMIT_S, between=None) -> None:
        stage_end = time.monotonic() + limit_s
        while not ready():
            _check_stop()
            self.check_children(allowed_done)
            if time.monotonic() > min(stage_end, self.plan.deadline_mono):
                lim = "the --timeout" if time.monotonic() > self.plan.deadline_mono else f"{limit_s:.0f} s"
                raise LaunchError(f"timed out ({lim}) waiting for {what}")
            if between:
                between()
            self.pump(50)

    # the logger's readiness: a probe published on the bus shows up in the log file
    def probe_logged(self) -> bool:
        nonce = f"ffm-fly probe {os.getpid()} {self._probe_n}".encode()
        try:
            with open(self.log, "rb") as f:
                f.seek(max(0, self._log_pos - 256))
                data = f.read()
        except FileNotFoundError:
            return False
        if nonce in data:
            self._log_pos = max(0, self._log_pos - 256) + data.index(nonce) + len(nonce)
            return True
        return False

    def publish_probe(self) -> None:
        self.lc.publish(PROBE_CHANNEL, f"ffm-fly probe {os.getpid()} {self._probe_n}".encode())

    def logger_sync(self, what: str) -> None:
        """Publish probes until the logger has written one: everything it received before is written."""
        self._probe_n += 1
        self.wait_for(what, self.probe_logged, allowed_done=("runtime", "node"), between=self.publish_probe)

    def stop_all(self) -> None:
        for key in ("node", "runtime", "logger"):
            if key in self.procs:
                _stop_group(self.procs[key])
        for f in self.outs:
            f.close()
        self.outs = []

    def fly(self) -> None:
        plan = self.plan
        rt = plan.rt_priority
        chrt = ["chrt", "-f", str(rt - 5)] if rt and shutil.which("chrt") else []
        logger = self.start("logger", [*chrt, "lcm-logger", f"--lcm-url={LOGGER_LCM_URL}", str(self.log)])
        raise_logger_priority(logger.pid)
        self.logger_sync("lcm-logger to write a probe into the log")
        _say(plan, f"lcm-logger ready (pid {self.procs['logger'].pid}): {self.log}")

        self.start("runtime", [plan.flight_bin, "--controller", plan.controller, "--mode", plan.mode,
                               "--episodes", "1", "--lcm-url", LCM_URL,
                               *(["--compute-budget-ms", repr(plan.compute_budget_ms)] if plan.mode == "realtime" else []),
                               *(["--rt-priority", str(rt)] if rt else []),
                               *(["--obstacle-radius", repr(plan.obstacle_radius)] if plan.obstacle_radius is not None else []),
                               *(["--plan", plan.plan_file] if plan.plan_file else [])])
        self.wait_for("ffm-flight's start event on FFM_RUNTIME_EVENT", lambda: bool(self.start_events))
        _say(plan, f"ffm-flight ready (pid {self.procs['runtime'].pid}): {self.start_events[0]}")

        node = [str(Path(plan.bin) / "ffsim-node"), "--mode", plan.mode, "--episodes", "1", "--noise", str(plan.noise),
                "--noise-frame", plan.noise_frame, "--seed", str(plan.seed), "--steps", str(plan.steps),
                "--lcm-url", LCM_URL]
        if rt:
            node += ["--rt-priority", str(rt - 1)]
        if plan.mode == "realtime":
            node += ["--compute-budget-ms", repr(plan.compute_budget_ms)]
        if plan.actuation_delay not in ("0", "0.0"):
            node += ["--actuation-delay-ms", plan.actuation_delay]
        if plan.scenario:
            node += ["--scenario", plan.scenario]
        caps = node_capabilities(plan.bin)
        if "--result-json" in caps:
            node += ["--result-json", str(self.rd / "result.json")]
        if "--ready-fd" in caps:
            r, w = os.pipe()
            try:
                self.start("node", node + ["--ready-fd", str(w)], pass_fds=(w,))
            finally:
                os.close(w)
            got = bytearray()

            def ready_line():
                rl, _, _ = select.select([r], [], [], 0)
                if rl:
                    chunk = os.read(r, 64)
                    if not chunk:   # closed without the line: the node is gone, or about to be
                        self.procs["node"].wait(timeout=STOP_GRACE_S)
                        self.check_children()
                        raise LaunchError("ffsim-node closed its --ready-fd without saying ready")
                    got.extend(chunk)
                return b"ready\n" in got
            try:
                self.wait_for("ffsim-node's ready line (--ready-fd)", ready_line)
            finally:
                os.close(r)
        else:
            self.start("node", node)
            self.wait_for("ffsim-node's first FFM_STATE", lambda: self.states > 0)
        _say(plan, f"ffsim-node ready (pid {self.procs['node'].pid}): {plan.mode}, {plan.steps} steps")
        self.lc.unsubscribe(self._state_sub)

        # the episode: the node exits after its END; the runtime after it has seen that END
        node_p, rt_p = self.procs["node"], self.procs["runtime"]
        node_done_at = []

        def episode_over():
            if rt_p.poll() is not None and node_p.poll() is None and self.ends == 0:
                # The runtime exits once it has read the END (--episodes 1); the same datagram reaches our socket
                # too, but on a loaded machine a moment later (measured: a flight of eval-set beside two trainings
                # judged failed while the runtime's summary said "episodes ended 1"). Give it a bounded grace.
                grace_end = time.monotonic() + END_GRACE_S
                self.pump(0)
                while self.ends == 0 and node_p.poll() is None and time.monotonic() < grace_end:
                    self.pump(100)
                if self.ends == 0 and node_p.poll() is None:
                    raise LaunchError(f"ffm-flight (pid {rt_p.pid}) {_describe_status(rt_p.returncode)} "
                                      f"before the episode ended; see {self.rd / 'runtime.out'}")
            if node_p.poll() is not None and rt_p.poll() is None:
                # the runtime exits once it has seen the END (--episodes 1); one that does not is stuck
                node_done_at.append(time.monotonic())
                if time.monotonic() - node_done_at[0] > RUNTIME_EXIT_GRACE_S:
                    raise LaunchError(f"ffm-flight (pid {rt_p.pid}) did not exit within {RUNTIME_EXIT_GRACE_S:.0f} s "
                                      f"of ffsim-node's end (the launcher saw {self.ends} END event(s)); "
                                      f"see {self.rd / 'runtime.out'}")
            return node_p.poll() is not None and rt_p.poll() is not None
        self.wait_for("the episode to end (ffsim-node and ffm-flight to exit)", episode_over,
                      allowed_done=("runtime", "node"), limit_s=max(_remaining(plan), 1.0))
        self.check_children(allowed_done=("runtime", "node"))
        self.logger_sync("lcm-logger to write everything the flight published")
        _stop_group(self.procs["logger"])
        rc = self.procs["logger"].returncode
        if rc != 0:
            raise LaunchError(f"lcm-logger (pid {self.procs['logger'].pid}) {_describe_status(rc)} when stopped "
                              f"with SIGTERM; see {self.rd / 'logger.out'}")
        _say(plan, "episode over; every process exited cleanly")


_CAPS_CACHE: dict = {}


def node_capabilities(bin_dir: str) -> set[str]:
    """The optional ffsim-node options this build has (--ready-fd, --result-json), from its --help."""
    if bin_dir not in _CAPS_CACHE:
        p = subprocess.run([str(Path(bin_dir) / "ffsim-node"), "--help"], capture_output=True, text=True, timeout=30)
        text = p.stdout + p.stderr
        _CAPS_CACHE[bin_dir] = {o for o in ("--ready-fd", "--result-json") if o in text}
    return _CAPS_CACHE[bin_dir]


# ------------------------------------------------------------------------------------------ the verdict


REQUIRED_METRICS = ("min_distance_m", "min_orientation_error_deg", "capture_hold_fraction",
                    "min_obstacle_clearance_m", "peak_joint_speed_sq")


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def node_verdict(rd: Path, log) -> dict | None:
    """The simulator's own verdict: RUN_DIR/result.json (the node's --result-json) or the log's END event.
    None when neither carries one (a node from before verdicts): then logtools' rule is the only one."""
    path = rd / "result.json"
    if path.is_file():
        try:
            episodes = json.loads(path.read_text())
        except ValueError as e:
            raise LaunchError(f"{path}: not JSON ({e})") from None
        if not isinstance(episodes, list) or len(episodes) != 1 or not isinstance(episodes[0], dict):
            raise LaunchError(f"{path}: expected one episode's result, got {type(episodes).__name__} "
                              f"of {len(episodes) if isinstance(episodes, list) else '?'}")
        e = episodes[0]
        src = "ffsim-node --result-json"
    else:
        ends = [m for m in log.messages("FFM_EPISODE") if m.kind == 1]
        if not ends or not hasattr(ends[-1], "paper_success"):
            return None
        if len(ends) != 1:
            raise LaunchError(f"the log holds {len(ends)} END events for one episode")
        m = ends[-1]
        e = {k: getattr(m, k) for k in m.__slots__}
        src = "the END event"
    for k in REQUIRED_METRICS + ("paper_success", "verdict"):
        if not _finite(e.get(k)):
            raise LaunchError(f"the simulator's result ({src}) has {k} = {e.get(k)!r}: missing or not finite")
    if e.get("stopped"):
        raise LaunchError(f"the simulator's result ({src}) says the node was stopped before the episode's end")
    names = {0: "NO_CAPTURE", 1: "LEFT_REGION", 2: "COLLISION", 3: "CAPTURED", 4: "DOCKED"}
    name = e.get("verdict_name") or names.get(int(e["verdict"]), f"verdict {e['verdict']}")
    return {"source": src, "success": bool(e["paper_success"]), "verdict": name,
            "strict_success": bool(e.get("strict_success", False)), "fields": e}


def judge(plan: Plan, rd: Path) -> tuple[int, str, dict]:
    """summary.json, the table, and the exit status with its reason."""
    from ffm.logtools import flightlog, summary
    try:
        log = flightlog.read(str(rd / "flight.lcmlog"))
    except flightlog.LogError as e:
        raise LaunchError(f"the flight log cannot be read: {e}") from None
    for w in log.warnings:
        print(f"warning: {w}", file=sys.stderr)
    m = summary.metrics(log)
    summary.write_json(rd / "summary.json", m)
    print(summary.table(m), flush=True)
    s_ok, s_why = summary.success(m)
    nv = node_verdict(rd, log)
    info = {"summary_success": s_ok, "summary_why": s_why, "node": nv and {k: v for k, v in nv.items() if k != "fields"}}
    bad = [k for k in REQUIRED_METRICS if k in m and not _finite(m[k])]
    if bad:
        raise LaunchError(f"summary.json: {', '.join(bad)} not finite: not a result")
    if m.get("controller") not in (None, plan.controller):
        raise LaunchError(f"the runtime says controller {m.get('controller')!r}, the launch asked for {plan.controller!r}")
    if plan.expected_policy_crc and m.get("policy_hash") != plan.expected_policy_crc:
        raise LaunchError(f"the runtime flew policy crc {m.get('policy_hash')}, but this run's header "
                          f"{plan.policy_header} carries {plan.expected_policy_crc}")
    if nv is None:
        why = f"logtools summary: {s_why} (this node reports no verdict of its own)"
        return (EXIT_SUCCESS if s_ok else EXIT_EPISODE_FAILED), why, info
    why = f"{nv['verdict']} (the simulator's verdict, {nv['source']})"
    if nv["success"] and s_ok:
        return EXIT_SUCCESS, why, info
    if not nv["success"]:
        if s_ok:
            why += f"; logtools summary disagrees ({s_why}): its rule is not the simulator's"
        return EXIT_EPISODE_FAILED, why, info
    raise LaunchError(f"the verdicts disagree: the simulator says {nv['verdict']}, logtools summary says "
                      f"FAILURE ({s_why}): not a success")


# ------------------------------------------------------------------------------------------ entry points


def _write_plan(plan: Plan, rd: Path) -> None:
    from ffm.fileio import atomic_write_json
    atomic_write_json(rd / "launch.json", asdict(plan))


def _inside(plan_path: str) -> int:
    """In the private namespace (the same process, re-executed by unshare)."""
    plan = Plan(**json.loads(Path(plan_path).read_text()))
    if plan.pid != os.getpid() or plan.outer_netns == _netns_id():
        print(f"ffm-fly: {plan_path} is not this launch's, or the namespace is not private", file=sys.stderr)
        return EXIT_FLIGHT_FAILED
    rd = Path(plan.run_dir)
    flight = None
    code, why, info = EXIT_FLIGHT_FAILED, "", {}
    try:
        _install_signal_handlers()
        setup_loopback()
        flight = Flight(plan)
        flight.fly()
        flight.stop_all()
        _write_plan(plan, rd)
        tail = (rd / "runtime.out").read_text(errors="replace").splitlines()[-14:]
        if not plan.quiet:
            print("\n".join(tail) + "\n", file=sys.stderr)
        code, why, info = judge(plan, rd)
    except LaunchError as e:
        code, why = e.code, str(e)
    except Stopped as e:
        code, why = EXIT_FLIGHT_FAILED, f"stopped by {e}"
    finally:
        if flight is not None:
            flight.stop_all()   # the handlers only set a flag: a second Ctrl-C cannot cut this short
    return _finish(plan, rd, code, why, info)


def _finish(plan: Plan, rd: Path | None, code: int, why: str, info: dict) -> int:
    word = {EXIT_SUCCESS: "SUCCESS", EXIT_EPISODE_FAILED: "EPISODE FAILED"}.get(code, "FLIGHT FAILED")
    if code in (EXIT_SUCCESS, EXIT_EPISODE_FAILED):
        print(f"\nresult: {'SUCCESS' if code == 0 else 'FAILURE'}: {why}", flush=True)
    print(f"ffm-fly: {word}: {why}" + (f" [{rd}]" if rd else ""), file=sys.stderr, flush=True)
    if rd is not None and rd.is_dir():
        try:
            from ffm.fileio import atomic_write_json
            atomic_write_json(rd / "verdict.json", {"exit_status": code, "result": word, "why": why,
                                                    "children": plan.children, **info})
        except Exception as e:   # noqa: BLE001 - the exit status is the verdict; say why the file is missing
            print(f"ffm-fly: verdict.json not written: {e}", file=sys.stderr)
    return code


def _netns_exec(cmd: list[str]) -> int:
    """--netns-exec CMD...: run CMD in a private network namespace (an existing one when FFM_IN_NETNS=1)."""
    if not cmd:
        print("ffm-fly: --netns-exec needs a command", file=sys.stderr)
        return EXIT_FLIGHT_FAILED
    if os.environ.get("FFM_IN_NETNS") == "1":
        os.execvp(cmd[0], cmd)
    os.execvp("unshare", _unshare_argv() + [sys.executable, "-m", "ffm.flight.launcher", _NETNS_CHILD_FLAG, *cmd])
    return EXIT_FLIGHT_FAILED   # not reached


def _netns_child(cmd: list[str]) -> int:
    try:
        setup_loopback()
    except LaunchError as e:
        print(f"ffm-fly: {e}", file=sys.stderr)
        return EXIT_FLIGHT_FAILED
    os.environ["FFM_IN_NETNS"] = "1"
    os.execvp(cmd[0], cmd)
    return EXIT_FLIGHT_FAILED


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--netns-exec"]:
        return _netns_exec(argv[1:])
    if argv[:1] == [_NETNS_CHILD_FLAG]:
        return _netns_child(argv[1:])
    if argv[:1] == [_INSIDE_FLAG] and len(argv) == 2:
        return _inside(argv[1])
    args = build_parser().parse_args(argv)
    try:
        plan = validate(args)
    except LaunchError as e:
        print(f"ffm-fly: {e}", file=sys.stderr)
        return EXIT_FLIGHT_FAILED
    plan.deadline_mono = time.monotonic() + plan.timeout_s
    rd = None
    try:
        _install_signal_handlers()
        rd = claim_run_dir(plan)
        _say(plan, f"{plan.mode}, controller {plan.controller}, noise {plan.noise} ({plan.noise_frame}), "
                   f"seed {plan.seed} -> {rd}")
        prepare_policy(plan, rd)
        plan.pid, plan.outer_netns = os.getpid(), _netns_id()
        _write_plan(plan, rd)
    except LaunchError as e:
        return _finish(plan, rd, e.code, str(e), {})
    except Stopped as e:
        return _finish(plan, rd, EXIT_FLIGHT_FAILED, f"stopped by {e}", {})
    if _STOP:
        return _finish(plan, rd, EXIT_FLIGHT_FAILED, f"stopped by {_STOP[0]}", {})
    sys.stdout.flush()
    sys.stderr.flush()
    # the same process goes on inside its own network namespace (unshare execs, it does not fork)
    try:
        os.execvp("unshare", _unshare_argv() + [sys.executable, "-m", "ffm.flight.launcher", _INSIDE_FLAG,
                                                str(rd / "launch.json")])
    except OSError as e:
        return _finish(plan, rd, EXIT_FLIGHT_FAILED, f"cannot execute unshare: {e}", {})
    return EXIT_FLIGHT_FAILED   # not reached


if __name__ == "__main__":
    sys.exit(main())
