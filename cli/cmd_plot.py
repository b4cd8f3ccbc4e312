"""``interarea plot``: signals of a recording against simulated time."""

from __future__ import annotations

import argparse
from pathlib import Path

#: Signals shown in degrees (angles are radians inside, degrees in reports).
_DEGREES = (".delta", "cps.phi", "cps.u_ss", "/cps/command", "/plant/bus_")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot", help="plot recorded signals against simulated time (PNG/PDF/SVG)",
        description="One panel per signal, sharing the simulated-time axis. A signal is an FMU variable "
                    "(line_50_51.P, G1.delta) or a topic (/plant/line_50_51/P, /csc/command). Angles (rotor "
                    "angles, the CPS angle and its command) are drawn in degrees, everything else in its "
                    "recorded unit (pu on 100 MVA).")
    p.add_argument("file", type=Path, metavar="FILE")
    p.add_argument("--signals", required=True, metavar="LIST",
                   help="comma-separated signals, e.g. line_50_51.P,G1.delta,/csc/command")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FIG", help="figure file (.png, .pdf, .svg)")
    p.add_argument("--t0", type=float, default=None, metavar="S", help="start of the time axis, s")
    p.add_argument("--t1", type=float, default=None, metavar="S", help="end of the time axis, s")
    p.set_defaults(func=run)


def resolve_signal(name: str, topics) -> str:
    """Topic of a signal given as a topic or an FMU variable name; UserError listing what exists."""
    from interarea.controllers.topics import is_fmu_variable_name, signal_topic
    from interarea.errors import UserError

    topic = name if name.startswith("/") else (signal_topic(name) if is_fmu_variable_name(name) else "/" + name)
    if topic not in topics:
        have = ", ".join(t for t in topics if t.startswith("/plant/") or t.endswith("/command"))
        raise UserError(f"signal {name!r} ({topic}) is not in the recording; it has: {have}")
    return topic


def run(args: argparse.Namespace) -> int:
    import io
    import sys

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from interarea.bridge.recording import read_recording
    from interarea.errors import UserError

    from .fileio import write_atomic

    names = [s.strip() for s in args.signals.split(",") if s.strip()]
    if not names:
        raise UserError("--signals: give at least one signal")
    fmt = args.output.suffix.lstrip(".").lower() or "png"
    if fmt not in ("png", "pdf", "svg"):
        raise UserError(f"-o {args.output}: the figure format must be png, pdf or svg")
    rec = read_recording(args.file)
    topics = [t for t, (typ, _md) in rec.channels.items() if typ == "std_msgs/msg/Float64"]
    chosen = [resolve_signal(n, topics) for n in names]
    fig, axes = plt.subplots(len(chosen), 1, sharex=True, figsize=(8, 1.9 * len(chosen) + 0.8), squeeze=False)
    events = [(t * 1e-9, m.data) for t, m in rec.of("/scenario/events")]
    for ax, topic in zip(axes[:, 0], chosen):
        t, y = rec.series(topic)
        deg = any(k in topic.replace("/", ".") or k in topic for k in _DEGREES)
        ax.plot(t, np.degrees(y) if deg else y, lw=1.0)
        ax.set_ylabel(f"{topic}\n[{'deg' if deg else 'pu'}]", fontsize=7)
        ax.grid(True, alpha=0.3)
        for te, _ in events:
            ax.axvline(te, color="0.6", lw=0.6, ls="--")
    axes[-1, 0].set_xlabel("simulated time [s]")
    if args.t0 is not None or args.t1 is not None:
        axes[-1, 0].set_xlim(args.t0, args.t1)
    title = rec.metadata.get("run", {}).get("scenario", Path(args.file).stem)
    fig.suptitle(f"{title} ({rec.metadata.get('run', {}).get('link', '')})", fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=120)
    plt.close(fig)
    write_atomic(args.output, buf.getvalue())
    print(f"wrote {args.output}", file=sys.stderr)
    return 0
