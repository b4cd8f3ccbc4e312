"""Benchmark: ``interarea evaluate`` on the paper's Tables V-VII (issue 7: within 3 minutes here).

Times, in one run:

* the whole evaluation of a controller file (the design's output when it
  exists, else the committed design) on all 11 rows: power flow, FMU
  build, linearization (both steps), modal analysis, continuation of the
  four inter-area modes and the common-speed mode into the closed loop;
* the continuation alone on the 700 MW row against a peer on the same
  matrices: brute-force tracking with 1000 uniform steps and plain
  nearest-neighbour matching (what one would write without step control),
  and the two results' agreement.

    .venv/bin/python bench/evaluate.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from interarea.controllers.spec import load_controller_file
from interarea.core.blas import single_blas_thread
from interarea.design.linear.closedloop import close_loops
from interarea.design.linear.continuation import track_eigenvalues
from interarea.design.linear.plant import linear_plant, modes_of
from interarea.design.robustness.evaluate import EXTRA_OUTPUTS, evaluate, loop_controllers, operating_point_of
from interarea.design.robustness.paper_tables import ALL_ROWS, TABLE_V

GOAL_S = 180.0
#: The design's controllers: a fresh `interarea design`, else the committed design.
DESIGNS = (Path("out/design/controllers.yaml"), Path(__file__).resolve().parents[1] / "docs/design/controllers.yaml")


def main() -> int:
    cfile = load_controller_file(next((p for p in DESIGNS if p.is_file()), None))
    print(f"controllers: {cfile.path}{' (PLACEHOLDER)' if cfile.is_placeholder else ''}")
    t0 = time.perf_counter()
    ev = evaluate(cfile, ALL_ROWS)
    total = time.perf_counter() - t0
    per = [r.seconds for r in ev.rows]
    print(f"evaluate, {len(ev.rows)} rows: {total:.1f} s (per row {min(per):.2f}-{max(per):.2f} s); "
          f"goal {GOAL_S:g} s: {'met' if total < GOAL_S else 'NOT met'} ({total / GOAL_S:.2f} of it)")

    ctrls = loop_controllers(cfile)
    op = operating_point_of(TABLE_V[2])
    with single_blas_thread():
        lin = linear_plant(op, list(dict.fromkeys([s for s, _ in ctrls.values()] + list(EXTRA_OUTPUTS))))
        start = np.array([m.eigenvalue for m in modes_of(lin, op.case).inter_area_modes()])

        def a_of_k(k):
            return close_loops(lin, {d: (s, c.scaled(k)) for d, (s, c) in ctrls.items()}).a

        t0 = time.perf_counter()
        tr = track_eigenvalues(a_of_k, start)
        t_ours = time.perf_counter() - t0
        t0 = time.perf_counter()
        cur = start.copy()
        for k in np.linspace(0.0, 1.0, 1001)[1:]:
            ev1 = np.linalg.eigvals(a_of_k(k))
            cur = np.array([ev1[np.argmin(np.abs(ev1 - lam))] for lam in cur])
        t_peer = time.perf_counter() - t0
    agree = float(np.max(np.abs(tr.end - cur)))
    print(f"continuation, 700 MW row: {t_ours:.3f} s ({tr.steps} steps) vs brute force 1000 uniform steps "
          f"{t_peer:.3f} s: {t_peer / t_ours:.1f}x faster; largest difference {agree:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
