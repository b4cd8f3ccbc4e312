"""Benchmark: how the design path's cost grows with the grid (issue 17), the scalable stages against the dense ones.

Two parts, in one run:

* **grid cases** (one row each; the 68-bus NETS-NYPS case now, others are
  rows of ``GRID_CASES`` when their case files exist): the plant's states,
  the FMU's wall time per simulated second (Co-Simulation, 10 ms
  communication steps), and each stage of the design path, the dense
  reference against the scalable alternative on the same model:
  linearization (central differences column by column, ``linearize_fmu``,
  against colored columns, ``linearize_fmu_colored``, with the pattern of
  the dense run), eigen-analysis (dense ``eig`` with left vectors, as
  ``modal.py`` does, against ``band_eigs`` in 0.1-2 Hz), balanced truncation
  of the design's first channel to order 10 (SLICOT AB09MD through
  ``reduction.py``, and python-control's ``balred``, against
  ``lowrank_balanced_truncation``), with the agreement of each pair;
* **imported grids, ANDES beside them** (``IMPORTED_CASES``: the NPCC 140-bus case of
  ``interarea case-import``): the project's power flow on the imported case against
  ANDES' PFlow on the source files, and ANDES' own EIG and 5 s TDS with its state
  count -- the peer's times the plant's rows will stand beside once the C plant has
  the case's models (GENROU, GENCLS, IEEEX1, TGOV1); until then the row says so;
* **synthetic sparse grids** of growing size (a ring-with-chords network of
  swing machines, each with a four-state local loop, ``6 n_mach`` states):
  the same three stages dense against scalable, and per stage the growth
  exponent ``p`` of ``time ~ n^p`` fitted by least squares on log-log axes.
  The dense stages stop at ``--dense-max`` states (their cost grows as n^3).

Prints tables and ratios (dense / scalable: above 1 the scalable stage is faster). The grid
stages are the least time of ``--repeat`` runs, the synthetic ones single runs.
BLAS runs on one thread unless ``--blas-threads default`` (the 68-bus stages
are small dense problems, where OpenBLAS threads only spin on a shared machine).

    .venv/bin/python bench/scaling.py
    .venv/bin/python bench/scaling.py --sizes 200,500,1000 --dense-max 1000
"""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np
import scipy.sparse as sp

from interarea.core.blas import single_blas_thread
from interarea.design.grid.case import load_case
from interarea.design.grid.powerflow import FlowTargets, solve_operating_point, solve_power_flow
from interarea.design.linear.band_eigs import band_eigs
from interarea.design.linear.coloring import colored_jacobian, fmu_jacobian_pattern, linearize_fmu_colored
from interarea.design.linear.linearize import linearize_fmu, relative_angle_model
from interarea.design.linear.lowrank_bt import lowrank_balanced_truncation
from interarea.design.linear.modal import eigen_decomposition
from interarea.design.linear.plant import PAPER_SIGNALS
from interarea.design.linear.reduction import balanced_truncation
from interarea.plant_fmu.builder import build_fmu, compile_model
from interarea.plant_fmu.instance import FmuInstance

ORDER = 10
BAND = (0.1, 2.0)
ZETA = (-0.2, 0.5)
SIZES = (200, 500, 1000, 2000, 4000)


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


# ---------------------------------------------------------------------------------------------
# Grid cases


@dataclass
class GridCase:
    """A grid of the project as an FMU: how to build it and the channel the design reduces first."""

    name: str
    build: object            # build(tmp: Path) -> (fmu path, outputs, reference machine)
    channel: tuple           # (input, output) of the design's first plant


def _build_68bus(tmp: Path):
    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    return build_fmu(op, tmp / "NetsNyps68.fmu"), list(PAPER_SIGNALS.values()), "G13"


#: One row per grid. The IEEE 39-bus and NPCC 140-bus cases become rows here once their case
#: files can be built into an FMU (the PSS/E importer); nothing below depends on which grid it is.
GRID_CASES = [
    GridCase("68-bus NETS-NYPS, 700 MW", _build_68bus, ("csc.u_ss", "line_50_51.P")),
]


@dataclass
class ImportedCase:
    """A case imported from PSS/E, and the source files ANDES reads for the peer's times."""

    name: str
    case_file: str           # in design/grid/cases/
    raw: str                 # ANDES' case library paths (andes.utils.paths.get_case)
    dyr: str


IMPORTED_CASES = [ImportedCase("NPCC 140-bus", "npcc_140.toml", "npcc/npcc.raw", "npcc/npcc_full.dyr")]


def imported_row(case: ImportedCase, repeat: int) -> dict:
    """The project's power flow on the imported case, and ANDES' PFlow, EIG and TDS on its source files."""
    import andes
    from andes.utils.paths import get_case

    from interarea.design.grid.casegen import CASES_DIR

    andes.config_logger(stream_level=40)
    ours = load_case(CASES_DIR / case.case_file)
    row = {"case": case.name, "buses": len(ours.buses), "machines": len(ours.machines)}
    _, row["pf_ours"] = timed(solve_power_flow, ours, repeat=repeat)

    def andes_system():
        return andes.load(get_case(case.raw), addfile=get_case(case.dyr), no_output=True, default_config=True)

    ss = andes_system()                       # the first load generates ANDES' code: not timed
    row["andes_load"] = timed(andes_system)[1]
    _, row["pf_andes"] = timed(ss.PFlow.run)
    _, row["eig_andes"] = timed(ss.EIG.run)
    row["states_andes"] = int(ss.dae.n)
    ss = andes_system()
    ss.PFlow.run()
    ss.TDS.config.tf = 5.0
    ss.TDS.config.no_tqdm = 1
    _, row["tds_andes"] = timed(ss.TDS.run)
    return row


