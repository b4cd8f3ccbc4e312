"""Damaged, foreign and odd recordings: what the reader keeps, what the tools say, and the repair.

The oracles are independent of ``bridge/recording.py`` and ``bridge/repair.py``:

* which messages a cut file still holds is worked out from the *original*
  file's summary with the ``mcap`` package: a chunk survives a cut at byte c
  when its record (chunk_start_offset + chunk_length, from the chunk index)
  ends at or before c; its messages are read from the original's bytes with
  ``mcap``'s own record parser;
* a repaired copy is opened by ``rosbags`` (AnyReader), whose MCAP reader
  shares no code with ours; its decoded values are compared with rosbags'
  decoding of the original;
* expected sample counts and times are computed here from what the test wrote.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import re
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

from interarea.bridge.recorder import Recorder
from interarea.bridge.recording import read_recording
from interarea.core.errors import UserError
from interarea.main import main

from ros_helpers import REPO, domain_id, interarea

REFERENCE = REPO / "recordings" / "reference_short.mcap"


# -- oracles ---------------------------------------------------------------------------------
@dataclasses.dataclass
class Layout:
    """The original file as the mcap package's seeking reader sees it."""

    data: bytes
    chunks: list          # (start, end of the chunk record, [(topic, log_time, bytes)])
    metadata: list        # (start, end, name)
    header_end: int
    data_end: int         # offset of the DataEnd record


def layout(path: Path) -> Layout:
    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    data = path.read_bytes()
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    topic = {cid: ch.topic for cid, ch in summary.channels.items()}
    chunks = []
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        start, end = ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length
        chunk = Chunk.read(ReadDataStream(io.BytesIO(data[start + 9:end])))
        msgs = [(topic[r.channel_id], r.log_time, bytes(r.data)) for r in breakup_chunk(chunk)
                if isinstance(r, Message)]
        chunks.append((start, end, msgs))
    md = [(m.offset, m.offset + m.length, m.name) for m in summary.metadata_indexes]
    header_end = 8 + 9 + struct.unpack_from("<Q", data, 9)[0]
    # DataEnd: the record right before the summary section (its start is in the footer)
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]
    return Layout(data, chunks, md, header_end, summary_start - 13)


def surviving(lay: Layout, cut: int) -> list:
    """(topic, log_time, bytes) of the chunks whose record ends at or before byte ``cut``."""
    return [m for start, end, msgs in lay.chunks if end <= cut for m in msgs]


def by_topic(msgs) -> dict:
    out: dict = {}
    for topic, t, raw in msgs:
        out.setdefault(topic, []).append((t, raw))
    return {k: sorted(v) for k, v in out.items()}


def plain(obj):
    """A rosbags message as nested builtins (arrays as lists), for comparison."""
    if dataclasses.is_dataclass(obj):
        return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (list, tuple)):
        return [plain(x) for x in obj]
    return obj


def rosbags_read(path: Path, decode: str = "all") -> dict:
    """topic -> sorted [(t, raw bytes, decoded as builtins)], read and decoded by rosbags.

    ``decode="last"`` decodes only the last message of each topic (None for the others): that
    checks the copied schema of every topic at a fraction of the cost.
    """
    from rosbags.highlevel import AnyReader

    out: dict = {}
    with AnyReader([path]) as ar:
        rows = [(c, t, bytes(raw)) for c, t, raw in ar.messages()]
        last = {c.topic: i for i, (c, _t, _raw) in enumerate(rows)}
        for i, (c, t, raw) in enumerate(rows):
            dec = plain(ar.deserialize(raw, c.msgtype)) if decode == "all" or last[c.topic] == i else None
            out.setdefault(c.topic, []).append((t, raw, dec))
    return {k: sorted(v, key=lambda x: (x[0], x[1])) for k, v in out.items()}


def mcap_metadata(path: Path) -> dict:
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return {m.name: dict(m.metadata) for m in make_reader(fh).iter_metadata()}


