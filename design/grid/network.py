"""Network admittance model of a case, with the FACTS devices in it.

Branch model (the standard pi model with an off-nominal complex ratio at the
from end, as in PST and MATPOWER)::

    t   = tap * exp(j * shift)                  shift includes the CPS angle phi
    y_s = 1 / (r + j x_eff)                     x_eff = x (1 - kc) on the CSC branch
    [I_f]   [ (y_s + j b/2) / |t|^2    -y_s / conj(t) ] [V_f]
    [I_t] = [ -y_s / t                  y_s + j b/2   ] [V_t]

Bus shunts g + j b are added to the diagonal. The SVC is not part of this
matrix: in the power flow it is a fixed reactive injection, in the dynamic
model a controlled susceptance (the FMU adds it itself). A case without a
CSC or CPS (an imported one) has no branch that they change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from interarea.core.errors import UserError
from interarea.design.grid.case import Case


@dataclass
class DeviceSettings:
    """Steady-state settings of the FACTS devices used to build the network.

    Attributes
    ----------
    kc : float
        CSC degree of compensation (series reactance x (1 - kc)).
    phi_deg : float
        CPS phase-shift angle in degrees.
    svc_q_mvar : float
        SVC reactive injection in the power flow, MVAr.
    """

    kc: float
    phi_deg: float
    svc_q_mvar: float

    @classmethod
    def from_case(cls, case: Case) -> "DeviceSettings":
        """The case's own settings; a device the case lacks contributes nothing (0)."""
        return cls(kc=case.csc.kc if case.csc is not None else 0.0,
                   phi_deg=case.cps.phi_deg if case.cps is not None else 0.0,
                   svc_q_mvar=case.svc.q_mvar if case.svc is not None else 0.0)


@dataclass
class BranchAdmittances:
    """Per in-service branch: end buses (row indices) and the 2x2 admittances."""

    index: np.ndarray  # branch index in case.branches
    f: np.ndarray      # from-bus row
    t: np.ndarray      # to-bus row
    yff: np.ndarray
    yft: np.ndarray
    ytf: np.ndarray
    ytt: np.ndarray


def device_branch(case: Case, device: str) -> int | None:
    """Index in ``case.branches`` of the branch of the CSC (``"csc"``) or CPS (``"cps"``); None without one."""
    d = getattr(case, device)
    return None if d is None else case.branch_index(d.from_bus, d.to_bus, d.circuit)


def branch_admittances(case: Case, dev: DeviceSettings) -> BranchAdmittances:
    """Admittances of every in-service branch, with the CSC and CPS applied."""
    idx = case.bus_index()
    csc_i = device_branch(case, "csc")
    cps_i = device_branch(case, "cps")
    rows = [i for i, br in enumerate(case.branches) if br.in_service]
    n = len(rows)
    f = np.empty(n, dtype=int)
    t = np.empty(n, dtype=int)
    yff = np.empty(n, dtype=complex)
    yft = np.empty(n, dtype=complex)
    ytf = np.empty(n, dtype=complex)
    ytt = np.empty(n, dtype=complex)
    for k, i in enumerate(rows):
        br = case.branches[i]
        x = br.x_pu * (1.0 - dev.kc) if i == csc_i else br.x_pu
        shift = br.shift_deg + (dev.phi_deg if i == cps_i else 0.0)
        # The CPS sits at the from end of its branch in the case; if the case
        # lists the branch the other way round, the shift acts with its sign
        # reversed at the listed from end.
        if i == cps_i and br.from_bus != case.cps.from_bus:
            shift = br.shift_deg - dev.phi_deg
        ys = 1.0 / complex(br.r_pu, x)
        ratio = br.tap * np.exp(1j * np.deg2rad(shift))
        bc = 0.5j * br.b_pu
        f[k] = idx[br.from_bus]
        t[k] = idx[br.to_bus]
        yff[k] = (ys + bc) / abs(ratio) ** 2
        yft[k] = -ys / np.conj(ratio)
        ytf[k] = -ys / ratio
        ytt[k] = ys + bc
    return BranchAdmittances(np.array(rows, dtype=int), f, t, yff, yft, ytf, ytt)


def build_ybus(case: Case, dev: DeviceSettings) -> tuple[sp.csr_matrix, BranchAdmittances]:
    """Sparse bus admittance matrix (rows in the order of ``case.buses``)."""
    ba = branch_admittances(case, dev)
    nb = len(case.buses)
    rows = np.concatenate([ba.f, ba.f, ba.t, ba.t])
    cols = np.concatenate([ba.f, ba.t, ba.f, ba.t])
    vals = np.concatenate([ba.yff, ba.yft, ba.ytf, ba.ytt])
    ysh = np.array([complex(b.g_shunt_pu, b.b_shunt_pu) for b in case.buses])
    ybus = sp.coo_matrix((vals, (rows, cols)), shape=(nb, nb)).tocsr() + sp.diags(ysh, format="csr")
    return ybus.tocsr(), ba


def check_connected(case: Case) -> None:
    """Raise a UserError naming the buses cut off if the in-service network is not one island."""
    idx = case.bus_index()
    nb = len(case.buses)
    r = [idx[br.from_bus] for br in case.branches if br.in_service]
    c = [idx[br.to_bus] for br in case.branches if br.in_service]
    graph = sp.coo_matrix((np.ones(len(r)), (r, c)), shape=(nb, nb))
    ncomp, labels = connected_components(graph, directed=False)
    if ncomp == 1:
        return
    slack_label = labels[idx[case.slack_bus().number]]
    cut = [case.buses[i].number for i in range(nb) if labels[i] != slack_label]
    what = "; ".join(case.notes) or "the case"
    shown = ", ".join(str(b) for b in cut[:12]) + (" ..." if len(cut) > 12 else "")
    raise UserError(f"{what} islands the network: bus(es) {shown} lose every path to the swing bus "
                    f"{case.slack_bus().number}")
