"""Benchmark: the open-loop analysis of the 700 MW base case (issue 4), and its linearization
against python-control's ``linearize`` on the same FMU.

Times, in one run:

* the whole analysis: power flow + dispatch, FMU build (compiled binary
  cached), linearization with the step-halving check and every candidate
  signal as an output, eigen-analysis with inter-area classification,
  residues, and balanced truncation of the three device plants to 10th order;
* the linearization alone, ours (central differences with FMU state
  save/restore, both step sizes) against ``control.linearize`` of a
  ``control.nlsys`` whose update and output functions call the same FMU
  (python-control's own finite differences), and the two Jacobians'
  agreement.

    .venv/bin/python bench/analysis.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from interarea.design.grid.case import load_case
from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
from interarea.design.linear.linearize import DEVICE_INPUTS, linearize_fmu
from interarea.design.linear.plant import (
    DEVICE_INPUT,
    PAPER_SIGNALS,
    candidate_signals,
    device_plant,
    linear_plant,
    modes_of,
    residue_tables,
)
from interarea.design.linear.reduction import balanced_truncation
from interarea.plant_fmu.builder import build_fmu, compile_model
from interarea.plant_fmu.instance import FmuInstance


def whole_analysis() -> dict:
    t0 = time.perf_counter()
    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    t1 = time.perf_counter()
    cands = candidate_signals(op.case)
    outputs = sorted({n for names in cands.values() for n in names})
    lin = linear_plant(op, outputs)
    t2 = time.perf_counter()
    ma = modes_of(lin, op.case)
    tables = residue_tables(lin, ma, cands)
    t3 = time.perf_counter()
    for dev in DEVICE_INPUT:
        balanced_truncation(device_plant(lin, dev, PAPER_SIGNALS[dev]), 10)
        balanced_truncation(device_plant(lin, dev, tables[dev].best), 10)
    t4 = time.perf_counter()
    return {"power flow + dispatch": t1 - t0, "FMU build + linearization": t2 - t1,
            "modes + residues": t3 - t2, "6 reductions to order 10": t4 - t3, "total": t4 - t0,
            "n_states": lin.n_states, "n_outputs": len(outputs)}


def python_control_linearize(fmu: Path, outputs: list[str]):
    """control.linearize of an nlsys that evaluates the FMU (Model Exchange)."""
    import control

    t0 = time.perf_counter()  # from the FMU file, as linearize_fmu is timed
    inst = FmuInstance(fmu, "me", "control-linearize")
    inst.initialize()
    inst.enter_continuous_time_mode()
    in_vr = [inst.vr(n) for n in DEVICE_INPUTS]
    out_vr = [inst.vr(n) for n in outputs]
    x0 = inst.states()

    def upd(t, x, u, params):
        inst.fmu.setReal(in_vr, list(u))
        inst.set_states(x)
        return inst.derivatives()

    def out(t, x, u, params):
        inst.fmu.setReal(in_vr, list(u))
        inst.set_states(x)
        return inst.get_reals(out_vr)

    sys = control.nlsys(upd, out, states=inst.n_states, inputs=len(in_vr), outputs=len(out_vr))
    try:
        lin = sys.linearize(x0, np.zeros(len(in_vr)))
        elapsed = time.perf_counter() - t0
    finally:
        inst.close()
    return lin, elapsed


def main() -> int:
    compile_model()  # the compiled binary is cached; do not time the compiler
    print("open-loop analysis of the 700 MW base case (issue 4)")
    w = whole_analysis()
    for k, v in w.items():
        if k not in ("n_states", "n_outputs"):
            print(f"  {k:<28} {v:7.2f} s")
    print(f"  ({w['n_states']} states, {w['n_outputs']} outputs; goal: total under 10 s)")

    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    outputs = list(PAPER_SIGNALS.values())
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_fmu(op, Path(tmp) / "p.fmu")
        t0 = time.perf_counter()
        ours = linearize_fmu(fmu, outputs, check=False)
        t_ours = time.perf_counter() - t0
        t0 = time.perf_counter()
        linearize_fmu(fmu, outputs, check=True)
        t_ours_checked = time.perf_counter() - t0
        peer, t_peer = python_control_linearize(fmu, outputs)
    diff = np.max(np.abs(np.asarray(peer.A) - ours.a)) / np.max(np.abs(ours.a))
    print("linearization of the FMU (3 inputs, 3 outputs)")
    print(f"  interarea central differences:      {t_ours:7.3f} s  "
          f"({t_ours_checked:.3f} s with the step-halving check)")
    print(f"  control.linearize (python-control): {t_peer:7.3f} s")
    print(f"  ratio python-control / interarea:   {t_peer / t_ours:7.2f}")
    print(f"  largest difference in A, relative:  {diff:.1e} (python-control: one-sided differences)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
