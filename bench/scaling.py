"""Benchmark: how the design path's cost grows with the grid (issue 17), the scalable stages against the dense ones.

Two parts, in one run:

* **grid cases** (``GRID_CASES``, one row each: the IEEE 39-bus case with classical machines
  (``design/grid/ieee39.py``), the 68-bus NETS-NYPS case and the NPCC 140-bus, 48-machine
  case imported from PSS/E by ``interarea case-import``): the plant's
  states, the power flow and the FMU build, the FMU's wall time per simulated second
  (Co-Simulation, 10 ms communication steps), and each stage of the design path, the
  dense reference against the scalable alternative on the same model: linearization
  (central differences column by column, ``linearize_fmu``, against colored columns,
  ``linearize_fmu_colored``, with the pattern of the dense run), eigen-analysis (dense
  ``eig`` with left vectors, as ``modal.py`` does, against ``band_eigs`` in 0.1-2 Hz),
  balanced truncation of one channel of the case's own devices to order 10 (SLICOT
  AB09MD through ``reduction.py``, and python-control's ``balred``, against
  ``lowrank_balanced_truncation``), with the agreement of each pair checked against the
  tolerances of the tests on the 68-bus plant (``AGREE``), and the H-infinity synthesis of
  the reduced channel (the Riccati central controller and the LMI, the paper's weights:
  its size is the reduced order's, whatever the grid). A case imported from PSS/E has
  ANDES (the peer) beside it, on the same RAW + DYR files: its PFlow, its EIG (state
  matrix and eigenvalues) and a 5 s TDS, with its state count. Then, per stage, the growth
  exponent ``p`` of ``time ~ n^p`` across the grid rows, and the whole design path
  (case file to reduced model, the dense stages the design uses) timed end to end on the
  largest grid, with the C compiler's time on an empty binary cache beside it;
* **synthetic sparse grids** of growing size (a ring-with-chords network of
  swing machines, each with a four-state local loop, ``6 n_mach`` states):
  the same three stages dense against scalable, and per stage the growth
  exponent ``p`` fitted by least squares on log-log axes.
  The dense stages stop at ``--dense-max`` states (their cost grows as n^3).

Prints tables and ratios (dense / scalable: above 1 the scalable stage is faster). The grid
stages (ANDES' too) are the least time of ``--repeat`` runs, the synthetic ones single runs.
BLAS runs on one thread unless ``--blas-threads default`` (the grid stages are small dense
problems, where OpenBLAS threads only spin on a shared machine; ANDES' EIG runs under the
same setting).

    .venv/bin/python bench/scaling.py
    .venv/bin/python bench/scaling.py --sizes 200,500,1000 --dense-max 1000
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np
import scipy.sparse as sp

from interarea.core.blas import single_blas_thread
from interarea.design.grid.case import load_case
from interarea.design.grid.ieee39 import CLASSICAL_DYR, CLASSICAL_RAW, IEEE39_CASE
from interarea.design.grid.powerflow import FlowTargets, solve_operating_point, solve_power_flow
from interarea.design.grid.psse import NPCC_CASE, npcc_files, source_network
from interarea.design.linear.band_eigs import band_eigs
from interarea.design.linear.coloring import colored_jacobian, fmu_jacobian_pattern, linearize_fmu_colored
from interarea.design.linear.linearize import linearize_fmu, relative_angle_model
from interarea.design.linear.lowrank_bt import lowrank_balanced_truncation
from interarea.design.linear.modal import eigen_decomposition
from interarea.design.linear.plant import PAPER_SIGNALS, reference_machine
from interarea.design.linear.reduction import balanced_truncation
from interarea.design.procedure.sequential import DesignOptions, synthesize
from interarea.plant_fmu.builder import build_fmu, capacity_defines, compile_model, state_layout
from interarea.plant_fmu.instance import FmuInstance

ORDER = 10
BAND = (0.1, 2.0)
ZETA = (-0.2, 0.5)
SIZES = (200, 500, 1000, 2000, 4000)
#: The agreement each scalable stage keeps with the dense reference: the tolerances of the tests
#: on the 68-bus plant. ``lin``: every matrix of the colored linearization against the dense one,
#: relative to its largest entry (tests/test_coloring.py); ``band``: every band mode of dense
#: ``eig`` found, relative distance (tests/test_band_eigs.py); ``hsv``: the 20 leading Hankel
#: singular values, relative to the largest; ``bound``: the error bound, relative; ``reduced``:
#: the two reduced models' frequency responses, relative to the full model's peak gain
#: (tests/test_lowrank_bt.py).
AGREE = {"lin": 1e-9, "band": 1e-8, "hsv": 1e-6, "bound": 1e-5, "reduced": 1e-6}
#: The ADI tolerance of the second low-rank run made when the error bounds disagree beyond
#: ``AGREE["bound"]`` (the default is lowrank_bt.RESIDUAL_TOL, 1e-10): shows whether the
#: difference is the Gramians' convergence.
TIGHT_ADI_TOL = 1e-12
#: Frequencies of the reduced-model comparison, rad/s (0.01-10 Hz).
FREQS = 2 * np.pi * np.logspace(-2, 1, 300)
#: ANDES' time-domain run: simulated seconds.
TDS_SECONDS = 5.0


def timed(fn, *args, repeat: int = 1, **kwargs):
    """(result, least wall time over ``repeat`` runs)."""
    best = float("inf")
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        best = min(best, time.perf_counter() - t0)
    return out, best


def band_agreement(lam_dense, lam_band) -> tuple[int, int, float]:
    """(dense count in the band, band count, largest relative distance of a dense one to its nearest)."""
    sel = lam_dense[(lam_dense.imag >= 2 * np.pi * BAND[0]) & (lam_dense.imag <= 2 * np.pi * BAND[1])
                    & (-lam_dense.real / np.abs(lam_dense) >= ZETA[0])
                    & (-lam_dense.real / np.abs(lam_dense) <= ZETA[1])]
    if not len(sel) or not len(lam_band):
        return len(sel), len(lam_band), float("nan")
    return len(sel), len(lam_band), float(max(np.min(np.abs(lam_band - x)) / abs(x) for x in sel))


def hsv_agreement(dense_hsv, low_hsv, k=20) -> float:
    m = min(k, len(dense_hsv), len(low_hsv))
    return float(np.max(np.abs(dense_hsv[:m] - low_hsv[:m])) / dense_hsv[0]) if m else float("nan")


def frequency_response(sys: ct.StateSpace, w=FREQS) -> np.ndarray:
    """SISO frequency response at ``w`` (rad/s), dense solves."""
    a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    eye = np.eye(a.shape[0])
    return np.array([(c @ np.linalg.solve(1j * x * eye - a, b) + d)[0, 0] for x in w])


# ---------------------------------------------------------------------------------------------
# Grid cases


@dataclass
class GridCase:
    """A grid of the project as an FMU: how to make its operating point, what to linearize, the
    channel the benchmark reduces, and (for a case imported from PSS/E) the files ANDES reads."""

    name: str
    load: Callable           # () -> Case
    solve: Callable          # (Case) -> PowerFlowResult: the timed power flow
    outputs: list[str]       # the linearization's outputs
    channel: tuple           # (input, output) of the reduction
    peer: Callable | None = None       # () -> (RAW, DYR) paths ANDES reads (needs andes installed)
    peer_network: Callable | None = None   # (Case) -> the case as the peer's files have it


def _paper_operating_point(case):
    return solve_operating_point(case, FlowTargets(tie_flow_mw=700.0))


def _npcc_case():
    # Constant-impedance loads: ANDES turns its PQ loads into impedances at TDS and EIG init.
    return load_case(NPCC_CASE).with_load_model("ci")


def _ieee39_case():
    return load_case(IEEE39_CASE).with_load_model("ci")


#: One row per grid; nothing below depends on which grid it is. The IEEE 39-bus case has classical
#: machines (design/grid/ieee39.py: ANDES' data has no usable subtransient values, docs/scaling.md).
GRID_CASES = [
    # The benchmark's devices of design/grid/cases/source/ieee39_facts.toml: CSC on 16-17, SVC at
    # bus 16, CPS on 1-39.
    GridCase("IEEE 39-bus, 10 classical machines, CI loads", _ieee39_case, solve_power_flow,
             ["line_16_17.P", "line_1_39.P"], ("csc.u_ss", "line_16_17.P"),
             peer=lambda: (CLASSICAL_RAW, CLASSICAL_DYR), peer_network=source_network),
    GridCase("68-bus NETS-NYPS, 700 MW", load_case, _paper_operating_point, list(PAPER_SIGNALS.values()),
             ("csc.u_ss", "line_50_51.P")),
    # The FACTS devices of design/grid/cases/source/npcc_facts.toml: CSC on 54-103, SVC at bus 35 (its
    # signal the tie 35-73), CPS on 29-37.
    GridCase("NPCC 140-bus, 48-machine, CI loads", _npcc_case, solve_power_flow,
             ["line_54_103.P", "line_35_73.P", "line_29_37.P"], ("csc.u_ss", "line_54_103.P"),
             peer=npcc_files, peer_network=source_network),
]


def fmu_seconds_per_simulated_second(fmu: Path, t_sim: float = 10.0, h: float = 0.01) -> float:
    """Wall seconds per simulated second: Co-Simulation at 10 ms communication, no event."""
    inst = FmuInstance(fmu, "cs", "bench-scaling")
    try:
        inst.initialize()
        n = int(round(t_sim / h))
        inst.do_step(0.0, h)                  # warm-up
        t0 = time.perf_counter()
        for i in range(1, n + 1):
            inst.do_step(i * h, h)
        return (time.perf_counter() - t0) / t_sim
    finally:
        inst.close()


def initial_derivative(fmu: Path) -> float:
    """Largest |dx/dt| of the initialized FMU (Model Exchange, t = 0): the operating point's mismatch."""
    inst = FmuInstance(fmu, "me", "bench-scaling")
    try:
        inst.initialize()
        inst.enter_continuous_time_mode(0.0)
        return float(np.max(np.abs(inst.derivatives())))
    finally:
        inst.close()


