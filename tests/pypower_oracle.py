"""PYPOWER as an independent oracle for the power flow.

The PYPOWER case is built from the raw TOML of the case file (not through
``interarea.design.grid.case``), with the FACTS devices written the way a
conventional power-flow program takes them: the CSC as the reduced series
reactance x (1 - kc), the CPS as a phase-shifting branch (MATPOWER's SHIFT at
the from end), the SVC as a fixed reactive injection (a negative reactive
load).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
from pypower.api import ppoption, runpf
from pypower.idx_brch import BR_B, BR_R, BR_STATUS, BR_X, F_BUS, PF, PT, QF, QT, SHIFT, T_BUS, TAP
from pypower.idx_bus import BS, BUS_I, BUS_TYPE, GS, PD, QD, VA, VM
from pypower.idx_gen import GEN_BUS, GEN_STATUS, PG, QG, QMAX, QMIN, VG

_TYPES = {"PQ": 1, "PV": 2, "slack": 3}


def pypower_case(case_path: Path, *, gen_scale: float = 1.0, kc: float | None = None,
                 phi_deg: float | None = None, svc_q_mvar: float | None = None,
                 out_of_service: tuple[tuple[int, int, int], ...] = ()) -> tuple[dict, list]:
    """PYPOWER case dict for the TOML case, and the raw branch rows in the same order."""
    doc = tomllib.loads(Path(case_path).read_text())
    base = doc["base_mva"]
    facts = doc["facts"]
    kc = facts["csc"]["kc"] if kc is None else kc
    phi = facts["cps"]["phi_deg"] if phi_deg is None else phi_deg
    qsvc = facts["svc"]["q_mvar"] if svc_q_mvar is None else svc_q_mvar
    scaled = set(doc["dispatch"]["scaled_generator_buses"])

    bus_rows, gen_rows = [], []
    for b in doc["bus"]:
        row = np.zeros(13)
        row[BUS_I] = b["bus"]
        row[BUS_TYPE] = _TYPES[b["type"]]
        row[PD] = b["p_load_pu"] * base
        row[QD] = b["q_load_pu"] * base - (qsvc if b["bus"] == facts["svc"]["bus"] else 0.0)
        row[GS] = b["g_shunt_pu"] * base
        row[BS] = b["b_shunt_pu"] * base
        row[VM] = b["v_pu"]
        row[VA] = b["angle_deg"]
        row[6] = b["area"]
        row[9] = 345.0
        row[10] = 1
        row[11] = 1.5
        row[12] = 0.5
        bus_rows.append(row)
        if b["type"] != "PQ":
            g = np.zeros(21)
            g[GEN_BUS] = b["bus"]
            g[PG] = b["p_gen_pu"] * base * (gen_scale if b["bus"] in scaled else 1.0)
            g[QG] = b["q_gen_pu"] * base
            g[QMAX] = 1e5
            g[QMIN] = -1e5
            g[VG] = b["v_pu"]
            g[6] = base
            g[GEN_STATUS] = 1
            g[8] = 1e5
            gen_rows.append(g)

    br_rows = []
    csc = facts["csc"]
    cps = facts["cps"]
    for br in doc["branch"]:
        row = np.zeros(13)
        row[F_BUS], row[T_BUS] = br["from"], br["to"]
        row[BR_R], row[BR_X], row[BR_B] = br["r_pu"], br["x_pu"], br["b_pu"]
        row[TAP] = br["tap"]
        row[SHIFT] = br["shift_deg"]
        key = (br["from"], br["to"], br["circuit"])
        if key == (csc["from"], csc["to"], csc["circuit"]):
            row[BR_X] = br["x_pu"] * (1.0 - kc)
        if key == (cps["from"], cps["to"], cps["circuit"]):
            row[SHIFT] = br["shift_deg"] + phi
        row[BR_STATUS] = 0 if key in out_of_service else 1
        row[11], row[12] = -360, 360
        br_rows.append(row)

    ppc = {"version": "2", "baseMVA": base, "bus": np.array(bus_rows),
           "gen": np.array(gen_rows), "branch": np.array(br_rows)}
    return ppc, doc["branch"]


PYPOWER_OPTIONS = ppoption(PF_TOL=1e-12, PF_MAX_IT=30, VERBOSE=0, OUT_ALL=0)


def pypower_solve(case_path: Path, **kwargs) -> dict:
    """Solve the case with PYPOWER; return V (pu), angles (deg) and branch flows (MW) by bus/branch.

    Keyword arguments are those of :func:`pypower_case`.
    """
    ppc, raw_branches = pypower_case(case_path, **kwargs)
    res, ok = runpf(ppc, PYPOWER_OPTIONS)
    if not ok:
        raise RuntimeError("PYPOWER did not converge")
    buses = {int(r[BUS_I]): (r[VM], r[VA]) for r in res["bus"]}
    flows = {}
    for r, src in zip(res["branch"], raw_branches):
        flows[(src["from"], src["to"], src["circuit"])] = (r[PF], r[QF], r[PT], r[QT])
    return {"buses": buses, "flows": flows}
