"""Inspect an ffm flight log (an LCM event log written by lcm-logger in `make run`).

  python -m ffm.logtools summary LOG [--json OUT]     channels, counts, rates, duration, sequence gaps and drops,
                                                  safe-mode intervals, cycle slips, the run's metrics
  python -m ffm.logtools export LOG [-o DIR]          CSV and NPZ per channel, time in s from the episode start
  python -m ffm.logtools plot LOG [-o DIR]            PNG figures (pose error, torques, sum(qdot^2), base drift,
                                                  runtime compute time and tick period, 3D snapshots)
  python -m ffm.logtools compare LOG_A LOG_B [-o DIR] the same curves of two flights on one figure
  python -m ffm.logtools all LOG [-o DIR]             summary (text and JSON), export and plot into DIR
  python -m ffm.logtools mcap LOG [-o OUT.mcap]       MCAP for Foxglove, Lichtblick, PlotJuggler: every event raw
                                                  (lcm) and decoded (json), and the 3D scene (foxglove.*)
  python -m ffm.logtools lcmlog MCAP [-o OUT.lcmlog]  the way back: the lcm messages of an MCAP as an LCM log
  python -m ffm.logtools mcapinfo MCAP                `mcap info`-style summary: counts, span, channels, schemas
  python -m ffm.logtools replay LOG [-o OUT.html]     one self-contained HTML file: the flight in 3D, a time
                                                  slider, d, theta and torques under it

Exit status, the same for every subcommand (warnings go to stderr: a truncated log, corrupt records,
unknown channels):
  0  done; for summary and all, the episode succeeded
  1  the episode failed (summary, all): a collision, no capture, left the region, the episode did not end,
     missing or non-finite metrics, conflicting END events
  2  the tool itself failed: the log cannot be read at all (missing, empty, not an LCM log), the
     arguments are wrong, or an output could not be written (a full disk, a target that is not a file)
  3  with --strict, the log had warnings"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ffm.logtools import flightlog

PROG = "python -m ffm.logtools"


def _read(path, progress=False):
    from ffm.logtools.export import progress_printer
    reading, _ = progress_printer(progress)
    log = flightlog.read(path, progress=reading)
    for w in log.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return log


def _progress(args):
    return args.progress or (args.progress is None and sys.stderr.isatty())


def cmd_summary(args):
    from ffm.logtools import report, summary
    log = _read(args.log)
    rep = report.report(log, args.episode)
    print(report.text(rep))
    if args.json:
        summary.write_json(args.json, rep)
    args.episode_ok = summary.success(rep["metrics"])[0]
    return log


def cmd_export(args):
    from ffm.logtools import export
    prog = _progress(args)
    log = _read(args.log, prog)
    out = Path(args.out or Path(args.log).with_suffix("").as_posix() + "-export")
    fmts = ("csv", "npz") if args.format == "both" else (args.format,)
    _, wrote = export.progress_printer(prog)
    paths = export.export(log, out, args.episode, fmts, progress=wrote)
    print(f"exported {len(paths)} files to {out}/")
    return log


def cmd_plot(args):
    log = _read(args.log)
    from ffm.logtools import plot
    out = Path(args.out or Path(args.log).parent / "plots")
    f = plot.load(log, args.label, args.episode)
    paths = plot.plot_all(f, out, only=args.only, warn=lambda m: print(f"warning: {m}", file=sys.stderr))
    for p in paths:
        print(p)
    return log


def cmd_compare(args):
    la, lb = _read(args.log_a), _read(args.log_b)
    from ffm.logtools import plot
    labels = args.label or []
    a = plot.load(la, labels[0] if len(labels) > 0 else _default_label(args.log_a, args.log_b, 0))
    b = plot.load(lb, labels[1] if len(labels) > 1 else _default_label(args.log_a, args.log_b, 1))
    out = Path(args.out or "compare")
    for p in plot.compare(a, b, out):
        print(p)
    return [la, lb]


def _default_label(a, b, i):
    pa, pb = Path(a).resolve(), Path(b).resolve()
    names = (pa.parent.name, pb.parent.name) if pa.parent.name != pb.parent.name else (pa.stem, pb.stem)
    return names[i] if names[0] != names[1] else ("A", "B")[i]


def cmd_all(args):
    prog = _progress(args)
    log = _read(args.log, prog)
    from ffm.logtools import export, plot, report, summary
    from ffm.fileio import atomic_write_text, ensure_dir
    out = ensure_dir(Path(args.out or Path(args.log).parent / "inspect"))
    rep = report.report(log, args.episode)
    text = report.text(rep)
    print(text)
    atomic_write_text(out / "summary.txt", text + "\n")
    summary.write_json(out / "summary.json", rep)
    args.episode_ok = summary.success(rep["metrics"])[0]
    _, wrote = export.progress_printer(prog)
    paths = export.export(log, out / "export", args.episode, progress=wrote)
    figs = plot.plot_all(plot.load(log, args.label, args.episode), out / "plots",
                         warn=lambda m: print(f"warning: {m}", file=sys.stderr))
    print(f"\nwrote {out}/summary.txt, summary.json, {len(paths)} files in export/, {len(figs)} figures in plots/")
    return log


def _bytes_progress(prog, what):
    if not prog:
        return None
    from ffm.logtools.export import progress_printer
    return progress_printer(prog)[0]


def cmd_mcap(args):
    import time
    from ffm.logtools import mcapfile
    out = Path(args.out or Path(args.log).with_suffix(".mcap"))
    t, c = time.perf_counter(), time.process_time()
    log, st = mcapfile.to_mcap(args.log, out, progress=_bytes_progress(_progress(args), "reading"),
                               scene=not args.no_scene)
    dt, dc = time.perf_counter() - t, time.process_time() - c
    for w in log.warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(f"wrote {out}: {st.events} LCM events ({st.json_messages} decoded to JSON, {st.scene_messages} scene "
          f"messages) in {dt:.2f} s ({st.events / dt if dt > 0 else 0:.0f} events/s), CPU {dc:.2f} s "
          f"({st.events / dc if dc > 0 else 0:.0f} events/s of CPU)")
    return log


def cmd_lcmlog(args):
    import time
    from ffm.logtools import mcapfile
    out = Path(args.out or Path(args.mcap).with_suffix(".lcmlog"))
    t, c = time.perf_counter(), time.process_time()
    back = mcapfile.to_lcmlog(args.mcap, out)
    dt, dc = time.perf_counter() - t, time.process_time() - c
    for w in back.warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(f"wrote {out}: {back.events} LCM events in {dt:.2f} s ({back.events / dt if dt > 0 else 0:.0f} events/s), "
          f"CPU {dc:.2f} s on "
          + ", ".join(f"{c} ({n})" for c, n in back.channels.items()))
    return back


def cmd_mcapinfo(args):
    from ffm.logtools import mcapfile
    print(mcapfile.info(args.mcap))
    return []


def cmd_replay(args):
    from ffm.logtools import replay
    log = _read(args.log, _progress(args))
    out = Path(args.out or Path(args.log).with_suffix(".html"))
    replay.write(log, out, args.episode, args.label, args.max_frames)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB, opens offline)")
    return log


def _at_least_2(text):
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 2:
        raise argparse.ArgumentTypeError(f"--max-frames must be a whole number >= 2, got {text!r}")
    return n


def parser():
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    exit_help = __doc__[__doc__.index("Exit status"):]
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="{summary,export,plot,compare,all,mcap,lcmlog,mcapinfo,replay}")

    def common(p, one_log=True):
        p.epilog, p.formatter_class = exit_help, argparse.RawDescriptionHelpFormatter
        if one_log:
            p.add_argument("log", help="LCM log file (flight.lcmlog)")
            p.add_argument("--episode", type=int, help="episode number (default: the last one that ended)")
        p.add_argument("--strict", action="store_true", help="exit 3 when the log had warnings")
        return p

    p = common(sub.add_parser("summary", help="channels, rates, gaps, safe mode, slips and the run metrics",
                              description="Channels, counts, rates, duration, sequence gaps and drops, safe-mode "
                              "intervals, cycle slips, and the run's metrics (the definitions of summary.json)."))
    p.add_argument("--json", metavar="OUT", help="also write everything as JSON to OUT")
    p.set_defaults(fn=cmd_summary)

    p = common(sub.add_parser("export", help="CSV and NPZ per channel",
                              description=__import__("ffm.logtools.export", fromlist=["x"]).__doc__))
    p.add_argument("-o", "--out", metavar="DIR", help="output folder (default: LOG without suffix + '-export')")
    p.add_argument("--format", choices=("csv", "npz", "both"), default="both")
    p.add_argument("--progress", action="store_true", default=None, help="progress on stderr (default: when a tty)")
    p.set_defaults(fn=cmd_export)

    p = common(sub.add_parser("plot", help="PNG figures of one flight", description="PNG figures of one flight: "
                              + ", ".join(__import__("ffm.logtools.plot", fromlist=["x"]).FIGURES)))
    p.add_argument("-o", "--out", metavar="DIR", help="output folder (default: plots/ next to LOG)")
    p.add_argument("--label", help="flight name in the titles (default: the log's folder)")
    p.add_argument("--only", nargs="+", metavar="FIG", help="only these figures")
    p.set_defaults(fn=cmd_plot)

    p = common(sub.add_parser("compare", help="the same curves of two flights on one figure",
                              description="compare.png (d, theta, sum(qdot^2), base attitude and drift, compute "
                              "time) and compare_torques.png of two flights."), one_log=False)
    p.add_argument("log_a")
    p.add_argument("log_b")
    p.add_argument("-o", "--out", metavar="DIR", help="output folder (default: ./compare)")
    p.add_argument("--label", nargs=2, metavar=("A", "B"), help="names of the two flights")
    p.set_defaults(fn=cmd_compare)

    p = common(sub.add_parser("all", help="summary, export and plot into one folder (make inspect)"))
    p.add_argument("-o", "--out", metavar="DIR", help="output folder (default: inspect/ next to LOG)")
    p.add_argument("--label", help="flight name in the titles")
    p.add_argument("--progress", action="store_true", default=None, help="progress on stderr (default: when a tty)")
    p.set_defaults(fn=cmd_all)

    from ffm.logtools import mcapfile, replay
    p = common(sub.add_parser("mcap", help="MCAP of the log: raw lcm and decoded json per channel, 3D scene",
                              description=mcapfile.__doc__, formatter_class=argparse.RawDescriptionHelpFormatter),
               one_log=False)
    p.add_argument("log", help="LCM log file (flight.lcmlog); every episode is converted")
    p.add_argument("-o", "--out", metavar="OUT", help="output file (default: LOG with the suffix .mcap)")
    p.add_argument("--no-scene", action="store_true", help="only the log's channels, no /tf and /scene/*")
    p.add_argument("--progress", action="store_true", default=None, help="progress on stderr (default: when a tty)")
    p.set_defaults(fn=cmd_mcap)

    p = common(sub.add_parser("lcmlog", help="the way back: an MCAP's lcm messages as an LCM log",
                              description=mcapfile.to_lcmlog.__doc__), one_log=False)
    p.add_argument("mcap", help="MCAP file (written by `mcap`)")
    p.add_argument("-o", "--out", metavar="OUT", help="output file (default: MCAP with the suffix .lcmlog)")
    p.set_defaults(fn=cmd_lcmlog)

    p = common(sub.add_parser("mcapinfo", help="an `mcap info`-style summary of an MCAP file",
                              description=mcapfile.info.__doc__), one_log=False)
    p.add_argument("mcap", help="MCAP file")
    p.set_defaults(fn=cmd_mcapinfo)

    p = common(sub.add_parser("replay", help="one self-contained HTML file: 3D, time slider, curves",
                              description=replay.__doc__, formatter_class=argparse.RawDescriptionHelpFormatter))
    p.add_argument("-o", "--out", metavar="OUT", help="output file (default: LOG with the suffix .html)")
    p.add_argument("--label", help="flight name in the title (default: the log's folder)")
    p.add_argument("--max-frames", type=_at_least_2, default=replay.MAX_FRAMES, metavar="N",
                   help=f"at most N frames in the 3D (a stride over the states; default {replay.MAX_FRAMES})")
    p.add_argument("--progress", action="store_true", default=None, help="progress on stderr (default: when a tty)")
    p.set_defaults(fn=cmd_replay)
    return ap


EXIT_OK, EXIT_EPISODE_FAILED, EXIT_TOOL_FAILED, EXIT_STRICT = 0, 1, 2, 3


def main(argv=None) -> int:
    from ffm.fileio import WriteError
    args = parser().parse_args(argv)   # bad arguments: argparse exits 2
    args.episode_ok = True
    try:
        logs = args.fn(args)
    except (flightlog.LogError, WriteError) as e:
        print(f"{PROG} {args.cmd}: error: {e}", file=sys.stderr)
        return EXIT_TOOL_FAILED
    except BrokenPipeError:
        return EXIT_OK
    logs = logs if isinstance(logs, list) else [logs]
    if args.strict and any(l.warnings for l in logs):
        print(f"{PROG} {args.cmd}: {sum(len(l.warnings) for l in logs)} warnings (--strict)", file=sys.stderr)
        return EXIT_STRICT
    return EXIT_OK if args.episode_ok else EXIT_EPISODE_FAILED


if __name__ == "__main__":
    sys.exit(main())