def peer_times(raw: Path, dyr: Path, repeat: int) -> dict:
    """ANDES on the source files: load, PFlow, EIG and a 5 s TDS, each the least of ``repeat`` fresh systems."""
    import andes

    andes.config_logger(stream_level=40)

    def system():
        return andes.load(str(raw), addfile=str(dyr), no_output=True, default_config=True)

    system()                                  # the first load generates ANDES' code: not timed
    out = {k: float("inf") for k in ("load", "pf", "eig", "eig_core", "tds_init", "tds")}
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        ss = system()
        out["load"] = min(out["load"], time.perf_counter() - t0)
        _, t = timed(ss.PFlow.run)
        out["pf"] = min(out["pf"], t)
        _, t = timed(ss.EIG.run)              # TDS init, one step, state matrix, eig, participation
        out["eig"] = min(out["eig"], t)
        out["eig_core"] = min(out["eig_core"], float(ss.EIG.exec_time))   # state matrix and eig only
        out["states"] = int(ss.dae.n)
        lam = np.asarray(ss.EIG.mu).ravel()
        out["states_eig"] = len(lam)
        out["max_re"] = float(lam.real.max())
        ss = system()
        ss.PFlow.run()
        ss.TDS.config.tf = TDS_SECONDS
        ss.TDS.config.no_tqdm = 1
        _, t = timed(ss.TDS.init)
        out["tds_init"] = min(out["tds_init"], t)
        _, t = timed(ss.TDS.run)
        out["tds"] = min(out["tds"], t)
        out["tds_step"] = float(ss.TDS.config.tstep)
    return out