def print_imported_rows(rows: list[dict]) -> None:
    print("imported grids: the project's stages so far, ANDES (the peer) on the same source files")
    for r in rows:
        print(f"  {r['case']}: {r['buses']} buses, {r['machines']} machines; ANDES: {r['states_andes']} states")
        print(f"    power flow:                   ours    {r['pf_ours']:.3f} s   ANDES PFlow {r['pf_andes']:.3f} s"
              f"   ratio {r['pf_andes'] / r['pf_ours']:5.2f}   (ANDES' load and setup {r['andes_load']:.2f} s)")
        print(f"    eigen-analysis:               ours        -     ANDES EIG   {r['eig_andes']:.3f} s")
        print(f"    time-domain, 5 s:             ours        -     ANDES TDS   {r['tds_andes']:.3f} s")
        print("    (the plant FMU, linearization, eigen-analysis and reduction of this case wait for the C "
              "plant's GENROU, GENCLS, IEEEX1 and TGOV1)")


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


def grid_row(case: GridCase, tmp: Path, repeat: int) -> dict:
    fmu, outputs, ref = case.build(tmp)
    row = {"case": case.name, "fmu_s_per_s": min(fmu_seconds_per_simulated_second(fmu) for _ in range(repeat))}
    dense_lin, row["lin_dense"] = timed(linearize_fmu, fmu, outputs, repeat=repeat)
    pattern = fmu_jacobian_pattern(dense_lin)
    (col_lin, cj), row["lin_colored"] = timed(linearize_fmu_colored, fmu, outputs, pattern=pattern, repeat=repeat)
    row["states"] = dense_lin.n_states
    row["density"] = pattern.nnz / np.prod(pattern.shape)
    row["groups"] = cj.n_groups
    m = len(dense_lin.input_names)
    row["evals"] = (4 * (dense_lin.n_states + m), 2 * cj.evaluations + 4 * m)   # both step sizes
    row["lin_agree"] = float(np.max(np.abs(col_lin.a - dense_lin.a)) / np.max(np.abs(dense_lin.a)))
    lin = relative_angle_model(dense_lin, reference=ref)
    row["states_rel"] = lin.n_states
    (lam, _, _), row["eig_dense"] = timed(eigen_decomposition, lin.a, repeat=repeat)
    be, row["eig_band"] = timed(band_eigs, lin.a, BAND, ZETA, repeat=repeat)
    row["eig_counts"] = band_agreement(lam, be.eigenvalues)
    G = lin.state_space([case.channel[0]], [case.channel[1]])
    dense, row["bt_dense"] = timed(balanced_truncation, G, ORDER, repeat=repeat)
    _, row["bt_control"] = timed(ct.balred, G, ORDER, alpha=-1e-5, repeat=repeat)
    low, row["bt_lowrank"] = timed(lowrank_balanced_truncation, G, ORDER, repeat=repeat)
    row["hsv_agree"] = hsv_agreement(dense.hsv, low.hsv)
    row["bound"] = (dense.error_bound, low.error_bound)
    return row


def print_grid_rows(rows: list[dict]) -> None:
    print("grid cases: dense reference against the scalable stage, same model (ratio = dense / scalable)")
    for r in rows:
        n_dense, n_band, agree = r["eig_counts"]
        print(f"  {r['case']}: {r['states']} FMU states ({r['states_rel']} in relative angles)")
        print(f"    FMU, Co-Simulation at 10 ms:  {r['fmu_s_per_s'] * 1e3:8.2f} ms per simulated second "
              f"({1 / r['fmu_s_per_s']:.0f}x real time)")
        print(f"    linearization, step check:    dense {r['lin_dense']:7.3f} s   colored {r['lin_colored']:7.3f} s   "
              f"ratio {r['lin_dense'] / r['lin_colored']:5.2f}   ([A; C] {r['density']:.1%} structural nonzeros, "
              f"{r['groups']} groups for {r['states']} columns: {r['evals'][1]} FMU evaluations instead of "
              f"{r['evals'][0]}; A agrees to {r['lin_agree']:.1e})")
        print(f"    eigen-analysis:               dense {r['eig_dense']:7.3f} s   band    {r['eig_band']:7.3f} s   "
              f"ratio {r['eig_dense'] / r['eig_band']:5.2f}   ({n_band} of {n_dense} band modes, "
              f"largest difference {agree:.1e} relative)")
        print(f"    balanced truncation to {ORDER}:   dense {r['bt_dense']:7.3f} s   "
              f"low-rank {r['bt_lowrank']:6.3f} s   ratio {r['bt_dense'] / r['bt_lowrank']:5.2f}   "
              f"(python-control balred {r['bt_control']:.3f} s; HSVs agree to {r['hsv_agree']:.1e} of the "
              f"largest; bounds {r['bound'][0]:.5g} / {r['bound'][1]:.5g})")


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
    ap.add_argument("--no-imported", action="store_true",
                    help="skip the imported grids (the project's power flow and ANDES' PFlow, EIG and TDS)")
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
                    rows.append(grid_row(case, Path(tmp), args.repeat))
            print_grid_rows(rows)
        if not args.no_imported:
            print_imported_rows([imported_row(c, args.repeat) for c in IMPORTED_CASES])
        syn = []
        for size in sizes:
            syn.append(synthetic_row(size, args.dense_max))
            print(f"  (synthetic n = {syn[-1]['n']} done)", flush=True)
        print_synthetic(syn)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
