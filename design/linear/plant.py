"""Open-loop linear analysis of an operating point: the paper's Section II before synthesis.

Ties the pieces together: build the plant FMU for an operating point,
linearize it (:mod:`.linearize`), remove the angle reference, find the modes
(:mod:`.modal`) and the residues of the inter-area modes in each device's
candidate signals (:mod:`.residues`).

Candidate signals of a device are the active powers on every in-service
branch at the device's buses (both terminals of the CSC and CPS branches, the
SVC bus), at the branch's from end as the case lists it: the candidates of the
paper's Table I.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from interarea.core.errors import UserError
from interarea.design.grid import opspec
from interarea.design.grid.case import Case
from interarea.design.grid.powerflow import PowerFlowResult
from interarea.design.linear.linearize import DEVICE_INPUTS, LinearModel, linearize_fmu, relative_angle_model
from interarea.design.linear.modal import INTER_AREA_BAND_HZ, ModalAnalysis, modal_analysis
from interarea.design.linear.residues import best_signal, normalized, residues
from interarea.plant_fmu.builder import build_fmu

DEVICES = ("csc", "svc", "cps")
DEVICE_INPUT = dict(zip(DEVICES, DEVICE_INPUTS))
#: The signals the paper chose (its P50,51, P18,16 and P17,13 in this numbering).
PAPER_SIGNALS = {"csc": "line_50_51.P", "svc": "line_52_68.P", "cps": "line_37_65.P"}
#: The circuit that opens after the paper's fault (its 53-54 double circuit tie).
POST_FAULT_OUTAGE = "1-2:1"

#: The paper's Table II, open-loop columns: (damping ratio, frequency Hz) of modes 1..4.
PAPER_OPEN_LOOP = {
    "pre-fault": [(0.0626, 0.3945), (0.0434, 0.5105), (0.0560, 0.6269), (0.0499, 0.7923)],
    "post-fault": [(0.0513, 0.3759), (0.0422, 0.5094), (0.0476, 0.5978), (0.0499, 0.7920)],
}


def machine_areas(case: Case) -> dict[str, str]:
    """Machine name ``G<k>`` -> name of the area of its bus."""
    return {f"G{m['machine']}": case.areas[case.area_of(m["bus"])] for m in case.machines}


def device_buses(case: Case) -> dict[str, tuple[int, ...]]:
    return {"csc": (case.csc.from_bus, case.csc.to_bus), "svc": (case.svc.bus,),
            "cps": (case.cps.from_bus, case.cps.to_bus)}


def candidate_signals(case: Case) -> dict[str, list[str]]:
    """Per device, the FMU output names of P on every in-service branch at its buses."""
    out = {}
    for dev, buses in device_buses(case).items():
        names = []
        for br in case.branches:
            if br.in_service and (br.from_bus in buses or br.to_bus in buses):
                names.append(f"{br.name}.P")
        out[dev] = names
    return out


def reference_machine(case: Case) -> str:
    """The angle reference of the linear plant: the machine at the slack bus (of several there, the
    lowest-numbered). In the 68-bus case that is G13, the NYPS swing machine, the paper's reference."""
    at_slack = sorted(int(m["machine"]) for m in case.machines if m["bus"] == case.slack_bus().number)
    if not at_slack:
        raise UserError(f"{case.name}: no machine at the slack bus {case.slack_bus().number} to refer the "
                        f"rotor angles to")
    return f"G{at_slack[0]}"


def post_fault_point(pre: PowerFlowResult, outage: str = POST_FAULT_OUTAGE) -> PowerFlowResult:
    """The post-fault steady state with one circuit out, by default the paper's
    (:func:`interarea.design.grid.opspec.post_fault_point`: same dispatch and device settings)."""
    return opspec.post_fault_point(pre, [outage])