def grid_row(case: GridCase, tmp: Path, repeat: int, peers: bool = True) -> dict:
    grid = case.load()
    op, t_pf = timed(case.solve, grid, repeat=repeat)
    # The plain Newton power flow of the case as scheduled (the 68-bus row's operating point adds the
    # dispatch that sets its tie flow): what the growth exponent compares across the grids.
    t_flow = t_pf if case.solve is solve_power_flow else timed(solve_power_flow, grid, repeat=repeat)[1]
    fmu = tmp / (re.sub(r"[^A-Za-z0-9]+", "_", case.name) + ".fmu")
    _, t_build = timed(build_fmu, op, fmu, repeat=repeat)
    row = {"case": case.name, "buses": len(grid.buses), "machines": len(grid.machines), "pf": t_pf, "flow": t_flow,
           "build": t_build, "dxdt0": initial_derivative(fmu),
           "fmu_s_per_s": min(fmu_seconds_per_simulated_second(fmu) for _ in range(repeat))}
    if case.peer_network is not None:
        row["states_peer_network"] = len(state_layout(case.solve(case.peer_network(grid))))
    dense_lin, row["lin_dense"] = timed(linearize_fmu, fmu, case.outputs, repeat=repeat)
    pattern = fmu_jacobian_pattern(dense_lin)
    (col_lin, cj), row["lin_colored"] = timed(linearize_fmu_colored, fmu, case.outputs, pattern=pattern,
                                              repeat=repeat)
    row["states"] = dense_lin.n_states
    row["density"] = pattern.nnz / np.prod(pattern.shape)
    row["groups"] = cj.n_groups
    m = len(dense_lin.input_names)
    row["evals"] = (4 * (dense_lin.n_states + m), 2 * cj.evaluations + 4 * m)   # both step sizes
    row["lin_agree"] = max(float(np.max(np.abs(getattr(col_lin, k) - getattr(dense_lin, k)))
                                 / max(np.max(np.abs(getattr(dense_lin, k))), 1e-300)) for k in "abcd")
    lin = relative_angle_model(dense_lin, reference=reference_machine(grid))
    row["states_rel"] = lin.n_states
    (lam, _, _), row["eig_dense"] = timed(eigen_decomposition, lin.a, repeat=repeat)
    row["max_re"] = float(lam.real.max())
    be, row["eig_band"] = timed(band_eigs, lin.a, BAND, ZETA, repeat=repeat)
    row["eig_counts"] = band_agreement(lam, be.eigenvalues)
    G = lin.state_space([case.channel[0]], [case.channel[1]])
    dense, row["bt_dense"] = timed(balanced_truncation, G, ORDER, repeat=repeat)
    _, row["bt_control"] = timed(ct.balred, G, ORDER, alpha=-1e-5, repeat=repeat)
    low, row["bt_lowrank"] = timed(lowrank_balanced_truncation, G, ORDER, repeat=repeat)
    row["kept"] = (dense.kept_poles, low.kept_poles)
    row["ranks"] = (low.controllability.z.shape[1], low.observability.z.shape[1])
    row["hsv_agree"] = hsv_agreement(dense.hsv, low.hsv)
    row["bound"] = (dense.error_bound, low.error_bound)
    row["bound_agree"] = abs(low.error_bound - dense.error_bound) / dense.error_bound
    nh = min(len(dense.hsv), len(low.hsv))
    row["hsv_below"] = (int(np.sum(low.hsv[:nh] < dense.hsv[:nh])), nh)
    full, rd, rl = (frequency_response(s) for s in (G, dense.sys, low.sys))
    peak = float(np.max(np.abs(full)))
    row["reduced_agree"] = float(np.max(np.abs(rd - rl))) / peak
    row["hinf_err"] = (float(np.max(np.abs(full - rd))), float(np.max(np.abs(full - rl))))
    if row["bound_agree"] > AGREE["bound"]:
        tight, t = timed(lowrank_balanced_truncation, G, ORDER, tol=TIGHT_ADI_TOL)
        row["bound_tight"] = (abs(tight.error_bound - dense.error_bound) / dense.error_bound, t)
    # The design's H-infinity synthesis on the reduced channel (the paper's weights): its size is the
    # reduced order, not the grid's, so its cost should not grow with the grid.
    _, row["syn_riccati"] = timed(synthesize, dense.sys, DesignOptions(synthesis="riccati"), repeat=repeat)
    _, row["syn_lmi"] = timed(synthesize, dense.sys, DesignOptions(synthesis="lmi"), repeat=repeat)
    if peers and case.peer is not None:
        row["peer"] = peer_times(*case.peer(), repeat)
    return row


