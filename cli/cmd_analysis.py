"""``interarea modes`` and ``interarea residues``: open-loop linear analysis of the plant FMU."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from interarea.oparg import add_operating_point_args, operating_point_from_args


def _say(msg: str) -> None:
    print(f"  {msg}", file=sys.stderr)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "modes", help="eigen-analysis of the plant FMU: inter-area modes pre- and post-fault",
        description="Build the plant FMU at the operating point, linearize it through Model "
                    "Exchange (angles relative to the machine at the slack bus: G13 in the 68-bus "
                    "case), and list the inter-area modes (0.1-1.0 Hz, "
                    "electromechanical, speed shapes splitting areas) before and after the loss "
                    "of circuit 1-2:1, beside the paper's Table II open-loop columns. Writes a "
                    "mode-shape compass plot (PNG) per inter-area mode.")
    add_operating_point_args(p)
    p.add_argument("--json", metavar="PATH",
                   help="write n_states and every mode as JSON ('-': to stdout, the text to stderr)")
    p.add_argument("--out-dir", type=Path, default=Path("out/modes"), metavar="DIR",
                   help="folder for the mode-shape PNGs (default: out/modes)")
    p.add_argument("--no-plots", action="store_true", help="do not write PNGs")
    p.add_argument("--all", action="store_true", help="also list every mode below 2 Hz")
    p.set_defaults(func=run_modes)

    r = sub.add_parser(
        "residues", help="residues of the inter-area modes in each device's candidate signals",
        description="Residues of the open-loop inter-area modes in the transfer function from each "
                    "FACTS device's supplementary input to the active power on each branch at the "
                    "device's buses, normalized per mode by the device's largest (the paper's "
                    "Table I), and the signal chosen per device: the largest normalized residue "
                    "summed over the inter-area modes.")
    add_operating_point_args(r)
    r.add_argument("--json", metavar="PATH",
                   help="write the residue tables as JSON ('-': to stdout, the text to stderr)")
    r.set_defaults(func=run_residues)

    d = sub.add_parser(
        "reduce", help="balanced truncation of a device's SISO plant (the paper's Fig. 8)",
        description="Reduce the plant from a device's supplementary input to its feedback signal "
                    "by balanced truncation (SLICOT AB09MD through python-control/slycot; modes "
                    "with Re >= -1e-5, such as the common-speed mode at zero, are split off and "
                    "kept exactly). Prints the Hankel singular values and the error over "
                    "0.1-2 Hz, and writes the full and reduced gain plots as PNG.")
    add_operating_point_args(d)
    d.add_argument("--device", choices=("csc", "svc", "cps"), required=True)
    d.add_argument("--order", type=int, default=10, help="order of the reduced plant (default 10)")
    d.add_argument("--signal", default="residues", metavar="NAME",
                   help="feedback signal: an FMU output such as line_50_51.P, 'paper' for the "
                        "paper's choice, or 'residues' (default) for the residue rule's choice")
    d.add_argument("--method", choices=("truncate", "matchdc"), default="truncate",
                   help="balanced truncation (default) or singular perturbation (DC-matching)")
    d.add_argument("--out-dir", type=Path, default=Path("out/reduce"), metavar="DIR",
                   help="folder for the PNG (default: out/reduce)")
    d.add_argument("--json", metavar="PATH", help="write Hankel singular values and errors as JSON ('-': to stdout)")
    d.set_defaults(func=run_reduce)


def _modes_record(lin, ma) -> dict:
    return {"n_states": lin.n_states, "modes": [m.to_json() for m in ma.modes]}


def run_modes(args: argparse.Namespace) -> int:
    from interarea import jsonout
    from interarea.design.linear.plant import (
        PAPER_OPEN_LOOP,
        POST_FAULT_OUTAGE,
        linear_plant,
        machine_areas,
        modes_of,
        post_fault_point,
        reference_machine,
    )
    from interarea.design.procedure.plots import plot_mode_shape

    jsonout.check_target(args.json)
    pre = operating_point_from_args(args)
    _say(f"operating point solved: NETS->NYPS {pre.nets_to_nyps_mw:.1f} MW")
    post = post_fault_point(pre)
    results = {}
    for label, op in (("pre-fault", pre), ("post-fault", post)):
        lin = linear_plant(op, ["line_8_9.P"], progress=_say)
        results[label] = (lin, modes_of(lin, op.case))
    lin_pre, ma_pre = results["pre-fault"]
    lin_post, ma_post = results["post-fault"]
    print(f"Open-loop modes of the plant FMU: {lin_pre.n_states} states (angles relative to "
          f"{reference_machine(pre.case)}), "
          f"NETS->NYPS {pre.nets_to_nyps_mw:.1f} MW pre-fault; post-fault = {POST_FAULT_OUTAGE} out, "
          f"same dispatch")
    print(f"{'':5}{'pre-fault':^34}{'post-fault':^18}{'paper pre':^16}{'paper post':^16}")
    print(f"{'mode':<5}{'zeta':>8}{'f (Hz)':>8}  {'swing':<16}{'zeta':>8}{'f (Hz)':>8}  "
          f"{'zeta':>8}{'f (Hz)':>8}{'zeta':>8}{'f (Hz)':>8}")
    im_pre, im_post = ma_pre.inter_area_modes(), ma_post.inter_area_modes()
    for k in range(max(len(im_pre), len(im_post), 4)):
        a = im_pre[k] if k < len(im_pre) else None
        b = im_post[k] if k < len(im_post) else None
        pp = PAPER_OPEN_LOOP["pre-fault"][k] if k < 4 else None
        pq = PAPER_OPEN_LOOP["post-fault"][k] if k < 4 else None
        def cell(m):
            return f"{m.damping_ratio:8.4f}{m.freq_hz:8.4f}" if m else f"{'-':>8}{'-':>8}"

        def paper(t):
            return f"{t[0]:8.4f}{t[1]:8.4f}" if t else f"{'-':>8}{'-':>8}"
        swing = (a.description if a else "")[:15]
        print(f"{k + 1:<5}{cell(a)}  {swing:<16}{cell(b)}  {paper(pp)}{paper(pq)}")
    for m in im_pre:
        print(f"  {m.freq_hz:.4f} Hz: {m.description}")
    if args.all:
        print("\nAll pre-fault modes below 2 Hz:")
        for m in ma_pre.modes:
            if m.freq_hz < 2.0:
                print(f"  {m.eigenvalue.real:9.4f} {m.eigenvalue.imag:+9.4f}j  zeta {m.damping_ratio:7.4f}  "
                      f"f {m.freq_hz:6.4f} Hz  {m.description or ', '.join(m.dominant_states[:3])}")
    if not args.no_plots:
        args.out_dir.mkdir(parents=True, exist_ok=True)
        areas = machine_areas(pre.case)
        for k, m in enumerate(im_pre, 1):
            path = args.out_dir / f"mode{k}_pre_fault.png"
            plot_mode_shape(f"mode {k}: {m.freq_hz:.3f} Hz, zeta {m.damping_ratio:.3f}\n{m.description}",
                            ma_pre.speed_shape(m, lin_pre.speed_states()), areas, path)
            _say(f"wrote {path}")
    if args.json:
        rec = _modes_record(lin_pre, ma_pre)
        rec["operating_point"] = {"nets_to_nyps_mw": pre.nets_to_nyps_mw, "notes": pre.case.notes}
        rec["post_fault"] = _modes_record(lin_post, ma_post)
        rec["post_fault"]["outage"] = POST_FAULT_OUTAGE
        jsonout.emit(args, rec, _say)
    return 0


def run_residues(args: argparse.Namespace) -> int:
    from interarea import jsonout
    from interarea.design.linear.plant import PAPER_SIGNALS, candidate_signals, linear_plant, modes_of, residue_tables

    jsonout.check_target(args.json)
    op = operating_point_from_args(args)
    cands = candidate_signals(op.case)
    outputs = sorted({n for names in cands.values() for n in names})
    lin = linear_plant(op, outputs, progress=_say)
    ma = modes_of(lin, op.case)
    tables = residue_tables(lin, ma, cands)
    rec = {"n_states": lin.n_states, "devices": {}}
    inter = ma.inter_area_modes()
    print(f"Normalized residues of the inter-area modes ({len(inter)} modes: "
          + ", ".join(f"{m.freq_hz:.3f} Hz" for m in inter) + ")")
    for dev, tab in tables.items():
        print(f"\n{dev.upper()} (input {lin.input_names[('csc', 'svc', 'cps').index(dev)]}):")
        print(f"  {'signal':<16}" + "".join(f"{'mode ' + str(k + 1):>9}" for k in range(len(inter)))
              + f"{'sum':>8}")
        for name, norm in sorted(tab.normalized.items(), key=lambda kv: -kv[1].sum()):
            mark = " <- chosen" if name == tab.best else ""
            paper = " (paper's)" if name == PAPER_SIGNALS[dev] else ""
            print(f"  {name:<16}" + "".join(f"{x:9.2f}" for x in norm) + f"{norm.sum():8.2f}{mark}{paper}")
        reach = tab.mode_reach()
        print(f"  {'mode reach':<16}" + "".join(f"{x:9.2f}" for x in reach)
              + "   (largest |residue| per mode over the signals, relative)")
        rec["devices"][dev] = {
            "input": lin.input_names[("csc", "svc", "cps").index(dev)],
            "chosen": tab.best, "paper": PAPER_SIGNALS[dev],
            "mode_reach": [float(x) for x in tab.mode_reach()],
            "modes_hz": [m.freq_hz for m in inter],
            "signals": {n: {"normalized": [float(x) for x in tab.normalized[n]],
                            "residue_re": [float(x.real) for x in tab.raw[n]],
                            "residue_im": [float(x.imag) for x in tab.raw[n]]}
                        for n in tab.raw}}
    jsonout.emit(args, rec, _say)
    return 0


def run_reduce(args: argparse.Namespace) -> int:
    from interarea import jsonout
    from interarea.core.errors import UserError
    from interarea.design.linear.plant import (
        PAPER_SIGNALS,
        REDUCTION_BAND_HZ,
        band_error,
        candidate_signals,
        device_plant,
        frequency_response,
        linear_plant,
        modes_of,
        residue_tables,
    )
    from interarea.design.linear.reduction import balanced_truncation
    from interarea.design.procedure.plots import plot_sigma

    jsonout.check_target(args.json)
    if args.order < 1:
        raise UserError(f"--order {args.order}: the reduced plant needs at least one state")
    op = operating_point_from_args(args)
    cands = candidate_signals(op.case)
    if args.signal == "paper":
        signal = PAPER_SIGNALS[args.device]
    elif args.signal == "residues":
        outputs = sorted({n for names in cands.values() for n in names})
        lin = linear_plant(op, outputs, progress=_say)
        signal = residue_tables(lin, modes_of(lin, op.case), {args.device: cands[args.device]})[args.device].best
    else:
        signal = args.signal
    if args.signal != "residues":
        lin = linear_plant(op, [signal], progress=_say)
    full = device_plant(lin, args.device, signal)
    red = balanced_truncation(full, args.order, method=args.method)
    err = band_error(full, red.sys)
    lo, hi = REDUCTION_BAND_HZ
    print(f"{args.device.upper()} plant {lin.input_names[('csc', 'svc', 'cps').index(args.device)]} -> "
          f"{signal}: order {full.nstates} -> {red.order} ({args.method})")
    print(f"  kept exactly (Re >= -{red.stability_margin:g}): {red.n_kept} mode(s) "
          + ", ".join(f"{p.real:.2e}{p.imag:+.2e}j" for p in red.kept_poles))
    print("  Hankel singular values: " + " ".join(f"{h:.4g}" for h in red.hsv[:16])
          + (" ..." if len(red.hsv) > 16 else ""))
    print(f"  error bound 2*sum(discarded HSV) = {red.error_bound:.4g}")
    print(f"  {lo:g}-{hi:g} Hz: largest error {err['peak_relative']:.2%} of the largest gain "
          f"(pointwise relative {err['pointwise']:.1%})")
    for note in red.notes:
        print(f"  note: {note}")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    import numpy as np

    f = np.logspace(-2, 1, 800)
    png = args.out_dir / f"{args.device}_plant_order{red.order}.png"
    plot_sigma([(f"full ({full.nstates} states)", f, np.abs(frequency_response(full, f)), "--"),
                (f"reduced ({red.order} states)", f, np.abs(frequency_response(red.sys, f)), "-")],
               f"{args.device.upper()}: {signal} / {args.device}.u_ss", png, band_hz=REDUCTION_BAND_HZ)
    _say(f"wrote {png}")
    if args.json:
        jsonout.emit(args, {"device": args.device, "signal": signal, "order_full": full.nstates,
                               "order": red.order, "method": args.method,
                               "hsv": [float(h) for h in red.hsv], "error_bound": red.error_bound,
                               "band_hz": list(REDUCTION_BAND_HZ), "band_error": err,
                               "kept_poles": [[p.real, p.imag] for p in red.kept_poles]}, _say)
    return 0