def cut_file(tmp_path: Path, data: bytes, cut: int, name: str = "cut") -> Path:
    p = tmp_path / f"{name}_{cut}.mcap"
    p.write_bytes(data[:cut])
    return p


def kept_pattern(msgs) -> str:
    """Regex of the 'kept ...' end of a damage line, from the surviving messages."""
    if not msgs:
        return "kept no messages$"
    t_end = max(t for _, t, _ in msgs) / 1e9
    return rf"kept (all )?{len(msgs)} messages, simulated time up to t = {t_end:.3f} s"


@pytest.fixture(scope="module")
def ref(tmp_path_factory) -> tuple[Path, Layout, dict]:
    """A copy of the reference recording, its layout and rosbags' reading of it."""
    p = tmp_path_factory.mktemp("ref") / "reference_short.mcap"
    shutil.copyfile(REFERENCE, p)
    return p, layout(p), rosbags_read(p)


def cut_offsets(lay: Layout) -> list[int]:
    """Every chunk boundary, offsets inside chunks and their message indexes, the metadata, the summary."""
    size = len(lay.data)
    summary = struct.unpack_from("<Q", lay.data, size - 28)[0]
    cuts = {lay.header_end, lay.header_end + 5, lay.data_end, lay.data_end + 5, lay.data_end + 13, summary + 100,
            (summary + size) // 2, size - 30, size - 21, size - 3, size - 1, size}
    cuts |= {lay.metadata[0][0] + 400, lay.metadata[-1][0] + 100} | {e for _s, e, _n in lay.metadata}
    for k, (start, end, _) in enumerate(lay.chunks):
        inside = (start + 1, start + 9 + 20, (start + end) // 2, end - 1)[k % 4]   # record header .. last byte
        cuts |= {start, inside, end, end + 5}
    return sorted(cuts)


# -- the repair, against rosbags ---------------------------------------------------------------
def test_repair_of_a_cut_anywhere_holds_what_the_complete_chunks_held(ref, tmp_path):
    from interarea.bridge.repair import repair

    src, lay, original = ref
    for cut in cut_offsets(lay):
        damaged = cut_file(tmp_path, lay.data, cut)
        out = tmp_path / f"repaired_{cut}.mcap"
        repair(damaged, out)
        want = by_topic(surviving(lay, cut))
        got = rosbags_read(out, decode="last")
        assert {k: len(v) for k, v in got.items()} == {k: len(v) for k, v in want.items()}, cut
        for topic, rows in got.items():
            assert [(t, raw) for t, raw, _ in rows] == want[topic], (cut, topic)
            index = {(t, raw): dec for t, raw, dec in original[topic]}
            assert all(dec == index[(t, raw)] for t, raw, dec in rows if dec is not None), (cut, topic)
        md = mcap_metadata(out)
        assert set(md) == {name for s, e, name in lay.metadata if e <= cut} | {"repair"}, cut
        assert md["repair"]["source"] == str(damaged)
        assert md["repair"]["kept_messages"] == str(sum(len(v) for v in want.values()))
        out.unlink()
        damaged.unlink()


def test_a_cut_inside_a_chunk_loses_that_chunk_only(ref, tmp_path):
    from interarea.bridge.repair import repair

    _src, lay, _ = ref
    for k, (start, end, msgs) in enumerate(lay.chunks):
        before = sum(len(m) for _s, _e, m in lay.chunks[:k])
        inside = repair(cut_file(tmp_path, lay.data, (start + end) // 2), tmp_path / "in.mcap")
        whole = repair(cut_file(tmp_path, lay.data, end), tmp_path / "whole.mcap")
        assert inside.messages == before
        assert whole.messages - inside.messages == len(msgs)
        assert f"the incomplete Chunk at byte {start}" in inside.metadata["lost"]


def test_repair_of_a_complete_file_changes_no_message(ref, tmp_path):
    from mcap.reader import make_reader

    from interarea.bridge.repair import repair

    src, _lay, original = ref
    out = tmp_path / "same.mcap"
    res = repair(src, out)
    assert res.metadata["lost"].startswith("nothing")
    assert rosbags_read(out) == original

    def content(p):
        with open(p, "rb") as fh:
            r = make_reader(fh)
            chans = {c.topic: (c.message_encoding, dict(c.metadata), r.get_summary().schemas[c.schema_id].name,
                               r.get_summary().schemas[c.schema_id].data)
                     for c in r.get_summary().channels.values()}
            msgs = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data) for _s, c, m in r.iter_messages()]
            return r.get_header().profile, chans, msgs

    assert content(out) == content(src)
    md = mcap_metadata(out)
    assert md.pop("repair")["damage"] == "none" and md == mcap_metadata(src)


def test_a_killed_writer_repaired(tmp_path):
    """A file never closed (no summary, no footer: the SIGKILL case) cut inside its last chunk."""
    from rosbags.highlevel import AnyReader

    from interarea.bridge.repair import repair

    full = tmp_path / "full.mcap"
    _write_run(full, steps=1500)                     # the same run, closed: the oracle's layout
    lay = layout(full)
    open_ = tmp_path / "killed.mcap"
    _write_run(open_, steps=1500, close=False)
    data = open_.read_bytes()
    start, end, msgs = lay.chunks[-2]                # a chunk every killed file at this size has complete
    with pytest.raises(Exception, match="magic"):
        with AnyReader([open_]):
            pass
    damaged = cut_file(tmp_path, data, (start + end) // 2, "killed")
    res = repair(damaged, tmp_path / "fixed.mcap")
    got = rosbags_read(tmp_path / "fixed.mcap")
    assert {k: [(t, raw) for t, raw, _ in v] for k, v in got.items()} == by_topic(surviving(lay, start))
    assert res.metadata["kept_messages"] == str(len(surviving(lay, start)))


def test_inspect_repair_cli(ref, tmp_path, capsys):
    src, lay, _ = ref
    start, end, _ = lay.chunks[2]
    damaged = cut_file(tmp_path, lay.data, start + 100)
    out = tmp_path / "fixed.mcap"
    assert main(["inspect", str(damaged), "--repair", str(out)]) == 0
    cap = capsys.readouterr()
    assert "INCOMPLETE (" in cap.out
    err = cap.err.strip().splitlines()
    assert len(err) == 2 and err[0].startswith("interarea inspect: warning: ")
    assert err[1].startswith(f"interarea inspect: wrote {out}: a readable copy of {damaged} with "
                             f"{len(surviving(lay, start + 100))} messages")
    assert rosbags_read(out)
    assert main(["inspect", str(out)]) == 0 and "profile 'ros2', complete" in capsys.readouterr().out
    # nothing to repair in a file cut inside its header; the original is never overwritten
    assert main(["inspect", str(cut_file(tmp_path, lay.data, lay.header_end - 3)), "--repair", str(out)]) == 2
    assert "not a readable MCAP file" in capsys.readouterr().err
    assert main(["inspect", str(damaged), "--repair", str(damaged)]) == 2
    assert "that is FILE itself" in capsys.readouterr().err
    from interarea.bridge.repair import repair

    with pytest.raises(UserError, match="nothing to repair"):
        repair(cut_file(tmp_path, lay.data, 20), tmp_path / "x.mcap")


# -- defect 10: the tools on an incomplete or damaged recording --------------------------------
def _damaged_files(tmp_path, lay):
    """(path, damage regex, surviving messages): a cut in chunk 4, a CRC mismatch and bad data in chunk 3."""
    size = len(lay.data)
    s2, e2, _ = lay.chunks[2]
    s3, e3, _ = lay.chunks[3]
    cut = cut_file(tmp_path, lay.data, (s3 + e3) // 2)
    crc = bytearray(lay.data)
    off = s2 + 9 + 24                                 # uncompressed_crc: after start, end times and size
    struct.pack_into("<I", crc, off, struct.unpack_from("<I", crc, off)[0] ^ 1)
    (tmp_path / "crc.mcap").write_bytes(bytes(crc))
    flip = bytearray(lay.data)
    flip[(s2 + e2) // 2] ^= 0xFF
    (tmp_path / "flip.mcap").write_bytes(bytes(flip))
    return [(cut, rf"is incomplete: no footer: the file ends inside the Chunk record at byte {s3} ",
             surviving(lay, s3)),
            (tmp_path / "crc.mcap", rf"is damaged: CRC mismatch in the Chunk at byte {s2} ", surviving(lay, s2)),
            (tmp_path / "flip.mcap", rf"is damaged: .*Chunk at byte {s2}", surviving(lay, s2)),
            (cut_file(tmp_path, lay.data, size - 10), r"is incomplete: .*summary section", surviving(lay, size))]


def _one_warning(err: str, command: str, pattern: str, kept: list) -> None:
    lines = [ln for ln in err.splitlines() if "warning" in ln]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"interarea {command}: warning: ")
    assert re.search(pattern, lines[0]), lines[0]
    assert re.search(kept_pattern(kept), lines[0]), (lines[0], kept_pattern(kept))


def test_every_tool_says_the_recording_is_incomplete(ref, tmp_path, capsys):
    _src, lay, _ = ref
    for path, pattern, kept in _damaged_files(tmp_path, lay):
        rec = read_recording(path)
        assert len(rec.messages) == len(kept) and rec.damage is not None
        assert main(["inspect", str(path)]) == 0
        cap = capsys.readouterr()
        assert "INCOMPLETE (" in cap.out
        _one_warning(cap.err, "inspect", pattern, kept)
        assert main(["plot", str(path), "--signals", "line_50_51.P", "-o", str(tmp_path / "f.png")]) == 0
        _one_warning(capsys.readouterr().err, "plot", pattern, kept)
        assert main(["export", str(path), "--csv", str(tmp_path / "csv")]) == 0
        _one_warning(capsys.readouterr().err, "export", pattern, kept)
        code = main(["ringdown", str(path), "--signals", "line_50_51.P", "--start", "0.6", "--end", "0.9",
                     "--dt", "0.02", "--no-linear"])
        assert code == 0
        _one_warning(capsys.readouterr().err, "ringdown", pattern, kept)


def test_ringdown_check_fails_on_an_incomplete_recording(ref, tmp_path, capsys, monkeypatch):
    """--check: a fit that agrees passes on the complete file and fails on the cut one."""
    import interarea.bridge.ringdown as rd

    def agreeing(path, **kw):   # the fit and the linear model are tested elsewhere: only --check here
        lam = complex(-0.2, 2 * math.pi * 0.5)
        e = rd.Estimate(0.5, 0.0637, 1.0, lam)
        return rd.RingdownReport(file=str(path), signals=["line_50_51.P"], start=0.0, end=1.0, dt_fit=0.05,
                                 residual=0.001, reliable=True, order=2, estimates=[e], devices=[], outages=[],
                                 matches=[rd.Match(e, lam, 1, lam, "test")])

    monkeypatch.setattr(rd, "ringdown_report", agreeing)
    src, lay, _ = ref
    assert main(["ringdown", str(src), "--signals", "line_50_51.P", "--check"]) == 0
    capsys.readouterr()
    path, pattern, kept = _damaged_files(tmp_path, lay)[0]
    assert main(["ringdown", str(path), "--signals", "line_50_51.P", "--check",
                 "--json", str(tmp_path / "r.json")]) == 1
    err = capsys.readouterr().err
    _one_warning(err, "ringdown", pattern, kept)
    assert "--check fails on it" in err
    assert re.search(pattern, json.loads((tmp_path / "r.json").read_text())["recording_damage"])


def test_replay_refuses_an_incomplete_recording_before_starting_nodes(ref, tmp_path, capsys, monkeypatch):
    dom = domain_id()
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(dom))
    _src, lay, _ = ref
    for path, pattern, kept in _damaged_files(tmp_path, lay):
        assert main(["replay", str(path), "--domain-id", str(dom)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("interarea replay: error: "), err
        assert re.search(pattern, err[0]) and re.search(kept_pattern(kept), err[0])
        assert "--allow-incomplete" in err[0]


def test_replay_allow_incomplete_says_it_covers_the_surviving_steps(ref, tmp_path):
    _src, lay, _ = ref
    path, pattern, kept = _damaged_files(tmp_path, lay)[0]
    steps = sum(1 for topic, _t, _raw in kept if topic == "/csc/measurement")
    dom = domain_id()
    r = interarea("replay", path, "--allow-incomplete", "--devices", "csc", "--domain-id", dom, dom=dom,
                  timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"replay csc: PASS over the surviving steps only (incomplete recording): {steps} steps, "
        f"largest |u_replay - u_recorded| = "), lines
    # not bit-exact across machines (see test_replay.py): rounding only
    assert float(lines[0].split("= ")[1].split()[0]) <= 1e-12, lines[0]
    _one_warning(r.stderr, "replay", pattern, kept)


# -- defect 6: a window too short for the matrix pencil --------------------------------------
def _write_long_run(path: Path, duration: float = 30.0) -> np.ndarray:
    """A 30 s ringdown of two default signals at 0.01 s; returns the sample times."""
    r = Recorder(path, {"run": {"scenario": "unit", "step_size": "0.01", "devices": ""}})
    ts = np.arange(int(round(duration / 0.01)) + 1) * 0.01
    for k, t in enumerate(ts):
        t_ns = k * 10_000_000
        r.float64("/plant/line_8_9/P", t_ns, 5 + math.exp(-0.1 * t) * math.sin(2 * math.pi * 0.5 * t))
        r.float64("/plant/G1/delta", t_ns, 0.3 + 0.1 * math.exp(-0.2 * t) * math.cos(2 * math.pi * 0.7 * t))
    r.close({"status": "completed"})
    return ts


def _too_short_line(err: str, n: int) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("interarea ringdown: error: "), err
    assert "too short" in lines[0] and f"{n} samples at dt = 0.05 s" in lines[0] and "at least 10" in lines[0]
    return lines[0]


def test_ringdown_on_a_short_window_says_what_to_change(tmp_path, capsys):
    ts = _write_long_run(tmp_path / "long.mcap")
    n = len(ts[ts >= 29.7 - 1e-9][::5])              # decimated to 0.05 s from 29.7 s
    assert main(["ringdown", str(tmp_path / "long.mcap"), "--start", "29.7", "--no-linear"]) == 2
    line = _too_short_line(capsys.readouterr().err, n)
    start = re.search(r"--start (\S+) or earlier", line).group(1)
    dt = re.search(r"--dt (\S+) or less", line).group(1)
    # what the line says to do is enough
    assert main(["ringdown", str(tmp_path / "long.mcap"), "--start", start, "--no-linear"]) == 0
    assert main(["ringdown", str(tmp_path / "long.mcap"), "--start", "29.7", "--dt", dt, "--no-linear"]) == 0


def test_ringdown_on_the_short_reference_run(ref, capsys):
    src, _lay, original = ref
    events = [json.loads(d["data"])["time"] for _t, _raw, d in original["/scenario/events"]]
    t = np.array([t for t, _raw, _d in original["/plant/line_50_51/P"]]) / 1e9
    n = len(t[t >= max(events) + 1.0 - 1e-9][::5])   # the default window: 1 s after the last event
    assert main(["ringdown", str(src), "--signals", "line_50_51.P,line_52_68.P", "--no-linear"]) == 2
    line = _too_short_line(capsys.readouterr().err, n)
    assert "--start" in line and "--dt" in line


# -- defect 8: a valid MCAP that is not a ROS 2 recording --------------------------------------
def _write_json_mcap(path: Path, profile: str = "", with_cdr: bool = False) -> list[dict]:
    """JSON messages written with the mcap package's writer (and a protobuf channel, bytes only)."""
    from mcap.writer import Writer

    docs = [{"x": 0.5 * k, "y": -k} for k in range(7)]
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile=profile, library="test")
        sid = w.register_schema("Point", "jsonschema", b'{"type": "object"}')
        cid = w.register_channel("/plant/line_8_9/P", "json", sid)
        pid = w.register_channel("/proto", "protobuf", w.register_schema("pkg.Msg", "protobuf", b"\x01\x02"))
        for k, d in enumerate(docs):
            w.add_message(cid, log_time=k * 10_000_000, data=json.dumps(d).encode(), publish_time=k * 10_000_000)
            w.add_message(pid, log_time=k * 10_000_000, data=bytes([k, 255]), publish_time=k * 10_000_000)
        if with_cdr:
            from rclpy.serialization import serialize_message
            from std_msgs.msg import Float64

            fid = w.register_channel("/plant/line_50_51/P", "cdr",
                                     w.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data\n"))
            for k in range(20):
                w.add_message(fid, log_time=k * 10_000_000, data=serialize_message(Float64(data=1.0 + k)),
                              publish_time=k * 10_000_000)
        w.finish()
    return docs


def test_a_json_mcap_is_read_and_inspected(tmp_path, capsys):
    from interarea.bridge.recording import Undecoded

    p = tmp_path / "json.mcap"
    docs = _write_json_mcap(p)
    rec = read_recording(p)
    assert rec.damage is None and not rec.is_ros2()
    assert [m for _t, m in rec.of("/plant/line_8_9/P")] == docs
    proto = [m for _t, m in rec.of("/proto")]
    assert all(isinstance(m, Undecoded) for m in proto) and [m.data for m in proto] == [bytes([k, 255])
                                                                                        for k in range(7)]
    assert main(["inspect", str(p), "--json", str(tmp_path / "r.json")]) == 0
    out = capsys.readouterr().out
    assert "profile ''" in out and "message encodings: json, protobuf -- not a ROS 2 recording" in out
    assert re.search(r"/plant/line_8_9/P\s+7\s+Point\s+\[message encoding json, schema encoding jsonschema\]", out)
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["topics"]["/plant/line_8_9/P"] == {"type": "Point", "count": 7, "encoding": "json",
                                                "schema_encoding": "jsonschema"}
    assert r["topics"]["/proto"]["count"] == 7 and r["ros2"] is False


def test_plot_export_ringdown_refuse_a_json_mcap(tmp_path, capsys):
    p = tmp_path / "json.mcap"
    _write_json_mcap(p)
    for argv in (["plot", str(p), "--signals", "line_8_9.P", "-o", str(tmp_path / "f.png")],
                 ["export", str(p), "--csv", str(tmp_path / "csv")], ["ringdown", str(p)]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        assert err[0].startswith(f"interarea {argv[0]}: error: {p} is not a ROS 2 recording of interarea run "
                                 f"(profile '', message encoding json, protobuf")
    assert not (tmp_path / "f.png").exists()


def test_a_json_topic_in_a_ros2_recording(tmp_path, capsys):
    p = tmp_path / "mixed.mcap"
    _write_json_mcap(p, profile="ros2", with_cdr=True)
    assert main(["plot", str(p), "--signals", "line_8_9.P", "-o", str(tmp_path / "f.png")]) == 2
    assert ("signal line_8_9.P (/plant/line_8_9/P) has message encoding json, not cdr"
            in capsys.readouterr().err)
    assert main(["export", str(p), "--csv", str(tmp_path / "csv")]) == 0
    err = capsys.readouterr().err
    assert "interarea export: warning: skipped /plant/line_8_9/P (7 messages): message encoding json, not cdr" in err
    assert "interarea export: warning: skipped /proto (7 messages): message encoding protobuf, not cdr" in err
    rows = (tmp_path / "csv" / "plant.line_50_51.P.csv").read_text().splitlines()
    assert rows[0] == "t_s,value" and [float(r.split(",")[1]) for r in rows[1:]] == [1.0 + k for k in range(20)]


# -- defect 9: a topic of an unexpected type ---------------------------------------------------
def _write_point_run(path: Path, steps: int = 40) -> None:
    from geometry_msgs.msg import Point

    r = Recorder(path, {"run": {"scenario": "unit", "step_size": "0.01"}})
    for k in range(steps):
        t = k * 10_000_000
        r.clock(t)
        r.float64("/plant/line_50_51/P", t, 1.0 + 0.5 * k)
        r.float64("/csc/command", t, -0.01 * k)
        r.message("/plant/line_8_9/P", "geometry_msgs/msg/Point", t, Point(x=1.0 * k, y=2.0, z=3.0))
    r.close({"status": "completed"})


def test_export_says_which_topics_it_skipped(tmp_path, capsys):
    p = tmp_path / "point.mcap"
    _write_point_run(p)
    assert main(["export", str(p), "--csv", str(tmp_path / "csv")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == ("interarea export: warning: skipped /plant/line_8_9/P (40 messages): type "
                      "geometry_msgs/msg/Point, expected std_msgs/msg/Float64")
    assert "1 topic skipped" in err[-1]
    assert not (tmp_path / "csv" / "plant.line_8_9.P.csv").exists()
    assert len((tmp_path / "csv" / "plant.line_50_51.P.csv").read_text().splitlines()) == 41
    meta = json.loads((tmp_path / "csv" / "metadata.json").read_text())
    assert set(meta["_skipped_topics"]) == {"/plant/line_8_9/P"}


def test_plot_names_the_type_of_a_signal_and_lists_the_signals_there(tmp_path, capsys):
    p = tmp_path / "point.mcap"
    _write_point_run(p)
    assert main(["plot", str(p), "--signals", "line_8_9.P", "-o", str(tmp_path / "f.png")]) == 2
    assert capsys.readouterr().err.strip() == (
        "interarea plot: error: signal line_8_9.P (/plant/line_8_9/P) is recorded as geometry_msgs/msg/Point, "
        "not std_msgs/msg/Float64")
    assert main(["plot", str(p), "--signals", "G9.delta", "-o", str(tmp_path / "f.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("interarea plot: error: signal G9.delta (/plant/G9/delta) is not in the recording; it has: ")
    assert err.split("it has: ")[1].split(", ") == ["line_50_51.P", "/csc/command"]
    assert main(["ringdown", str(p), "--signals", "line_8_9.P", "--no-linear"]) == 2
    assert "is recorded as geometry_msgs/msg/Point, not std_msgs/msg/Float64" in capsys.readouterr().err


# -- a recording written here (the killed-writer case) -----------------------------------------
def _write_run(path: Path, steps: int, close: bool = True) -> Path:
    r = Recorder(path, {"run": {"scenario": "unit", "step_size": "0.01"}})
    for k in range(steps):
        t = k * 10_000_000
        r.clock(t)
        r.float64("/plant/line_50_51/P", t, 11.5 + math.sin(0.1 * k))
        r.array("/csc/measurement", t, "k,t,h,y", (k, k * 0.01, 0.01, 11.5 + k))
        r.array("/csc/command_stamped", t, "k,t,u,flags", (k, k * 0.01, -0.001 * k, 0))
    if close:
        r.close({"status": "completed"})
    else:
        r._fh.flush()      # killed: what the writer flushed is on disk, nothing more
    return path