def agreement_flags(r: dict) -> list[str]:
    """The pairs that disagree beyond :data:`AGREE` (empty: all within)."""
    n_dense, n_band, band = r["eig_counts"]
    bad = []
    if not r["lin_agree"] <= AGREE["lin"]:
        bad.append(f"linearization {r['lin_agree']:.1e} > {AGREE['lin']:g}")
    if n_dense != n_band or not band <= AGREE["band"]:
        bad.append(f"band modes {n_band} of {n_dense}, {band:.1e} (tolerance {AGREE['band']:g})")
    for key, what in (("hsv_agree", "hsv"), ("bound_agree", "bound"), ("reduced_agree", "reduced")):
        if not r[key] <= AGREE[what]:
            bad.append(f"{what} {r[key]:.1e} > {AGREE[what]:g}")
    return bad


def print_grid_rows(rows: list[dict]) -> None:
    print("grid cases: dense reference against the scalable stage, same model (ratio = dense / scalable)")
    for r in rows:
        n_dense, n_band, agree = r["eig_counts"]
        net = (f"; {r['states_peer_network']} without its FACTS devices (the network of the source files)"
               if "states_peer_network" in r else "")
        print(f"  {r['case']}: {r['buses']} buses, {r['machines']} machines, {r['states']} FMU states "
              f"({r['states_rel']} in relative angles){net}")
        flow = (f"power flow {r['pf']:.3f} s" if r["flow"] == r["pf"] else
                f"operating point {r['pf']:.3f} s (power flow as scheduled {r['flow']:.3f} s)")
        print(f"    {flow}, FMU build {r['build']:.3f} s (compiled binary cached); "
              f"initialized FMU's largest |dx/dt| {r['dxdt0']:.1e}; largest Re(eig) {r['max_re']:+.4g} 1/s")
        print(f"    FMU, Co-Simulation at 10 ms:  {r['fmu_s_per_s'] * 1e3:8.2f} ms per simulated second "
              f"({1 / r['fmu_s_per_s']:.0f}x real time)")
        print(f"    linearization, step check:    dense {r['lin_dense']:7.3f} s   colored {r['lin_colored']:7.3f} s   "
              f"ratio {r['lin_dense'] / r['lin_colored']:5.2f}   ([A; C] {r['density']:.1%} structural nonzeros, "
              f"{r['groups']} groups for {r['states']} columns: {r['evals'][1]} FMU evaluations instead of "
              f"{r['evals'][0]}; A, B, C, D agree to {r['lin_agree']:.1e})")
        print(f"    eigen-analysis:               dense {r['eig_dense']:7.3f} s   band    {r['eig_band']:7.3f} s   "
              f"ratio {r['eig_dense'] / r['eig_band']:5.2f}   ({n_band} of {n_dense} band modes, "
              f"largest difference {agree:.1e} relative)")
        print(f"    balanced truncation to {ORDER}:   dense {r['bt_dense']:7.3f} s   "
              f"low-rank {r['bt_lowrank']:6.3f} s   ratio {r['bt_dense'] / r['bt_lowrank']:5.2f}   "
              f"(python-control balred {r['bt_control']:.3f} s; kept {len(r['kept'][0])} / {len(r['kept'][1])} "
              f"modes; Gramian ranks {r['ranks'][0]}/{r['ranks'][1]}; HSVs agree to {r['hsv_agree']:.1e} of the "
              f"largest; bounds {r['bound'][0]:.6g} / {r['bound'][1]:.6g}, {r['bound_agree']:.1e} relative; "
              f"H-inf errors {r['hinf_err'][0]:.6g} / {r['hinf_err'][1]:.6g}; reduced models differ by "
              f"{r['reduced_agree']:.1e} of the peak gain)")
        print(f"    H-inf synthesis of the reduced channel (order {ORDER}, the paper's weights): Riccati central "
              f"controller {r['syn_riccati']:.3f} s (the design's default), LMI with gamma bisection "
              f"{r['syn_lmi']:.2f} s")
        bad = agreement_flags(r)
        print("    agreement with the dense reference: " + ("within the 68-bus tests' tolerances" if not bad
                                                            else "BEYOND the 68-bus tests' tolerances: "
                                                            + "; ".join(bad)))
        if "bound_tight" in r:
            below, nh = r["hsv_below"]
            print(f"      (the low-rank HSVs lie below SLICOT's for {below} of {nh}: the ADI Gramians approach "
                  f"from below; with ADI tolerance {TIGHT_ADI_TOL:g} the bounds agree to "
                  f"{r['bound_tight'][0]:.1e}, low-rank {r['bound_tight'][1]:.3f} s)")
        p = r.get("peer")
        if p:
            print(f"    ANDES on the same RAW + DYR ({p['states']} states, {p['states_eig']} in its EIG state "
                  f"matrix; largest Re(eig) {p['max_re']:+.4g} 1/s; load and setup {p['load']:.2f} s):")
            print(f"      power flow:     ours {r['pf']:7.3f} s   ANDES PFlow {p['pf']:7.3f} s")
            print(f"      eigen-analysis: ours {r['lin_dense'] + r['eig_dense']:7.3f} s (dense linearization + "
                  f"eig)   ANDES EIG {p['eig']:7.3f} s (of which state matrix + eig {p['eig_core']:.3f} s, "
                  f"the rest its TDS init)")
            print(f"      time domain:    ours {r['fmu_s_per_s'] * 1e3:7.2f} ms per simulated second (RK4 5 ms) "
                  f"  ANDES TDS {p['tds'] / TDS_SECONDS * 1e3:7.2f} ms per simulated second (trapezoid "
                  f"{p['tds_step']:.4g} s; {TDS_SECONDS:g} s in {p['tds']:.3f} s after a {p['tds_init']:.3f} s "
                  f"init)")


