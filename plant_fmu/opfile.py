"""The operating point the builder writes into the FMU (``resources/operating_point.txt``).

One record a line, fields separated by blanks, every real printed with 17
significant digits (``repr``) so that the C reader (``src/opdata.c``) gets
the same doubles back. Indices are 0-based rows of the case's tables. All
impedances are per unit on the system base; machine data is converted here
from each machine's own base (x * S_sys/S_mach, H * S_mach/S_sys).

Records::

    interarea-operating-point 3
    guid {...}                       the FMU's GUID (checked at instantiation)
    base_mva B / frequency_hz F / step_size H
    counts nbus nbranch nmachine nexciter npss ngovernor
    ref_machine g                    machine whose angle is the reference (at the slack bus)
    bus i number area Vre Vim gsh bsh P_load Q_load pz pi pp qz qi qp
    branch k f t circuit r x b tap shift_rad in_service name
    machine g number bus model xl ra xd x'd x''d T'd0 T''d0 xq x'q x''q T'q0 T''q0 H D S10 S12 P Q
                                     model: subtransient | genrou | gencls (GENCLS: x'd = x''d
                                     = its xd1, the others 0); P, Q: its own share of its bus's
                                     generation (pu), which the plant uses where machines share a bus
    exciter e machine dc1|static|ieeex1 T_R K_A T_A V_Rmax V_Rmin K_E T_E E1 S_E(E1) E2 S_E(E2) K_F T_F T_B T_C
    pss p machine K T_w T_n1 T_d1 T_n2 T_d2 v_max v_min
    governor t machine tgov1 R T1 V_max V_min T2 T3 D_t    (system base)
    csc branch kc0 T kc_min kc_max                          (each FACTS record only where the
    svc bus Q_pf_pu T_m K_r T_v1 T_v2 T_svc B_min B_max      case has the device)
    cps branch phi0_rad T phi_min_rad phi_max_rad sign
    motor enabled bus p_fraction loading r_s x_s x_m r_r x_r H     (motor base)
    state i name                     the modelDescription's continuous states, in order: the C
                                     model checks them against its own layout at instantiation
    end
"""

from __future__ import annotations

import math

from interarea.core.errors import UserError
from interarea.design.grid.case import machine_model
from interarea.design.grid.powerflow import PowerFlowResult

#: The exciter record's fields (dc1, static: the 68-bus case's names; T_B, T_C are IEEEX1's).
_EXCITER_FIELDS = ("T_R", "K_A", "T_A", "V_Rmax", "V_Rmin", "K_E", "T_E", "E_1", "S_E_E1", "E_2", "S_E_E2",
                   "K_F", "T_F", "T_B", "T_C")
#: The same fields from a PSS/E IEEEX1 row (its limits are multiples of the terminal voltage).
_IEEEX1_FIELDS = ("TR", "KA", "TA", "VRMAX", "VRMIN", "KE", "TE", "E1", "SE1", "E2", "SE2", "KF1", "TF1",
                  "TB", "TC")


def _f(x: float) -> str:
    return repr(float(x))


def machine_index(case, machine_number: int) -> int:
    """Row of a machine (by its number) in ``case.machines``."""
    for g, m in enumerate(case.machines):
        if m["machine"] == machine_number:
            return g
    raise KeyError(machine_number)


def reference_machine(case) -> int:
    """Row of the machine at the slack bus (G13 here): the angle reference."""
    slack = case.slack_bus().number
    return next(g for g, m in enumerate(case.machines) if m["bus"] == slack)


#: Version of the format (``src/opdata.c`` reads only this one). 2: the states by name. 3: machine
#: models and shares, IEEEX1, governors, optional FACTS devices.
FORMAT_VERSION = 3


