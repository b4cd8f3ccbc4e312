"""``interarea demo``: the main job end to end (what ``make demo`` runs).

1. the plant FMU of the paper's scenario (built once, cached);
2. the controllers: ``interarea design`` when the project has it (it reuses a
   design whose inputs are unchanged), else the given ``--controllers`` file,
   else the committed design;
3. the damping tables: ``interarea evaluate`` (Tables V-VII);
4. the paper's fault (700 MW, 80 ms three-phase fault at bus 1, circuit
   line_1_2_1 opened, 30 s) through the ROS 2 nodes and the bridge in
   lockstep, without and with the controllers, recorded to MCAP;
5. the figures (the paper's Figs. 10-11) drawn from the recordings by
   ``interarea plot``;
6. the modes of the recorded ringdowns (``interarea ringdown``) beside the
   linear model's eigenvalues at the post-fault point;
7. the 2 % settling times of the tie 8-9 power and the relative angles,
   measured from the fault clearing, with and without control, and the
   device outputs against their limits.

Everything goes to ``out/demo/`` (``--out-dir``): recordings, figures,
``evaluate.json``, ``ringdown.json``, ``summary.json`` and ``summary.md``.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import time
from pathlib import Path

from interarea.design.grid.case import SETTLING_SIGNALS  # the signals whose settling the demo reports

#: The settling the project claims for the inter-area oscillation, s after the fault clearing.
SETTLING_LIMIT_S = 15.0
#: The design's default output.
DESIGN_OUTPUT = Path("out/design/controllers.yaml")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo", help="the main job: FMU, design, damping tables, fault co-simulation with and without "
                     "control through ROS 2, figures, ringdown modes, settling times (make demo)",
        description="Build the plant FMU, design the controllers (interarea design, reusing a design whose "
                    "inputs are unchanged; the committed design when the project has no design command), "
                    "print the damping tables (interarea evaluate), run the paper's fault through the ROS 2 "
                    "controller nodes and the bridge (lockstep) without and with control, draw the figures "
                    "from the MCAP recordings (interarea plot), estimate the modes of the recorded "
                    "ringdowns (interarea ringdown) and print the 2 % settling times. Output under "
                    "--out-dir.",
        epilog="Every ROS 2 process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the domain of "
               "--domain-id (default $ROS_DOMAIN_ID, else one derived from the process id).")
    p.add_argument("--out-dir", type=Path, default=Path("out/demo"), metavar="DIR",
                   help="folder of everything the demo writes (default: out/demo)")
    p.add_argument("--controllers", type=Path, default=None, metavar="FILE",
                   help="use this controller file and skip the design")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated time of the fault runs (default: the scenario's 30 s)")
    p.add_argument("--domain-id", type=int, default=None, metavar="N", help="ROS_DOMAIN_ID of the runs")
    p.add_argument("--no-ros", action="store_true",
                   help="compute the controllers in this process instead of ROS 2 nodes (the reference run)")
    p.add_argument("--skip-evaluate", action="store_true", help="do not compute the damping tables")
    p.set_defaults(func=run)


class _Stages:
    """Numbered progress lines on stderr with the time each stage took."""

    def __init__(self, n: int):
        self.n, self.i, self.t0 = n, 0, time.perf_counter()
        self._t = self.t0

    def start(self, what: str) -> None:
        self.i += 1
        self._t = time.perf_counter()
        print(f"[demo {self.i}/{self.n}] {what}", file=sys.stderr, flush=True)

    def done(self, what: str = "") -> None:
        print(f"[demo {self.i}/{self.n}]   done in {time.perf_counter() - self._t:.1f} s"
              + (f": {what}" if what else ""), file=sys.stderr, flush=True)

    def say(self, msg: str) -> None:
        print(f"[demo {self.i}/{self.n}]   {msg}", file=sys.stderr, flush=True)


def design_available() -> bool:
    """Whether this installation has the ``interarea design`` command."""
    from interarea.main import COMMAND_MODULES

    return "interarea.cmd_design" in COMMAND_MODULES and importlib.util.find_spec("interarea.cmd_design") is not None


def run_design(stages: _Stages) -> tuple[Path | None, str]:
    """Run ``interarea design`` in a child process (its own progress shows); (file, how)."""
    if not design_available():
        from interarea.controllers.spec import committed_controller_file

        return committed_controller_file(), "this installation has no 'interarea design' command: the " \
                                            "committed design is used"
    cmd = [sys.executable, "-m", "interarea", "design"]
    stages.say("running: interarea design")
    rc = subprocess.call(cmd)
    if rc != 0:
        from interarea.core.errors import UserError

        raise UserError(f"interarea design failed with exit status {rc}")
    if not DESIGN_OUTPUT.is_file():
        from interarea.core.errors import UserError

        raise UserError(f"interarea design finished but {DESIGN_OUTPUT} does not exist")
    return DESIGN_OUTPUT, f"designed by interarea design ({DESIGN_OUTPUT})"


def settling_record(rec, name: str, t_clear: float) -> dict:
    """2 % settling of one recorded signal after the clearing (:func:`~interarea.core.metrics.settling_after`),
    of the signal and of its oscillation, as the summary records it."""
    from interarea.core.metrics import settling_after
    from interarea.wire.topics import signal_topic

    t, y = rec.series(signal_topic(name))
    s = settling_after(t, y, t_clear)
    # The same 2 % rule on the oscillation alone (the slow field-flux trend removed).
    osc_after = settling_after(t, y, t_clear, trend_removed=True).after_s
    return {"signal": name, "settling_after_clearing_s": s.after_s, "band": s.stats.band, "final": s.stats.final,
            "peak_deviation": s.peak_deviation,
            "within_limit": s.after_s is not None and s.after_s <= SETTLING_LIMIT_S,
            "oscillation_settling_after_clearing_s": osc_after,
            "oscillation_within_limit": osc_after is not None and osc_after <= SETTLING_LIMIT_S}


def device_ranges(rec) -> list[dict]:
    """Range of csc.kc, svc.B, cps.phi against the case's device limits."""
    from interarea.design.grid.case import DEVICE_OUTPUTS, load_case
    from interarea.wire.topics import signal_topic

    lims = load_case().device_output_limits()
    topics = set(rec.channels)
    out = []
    for name in DEVICE_OUTPUTS:
        if signal_topic(name) not in topics:
            continue
        _, y = rec.series(signal_topic(name))
        lo, hi = lims[name]
        span = hi - lo
        # "within" = never at a limit (the FMU clamps there): a margin of 0.1 % of the range.
        inside = bool(y.min() > lo + 1e-3 * span and y.max() < hi - 1e-3 * span)
        out.append({"signal": name, "min": float(y.min()), "max": float(y.max()), "limit_min": lo,
                    "limit_max": hi, "within_limits": inside})
    return out


