"""``interarea export``: a recording as CSV files."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export", help="export every topic of a recording to CSV",
        description="Write one CSV per topic into DIR (file name: the topic with '/' -> '.', e.g. "
                    "plant.line_50_51.P.csv), first column t_s = simulated time; Float64 topics have a "
                    "value column, step-stamped arrays one column per label (k,t,h,y / k,t,u,flags), "
                    "strings a text column, diagnostics one row per status. Also metadata.json.")
    p.add_argument("file", type=Path, metavar="FILE")
    p.add_argument("--csv", type=Path, required=True, metavar="DIR", help="folder to write (created if missing)")
    p.set_defaults(func=run)


def csv_tables(rec) -> dict:
    """Topic -> (header, rows) of a read recording."""
    import json

    tables: dict[str, tuple[list, list]] = {}
    for topic, typ, t_ns, m in rec.messages:
        t = t_ns * 1e-9
        if typ == "std_msgs/msg/Float64":
            head, row = ["t_s", "value"], [[t, m.data]]
        elif typ == "std_msgs/msg/Float64MultiArray":
            labels = m.layout.dim[0].label.split(",") if m.layout.dim else []
            data = list(m.data)
            labels = labels if len(labels) == len(data) else [f"v{i}" for i in range(len(data))]
            head, row = ["t_s"] + labels, [[t] + data]
        elif typ == "rosgraph_msgs/msg/Clock":
            head, row = ["t_s", "clock_ns"], [[t, m.clock.sec * 1_000_000_000 + m.clock.nanosec]]
        elif typ == "std_msgs/msg/String":
            head, row = ["t_s", "text"], [[t, m.data]]
        elif typ == "diagnostic_msgs/msg/DiagnosticArray":
            head = ["t_s", "level", "name", "message", "hardware_id", "values"]
            row = [[t, st.level if isinstance(st.level, int) else int.from_bytes(st.level, "little"), st.name,
                    st.message, st.hardware_id, json.dumps({kv.key: kv.value for kv in st.values})]
                   for st in m.status]
        else:
            continue
        tab = tables.setdefault(topic, (head, []))
        tab[1].extend(row)
    return tables


def run(args: argparse.Namespace) -> int:
    import csv
    import io
    import json
    import sys

    from interarea.bridge.recording import read_recording
    from interarea.errors import UserError

    from .fileio import write_atomic

    rec = read_recording(args.file)
    try:
        args.csv.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create {args.csv}: {exc.strerror}") from None
    n = 0
    for topic, (head, rows) in csv_tables(rec).items():
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(head)
        for r in rows:
            w.writerow([repr(x) if isinstance(x, float) else x for x in r])
        write_atomic(args.csv / (topic.strip("/").replace("/", ".") + ".csv"), buf.getvalue())
        n += 1
    meta = dict(rec.metadata)
    meta["_truncated"] = rec.truncated
    write_atomic(args.csv / "metadata.json", json.dumps(meta, indent=1) + "\n")
    print(f"wrote {n} CSV files and metadata.json to {args.csv}", file=sys.stderr)
    return 0