def _machine_fields(m: dict, zf: float) -> list[float]:
    """The record's xl ... D S10 S12 of one machine, on the system base (``zf`` = S_sys / S_mach)."""
    model = machine_model(m)
    if model == "subtransient":
        return [m["x_l"] * zf, m["r_a"] * zf, m["x_d"] * zf, m["x_d_t"] * zf, m["x_d_st"] * zf,
                m["T_d0_t"], m["T_d0_st"], m["x_q"] * zf, m["x_q_t"] * zf, m["x_q_st"] * zf,
                m["T_q0_t"], m["T_q0_st"], m["H"] / zf, (m["d_0"] + m["d_1"]) / zf, 0.0, 0.0]
    if model == "genrou":  # x''q = x''d
        return [m["xl"] * zf, m["ra"] * zf, m["xd"] * zf, m["xd1"] * zf, m["xd2"] * zf,
                m["Td10"], m["Td20"], m["xq"] * zf, m["xq1"] * zf, m["xd2"] * zf,
                m["Tq10"], m["Tq20"], m["H"] / zf, m["D"] / zf, m["S10"], m["S12"]]
    # GENCLS: a voltage behind ra + j xd1
    return [0.0, m["ra"] * zf, 0.0, m["xd1"] * zf, m["xd1"] * zf, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, m["H"] / zf, m.get("D", 0.0) / zf, 0.0, 0.0]


def machine_shares(op: PowerFlowResult) -> list[tuple[float, float]]:
    """Each machine's (P, Q) share of its bus's solved generation (pu, system base).

    Alone on its bus a machine has the bus's. Machines sharing a bus keep their own scheduled
    P (``p_gen_pu``) and split the bus's solved Q in equal parts of its difference from their
    scheduled ``q_gen_pu`` (the RAW's QG): the split ANDES' power flow gives, whose Newton
    update for generators on one bus is the minimum-norm one. The slack bus's P difference is
    split the same way.
    """
    case = op.case
    idx = case.bus_index()
    at: dict[int, list[dict]] = {}
    for m in case.machines:
        at.setdefault(m["bus"], []).append(m)
    out = []
    for m in case.machines:
        i = idx[m["bus"]]
        group = at[m["bus"]]
        if len(group) == 1:
            out.append((float(op.p_gen[i]), float(op.q_gen[i])))
            continue
        missing = [k for k in ("p_gen_pu", "q_gen_pu") if any(k not in g for g in group)]
        if missing:
            raise UserError(f"bus {m['bus']} has {len(group)} machines; each needs {missing[0]} "
                            f"(its share of the bus's generation)")
        n = len(group)
        dp = (float(op.p_gen[i]) - sum(g["p_gen_pu"] for g in group)) / n
        dq = (float(op.q_gen[i]) - sum(g["q_gen_pu"] for g in group)) / n
        out.append((m["p_gen_pu"] + dp, m["q_gen_pu"] + dq))
    return out