GRID_STAGES = (("power flow", "flow"), ("FMU build", "build"), ("FMU time per simulated second", "fmu_s_per_s"),
               ("linearization, dense", "lin_dense"), ("linearization, colored", "lin_colored"),
               ("eigen-analysis, dense", "eig_dense"), ("eigen-analysis, band", "eig_band"),
               ("balanced truncation, SLICOT", "bt_dense"), ("balanced truncation, low-rank", "bt_lowrank"),
               ("H-inf synthesis, Riccati", "syn_riccati"), ("H-inf synthesis, LMI", "syn_lmi"))


def print_grid_exponents(rows: list[dict]) -> None:
    ns = [r["states"] for r in rows]
    print(f"  growth exponent p (time ~ n^p) across the grid rows, n = {', '.join(map(str, ns))} states"
          + (" (two points: the slope between them)" if len(rows) == 2 else "") + ":")
    print("    " + "; ".join(f"{title} {growth_exponent(ns, [r[k] for r in rows]):.2f}" for title, k in GRID_STAGES))


def pipeline(case: GridCase, tmp: Path, cold_compile: bool) -> dict:
    """The design path once, end to end, on one grid: case file, power flow, FMU build (binary cached),
    dense linearization, relative angles and dense eig with left vectors, SLICOT balanced truncation
    of the channel; and the compiler's time on an empty binary cache (``cold_compile``)."""
    out = {"case": case.name}
    t0 = time.perf_counter()
    grid = case.load()
    op = case.solve(grid)
    t1 = time.perf_counter()
    fmu = build_fmu(op, tmp / "pipeline.fmu")
    t2 = time.perf_counter()
    absolute = linearize_fmu(fmu, case.outputs)
    lin = relative_angle_model(absolute, reference=reference_machine(grid))
    t3 = time.perf_counter()
    eigen_decomposition(lin.a)
    t4 = time.perf_counter()
    balanced_truncation(lin.state_space([case.channel[0]], [case.channel[1]]), ORDER)
    t5 = time.perf_counter()
    out.update(states=absolute.n_states, pf=t1 - t0, build=t2 - t1, lin=t3 - t2, eig=t4 - t3, bt=t5 - t4,
               total=t5 - t0)
    if cold_compile:
        old = os.environ.get("INTERAREA_CACHE")
        with tempfile.TemporaryDirectory(prefix="interarea-bench-cache-") as cache:
            os.environ["INTERAREA_CACHE"] = cache
            try:
                _, out["compile"] = timed(compile_model, capacity=capacity_defines(grid))
            finally:
                if old is None:
                    os.environ.pop("INTERAREA_CACHE", None)
                else:
                    os.environ["INTERAREA_CACHE"] = old
    return out