def fault_clearing_time(rec) -> float:
    """Time of the last scenario event (the clearing and line opening), s."""
    import json

    times = [json.loads(m.data)["time"] for _, m in rec.of("/scenario/events")]
    return max(times) if times else 0.0


def _fmt_s(x) -> str:
    return "not settled" if x is None else f"{x:.1f} s"


def run(args: argparse.Namespace) -> int:
    import signal as _signal

    from interarea.bridge.recording import read_recording
    from interarea.bridge.ringdown import format_report, ringdown_report
    from interarea.bridge.run import report_line, run_scenario
    from interarea.bridge.scenario import load_scenario
    from interarea.cmd_run import _interrupt
    from interarea.controllers.spec import load_controller_file
    from interarea.core.errors import UserError
    from interarea.core.fileio import write_atomic, write_json
    from interarea.core.metrics import TREND_CORNER_HZ
    from interarea.main import main as cli_main

    _signal.signal(_signal.SIGTERM, _interrupt)
    t_start = time.perf_counter()
    out = args.out_dir
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out-dir {out}: {exc.strerror or exc}") from None
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration {args.duration} must be positive")
    if args.controllers is not None:
        load_controller_file(args.controllers)  # a bad file stops here, before anything is built or run
    st = _Stages(7)
    summary: dict = {"format": "interarea-demo", "version": 1}

    # 1. The plant FMU of the scenario.
    from interarea.bridge.plant import ensure_fmu

    sc = load_scenario()
    if args.duration is not None:
        sc = sc.with_changes(duration_ns=int(round(args.duration * 1e9)))
    st.start(f"plant FMU for the paper's scenario ({sc.description})")
    fmu = ensure_fmu(sc, progress=st.say)
    st.done(str(fmu))

    # 2. The controllers.
    st.start("controllers")
    if args.controllers is not None:
        cpath, how = args.controllers, f"given with --controllers ({args.controllers})"
    else:
        cpath, how = run_design(st)
    cfile = load_controller_file(cpath)
    if cfile.is_placeholder:
        how += " -- PLACEHOLDER controllers (washout + lead-lag, not a design): expect no damping"
    summary["controllers"] = {"path": cfile.path, "sha256": cfile.sha256, "how": how,
                              "placeholder": cfile.is_placeholder}
    st.done(how)

    # 3. The damping tables.
    st.start("damping tables (interarea evaluate: Tables V-VII)")
    if args.skip_evaluate:
        st.done("skipped")
    else:
        from interarea.design.robustness.evaluate import evaluate, format_tables

        def prog(i, n, row, res):
            if res is not None:
                st.say(f"[{i + 1}/{n}] Table {row.table} {row.scenario}: "
                       + (res.error if res.error else f"{res.seconds:.1f} s"))

        ev = evaluate(cfile, progress=prog)
        text = format_tables(ev)
        print(text)
        write_json(out / "evaluate.json", ev.to_json())
        write_atomic(out / "evaluate.txt", text + "\n")
        summary["evaluate"] = {"passed": ev.passed(), "rows_passed": sum(r.passed() for r in ev.rows),
                               "rows": len(ev.rows), "errors": [r.row.scenario for r in ev.rows if r.error]}
        st.done(f"{summary['evaluate']['rows_passed']} of {len(ev.rows)} rows meet the criteria")

    # 4. The fault runs.
    st.start("the paper's fault through the ROS 2 nodes and the bridge, without and with control"
             if not args.no_ros else "the paper's fault, controllers in this process (no ROS)")
    link = "local" if args.no_ros else "ros"
    runs = {}
    from interarea.wire.topics import DEVICES

    in_loop = tuple(d for d in DEVICES if d in cfile.controllers)  # every device the file has a controller for
    for key, devices in (("without_control", ()), ("with_control", in_loop)):
        path = out / f"{key}.mcap"
        res, _ = run_scenario(sc.with_changes(devices=devices), out_path=path, link=link, controllers=cpath,
                              domain_id=args.domain_id, progress=True, log=st.say)
        st.say(report_line(res, path))
        if res.fault_devices:
            raise UserError(f"the run {key} had controller faults ({', '.join(res.fault_devices)}); "
                            f"see {path}")
        runs[key] = path
    st.done()

    # 5. Figures from the recordings, with the project's plot command.
    st.start("figures from the recordings (interarea plot)")
    w, wo = str(runs["with_control"]), str(runs["without_control"])
    labels = "with control,without control"
    figs = {"fig10_angles.png": "G1.delta,G14.delta,G15.delta,G16.delta",
            "fig11_tie_and_devices.png": "line_8_9.P,csc.kc,svc.B,cps.phi"}
    for name, sigs in figs.items():
        argv = ["plot", w, wo, "--signals", sigs, "-o", str(out / name), "--labels", labels]
        if name.startswith("fig11"):
            argv.append("--device-limits")
        argv += ["--title", f"paper's fault: {'Fig. 10' if name.startswith('fig10') else 'Fig. 11'} "
                            f"(solid: with control, dashed: without; angles relative to G13)"]
        if cli_main(argv) != 0:
            raise UserError(f"interarea plot failed for {name}")
    summary["figures"] = [str(out / n) for n in figs]
    st.done(", ".join(figs))

    # 6. Modes of the recorded ringdowns.
    st.start("modes of the recorded ringdowns (interarea ringdown)")
    ring = {}
    for key, path in runs.items():
        r = ringdown_report(path, say=st.say)
        ring[key] = r
        print(f"\n== ringdown, {key.replace('_', ' ')}")
        print(format_report(r))
    write_json(out / "ringdown.json", {k: r.to_json() for k, r in ring.items()})
    summary["ringdown"] = {k: {"inter_area_agreeing": r.inter_area_agreement()[0],
                               "inter_area_estimates": r.inter_area_agreement()[1],
                               "linear_error": r.linear_error} for k, r in ring.items()}
    st.done()

    # 7. Settling times and device ranges.
    st.start("settling times (2 % band, from the fault clearing) and device outputs")
    recs = {k: read_recording(p) for k, p in runs.items()}
    t_clear = fault_clearing_time(recs["with_control"])
    settle = {k: [settling_record(rec, s, t_clear) for s in SETTLING_SIGNALS] for k, rec in recs.items()}
    ranges = {k: device_ranges(rec) for k, rec in recs.items()}
    lines = [f"2 % settling after the fault clearing at t = {t_clear:g} s (band: 2 % of the largest deviation "
             f"from the final value); 'oscillation': the same rule on the signal minus its trend below "
             f"{TREND_CORNER_HZ:g} Hz (the slow field-flux decay and swings removed): the inter-area oscillation "
             f"the controllers damp",
             f"{'signal':<14}{'with control':>16}{'without':>16}{'oscillation, with':>20}{'without':>12}"]
    for a, b in zip(settle["with_control"], settle["without_control"]):
        lines.append(f"{a['signal']:<14}{_fmt_s(a['settling_after_clearing_s']):>16}"
                     f"{_fmt_s(b['settling_after_clearing_s']):>16}"
                     f"{_fmt_s(a['oscillation_settling_after_clearing_s']):>20}"
                     f"{_fmt_s(b['oscillation_settling_after_clearing_s']):>12}")
    lines.append("device outputs with control (range; limits):")
    for d in ranges["with_control"]:
        lines.append(f"  {d['signal']:<8} [{d['min']:.4g}, {d['max']:.4g}]  limits [{d['limit_min']:.4g}, "
                     f"{d['limit_max']:.4g}]  {'within' if d['within_limits'] else 'AT A LIMIT'}")
    ok_with = all(s["within_limit"] for s in settle["with_control"])
    ok_without = not any(s["within_limit"] for s in settle["without_control"])
    osc_with = all(s["oscillation_within_limit"] for s in settle["with_control"])
    osc_without = not any(s["oscillation_within_limit"] for s in settle["without_control"])
    ok_dev = all(d["within_limits"] for d in ranges["with_control"])
    n_raw = {k: sum(s["within_limit"] for s in v) for k, v in settle.items()}
    lines.append(f"criterion of the project: with control the inter-area oscillation of every signal settles "
                 f"into its 2 % band within {SETTLING_LIMIT_S:g} s of the clearing, without control none does, "
                 f"and the device outputs stay off their limits: "
                 f"{'MET' if osc_with and osc_without and ok_dev else 'NOT MET'} (oscillation with control: "
                 f"{'yes' if osc_with else 'no'}; without: {'none settles' if osc_without else 'some settle'}; "
                 f"devices within limits: {'yes' if ok_dev else 'no'})")
    lines.append(f"for information, the signals with their slow trend (field-flux decay, the CPS's 0.06 Hz swing "
                 f"in the angles; not a criterion): {n_raw['with_control']} of {len(SETTLING_SIGNALS)} settle "
                 f"within {SETTLING_LIMIT_S:g} s with control, {n_raw['without_control']} without")
    print("\n" + "\n".join(lines))
    summary["settling"] = settle
    summary["device_ranges"] = ranges
    summary["checks"] = {"criterion_met": osc_with and osc_without and ok_dev,
                         "settles_with_control": ok_with, "does_not_settle_without": ok_without,
                         "oscillation_settles_with_control": osc_with,
                         "oscillation_does_not_settle_without": osc_without,
                         "device_outputs_within_limits": ok_dev}
    summary["recordings"] = {k: str(p) for k, p in runs.items()}
    summary["wall_s"] = round(time.perf_counter() - t_start, 1)
    write_json(out / "summary.json", summary)
    md = ["# interarea demo", "", f"Controllers: {how}", "", "```", *lines, "```", ""]
    if (out / "evaluate.txt").is_file() and not args.skip_evaluate:
        md += ["## Damping tables", "", "```", (out / "evaluate.txt").read_text().rstrip(), "```", ""]
    md += ["## Ringdown", ""] + [f"### {k.replace('_', ' ')}\n\n```\n{format_report(r)}\n```\n"
                                 for k, r in ring.items()]
    md += ["## Figures", "", *[f"![{n}]({n})" for n in figs], ""]
    write_atomic(out / "summary.md", "\n".join(md))
    st.done()
    print(f"\ninterarea demo: {summary['wall_s']:.0f} s; wrote {out}/ (recordings, figures, evaluate.json, "
          f"ringdown.json, summary.json, summary.md)", file=sys.stderr)
    return 0