def write_operating_point(op: PowerFlowResult, guid: str, step_size: float, state_names: list[str]) -> str:
    """Text of the operating-point resource for a solved power flow.

    Parameters
    ----------
    op : PowerFlowResult
        Solved operating point; its ``case`` carries outages, load model and motor.
    guid : str
        GUID of the FMU (also in modelDescription.xml).
    step_size : float
        Default co-simulation step (s).
    state_names : list of str
        The continuous states the modelDescription declares, in order; the C
        model checks its own layout against them by name at instantiation.
        Empty for the text the builder asks the model's state table from.

    Returns
    -------
    str
    """
    case = op.case
    idx = case.bus_index()
    sb = case.base_mva
    out = ["# interarea operating point: see plant_fmu/opfile.py for the format",
           f"interarea-operating-point {FORMAT_VERSION}", f"guid {guid}", f"base_mva {_f(sb)}",
           f"frequency_hz {_f(case.frequency_hz)}", f"step_size {_f(step_size)}",
           f"counts {len(case.buses)} {len(case.branches)} {len(case.machines)} {len(case.exciters)} "
           f"{len(case.pss)} {len(case.governors)}",
           f"ref_machine {reference_machine(case)}"]
    for i, b in enumerate(case.buses):
        v = complex(op.v[i])
        out.append(" ".join(["bus", str(i), str(b.number), str(b.area), _f(v.real), _f(v.imag),
                             _f(b.g_shunt_pu), _f(b.b_shunt_pu), _f(b.p_load_pu), _f(b.q_load_pu),
                             *map(_f, b.load_p_mix), *map(_f, b.load_q_mix)]))
    for k, br in enumerate(case.branches):
        out.append(" ".join(["branch", str(k), str(idx[br.from_bus]), str(idx[br.to_bus]), str(br.circuit),
                             _f(br.r_pu), _f(br.x_pu), _f(br.b_pu), _f(br.tap), _f(math.radians(br.shift_deg)),
                             "1" if br.in_service else "0", br.name]))
    for g, (m, (pg, qg)) in enumerate(zip(case.machines, machine_shares(op))):
        out.append(" ".join(["machine", str(g), str(m["machine"]), str(idx[m["bus"]]), machine_model(m),
                             *map(_f, _machine_fields(m, sb / m["base_mva"])), _f(pg), _f(qg)]))
    for e_i, e in enumerate(case.exciters):
        g = machine_index(case, e["machine"])
        keys = _IEEEX1_FIELDS if e["type"] == "ieeex1" else _EXCITER_FIELDS
        out.append(" ".join(["exciter", str(e_i), str(g), e["type"], *(_f(e.get(k, 0.0)) for k in keys)]))
    for p_i, p in enumerate(case.pss):
        g = machine_index(case, p["machine"])
        keys = ("gain", "T_w", "T_n1", "T_d1", "T_n2", "T_d2", "v_max", "v_min")
        out.append(" ".join(["pss", str(p_i), str(g), *(_f(p[k]) for k in keys)]))
    for t_i, t in enumerate(case.governors):
        g = machine_index(case, t["machine"])
        zf = sb / case.machines[g]["base_mva"]  # R on the system base: R zf; the powers / zf
        out.append(" ".join(["governor", str(t_i), str(g), t["type"], _f(t["R"] * zf), _f(t["T1"]),
                             _f(t["VMAX"] / zf), _f(t["VMIN"] / zf), _f(t["T2"]), _f(t["T3"]), _f(t["Dt"] / zf)]))
    c = case.csc
    if c is not None:
        out.append(" ".join(["csc", str(case.branch_index(c.from_bus, c.to_bus, c.circuit)), _f(op.devices.kc),
                             _f(c.T_csc), _f(c.kc_min), _f(c.kc_max)]))
    s = case.svc
    if s is not None:
        out.append(" ".join(["svc", str(idx[s.bus]), _f(op.devices.svc_q_mvar / sb), _f(s.T_m), _f(s.K_r),
                             _f(s.T_v1), _f(s.T_v2), _f(s.T_svc), _f(s.B_min), _f(s.B_max)]))
    p = case.cps
    if p is not None:
        cps_k = case.branch_index(p.from_bus, p.to_bus, p.circuit)
        sign = 1.0 if case.branches[cps_k].from_bus == p.from_bus else -1.0
        out.append(" ".join(["cps", str(cps_k), _f(math.radians(op.devices.phi_deg)), _f(p.T_cps),
                             _f(math.radians(p.phi_min_deg)), _f(math.radians(p.phi_max_deg)), _f(sign)]))
    mo = case.motor
    if mo is not None:
        out.append(" ".join(["motor", "1" if mo.enabled else "0", str(idx[mo.bus]), _f(mo.p_fraction),
                             _f(mo.loading), _f(mo.r_s), _f(mo.x_s), _f(mo.x_m), _f(mo.r_r), _f(mo.x_r), _f(mo.H)]))
    out += [f"state {i} {name}" for i, name in enumerate(state_names)]
    out.append("end")
    return "\n".join(out) + "\n"
