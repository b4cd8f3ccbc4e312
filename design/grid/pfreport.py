"""Readable summary and JSON record of a solved power flow.

A case without FACTS devices or dispatch (an imported one) reports the devices
it has, and its area 1 -> area 2 interchange under its own area names.
"""

from __future__ import annotations

import numpy as np

from interarea.design.grid.powerflow import PowerFlowResult

#: The three NETS-NYPS ties, as (NETS end, NYPS end) bus pairs.
NETS_NYPS_TIES = ((2, 1), (27, 1), (8, 9))


def tie_flows_mw(res: PowerFlowResult) -> dict[str, float]:
    """Active power on each NETS-NYPS tie circuit, measured at its NETS end (MW), by label."""
    out: dict[str, float] = {}
    mva = res.case.base_mva
    for k, i in enumerate(res.branch_index):
        br = res.case.branches[i]
        areas = (res.case.area_of(br.from_bus), res.case.area_of(br.to_bus))
        if areas == (1, 2):
            out[br.label] = float(res.s_from[k].real * mva)
        elif areas == (2, 1):
            out[br.label] = float(res.s_to[k].real * mva)
    return out


def to_json(res: PowerFlowResult) -> dict:
    """The JSON record of ``interarea powerflow --json`` (MW, MVAr, degrees, pu voltages)."""
    case = res.case
    mva = case.base_mva
    buses = [{"bus": b.number, "area": b.area, "type": b.type,
              "v_pu": float(res.vm[i]), "angle_deg": float(res.va_deg[i]),
              "p_gen_mw": float(res.p_gen[i] * mva), "q_gen_mvar": float(res.q_gen[i] * mva),
              "p_load_mw": b.p_load_pu * mva, "q_load_mvar": b.q_load_pu * mva}
             for i, b in enumerate(case.buses)]
    branches = []
    for k, i in enumerate(res.branch_index):
        br = case.branches[i]
        branches.append({"from": br.from_bus, "to": br.to_bus, "circuit": br.circuit,
                         "name": br.name,
                         "p_from_mw": float(res.s_from[k].real * mva),
                         "q_from_mvar": float(res.s_from[k].imag * mva),
                         "p_to_mw": float(res.s_to[k].real * mva),
                         "q_to_mvar": float(res.s_to[k].imag * mva)})
    areas = []
    flows = res.area_flows_pu()
    for a, name in sorted(case.areas.items()):
        idx = [i for i, b in enumerate(case.buses) if b.area == a]
        exports = {case.areas[b]: float(v * mva) for (x, b), v in sorted(flows.items()) if x == a}
        areas.append({"area": a, "name": name,
                      "generation_mw": float(np.sum(res.p_gen[idx]) * mva),
                      "load_mw": float(sum(case.buses[i].p_load_pu for i in idx) * mva),
                      "net_export_mw": float(sum(v for (x, _), v in flows.items() if x == a) * mva),
                      "exports_mw": exports})
    out_of_service = [case.branches[i].label for i in range(len(case.branches))
                      if not case.branches[i].in_service]
    return {
        "case": case.name,
        "case_sha256": case.sha256,
        "notes": case.notes,
        "buses": buses,
        "branches": branches,
        "out_of_service": out_of_service,
        "ties_mw": tie_flows_mw(res),
        "nets_to_nyps_mw": res.nets_to_nyps_mw,
        "areas": areas,
        "devices": _devices(res),
        "targets_mw": res.targets,
        "dispatch_scale": res.dispatch_scale,
        "iterations": res.iterations,
        "outer_iterations": res.outer_iterations,
        "max_mismatch_pu": res.max_mismatch_pu,
    }


def _devices(res: PowerFlowResult) -> dict:
    """The operating point of each FACTS device the case has."""
    case, mva = res.case, res.case.base_mva
    out = {}
    for name, setting in (("csc", "kc"), ("cps", "phi_deg")):   # the two branch devices, alike
        d = getattr(case, name)
        if d is not None:
            out[name] = {"branch": f"{d.from_bus}-{d.to_bus}", setting: getattr(res.devices, setting),
                         "p_mw": float(res.branch_flow(d.from_bus, d.to_bus, d.circuit).real * mva)}
    if case.svc is not None:
        out["svc"] = {"bus": case.svc.bus, "q_mvar": res.devices.svc_q_mvar, "b_pu": res.svc_b_pu,
                      "v_pu": float(res.vm[case.bus_index()[case.svc.bus]])}
    return {k: out[k] for k in ("csc", "svc", "cps") if k in out}


def summary_text(res: PowerFlowResult) -> str:
    """Human summary: ties, area interchanges, devices, voltage range, convergence."""
    case = res.case
    rec = to_json(res)
    lines = [f"Power flow: {case.name}"]
    if case.notes:
        lines.append("  " + "; ".join(case.notes))
    lines.append(f"  converged in {res.iterations} Newton iterations, largest mismatch "
                 f"{res.max_mismatch_pu:.1e} pu")
    if res.targets:
        lines.append(f"  targets {res.targets} met in {res.outer_iterations} outer iterations")
    if case.dispatch_buses:
        lines.append(f"  dispatch scale on G1..G9 (buses {case.dispatch_buses[0]}..{case.dispatch_buses[-1]}): "
                     f"{res.dispatch_scale:.6f}")
    lines.append("")
    a1, a2 = case.areas.get(1, "area 1"), case.areas.get(2, "area 2")
    lines.append(f"{a1} -> {a2} interchange: {res.nets_to_nyps_mw:9.2f} MW (measured at the {a1} ends)")
    for label, mw in rec["ties_mw"].items():
        lines.append(f"  tie {label:<8} {mw:9.2f} MW")
    lines.append("")
    lines.append("Area interchange (MW leaving the row area towards the column area, at the row end):")
    names = [case.areas[a] for a in sorted(case.areas)]
    lines.append("  " + " " * 8 + "".join(f"{n:>10}" for n in names))
    flows = res.area_flows_pu()
    for a in sorted(case.areas):
        row = ""
        for b in sorted(case.areas):
            v = flows.get((a, b))
            row += f"{'':>10}" if v is None else f"{v * case.base_mva:10.1f}"
        lines.append(f"  {case.areas[a]:<8}{row}")
    lines.append("")
    d = rec["devices"]
    if "csc" in d:
        lines.append(f"CSC on {d['csc']['branch']}: kc = {d['csc']['kc']:.4f}, P = {d['csc']['p_mw']:.1f} MW")
    if "svc" in d:
        lines.append(f"SVC at bus {d['svc']['bus']}: Q = {d['svc']['q_mvar']:.1f} MVAr, "
                     f"B = {d['svc']['b_pu']:.4f} pu at V = {d['svc']['v_pu']:.4f} pu")
    if "cps" in d:
        lines.append(f"CPS on {d['cps']['branch']}: phi = {d['cps']['phi_deg']:.2f} deg, "
                     f"P = {d['cps']['p_mw']:.1f} MW")
    i_lo, i_hi = int(np.argmin(res.vm)), int(np.argmax(res.vm))
    lines.append(f"Voltage range: {res.vm[i_lo]:.4f} pu (bus {case.buses[i_lo].number}) to "
                 f"{res.vm[i_hi]:.4f} pu (bus {case.buses[i_hi].number})")
    if rec["out_of_service"]:
        lines.append("Out of service: " + ", ".join(rec["out_of_service"]))
    return "\n".join(lines)
