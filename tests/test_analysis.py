"""Linear analysis of the plant FMU: the linear model against the nonlinear FMU, residues, modes."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from interarea.design.grid.case import load_case
from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
from interarea.design.linear.linearize import DEVICE_INPUTS, linearize_fmu, relative_angle_model
from interarea.design.linear.plant import (
    PAPER_SIGNALS,
    candidate_signals,
    linear_plant,
    modes_of,
    post_fault_point,
    residue_tables,
)

SIGNALS = ["line_50_51.P", "line_52_68.P", "line_37_65.P", "line_8_9.P"]


@pytest.fixture(scope="module")
def op700():
    return solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))


@pytest.fixture(scope="module")
def plant_fmu(op700, tmp_path_factory):
    from interarea.plant_fmu.builder import build_fmu

    return build_fmu(op700, tmp_path_factory.mktemp("fmu") / "plant700.fmu")


@pytest.fixture(scope="module")
def lin700(plant_fmu):
    return relative_angle_model(linearize_fmu(plant_fmu, SIGNALS))


@pytest.fixture(scope="module")
def lin_candidates(op700):
    """Linear model with every device's candidate signals as outputs."""
    cands = candidate_signals(op700.case)
    outputs = sorted({n for names in cands.values() for n in names})
    return cands, linear_plant(op700, outputs, check=False)


