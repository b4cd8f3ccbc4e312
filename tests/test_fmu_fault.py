"""The paper's contingency in the plant FMU: 80 ms bolted fault at bus 1, then circuit 1 of 1-2 opens.

Co-simulation (fixed-step RK4 with switching-point location) is checked
against Model Exchange integrated by fmpy's CVode at rtol 1e-8, and against
itself under step halving; without controllers the 30 s response is stable
and shows the lightly damped inter-area swing on tie 8-9.
"""

from __future__ import annotations

import math

import numpy as np

from fmu_fixtures import TIES, angle_outputs, fault_cs, fault_me, fmu700, md700, op700  # noqa: F401


def _common(a, b):
    n = min(len(a), len(b))
    assert np.allclose(a["time"][:n], b["time"][:n], atol=1e-9)
    return a[:n], b[:n]


def test_cs_matches_cvode(fault_cs, fault_me, md700):
    cs, me = _common(fault_cs[0.005], fault_me)
    assert me["time"][-1] >= 19.99
    worst_deg = max(np.max(np.abs(cs[n] - me[n])) for n in angle_outputs(md700)) * 180 / math.pi
    assert worst_deg < 0.05, f"angles differ by {worst_deg:.3g} deg"
    worst_p = max(np.max(np.abs(cs[n] - me[n])) for n in TIES)
    assert worst_p < 1e-3, f"tie power differs by {worst_p:.3g} pu"
    # the comparison means something: the scenario moves the angles by tens of degrees
    assert np.ptp(me["G16.delta"]) * 180 / math.pi > 20.0


def test_step_halving_converges(fault_cs, md700):
    ref = fault_cs[0.0025]
    names = angle_outputs(md700) + TIES
    for n in names:
        e10 = np.max(np.abs(fault_cs[0.01][n] - ref[n]))
        e5 = np.max(np.abs(fault_cs[0.005][n] - ref[n]))
        assert e5 < 1e-4, (n, e5)
        assert e5 <= e10 / 3.0 or e10 < 1e-9, (n, e10, e5)


def test_fault_and_opening_happen_at_their_times(fault_cs):
    r = fault_cs[0.005]
    t = r["time"]
    assert np.all(r["bus_1.V"][(t >= 1.0) & (t < 1.08 - 1e-9)] == 0.0)
    assert np.all(r["bus_1.V"][(t < 1.0 - 1e-9) | (t >= 1.08)] > 0.8)
    assert np.all(r["line_1_2_2.P"][t < 1.0] < 0)   # at bus 1 (NYPS end): NETS exports


def test_stable_30s_with_lightly_damped_interarea_swing(fault_cs, md700):
    r = fault_cs[0.005]
    t = r["time"]
    assert t[-1] >= 29.99
    for n in angle_outputs(md700):
        if n == "G13.delta":      # the reference: identically zero
            continue
        assert np.all(np.abs(r[n]) < math.pi), n                     # no pole slip
        early, late = np.ptp(r[n][(t > 2) & (t < 7)]), np.ptp(r[n][t > 25])
        assert late < early, n                                        # swings decay
    p = r["line_8_9.P"]
    y = p[t >= 2.0] - np.mean(p[t >= 20.0])
    f = np.fft.rfftfreq(len(y), 0.01)
    spec = np.abs(np.fft.rfft(y * np.hanning(len(y))))
    band = (f > 0.1) & (f < 2.0)
    f_peak = f[band][np.argmax(spec[band])]
    assert 0.2 <= f_peak <= 1.0, f_peak                              # inter-area band
    # envelope decay from the RMS of 5 s windows: sigma, and zeta = sigma / (2 pi f)
    rms1 = np.std(p[(t > 2) & (t < 7)])
    rms2 = np.std(p[t > 25])
    sigma = math.log(rms1 / rms2) / 23.0
    zeta = sigma / (2 * math.pi * f_peak)
    assert 0.0 < zeta < 0.1, zeta                                     # lightly damped, but damped
    assert np.ptp(p[t > 20]) > 0.1                                    # still swinging after 20 s (> 10 MW)


def test_fault_with_constant_power_loads_and_motor_agrees_across_interfaces(tmp_path):
    """The load iteration (CP loads turning into impedance below 0.7 pu at the faulted bus) and the
    induction motor: CS and ME+CVode agree, the motor does not stall."""
    from fmpy import simulate_fmu

    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.plant_fmu.builder import build_fmu

    from fmu_fixtures import FAULT, post_event

    op = solve_operating_point(load_case().with_load_model("cp").with_motor(True), FlowTargets(tie_flow_mw=700))
    path = str(build_fmu(op, tmp_path / "cp.fmu"))
    outs = ["G1.delta", "G16.delta", "line_8_9.P", "bus_1.V", "bus_41.V", "motor.slip"]
    cs = post_event(simulate_fmu(path, fmi_type="CoSimulation", stop_time=4.0, output_interval=0.01,
                                 start_values=FAULT, output=outs))
    me = post_event(simulate_fmu(path, fmi_type="ModelExchange", relative_tolerance=1e-8, stop_time=4.0,
                                 output_interval=0.01, start_values=FAULT, output=outs))
    assert np.max(np.abs(cs["G16.delta"] - me["G16.delta"])) * 180 / math.pi < 0.05
    assert np.max(np.abs(cs["line_8_9.P"] - me["line_8_9.P"])) < 1e-3
    assert np.min(cs["bus_1.V"]) == 0.0
    assert 0.0 < np.max(cs["motor.slip"]) < 0.05