def print_pipeline(p: dict) -> None:
    cold = (f"; on an empty binary cache the C compiler adds {p['compile']:.1f} s" if "compile" in p else "")
    print(f"  whole design path on the largest grid, {p['case']} ({p['states']} states), one run end to end: "
          f"{p['total']:.2f} s (case file and power flow {p['pf']:.3f} s + FMU build {p['build']:.3f} s + "
          f"linearization {p['lin']:.3f} s + eigen-analysis {p['eig']:.3f} s + reduction {p['bt']:.3f} s){cold}")



# ---------------------------------------------------------------------------------------------
# Synthetic sparse grids


class SyntheticGrid:
    """Swing machines on a sparse network (a ring with random chords, mean degree 3), each with a
    four-state local loop (speed sensor and three lags back into its torque): 6 states per machine,
    ``f(x)`` nonlinear (the sine of the angle differences), its Jacobian analytic and sparse.

    State order, per machine ``i``: ``6 i + (0: angle, 1: speed, 2..5: local loop)``.
    """

    def __init__(self, n_mach: int, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.n_mach = n_mach
        self.n = 6 * n_mach
        ring = np.arange(n_mach)
        chords = rng.integers(0, n_mach, (n_mach // 2, 2))
        chords = chords[chords[:, 0] != chords[:, 1]]
        self.ea = np.r_[ring, chords[:, 0]]
        self.eb = np.r_[(ring + 1) % n_mach, chords[:, 1]]
        self.k = rng.uniform(5.0, 20.0, len(self.ea))
        self.m = rng.uniform(3.0, 10.0, n_mach)
        self.d = rng.uniform(0.2, 1.0, n_mach)
        self.g = rng.uniform(0.5, 2.0, n_mach)
        self.tc = rng.uniform(0.02, 0.1, (n_mach, 4))
        self.pm = rng.uniform(-0.5, 0.5, n_mach)
        self.x0 = np.zeros(self.n)
        self.x0[0::6] = rng.uniform(-0.3, 0.3, n_mach)        # angles: every cos(delta_a - delta_b) > 0.8
        self.b = np.zeros((self.n, 1))
        self.b[1, 0] = 1.0                                       # a torque on machine 0
        a0, b0 = self.ea[0], self.eb[0]
        kc = self.k[0] * np.cos(self.x0[6 * a0] - self.x0[6 * b0])
        self.c = np.zeros((1, self.n))
        self.c[0, 6 * a0], self.c[0, 6 * b0] = kc, -kc           # the flow on line 0, linearized

    def f(self, x):
        delta, omega = x[0::6], x[1::6]
        loc = x.reshape(self.n_mach, 6)[:, 2:]
        flow = self.k * np.sin(delta[self.ea] - delta[self.eb])
        pe = np.bincount(self.ea, flow, self.n_mach) - np.bincount(self.eb, flow, self.n_mach)
        out = np.empty_like(x)
        out[0::6] = omega
        out[1::6] = (self.pm - pe - self.d * omega - self.g * loc[:, 3]) / self.m
        prev = np.column_stack([omega, loc[:, :3]])
        out.reshape(self.n_mach, 6)[:, 2:] = (prev - loc) / self.tc
        return out

    def jac(self, x) -> sp.csc_matrix:
        delta = x[0::6]
        kc = self.k * np.cos(delta[self.ea] - delta[self.eb])
        i6 = 6 * np.arange(self.n_mach)
        rows, cols, vals = [i6], [i6 + 1], [np.ones(self.n_mach)]          # angle' = speed
        diag = np.bincount(self.ea, kc, self.n_mach) + np.bincount(self.eb, kc, self.n_mach)
        rows += [i6 + 1, 6 * self.ea + 1, 6 * self.eb + 1, i6 + 1, i6 + 1]
        cols += [i6, 6 * self.eb, 6 * self.ea, i6 + 1, i6 + 5]
        vals += [-diag / self.m, kc / self.m[self.ea], kc / self.m[self.eb], -self.d / self.m, -self.g / self.m]
        for s in range(4):                                                 # the local loop
            rows += [i6 + 2 + s, i6 + 2 + s]
            cols += [i6 + 1 + s, i6 + 2 + s]
            vals += [1.0 / self.tc[:, s], -1.0 / self.tc[:, s]]
        return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(self.n, self.n))


def dense_central_differences(fun, x0, steps) -> np.ndarray:
    """The dense reference: one column at a time, as linearize_fmu does."""
    n = len(x0)
    cols = []
    for j in range(n):
        e = np.zeros(n)
        e[j] = steps[j]
        cols.append((fun(x0 + e) - fun(x0 - e)) / (2 * steps[j]))
    return np.column_stack(cols)


def synthetic_row(size: int, dense_max: int) -> dict:
    grid = SyntheticGrid(max(2, int(round(size / 6))))
    n = grid.n
    row = {"n": n}
    steps = 1e-6 * np.maximum(np.abs(grid.x0), 1.0)
    a_exact = grid.jac(grid.x0)
    pattern = a_exact != 0
    cj, row["lin_colored"] = timed(colored_jacobian, grid.f, grid.x0, pattern, steps)
    row["groups"] = cj.n_groups
    row["lin_err"] = float(abs(cj.jac - a_exact).max() / abs(a_exact).max())
    a = a_exact
    be, row["eig_band"] = timed(band_eigs, a, BAND, ZETA)
    row["band_modes"] = len(be.eigenvalues)
    d = np.zeros((1, 1))
    low, row["bt_lowrank"] = timed(lowrank_balanced_truncation, (a, grid.b, grid.c, d), ORDER)
    row["lowrank_rank"] = (low.controllability.z.shape[1], low.observability.z.shape[1])
    if size <= dense_max:
        jd, row["lin_dense"] = timed(dense_central_differences, grid.f, grid.x0, steps)
        row["lin_dense_err"] = float(np.max(np.abs(jd - a_exact.toarray())) / abs(a_exact).max())
        ad = a.toarray()
        (lam, _, _), row["eig_dense"] = timed(eigen_decomposition, ad)
        row["eig_counts"] = band_agreement(lam, be.eigenvalues)
        dense, row["bt_dense"] = timed(balanced_truncation, ct.ss(ad, grid.b, grid.c, d), ORDER)
        row["hsv_agree"] = hsv_agreement(dense.hsv, low.hsv)
    return row


STAGES = (("linearization", "lin_dense", "lin_colored", "dense FD", "colored"),
          ("eigen-analysis", "eig_dense", "eig_band", "dense eig", "band"),
          (f"balanced truncation to {ORDER}", "bt_dense", "bt_lowrank", "SLICOT", "low-rank"))


def growth_exponent(ns, ts) -> float:
    """p of t ~ n^p, least squares on log-log axes (nan with fewer than two points)."""
    pts = [(n, t) for n, t in zip(ns, ts) if t is not None and t > 0]
    if len(pts) < 2:
        return float("nan")
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def print_synthetic(rows: list[dict]) -> None:
    print("synthetic sparse grids (6 states per machine; ratio = dense / scalable; '-' above --dense-max)")
    for title, kd, ks, ld, ls in STAGES:
        print(f"  {title}:")
        for r in rows:
            td, tsc = r.get(kd), r[ks]
            extra = ""
            if kd == "lin_dense":
                extra = f"{r['groups']} groups, error {r['lin_err']:.1e}"
            elif kd == "eig_dense":
                c = r.get("eig_counts")
                extra = f"{r['band_modes']} band modes" + (f" (dense: {c[0]}, agree to {c[2]:.1e})" if c else "")
            else:
                extra = f"ranks {r['lowrank_rank'][0]}/{r['lowrank_rank'][1]}" + (
                    f", HSVs agree to {r['hsv_agree']:.1e}" if "hsv_agree" in r else "")
            dense = f"{td:8.3f} s" if td is not None else "       - "
            ratio = f"{td / tsc:7.2f}" if td is not None else "      -"
            print(f"    n = {r['n']:5d}: {ld:>9} {dense}   {ls:>8} {tsc:8.3f} s   ratio {ratio}   {extra}")
        ns = [r["n"] for r in rows]
        pd = growth_exponent(ns, [r.get(kd) for r in rows])
        ps = growth_exponent(ns, [r[ks] for r in rows])
        print(f"    growth exponent p (time ~ n^p): {ld} {pd:.2f}, {ls} {ps:.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)),
                    help="synthetic grid sizes, states, comma-separated (default %(default)s)")
    ap.add_argument("--dense-max", type=int, default=2000,
                    help="largest synthetic size the dense stages run on (default %(default)s)")
    ap.add_argument("--no-grids", action="store_true", help="skip the grid cases (FMU rows)")
    ap.add_argument("--no-andes", "--no-imported", dest="no_andes", action="store_true",
                    help="skip ANDES' PFlow, EIG and TDS beside the imported grids")
    ap.add_argument("--no-cold-compile", action="store_true",
                    help="skip timing the C compiler on an empty binary cache")
    ap.add_argument("--repeat", type=int, default=3,
                    help="grid-case stages: least time of N runs (default %(default)s)")
    ap.add_argument("--blas-threads", choices=("1", "default"), default="1",
                    help="OpenBLAS threads for every stage (default %(default)s)")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    print(f"bench/scaling.py: load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores, "
          f"BLAS threads: {args.blas_threads}", flush=True)
    ctx = single_blas_thread() if args.blas_threads == "1" else contextlib.nullcontext()
    with ctx:
        if not args.no_grids:
            compile_model()   # the compiled binary is cached; do not time the compiler
            rows = []
            with tempfile.TemporaryDirectory(prefix="interarea-bench-scaling-") as tmp:
                for case in GRID_CASES:
                    rows.append(grid_row(case, Path(tmp), args.repeat, peers=not args.no_andes))
                    print(f"  ({case.name} done)", flush=True)
                largest = max(zip(rows, GRID_CASES), key=lambda rc: rc[0]["states"])[1]
                pipe = pipeline(largest, Path(tmp), cold_compile=not args.no_cold_compile)
            print_grid_rows(rows)
            print_grid_exponents(rows)
            print_pipeline(pipe)
            print(f"  (load average {os.getloadavg()[0]:.2f} after the grid cases)", flush=True)
        syn = []
        for size in sizes:
            syn.append(synthetic_row(size, args.dense_max))
            print(f"  (synthetic n = {syn[-1]['n']} done)", flush=True)
        if syn:
            print_synthetic(syn)
    print(f"bench/scaling.py: load average {os.getloadavg()[0]:.2f} at the end", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