def simulate_cs_pulse(fmu_path, input_name, amplitude, width, t_end, outputs):
    """Step the Co-Simulation FMU with a rectangular pulse on one input; outputs at every step."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    h = float(next(v.start for v in md.modelVariables if v.name == "solver.step_size"))
    unzip = extract(str(fmu_path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="pulse")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    n = int(round(t_end / h))
    out_vr = [vr[o] for o in outputs]
    y = np.empty((n + 1, len(outputs)))
    y[0] = fmu.getReal(out_vr)
    for k in range(n):
        t = k * h
        fmu.setReal([vr[input_name]], [amplitude if t < width - 1e-9 else 0.0])
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        y[k + 1] = fmu.getReal(out_vr)
    fmu.terminate()
    fmu.freeInstance()
    return h, y


@pytest.mark.parametrize("input_name", DEVICE_INPUTS)
def test_linear_model_reproduces_the_nonlinear_pulse_response(plant_fmu, lin700, input_name):
    """A 1e-3 pulse for 50 ms on a supplementary input: FMU (CS) vs linear model, 10 s, 2 % of peak."""
    amp, width, t_end = 1e-3, 0.05, 10.0
    h, y_nl = simulate_cs_pulse(plant_fmu, input_name, amp, width, t_end, SIGNALS)
    dy_nl = y_nl - y_nl[0]
    # The linear model, integrated exactly for the piecewise-constant input
    # (zero-order-hold discretization: a method independent of the FMU's RK4).
    j = lin700.input_names.index(input_name)
    ad, bd, cd, dd, _ = scipy.signal.cont2discrete(
        (lin700.a, lin700.b[:, [j]], lin700.c, lin700.d[:, [j]]), h, method="zoh")
    n = dy_nl.shape[0] - 1
    u = np.array([amp if k * h < width - 1e-9 else 0.0 for k in range(n)])
    x = np.zeros(lin700.n_states)
    dy_lin = np.zeros_like(dy_nl)
    for k in range(n):
        x = ad @ x + bd[:, 0] * u[k]
        # After doStep k the FMU's inputs still hold u[k]: outputs see it through D.
        dy_lin[k + 1] = cd @ x + dd[:, 0] * u[k]
    for i, name in enumerate(SIGNALS):
        peak = np.max(np.abs(dy_lin[:, i]))
        err = np.max(np.abs(dy_nl[:, i] - dy_lin[:, i]))
        assert peak > 0
        print(f"{input_name} -> {name}: peak {peak:.3e}, error {err / peak:.2e} of peak")
        assert err <= 0.02 * peak, f"{input_name} -> {name}: error {err:.3e} vs peak {peak:.3e}"


def test_residues_are_the_limit_of_s_minus_lambda_times_g(op700, lin_candidates):
    cands, lin = lin_candidates
    ma = modes_of(lin, op700.case)
    tables = residue_tables(lin, ma, cands)
    eye = np.eye(lin.n_states)
    for dev, tab in tables.items():
        j = lin.input_names.index(f"{dev}.u_ss")
        for name, res in tab.raw.items():
            c = lin.c[lin.output_names.index(name)]
            for mode, r in zip(tab.modes, res):
                lam = mode.eigenvalue
                vals = []
                for eps in (1e-5, 1e-7):
                    s = lam + eps
                    g = c @ np.linalg.solve(s * eye - lin.a, lin.b[:, j])
                    vals.append(eps * g)
                assert abs(vals[1] - r) <= 1e-3 * abs(r) + 1e-12, f"{dev}/{name} at {mode.freq_hz:.3f} Hz"
                assert abs(vals[1] - r) <= abs(vals[0] - r) + 1e-15
        # Normalized values lie in [0, 1] and each mode has a 1.
        mags = np.array(list(tab.normalized.values()))
        assert np.all(mags <= 1.0 + 1e-12) and np.allclose(mags.max(axis=0), 1.0)
        assert tab.best in tab.raw
    # The CPS signal the paper chose is the one the rule picks here as well.
    assert tables["cps"].best == PAPER_SIGNALS["cps"]


def test_inter_area_modes_pre_and_post_fault(op700, lin700):
    ma = modes_of(lin700, op700.case)
    inter = ma.inter_area_modes()
    # Five coherent groups (NETS, NYPS, areas 3-5): four inter-area modes in 0.1-1 Hz.
    assert len(inter) == 4
    assert all(0.1 <= m.freq_hz <= 1.0 and m.damping_ratio < 0.15 for m in inter)
    assert all(m.mech_share >= 0.5 for m in inter)
    # Every eigenvalue is in the open left half plane except the common-speed
    # mode at zero (no damping, no governors, frequency-independent loads).
    lam = ma.eigenvalues
    near_zero = np.abs(lam) < 1e-6
    assert near_zero.sum() == 1
    assert np.all(lam[~near_zero].real < 0)
    post = post_fault_point(op700)
    assert not post.case.branches[post.case.branch_index(1, 2, 1)].in_service
    lin_post = linear_plant(post, ["line_8_9.P"], check=False)
    inter_post = modes_of(lin_post, post.case).inter_area_modes()
    assert len(inter_post) == 4
    # The same four swings after the fault, each within 0.05 Hz of its pre-fault frequency.
    for a, b in zip(inter, inter_post):
        assert abs(a.freq_hz - b.freq_hz) < 0.05


@pytest.mark.parametrize("device", ["csc", "svc", "cps"])
def test_tenth_order_plants_match_in_the_band(op700, lin_candidates, device):
    """Balanced truncation to 10th order: peak error over 0.1-2 Hz below 5 % of the peak gain,
    for the paper's signal and for the residue rule's choice."""
    from interarea.design.linear.plant import REDUCTION_BAND_HZ, band_error, device_plant
    from interarea.design.linear.reduction import balanced_truncation

    cands, lin = lin_candidates
    chosen = residue_tables(lin, modes_of(lin, op700.case), {device: cands[device]})[device].best
    for signal in {PAPER_SIGNALS[device], chosen}:
        full = device_plant(lin, device, signal)
        red = balanced_truncation(full, 10)
        assert red.order == 10 and red.n_kept == 1  # the common-speed mode at zero, kept exactly
        err = band_error(full, red.sys)
        print(f"{device} {signal}: {err['peak_relative']:.2%}")
        assert err["peak_relative"] < 0.05
        # Independent check of the error measure: c (sI - A)^-1 b + d by direct solves.
        f = np.linspace(*REDUCTION_BAND_HZ, 300)

        def direct(sys, f=f):
            a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
            eye = np.eye(a.shape[0])
            return np.array([(c @ np.linalg.solve(2j * np.pi * x * eye - a, b) + d).item() for x in f])

        g, gr = direct(full), direct(red.sys)
        assert np.max(np.abs(g - gr)) / np.max(np.abs(g)) < 0.05
