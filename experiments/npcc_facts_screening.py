"""Where the NPCC study's FACTS devices go: a residue screening of the inter-area paths.

For the NPCC 140-bus case without devices (``source_network``: the network the PSS/E files hold;
constant-impedance loads), one device at a time is placed on each candidate -- a CSC (kc = 0.3)
or a CPS (phi = 0) on each of the 19 inter-area branches, an SVC (Q = 0) at each PQ end bus of
them -- and the plant FMU is linearized from the device's input to the active power of the
candidate branch (the SVC: of the tie at its bus). The residues of the three least damped
inter-area modes (0.614, 0.658, 0.806 Hz: the plant's modes, equal to ANDES' EIG) are
normalized per mode by the largest over the candidates of that device, and summed; the table
is printed best first. Its outcome is in ``design/grid/cases/source/npcc_facts.toml``, whose
devices the shipped case ``npcc_140.toml`` carries.

Usage: ``.venv/bin/python experiments/npcc_facts_screening.py`` (about 2 min). Not part of the
package: the measurement behind a choice of data.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import numpy as np

from interarea.core.errors import UserError
from interarea.design.grid.case import Cps, Csc, Svc, load_case
from interarea.design.grid.powerflow import solve_power_flow
from interarea.design.grid.psse import NPCC_CASE, source_network
from interarea.design.linear.linearize import linearize_fmu
from interarea.design.linear.modal import eigen_decomposition, frequency_hz
from interarea.design.linear.residues import residues
from interarea.plant_fmu.builder import build_fmu

#: The three least damped inter-area modes of the case without devices (Hz).
TARGET_HZ = (0.614, 0.658, 0.806)


def residue_row(case, device: str, signal: str) -> np.ndarray | str:
    """|residue| of the TARGET_HZ modes from ``device``'s input to ``signal`` (the mode nearest each).

    A candidate whose linearization does not converge under step halving is returned as the
    reason, not as a number (branch 60-140 carries no power: its row of C is rounding noise).
    """
    op = solve_power_flow(case)
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_fmu(op, Path(tmp) / "plant.fmu")
        try:
            lin = linearize_fmu(fmu, outputs=[signal], inputs=[f"{device}.u_ss"])
        except UserError as e:
            return str(e)
    lam, v, w = eigen_decomposition(lin.a)
    upper = np.where(lam.imag > 0, 0.0, np.inf)
    idx = [int(np.argmin(np.abs(frequency_hz(lam) - f) + upper)) for f in TARGET_HZ]
    return np.abs(residues(lin.a, lin.b[:, 0], lin.c[0], eig_index=idx, decomposition=(lam, v, w)))


def main() -> int:
    base = source_network(load_case(NPCC_CASE)).with_load_model("ci")
    area = {b.number: b.area for b in base.buses}
    kind = {b.number: b.type for b in base.buses}
    ties = [br for br in base.branches if area[br.from_bus] != area[br.to_bus]]
    candidates = {"csc": [], "cps": [], "svc": []}
    for br in ties:
        at = (br.from_bus, br.to_bus, br.circuit)
        candidates["csc"].append((br.name, Csc(*at, 0.3, 0.02, 0.0, 0.6), br.name + ".P"))
        candidates["cps"].append((br.name, Cps(*at, 0.0, 0.05, -30.0, 30.0), br.name + ".P"))
        for bus in at[:2]:
            if kind[bus] == "PQ":
                candidates["svc"].append((f"bus {bus} ({br.name})",
                                          Svc(bus, 0.0, 0.01, 50.0, 0.1, 0.5, 0.01, -1.0, 3.0), br.name + ".P"))
    for device, rows in candidates.items():
        mags = [(label, residue_row(dataclasses.replace(base, **{device: dev}), device, signal))
                for label, dev, signal in rows]
        for label, m in mags:
            if isinstance(m, str):
                print(f"{device.upper()} at {label}: left out, {m}")
        mags = [(label, m) for label, m in mags if not isinstance(m, str)]
        top = np.max([m for _, m in mags], axis=0)
        print(f"{device.upper()}: residues of the {', '.join(f'{f} Hz' for f in TARGET_HZ)} modes, "
              f"normalized per mode, and their sum")
        for label, m in sorted(mags, key=lambda r: -float(np.sum(r[1] / top)))[:8]:
            print(f"  {label:28s} {'  '.join(f'{x:.2f}' for x in m / top)}   {np.sum(m / top):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
