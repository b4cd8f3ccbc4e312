"""Benchmark: LMI H-infinity synthesis (interarea) against python-control's hinfsyn (SLICOT SB10AD).

Plant: a 10th-order SISO power-system-like plant (four lightly damped modes
at 0.25-0.8 Hz, two real poles), the size of the reduced plant of the
design, with the paper's weights (20)-(21): 15 states in the generalized
plant.

* The paper's problem is singular (W2 strictly proper, D12 = 0), which the
  Riccati solver does not accept (SB10AD's assumption A2; in a trial run it
  did not return within 10 minutes), so the peer comparison is made on the
  regular neighbour W2 + 1e-3 (a feedthrough on the control weight), solved
  by both in the same run. The paper's problem itself is timed for the LMI.
* Times are wall-clock medians of ``--repeat`` runs and include cvxpy's
  compilation, both LMI solves (gamma_opt and the controller at 1 % back-off)
  and the independent closed-loop check.
* ``--region`` adds a min_damping = 0.1 synthesis (a 60x60 sector LMI; tens
  of seconds).

    .venv/bin/python bench/hinf.py [--repeat N] [--region]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import control as ct

from interarea.design.synthesis.lmi_hinf import lmi_hinf
from interarea.design.synthesis.mixsens import mixsens_plant, modal_plant, paper_weights


def plant():
    return modal_plant([(0.25, 0.03, 0.5 + 0.2j), (0.5, 0.05, -0.3 + 0.4j),
                        (0.65, 0.04, 0.2 - 0.1j), (0.8, 0.08, 0.3j)],
                       real_poles=[(-2.0, 1.0), (-20.0, 5.0)])


def timed(fn, repeat):
    out, times = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="timed repetitions (median reported)")
    ap.add_argument("--region", action="store_true", help="also time a min_damping = 0.1 synthesis")
    args = ap.parse_args()
    warnings.simplefilter("ignore", FutureWarning)
    G = plant()
    W1, W2 = paper_weights()
    paper = mixsens_plant(G, W1, W2)
    regular = mixsens_plant(G, W1, W2 + 1e-3)

    lmi_hinf(regular)  # warm-up (imports, cvxpy caches)
    r_reg, t_lmi = timed(lambda: lmi_hinf(regular), args.repeat)
    (K, _, g_ric, _), t_ric = timed(lambda: ct.hinfsyn(regular.P, 1, 1), args.repeat)
    n_ric = ct.linfnorm(regular.P.lft(K, 1, 1))[0]
    r_pap, t_pap = timed(lambda: lmi_hinf(paper), args.repeat)

    print(f"H-infinity synthesis, 10th-order plant + paper's weights ({paper.P.nstates} states), "
          f"median of {args.repeat}")
    print("  regular problem (W2 + 1e-3):")
    print(f"    interarea LMI:  {t_lmi:7.2f} s   gamma_opt {r_reg.gamma_opt:.5f}, "
          f"controller at {r_reg.gamma_requested:.5f}, achieved {r_reg.hinf_norm:.5f}")
    print(f"    hinfsyn SB10AD: {t_ric:7.2f} s   gamma {g_ric:.5f}, achieved {n_ric:.5f}")
    print(f"    ratio LMI / Riccati time: {t_lmi / t_ric:.2f}   gamma_opt LMI / Riccati: "
          f"{r_reg.gamma_opt / g_ric:.5f}")
    print("  the paper's problem (W2 strictly proper, D12 = 0; no Riccati peer):")
    print(f"    interarea LMI:  {t_pap:7.2f} s   gamma_opt {r_pap.gamma_opt:.5f}, achieved "
          f"{r_pap.hinf_norm:.5f}, controller |poles| <= {r_pap.controller_pole_range[1]:.3g} rad/s")
    if args.region:
        r, t = timed(lambda: lmi_hinf(paper, min_damping=0.1), 1)
        print(f"    with min_damping = 0.1: {t:7.2f} s   gamma_opt {r.gamma_opt:.5f}, achieved "
              f"{r.hinf_norm:.5f}, closed-loop min damping {r.min_damping:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
