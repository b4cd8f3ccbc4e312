"""Benchmark: this project's Newton-Raphson power flow against PYPOWER's runpf.

Both solve the same 68-bus case with the same FACTS settings (CSC as reduced
reactance, CPS as phase shift, SVC as fixed injection), from the same flat
start, to a comparable tolerance (1e-10 pu here, 1e-12 pu for PYPOWER), in one run; both
times include building the admittance matrix. Prints the median time of each
and their ratio, and the 700 MW dispatch (an outer Newton loop over power
flows) for reference.

    .venv/bin/python bench/powerflow.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from pypower.api import runpf

from interarea.design.grid.case import load_case
from interarea.design.grid.casegen import DEFAULT_CASE
from interarea.design.grid.powerflow import FlowTargets, solve_operating_point, solve_power_flow

from pypower_oracle import PYPOWER_OPTIONS, pypower_case


def median_time(fn, repeat: int) -> float:
    fn()  # warm-up (imports, caches)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=30, help="timed repetitions (median reported)")
    args = ap.parse_args()
    case = load_case()
    ours = median_time(lambda: solve_power_flow(case), args.repeat)
    ppc, _ = pypower_case(DEFAULT_CASE)  # built once: the timing compares the solvers
    peer = median_time(lambda: runpf(ppc, PYPOWER_OPTIONS), args.repeat)
    dispatch = median_time(lambda: solve_operating_point(case, FlowTargets(tie_flow_mw=700.0)),
                           max(3, args.repeat // 5))
    print("power flow, 68-bus case with CSC/SVC/CPS (median of %d)" % args.repeat)
    print(f"  interarea NR (scipy.sparse):  {ours * 1e3:8.2f} ms")
    print(f"  PYPOWER runpf (NR):           {peer * 1e3:8.2f} ms")
    print(f"  ratio PYPOWER / interarea:    {peer / ours:8.2f}")
    print(f"  700 MW tie-flow dispatch:     {dispatch * 1e3:8.2f} ms (outer Newton over NR solutions)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
