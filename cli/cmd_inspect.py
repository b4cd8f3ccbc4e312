"""``interarea inspect``: what a recording holds."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "inspect", help="topics, counts, duration, metadata and per-signal statistics of a recording",
        description="Read an MCAP recording (also one whose writer was killed: up to the last complete "
                    "chunk) and print its run metadata, topics with types and message counts, duration, "
                    "and for every Float64 signal its range, final value and 2 % settling time (the time "
                    "after which it stays within 2 % of its largest deviation from the final value).")
    p.add_argument("file", type=Path, metavar="FILE")
    p.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write the report as JSON")
    p.set_defaults(func=run)


def inspect_report(path) -> dict:
    """The report of ``interarea inspect`` as a dict."""
    from interarea.bridge.analysis import signal_stats
    from interarea.bridge.recording import read_recording

    rec = read_recording(path)
    topics = rec.topics()
    signals = {}
    for topic in topics:
        if rec.channels.get(topic, ("",))[0] == "std_msgs/msg/Float64":
            t, y = rec.series(topic)
            s = signal_stats(t, y)
            signals[topic] = {"n": s.n, "min": s.minimum, "max": s.maximum, "final": s.final,
                              "settling_time_s": s.settling_time, "band": s.band}
    stats = rec.statistics
    return {"file": str(path), "size_bytes": Path(path).stat().st_size, "profile": rec.profile,
            "complete": rec.truncated is None, "truncated": rec.truncated,
            "messages": len(rec.messages), "duration_s": rec.duration_s(),
            "statistics_message_count": stats.message_count if stats else None,
            "metadata": {k: v for k, v in rec.metadata.items() if k not in ("scenario", "controllers")},
            "topics": {t: {"type": rec.channels.get(t, ("?",))[0], "count": n} for t, n in topics.items()},
            "signals": signals,
            "faults": [m.data for _, m in rec.of("/bridge/faults")],
            "events": [m.data for _, m in rec.of("/scenario/events")]}


def run(args: argparse.Namespace) -> int:
    from .fileio import write_json

    r = inspect_report(args.file)
    out = [f"{r['file']}: {r['size_bytes']} bytes, profile {r['profile']!r}, "
           f"{'complete' if r['complete'] else 'INCOMPLETE (' + str(r['truncated']) + ')'}",
           f"{r['messages']} messages over {r['duration_s']:.3f} s of simulated time"]
    for name, md in r["metadata"].items():
        out.append(f"metadata {name}:")
        out += [f"  {k}: {v}" for k, v in md.items()]
    out.append("topics:")
    w = max((len(t) for t in r["topics"]), default=10)
    for t, d in r["topics"].items():
        out.append(f"  {t:<{w}}  {d['count']:>7}  {d['type']}")
    if r["events"]:
        out.append("scenario events:")
        out += [f"  {e}" for e in r["events"]]
    if r["faults"]:
        out.append(f"faults ({len(r['faults'])}):")
        out += [f"  {f}" for f in r["faults"][:20]]
    out.append("signals (range, final value, 2 % settling time):")
    for t, s in r["signals"].items():
        st = "not settled" if s["settling_time_s"] is None else f"{s['settling_time_s']:.2f} s"
        out.append(f"  {t:<{w}}  [{s['min']:.6g}, {s['max']:.6g}]  final {s['final']:.6g}  settles {st}")
    print("\n".join(out))
    if args.json:
        write_json(args.json, r)
    return 0
