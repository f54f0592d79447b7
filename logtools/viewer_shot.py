"""A `logtools mcap` file opened in a real viewer, Rerun's web viewer, with a screenshot and what it decoded.

    python -m ffm.logtools.viewer_shot INPUT -o OUT.png [--rerun-venv DIR] [--report OUT.json]
                                       [--layout 3d|tables] [--size WxH] [--time-at FRACTION] [--timeout S]

INPUT is a flight log (converted with `logtools mcap` first) or an MCAP file. What it does:
 1. `rerun mcap convert` the MCAP (Rerun's own MCAP loader) and `rerun rrd print` the result: for every topic,
    what Rerun made of it (Transform3D, a protobuf struct, raw bytes), printed as a table;
 2. saves a blueprint (logtools/replay/rerun_blueprint.py, run by the rerun venv's Python): a 3D view of the
    /tf frames in `world`, the transform tree, the table of /scene/robot (--layout tables: FFM_STATE/json,
    /scene/trail and /tf as tables instead);
 3. in a private network namespace (python -m ffm.flight.launcher --netns-exec; it refuses to run if any
    interface other than lo is up): `rerun --serve-web --bind 127.0.0.1` serves the MCAP and the blueprint,
    Debian's chromium (headless, WebGL by SwiftShader, playwright-core: logtools/replay/viewer_shot.mjs) opens
    the viewer and screenshots it once it has stopped changing; nothing leaves the namespace (the viewer's
    requests for Google fonts and its examples list fail there, and are listed);
 4. writes OUT.png (atomically; 256 colours, 2-3 times smaller) and, with --report, the JSON of all of the above.

Rerun is not a project dependency (rerun-sdk is a 186 MB wheel): install it into its own venv,
    python3 -m venv /tmp/rerun-venv && /tmp/rerun-venv/bin/pip install rerun-sdk==0.46.1
    /tmp/rerun-venv/bin/rerun analytics disable
and pass --rerun-venv (default $FFM_RERUN_VENV, else /tmp/rerun-venv). `make viewer-shot LOG=...` runs this.
The node side is $(BUILD)/replay (`make replay-js`; $FFM_REPLAY_JS's folder), chromium $FFM_CHROMIUM.

Exit status: 0 the screenshot is written and the view had settled; 2 anything else, one line naming what: a
missing input or tool, a bad option, Rerun's loader did not turn every /tf message into Transform3D rows (the
one thing of our MCAP it draws), the viewer did not come up or never settled.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from ffm.fileio import WriteError, atomic_write_bytes, atomic_write_json

PROG = "python -m ffm.logtools.viewer_shot"
HERE = Path(__file__).resolve().parent
BLUEPRINT_PY = HERE / "replay" / "rerun_blueprint.py"
APP_ID = "flight"                 # Rerun names the recording after the file: the MCAP is staged as flight.mcap
WEB_PORT, GRPC_PORT = 9090, 9876  # inside the private namespace only
_INSIDE = "--inside-netns"
_CHUNK = re.compile(r"with (\d[\d ]*) rows .* - (/\S*) - data columns: \[(.*)\]")


class ShotError(Exception):
    """One line for the user: what failed."""


def _progress(msg: str) -> None:
    print(f"viewer_shot: {msg}", file=sys.stderr, flush=True)


def _run(argv, what: str, timeout: float, **kw) -> subprocess.CompletedProcess:
    try:
        p = subprocess.run([str(a) for a in argv], capture_output=True, text=True, timeout=timeout, **kw)
    except subprocess.TimeoutExpired:
        raise ShotError(f"{what}: no answer in {timeout:.0f} s") from None
    except OSError as e:
        raise ShotError(f"{what}: cannot run {argv[0]}: {e.strerror or e}") from None
    if p.returncode != 0:
        lines = [ln.strip() for ln in (p.stderr or p.stdout).splitlines() if ln.strip()]
        why = [ln for ln in lines if "Error" in ln or "error:" in ln][:2] or lines[-3:]
        raise ShotError(f"{what}: exit {p.returncode}: {' | '.join(why)}")
    return p


# --- what Rerun's MCAP loader makes of each topic -------------------------------------------------------------

def classify(columns: set[str]) -> str:
    """One phrase for the components Rerun logged for a topic (the McapChannel/McapSchema columns, the
    channel's static description that every topic gets, are left out)."""
    data = sorted(c for c in columns if not c.startswith(("McapChannel:", "McapSchema:")))
    if any(c.startswith("Transform3D:") for c in data):
        return "decoded: Transform3D (" + ", ".join(c.split(":", 1)[1] for c in data if c.startswith("Transform3D:")) + ")"
    if any(c.endswith(":message") for c in data):
        return "protobuf by reflection: one struct column " + ", ".join(c for c in data if c.endswith(":message")) + \
            " (no visualizer: not drawn)"
    if data == ["McapMessage:data"]:
        return "not decoded: the payload as raw bytes (McapMessage:data)"
    return ", ".join(data) or "channel and schema description only"


def decode_table(rrd_print: str) -> dict:
    """Per entity: its data columns and rows, from `rerun rrd print` (summary mode) of the converted MCAP."""
    out: dict = {}
    for line in rrd_print.splitlines():
        m = _CHUNK.search(line)
        if not m:
            continue
        rows, entity, cols = int(m.group(1).replace(" ", "")), m.group(2), set(m.group(3).split())
        e = out.setdefault(entity, {"columns": set(), "rows": 0})
        e["columns"] |= cols
        if not all(c.startswith(("McapChannel:", "McapSchema:")) for c in cols):
            e["rows"] += rows
    return {k: {"columns": sorted(v["columns"]), "rows": v["rows"], "what": classify(v["columns"])}
            for k, v in sorted(out.items())}


def tf_problem(table: dict, tf_messages: int) -> str | None:
    """Why Rerun's loader did not take our /tf (None: it did): every foxglove.FrameTransforms message must come
    out as Transform3D rows, at least one per message (one per transform: 10 for the paper's arm)."""
    tf = table.get("/tf")
    if tf is None:
        return "Rerun's MCAP loader logged no /tf entity"
    if not tf["what"].startswith("decoded: Transform3D"):
        return f"Rerun's MCAP loader did not decode /tf as Transform3D ({tf['what']})"
    if tf["rows"] < tf_messages:
        return f"Rerun's MCAP loader logged {tf['rows']} Transform3D rows for {tf_messages} /tf messages"
    return None


def _tf_messages(mcap: Path) -> int:
    from mcap.reader import make_reader
    with open(mcap, "rb") as f:
        summ = make_reader(f).get_summary()
    ids = [cid for cid, c in summ.channels.items() if c.topic == "/tf"]
    return sum(summ.statistics.channel_message_counts.get(cid, 0) for cid in ids)


def format_table(table: dict) -> str:
    w = max((len(k) for k in table), default=6)
    lines = [f"  {'entity':<{w}}  {'rows':>6}  what Rerun made of it"]
    lines += [f"  {k:<{w}}  {v['rows']:>6}  {v['what']}" for k, v in table.items()]
    return "\n".join(lines)


# --- inside the private network namespace ----------------------------------------------------------------------

def _only_loopback() -> None:
    # /proc/net/dev is this process's namespace's (sysfs may still show the host's)
    ifaces = sorted(ln.split(":")[0].strip() for ln in Path("/proc/net/dev").read_text().splitlines()[2:])
    if ifaces != ["lo"]:
        raise ShotError(f"not in a private network namespace (interfaces: {', '.join(ifaces)}): refusing to serve")


def _stop_group(proc: subprocess.Popen) -> None:
    """End the server's whole process group (the wrapper and the server it started), by its own id only."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        proc.poll()                         # reap the wrapper: a zombie still counts as in the group
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait()


def inside(work: Path, rerun: Path, node_dir: Path, size: str, timeout: float, time_at: str) -> int:
    """Serve the MCAP on 127.0.0.1, screenshot it with chromium, write work/shot.png and work/inside.json."""
    _only_loopback()
    log = open(work / "rerun.out", "w")
    try:
        srv = subprocess.Popen([str(rerun), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(WEB_PORT),
                                "--port", str(GRPC_PORT), "--hide-welcome-screen", "--threads", "1",
                                str(work / "flight.mcap"), str(work / "flight.rbl")],
                               stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "NO_COLOR": "1"},
                               start_new_session=True)   # bin/rerun is a Python wrapper: its child is the server
    except OSError as e:
        log.close()
        raise ShotError(f"cannot start {rerun}: {e.strerror or e}") from None
    try:
        deadline = time.monotonic() + timeout
        while True:
            if srv.poll() is not None:
                raise ShotError(f"rerun --serve-web exited {srv.returncode}: see {work / 'rerun.out'}")
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{WEB_PORT}/", timeout=5) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                raise ShotError(f"the web viewer did not answer on 127.0.0.1:{WEB_PORT} in {timeout:.0f} s")
            time.sleep(0.5)
        url = (f"http://127.0.0.1:{WEB_PORT}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{GRPC_PORT}%2Fproxy"
               "&renderer=webgl")
        p = _run(["node", node_dir / "viewer_shot.mjs", url, work / "shot.png", size, f"{timeout:.0f}", time_at],
                 "chromium (viewer_shot.mjs)", timeout + 120, cwd=node_dir)
        rep = json.loads(p.stdout.strip().splitlines()[-1])
    finally:
        _stop_group(srv)
        log.close()
    rep["url"] = url
    (work / "inside.json").write_text(json.dumps(rep))
    return 0


# --- outside -------------------------------------------------------------------------------------------------

def _stage_mcap(src: Path, work: Path) -> str:
    with open(src, "rb") as f:
        head = f.read(8)
    if head == b"\x89MCAP0\r\n":
        shutil.copyfile(src, work / "flight.mcap")
        return "mcap"
    from ffm.logtools import flightlog, mcapfile
    try:
        log, st = mcapfile.to_mcap(src, work / "flight.mcap")
    except flightlog.LogError as e:
        raise ShotError(str(e)) from None
    for w in st.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return "lcmlog"


def _small_png(path: Path) -> bytes:
    """The screenshot as a 256-colour PNG (a UI of flat colours: 2-3 times smaller, no visible change)."""
    import io

    from PIL import Image
    with Image.open(path) as im:
        q = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    buf = io.BytesIO()
    q.save(buf, "PNG", optimize=True)
    return buf.getvalue()


def shoot(args) -> dict:
    venv = Path(args.rerun_venv).absolute()
    rerun, rpy = venv / "bin" / "rerun", venv / "bin" / "python"
    for p, opt in ((args.input, "INPUT"), (rerun, "--rerun-venv"), (rpy, "--rerun-venv")):
        if not Path(p).is_file():
            raise ShotError(f"{opt}: {p}: no such file" + (" (install rerun-sdk there: --help)" if opt != "INPUT" else ""))
    node_dir = Path(args.node_dir).resolve()
    for p in (node_dir / "viewer_shot.mjs", node_dir / "node_modules" / "playwright-core"):
        if not p.exists():
            raise ShotError(f"--node-dir: {p} missing: run `make replay-js` (or `make viewer-shot`)")
    if shutil.which("node") is None:
        raise ShotError("node missing: run `make deps`")
    version = " ".join(_run([rerun, "--version"], "rerun --version", 120).stdout.split()[:2])
    with tempfile.TemporaryDirectory(prefix="viewer-shot-") as tmp:
        work = Path(tmp)
        _progress(f"[1/4] staging {args.input} as an MCAP")
        kind = _stage_mcap(Path(args.input), work)
        _progress(f"[2/4] Rerun's MCAP loader: rerun mcap convert + rerun rrd print ({version})")
        conv = _run([rerun, "mcap", "convert", "--application-id", APP_ID, work / "flight.mcap", "-o", work / "flight.rrd"], "rerun mcap convert", 300,
                    env={**os.environ, "NO_COLOR": "1"})
        table = decode_table(_run([rerun, "rrd", "print", work / "flight.rrd"], "rerun rrd print", 300).stdout)
        loader_warnings = [ln for ln in conv.stderr.splitlines() if " WARN " in ln or " ERROR " in ln]
        n_tf = _tf_messages(work / "flight.mcap")
        problem = tf_problem(table, n_tf)
        if problem:
            print(format_table(table), file=sys.stderr)
            raise ShotError(problem)
        _run([rpy, BLUEPRINT_PY, APP_ID, work / "flight.rbl", args.layout], "the blueprint (rerun_blueprint.py)", 300)
        _progress("[3/4] rerun --serve-web + headless chromium, in a private network namespace")
        _run([sys.executable, "-m", "ffm.flight.launcher", "--netns-exec", sys.executable, "-m", "ffm.logtools.viewer_shot",
              _INSIDE, work, rerun, node_dir, args.size, str(args.timeout), "" if args.time_at is None else str(args.time_at)],
             "the viewer in its namespace", args.timeout * 2 + 300)
        rep = json.loads((work / "inside.json").read_text())
        server = [ln for ln in (work / "rerun.out").read_text().splitlines() if " WARN " in ln or " ERROR " in ln]
        if not rep.get("settled"):
            raise ShotError(f"the viewer never stopped changing in {args.timeout} s ({rep.get('shots')} screenshots)")
        _progress(f"[4/4] writing {args.output}")
        atomic_write_bytes(args.output, _small_png(work / "shot.png"))
    return {"rerun": version, "input": str(args.input), "input_kind": kind, "tf_messages": n_tf, "decoded": table,
            "loader_warnings": loader_warnings, "server_warnings": server, "browser": rep,
            "screenshot": str(args.output)}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == [_INSIDE]:
        try:
            return inside(Path(argv[1]), Path(argv[2]), Path(argv[3]), argv[4], float(argv[5]), argv[6])
        except ShotError as e:
            print(f"viewer_shot: {e}", file=sys.stderr)
            return 2
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("input", metavar="INPUT", help="a flight log (lcm-logger) or an MCAP written by `logtools mcap`")
    ap.add_argument("-o", "--output", required=True, help="the screenshot (PNG)")
    ap.add_argument("--rerun-venv", default=os.environ.get("FFM_RERUN_VENV", "/tmp/rerun-venv"),
                    help="a venv with rerun-sdk (bin/rerun, bin/python); default $FFM_RERUN_VENV or /tmp/rerun-venv")
    default_node = Path(os.environ["FFM_REPLAY_JS"]).parent if os.environ.get("FFM_REPLAY_JS") else HERE.parent / "build" / "replay"
    ap.add_argument("--node-dir", default=str(default_node),
                    help="where viewer_shot.mjs and node_modules/playwright-core are (make replay-js); default %(default)s")
    ap.add_argument("--layout", choices=("3d", "tables"), default="3d",
                    help="3d: the /tf frames in 3D, the transform tree, /scene/robot's table (default); tables: "
                         "FFM_STATE/json, /scene/trail and /tf as Rerun loaded them")
    ap.add_argument("--report", help="also write everything measured as JSON here")
    ap.add_argument("--size", default="1400x860", help="browser viewport, WIDTHxHEIGHT (default %(default)s)")
    ap.add_argument("--time-at", type=float, default=None,
                    help="drag the time ruler at this fraction of the page width (0..1) to move the time cursor; "
                         "default: the end of the recording, where the viewer stops after loading")
    ap.add_argument("--timeout", type=int, default=180, help="seconds for the viewer to come up and settle (default %(default)s)")
    args = ap.parse_args(argv)
    if not re.fullmatch(r"[1-9]\d{2,3}x[1-9]\d{2,3}", args.size):
        print(f"{PROG}: error: --size: {args.size!r} is not WIDTHxHEIGHT (100..9999 each)", file=sys.stderr)
        return 2
    if args.time_at is not None and not 0.0 < args.time_at < 1.0:
        print(f"{PROG}: error: --time-at: {args.time_at} is not between 0 and 1", file=sys.stderr)
        return 2
    if not 10 <= args.timeout <= 3600:
        print(f"{PROG}: error: --timeout: {args.timeout} is not 10..3600 s", file=sys.stderr)
        return 2
    try:
        res = shoot(args)
        if args.report:
            atomic_write_json(args.report, res)
    except (ShotError, WriteError) as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    print(f"rerun {res['rerun']}: {res['input']} ({res['input_kind']})")
    print(format_table(res["decoded"]))
    for w in res["loader_warnings"] + res["server_warnings"]:
        print(f"rerun: {w}")
    b = res["browser"]
    print(f"browser: {len(b['pageErrors'])} page errors, {len(b['console'])} console errors/warnings, "
          f"requests that failed (no network in the namespace): {', '.join(sorted(set(b['failedRequests']))) or 'none'}")
    print(f"wrote {res['screenshot']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
