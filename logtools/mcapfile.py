"""LCM flight log <-> MCAP, for Foxglove, Lichtblick, PlotJuggler and the `mcap` tools.

to_mcap(LOG, OUT) writes every LCM event of LOG twice, in file order, at its log timestamp (ns = us * 1000):
- on topic CHANNEL (message encoding `lcm`, schema = the type's .lcm text, schema encoding `lcm`): the payload
  bytes exactly as logged, the event number as the MCAP sequence. This is what to_lcmlog() reads back.
  A channel that is not the flight loop's (LCM_SELF_TEST, ...) keeps its raw bytes under a schema named
  "unknown" with empty data: no type is known for it.
- on topic CHANNEL/json (message encoding `json`, schema encoding `jsonschema`, generated from lcmtypes/ by
  lcmschema): the decoded message, for plotting. A payload that does not decode has no JSON twin (a warning).
and the 3D scene, with the foxglove-sdk's own schemas (protobuf, the foxglove.* names the 3D panel knows):
- /tf           foxglove.FrameTransforms per state: world->base (the logged base pose), the URDF's joint
                chain base->link1..link6->tcp (forward kinematics of the logged joint angles, robot.py),
                world->target (the logged target pose), world->obstacle;
- /scene/robot  foxglove.SceneUpdate at each episode's first state: the base box and the link capsules from
                the URDF (frame-locked to their frames), the target sphere, the capture region (d0), the
                target and tool frames as axes, the obstacle sphere;
- /scene/trail  foxglove.SceneUpdate every TRAIL_EVERY states: the end effector's path so far this episode.

to_lcmlog(MCAP, OUT) writes the `lcm`-encoded messages back as an LCM log, in file order: the same events,
channels, event numbers, timestamps and payload bytes. Both write atomically (ffm.fileio): a bad input converts
what is readable and warns; nothing is ever left half-written under the final name.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ffm.fileio import atomic_write_via
from ffm.logtools import flightlog, lcmschema, robot

LIBRARY = "ffm.logtools"
TRAIL_EVERY = 10              # states between trail updates (0.25 s at 40 Hz)
TRAIL_MAX_POINTS = 2000       # display only: a longer path is thinned by a stride for the line
WORLD = "world"
UNKNOWN_SCHEMA = "unknown"
MCAP_MAGIC = b"\x89MCAP0\r\n"
POSE_FIELDS = ("base_pos", "base_quat", "joint_pos", "ee_pos", "target_pos", "target_quat", "obstacle_pos")


@dataclass
class Stats:
    events: int = 0            # LCM events written (raw channel)
    json_messages: int = 0
    scene_messages: int = 0
    warnings: list = field(default_factory=list)


# --- the scene ---------------------------------------------------------------------------------------------

def _scene_sizes():
    """Target and obstacle radii and the capture region's d0, from the simulator's defaults where the binding
    loads (the log does not carry them), else the flight defaults the plots use."""
    try:
        from ffm import sim
        sc, cfg = sim.default_scenario(), sim.default_config()
        return float(sc.target_radius), float(sc.obstacle_radius), float(cfg.capture_d0)
    except Exception:  # noqa: BLE001 - the scene does not need the simulator, only its sizes
        return 0.1, 0.1, 0.2


class Scene:
    """The foxglove messages of the 3D scene, built from the decoded states."""

    def __init__(self, rob: robot.Robot):
        import foxglove.messages as fm
        self.fm, self.rob = fm, rob
        self.r_target, self.r_obstacle, self.d0 = _scene_sizes()
        self.episode = None
        self.trail: list = []
        self.n = 0
        self.non_finite = 0           # states whose pose fields are not all finite

    def schemas(self):
        fm = self.fm
        return {"/tf": fm.FrameTransforms.get_schema(), "/scene/robot": fm.SceneUpdate.get_schema(),
                "/scene/trail": fm.SceneUpdate.get_schema()}

    def _ts(self, ns: int):
        return self.fm.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)

    def _pose(self, p=(0, 0, 0), R=None):
        fm = self.fm
        q = robot.matrix_quat(R) if R is not None else (1.0, 0.0, 0.0, 0.0)
        return fm.Pose(position=fm.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                       orientation=fm.Quaternion(w=float(q[0]), x=float(q[1]), y=float(q[2]), z=float(q[3])))

    def _tf(self, ts, parent, child, p, q):
        fm = self.fm
        return fm.FrameTransform(timestamp=ts, parent_frame_id=parent, child_frame_id=child,
                                 translation=fm.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                                 rotation=fm.Quaternion(w=float(q[0]), x=float(q[1]), y=float(q[2]), z=float(q[3])))

    def _axes(self, length, width):
        fm = self.fm
        out = []
        for k, rgb in enumerate(((1, 0, 0), (0, 0.8, 0), (0, 0.3, 1))):
            R = np.eye(3)
            if k == 1:
                R = robot.axis_angle([0, 0, 1], np.pi / 2)
            elif k == 2:
                R = robot.axis_angle([0, 1, 0], -np.pi / 2)
            out.append(fm.ArrowPrimitive(pose=self._pose(R=R), shaft_length=length * 0.8, shaft_diameter=width,
                                         head_length=length * 0.2, head_diameter=width * 2.5,
                                         color=fm.Color(r=rgb[0], g=rgb[1], b=rgb[2], a=1)))
        return out

    def robot_update(self, ts) -> bytes:
        fm, rob = self.fm, self.rob
        ents = []
        b = rob.base_box
        ents.append(fm.SceneEntity(timestamp=ts, frame_id=rob.base, id="base", frame_locked=True,
                                   cubes=[fm.CubePrimitive(pose=self._pose(), size=fm.Vector3(x=b[0], y=b[1], z=b[2]),
                                                           color=fm.Color(r=0.75, g=0.72, b=0.6, a=1))]))
        blue = fm.Color(r=0.16, g=0.42, b=0.78, a=1)
        for c in rob.capsules:
            ax = c.rot[:, 2]
            ends = [c.center - ax * c.length / 2, c.center + ax * c.length / 2]
            d = 2 * c.radius
            ents.append(fm.SceneEntity(
                timestamp=ts, frame_id=c.link, id=f"capsule/{c.link}", frame_locked=True,
                cylinders=[fm.CylinderPrimitive(pose=self._pose(c.center, c.rot), size=fm.Vector3(x=d, y=d, z=c.length),
                                                bottom_scale=1, top_scale=1, color=blue)],
                spheres=[fm.SpherePrimitive(pose=self._pose(e), size=fm.Vector3(x=d, y=d, z=d), color=blue)
                         for e in ends]))
        ents.append(fm.SceneEntity(timestamp=ts, frame_id="tcp", id="tcp", frame_locked=True, arrows=self._axes(0.2, 0.015)))
        dt, dd = 2 * self.r_target, 2 * self.d0
        ents.append(fm.SceneEntity(
            timestamp=ts, frame_id="target", id="target", frame_locked=True, arrows=self._axes(0.3, 0.02),
            spheres=[fm.SpherePrimitive(pose=self._pose(), size=fm.Vector3(x=dt, y=dt, z=dt),
                                        color=fm.Color(r=0.85, g=0.15, b=0.15, a=0.6)),
                     fm.SpherePrimitive(pose=self._pose(), size=fm.Vector3(x=dd, y=dd, z=dd),
                                        color=fm.Color(r=0.85, g=0.15, b=0.15, a=0.12))]))
        do = 2 * self.r_obstacle
        ents.append(fm.SceneEntity(timestamp=ts, frame_id="obstacle", id="obstacle", frame_locked=True,
                                   spheres=[fm.SpherePrimitive(pose=self._pose(), size=fm.Vector3(x=do, y=do, z=do),
                                                               color=fm.Color(r=0.15, g=0.15, b=0.15, a=0.9))]))
        dele = [fm.SceneEntityDeletion(timestamp=ts, type=fm.SceneEntityDeletionType.All)]
        return fm.SceneUpdate(deletions=dele, entities=ents).encode()

    def trail_update(self, ts) -> bytes:
        fm = self.fm
        pts = self.trail
        if len(pts) > TRAIL_MAX_POINTS:
            step = int(np.ceil(len(pts) / TRAIL_MAX_POINTS))
            pts = pts[::step] + [pts[-1]]
        line = fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, pose=self._pose(), thickness=0.012,
                                points=[fm.Point3(x=p[0], y=p[1], z=p[2]) for p in pts],
                                color=fm.Color(r=0.1, g=0.65, b=0.2, a=1))
        return fm.SceneUpdate(entities=[fm.SceneEntity(timestamp=ts, frame_id=WORLD, id="ee_trail", lines=[line])]).encode()

    def state(self, ns: int, s) -> list[tuple[str, bytes]]:
        """The scene messages for one decoded robot_state_t logged at ns."""
        ts = self._ts(ns)
        out = []
        new_episode = s.episode != self.episode or s.seq == 0
        if new_episode:
            self.episode, self.trail, self.n = s.episode, [], 0
            out.append(("/scene/robot", self.robot_update(ts)))
        if not all(math.isfinite(v) for name in POSE_FIELDS for v in getattr(s, name)):
            self.non_finite += 1            # no frames for it: a viewer keeps the last good pose
            return out
        tfs = [self._tf(ts, WORLD, self.rob.base, s.base_pos, s.base_quat)]
        for parent, child, p, q in robot.local_quats(self.rob, s.joint_pos):
            tfs.append(self._tf(ts, parent, child, p, q))
        tfs.append(self._tf(ts, WORLD, "target", s.target_pos, s.target_quat))
        tfs.append(self._tf(ts, WORLD, "obstacle", s.obstacle_pos, (1, 0, 0, 0)))
        out.append(("/tf", self.fm.FrameTransforms(transforms=tfs).encode()))
        self.trail.append([float(x) for x in s.ee_pos])
        self.n += 1
        if self.n % TRAIL_EVERY == 1 or new_episode:
            out.append(("/scene/trail", self.trail_update(ts)))
        return out

    def episode_end(self, ns: int) -> list[tuple[str, bytes]]:
        return [("/scene/trail", self.trail_update(self._ts(ns)))] if self.trail else []


# --- LCM log -> MCAP -----------------------------------------------------------------------------------------

def to_mcap(log_path, out_path, progress=None, scene=True) -> tuple[flightlog.FlightLog, Stats]:
    """Convert an LCM flight log into MCAP at out_path (atomically). Returns the log (its warnings: the
    framing's, the decoding's and the conversion's) and the counts."""
    from mcap.writer import CompressionType, Writer
    log = flightlog.open_log(log_path)
    st = Stats()
    sc = Scene(robot.load()) if scene else None

    def write(tmp: Path):
        with open(tmp, "wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start(profile="", library=LIBRARY)
            raw, js, topics = {}, {}, {}

            def raw_channel(ch):
                if ch not in raw:
                    cls = flightlog.CHANNELS.get(ch)
                    if cls is not None:
                        sid = w.register_schema(f"ffm.{cls.__name__}", "lcm", lcmschema.lcm_text(cls.__name__).encode())
                        meta = {"lcm_channel": ch, "lcm_type": f"ffm.{cls.__name__}",
                                "lcm_fingerprint": f"{cls._get_packed_fingerprint().hex()}"}
                    else:
                        sid = w.register_schema(UNKNOWN_SCHEMA, "lcm", b"")
                        meta = {"lcm_channel": ch}
                    raw[ch] = w.register_channel(ch, "lcm", sid, meta)
                return raw[ch]

            def json_channel(ch):
                if ch not in js:
                    schema = lcmschema.json_schema(ch)
                    sid = w.register_schema(schema["title"], "jsonschema", json.dumps(schema).encode())
                    js[ch] = w.register_channel(f"{ch}/json", "json", sid, {"lcm_channel": ch})
                return js[ch]

            def topic(name):
                if name not in topics:
                    s = sc.schemas()[name]
                    topics[name] = w.register_channel(name, "protobuf", w.register_schema(s.name, s.encoding, bytes(s.data)))
                return topics[name]

            for ev in flightlog.raw_events(log, progress):
                if ev.timestamp_us < 0:
                    log.warnings.append(f"{log.path}: event {ev.num} on {ev.channel} at byte {ev.offset}: negative "
                                        f"timestamp {ev.timestamp_us} us, not representable in MCAP: skipped")
                    continue
                ns = ev.timestamp_us * 1000
                if not 0 <= ev.num < (1 << 32):
                    log.warnings.append(f"{log.path}: event {ev.num} on {ev.channel} at byte {ev.offset}: the event "
                                        "number does not fit MCAP's 32-bit sequence: stored modulo 2^32")
                seq = ev.num & 0xFFFFFFFF
                w.add_message(raw_channel(ev.channel), ns, ev.data, ns, seq)
                st.events += 1
                msg = flightlog.decode(log, ev)
                if msg is None:
                    continue
                w.add_message(json_channel(ev.channel), ns, json.dumps(lcmschema.to_json(ev.channel, msg),
                                                                       separators=(",", ":")).encode(), ns, seq)
                st.json_messages += 1
                if sc is None:
                    continue
                if ev.channel == "FFM_STATE":
                    extra = sc.state(ns, msg)
                elif ev.channel == "FFM_EPISODE" and msg.kind == flightlog.episode_event_t.END:
                    extra = sc.episode_end(ns)
                else:
                    extra = []
                for name, data in extra:
                    w.add_message(topic(name), ns, data, ns, seq)
                    st.scene_messages += 1
            flightlog.finish(log)
            if sc is not None and sc.non_finite:
                log.warnings.append(f"{log.path}: {sc.non_finite} states with a non-finite pose field (of "
                                    f"{', '.join(POSE_FIELDS)}) have no /tf and no trail point; their raw and "
                                    "JSON messages are written")
            w.add_metadata("ffm.lcmlog", {"source": str(log.path), "file_bytes": str(log.file_size),
                                          "bytes_read": str(log.bytes_read), "events": str(log.events),
                                          "warnings": str(len(log.warnings))})
            w.finish()

    atomic_write_via(out_path, write, suffix=".mcap")
    st.warnings = list(log.warnings)
    return log, st


# --- MCAP -> LCM log -----------------------------------------------------------------------------------------

class McapError(flightlog.LogError):
    """The MCAP cannot be read at all (missing, empty, not MCAP, no lcm channel)."""


@dataclass
class Back:
    path: Path
    events: int = 0
    channels: dict = field(default_factory=dict)    # LCM channel -> events
    warnings: list = field(default_factory=list)


def to_lcmlog(mcap_path, out_path) -> Back:
    """Write the `lcm`-encoded messages of an MCAP file back as an LCM event log (atomically), in file order.
    A damaged or truncated MCAP converts up to the damage, with a warning."""
    from mcap.reader import NonSeekingReader
    path = Path(mcap_path)
    if not path.exists():
        raise McapError(f"{path}: no such file")
    if not path.is_file():
        raise McapError(f"{path}: not a file")
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if not head:
        raise McapError(f"{path}: empty file, not an MCAP file")
    if head != MCAP_MAGIC:
        raise McapError(f"{path}: not an MCAP file (no MCAP magic at byte 0)")
    back = Back(path)

    def write(tmp: Path):
        with open(tmp, "wb") as out, open(path, "rb") as f:
            try:
                for _, channel, message in NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False):
                    if channel.message_encoding != "lcm":
                        continue
                    ch = channel.metadata.get("lcm_channel", channel.topic).encode("ascii", "strict")
                    if not 0 < len(ch) <= flightlog.LCM_MAX_CHANNEL_NAME_LENGTH:
                        raise ValueError(f"channel name {channel.topic!r} is not a valid LCM channel")
                    if message.log_time % 1000:
                        back.warnings.append(f"{path}: a message on {channel.topic} at {message.log_time} ns is not "
                                             "a whole microsecond: the LCM timestamp is rounded down")
                    out.write(flightlog.HEADER.pack(flightlog.SYNC, message.sequence, message.log_time // 1000,
                                                    len(ch), len(message.data)) + ch + bytes(message.data))
                    back.events += 1
                    name = ch.decode()
                    back.channels[name] = back.channels.get(name, 0) + 1
            except (MemoryError, KeyboardInterrupt, OSError):
                raise
            except Exception as e:  # noqa: BLE001 - the mcap reader raises its own and struct errors on damage
                back.warnings.append(f"{path}: damaged or truncated MCAP after {back.events} lcm messages "
                                     f"({type(e).__name__}: {e}); the rest is not converted")
            if back.events == 0:
                raise McapError(f"{path}: no lcm-encoded messages (is it an MCAP written by `logtools mcap`?)"
                                + (f"; {back.warnings[0]}" if back.warnings else ""))

    atomic_write_via(out_path, write, suffix=".lcmlog")
    return back



def info(mcap_path) -> str:
    """An `mcap info`-style summary, read with the mcap library: the header, counts, time span, compression,
    and every channel with its encoding, schema and message count."""
    from mcap.reader import make_reader
    path = Path(mcap_path)
    if not path.is_file():
        raise McapError(f"{path}: no such file" if not path.exists() else f"{path}: not a file")
    try:
        with open(path, "rb") as f:
            r = make_reader(f)
            header, summ = r.get_header(), r.get_summary()
    except Exception as e:  # noqa: BLE001 - the mcap reader's own errors
        raise McapError(f"{path}: not a readable MCAP file ({type(e).__name__}: {e})") from None
    if summ is None or summ.statistics is None:
        raise McapError(f"{path}: no summary section (not finished?); `lcmlog` still reads it")
    s = summ.statistics
    dur = (s.message_end_time - s.message_start_time) / 1e9
    comp: dict = {}
    for ci in summ.chunk_indexes:
        c = comp.setdefault(ci.compression or "none", [0, 0, 0])
        c[0] += 1
        c[1] += ci.compressed_size
        c[2] += ci.uncompressed_size
    L = [f"library:   {header.library}", f"profile:   {header.profile or '(none)'}",
         f"messages:  {s.message_count}", f"duration:  {dur:.3f} s",
         f"start:     {s.message_start_time / 1e9:.6f}", f"end:       {s.message_end_time / 1e9:.6f}",
         "compression:"]
    for k, (n, cs, us) in comp.items():
        L.append(f"\t{k}: [{n}/{len(summ.chunk_indexes)} chunks] [{us / 1e6:.2f} MB/{cs / 1e6:.2f} MB "
                 f"({100 * (1 - cs / us) if us else 0:.1f}%)]")
    L.append(f"channels:  {len(summ.channels)}")
    w = max(len(c.topic) for c in summ.channels.values()) if summ.channels else 0
    for cid, c in sorted(summ.channels.items()):
        n = s.channel_message_counts.get(cid, 0)
        sc = summ.schemas.get(c.schema_id)
        hz = f"{(n - 1) / dur:8.2f} Hz" if n > 1 and dur > 0 else "       - Hz"
        L.append(f"\t({cid:2d}) {c.topic:<{w}}  {n:8d} msgs {hz} : {sc.name if sc else '(no schema)'} "
                 f"[{c.message_encoding}/{sc.encoding if sc else '-'}]")
    L += [f"attachments: {s.attachment_count}", f"metadata: {s.metadata_count}"]
    return "\n".join(L)