def linear_plant(op: PowerFlowResult, outputs: list[str], *, progress=None,
                 check: bool = True) -> LinearModel:
    """Linear model of the plant FMU at ``op`` in angles relative to :func:`reference_machine`
    (G13 in the 68-bus case).

    Parameters
    ----------
    op : PowerFlowResult
    outputs : list of str
        FMU output names for C and D.
    progress : callable, optional
        One-line progress messages.
    check : bool
        Step-halving check of the finite differences.
    """

    with tempfile.TemporaryDirectory(prefix="interarea-plant-") as tmp:
        fmu = build_fmu(op, Path(tmp) / "plant.fmu")
        if progress:
            progress("linearizing the plant FMU (Model Exchange, central differences)")
        lin = linearize_fmu(fmu, outputs, check=check)
    return relative_angle_model(lin, reference=reference_machine(op.case))


def modes_of(lin: LinearModel, case: Case) -> ModalAnalysis:
    """Modal analysis with inter-area classification by the case's areas."""
    return modal_analysis(lin.a, lin.state_names, speed_states=lin.speed_states(),
                          machine_area=machine_areas(case),
                          mechanical_states=lin.mechanical_states())


@dataclass
class ResidueTable:
    """Normalized residues of one device: candidate -> array over the inter-area modes."""

    device: str
    modes: list
    raw: dict[str, np.ndarray]
    normalized: dict[str, np.ndarray]
    best: str

    def mode_reach(self) -> np.ndarray:
        """Largest |residue| over the candidates, per mode, relative to the largest mode.

        Residues of different modes of the same input compare directly (a
        gain K moves mode i by about R_i K), so this says which mode the
        device can move most.
        """
        mags = np.max(np.array([np.abs(r) for r in self.raw.values()]), axis=0)
        return mags / max(mags.max(), 1e-300)


def residue_tables(lin: LinearModel, ma: ModalAnalysis, candidates: dict[str, list[str]]
                   ) -> dict[str, ResidueTable]:
    """Residues of the inter-area modes from each device input to its candidate signals.

    Raises
    ------
    UserError
        If the operating point has no inter-area mode (a grid whose areas no swing of 0.1-1 Hz splits).
    """
    inter = ma.inter_area_modes()
    if not inter:
        lo, hi = INTER_AREA_BAND_HZ
        raise UserError(f"no inter-area mode at this operating point (electromechanical, {lo:g}-{hi:g} Hz, "
                        f"its speed shape splitting the case's areas): no residues to rank the signals by")
    idx = [m.index for m in inter]
    dec = (ma.eigenvalues, ma.right, ma.left)
    tables = {}
    for dev, names in candidates.items():
        j = lin.input_names.index(DEVICE_INPUT[dev])
        raw = {n: residues(lin.a, lin.b[:, j], lin.c[lin.output_names.index(n)], idx, dec)
               for n in names}
        norm = normalized(raw)
        tables[dev] = ResidueTable(device=dev, modes=inter, raw=raw, normalized=norm,
                                   best=best_signal(norm))
    return tables


#: Band over which a reduced plant must follow the full one (Hz).
REDUCTION_BAND_HZ = (0.1, 2.0)


def frequency_response(sys, f_hz: np.ndarray) -> np.ndarray:
    """Complex SISO frequency response at the frequencies ``f_hz`` (Hz)."""
    return np.asarray(sys(2j * np.pi * np.asarray(f_hz))).reshape(-1)


def band_error(full, reduced, band_hz: tuple[float, float] = REDUCTION_BAND_HZ,
               points: int = 600) -> dict[str, float]:
    """Error of a reduced SISO model over a band.

    Returns ``peak_relative``: max |G - Gr| over the band divided by max |G|
    over the band (the error as it shows on a gain plot), and ``pointwise``:
    max |G - Gr| / |G| (large near notches of G, where |G| is small).
    """
    f = np.logspace(np.log10(band_hz[0]), np.log10(band_hz[1]), points)
    g = frequency_response(full, f)
    gr = frequency_response(reduced, f)
    err = np.abs(g - gr)
    return {"peak_relative": float(err.max() / np.abs(g).max()),
            "pointwise": float(np.max(err / np.maximum(np.abs(g), 1e-300)))}


def device_plant(lin: LinearModel, device: str, signal: str):
    """SISO plant (python-control) from a device's supplementary input to a signal."""
    return lin.state_space([DEVICE_INPUT[device]], [signal])
