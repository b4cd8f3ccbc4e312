"""Modes of a recorded nonlinear run against the linear model's eigenvalues.

A small disturbance -- circuit line_1_2_1 opened at 0.5 s without a fault --
is recorded (in-process run: the same FMU and discretized controllers as the
ROS run, which equals it bit for bit, tests/test_bridge_determinism.py), and
the matrix-pencil estimates of its dominant modes are compared with the
eigenvalues of the post-disturbance point computed independently of
``bridge/ringdown.py``: the analysis package's ``post_fault_point`` and
``linear_plant``, the loop closed by python-control.

Tolerances (stated): frequency within 1 %, damping ratio within 0.005, on
the most energetic estimates -- well inside issue 7's 5 % and 0.02 for the
large fault; what is left is the nonlinear trajectory (the line opening
moves the tie flows by ~10 %) and the speed drift of a system without
governors, against a linearization at the post-disturbance equilibrium.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from controller_files import washout_lag_file
from ros_helpers import plant_fmu, write_scenario

FREQ_TOL = 0.01
ZETA_TOL = 0.005

SVC_FILE = washout_lag_file({"svc": 0.05}, method="test: washout 10 s + lag 0.05 s, K = 0.05")

RECORD = ["G1.delta", "G14.delta", "G15.delta", "G16.delta", "line_8_9.P"]


@pytest.fixture(scope="module")
def linear_post():
    """Eigenvalues of the post-disturbance point, open and with the SVC loop, by an independent path."""
    import control as ct

    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.design.linear.plant import linear_plant, post_fault_point

    pre = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700))
    post = post_fault_point(pre, "1-2:1")
    lin = linear_plant(post, ["line_52_68.P"])
    g = lin.state_space(["svc.u_ss"], ["line_52_68.P"])
    k = ct.ss([[-0.1, 0.0], [-20.0, -20.0]], [[0.1], [20.0]], [[0.0, 0.05]], 0.0)
    return np.linalg.eigvals(lin.a), ct.feedback(g, k, sign=+1).poles()


def run_trip(tmp_path, devices, controllers=None):
    from interarea.bridge.run import run_scenario
    from interarea.bridge.scenario import load_scenario

    sc = write_scenario(tmp_path / f"trip_{'_'.join(devices) or 'open'}.yaml", duration=25.0,
                        devices=list(devices), record=RECORD,
                        events=[{"time": 0.5, "action": "open", "line": "line_1_2_1"}])
    out = tmp_path / (sc.stem + ".mcap")
    run_scenario(load_scenario(sc), out_path=out, link="local", controllers=controllers, log=lambda s: None)
    return out


def nearest(eigs, lam):
    eigs = eigs[eigs.imag > 0]
    return eigs[np.argmin(np.abs(eigs - lam))]


def zeta(lam):
    return -lam.real / abs(lam)


def check_estimates(report, eigs, n):
    """The n most energetic estimates agree with their nearest independent eigenvalue."""
    assert report.reliable and report.residual < 0.01
    assert len(report.estimates) >= n
    for e in report.estimates[:n]:
        lam = nearest(eigs, e.eigenvalue)
        f = lam.imag / (2 * np.pi)
        assert abs(e.freq_hz - f) <= FREQ_TOL * f, (e, lam)
        assert abs(e.damping_ratio - zeta(lam)) <= ZETA_TOL, (e, lam)


def test_open_loop_ringdown_matches_the_linear_modes(tmp_path, linear_post):
    from interarea.bridge.ringdown import ringdown_report

    plant_fmu()
    rec = run_trip(tmp_path, ())
    r = ringdown_report(rec)
    assert r.start == pytest.approx(1.5) and r.devices == [] and r.outages == ["1-2:1"]
    open_eigs, _ = linear_post
    check_estimates(r, open_eigs, 2)
    # the report's own linear side names the same modes
    assert all(m.agrees for m in r.matches if not m.secondary)
    assert {m.mode_number for m in r.matches[:2]} <= {1, 2, 3}


def test_closed_loop_ringdown_matches_the_closed_loop_not_the_open(tmp_path, linear_post):
    from interarea.bridge.ringdown import ringdown_report

    cfile = tmp_path / "svc.yaml"
    cfile.write_text(SVC_FILE)
    rec = run_trip(tmp_path, ("svc",), controllers=cfile)
    r = ringdown_report(rec)
    open_eigs, closed_eigs = linear_post
    check_estimates(r, closed_eigs, 1)   # the second, mode 1 (zeta 0.1, 15 % of the energy), is less sure
    # The loop moves mode 2 (0.508 Hz, zeta 0.015 open) to about 0.48 Hz, zeta 0.067: the estimate
    # of that mode must sit at the closed-loop eigenvalue, far from the open-loop one.
    m2_open = nearest(open_eigs, complex(-0.05, 2 * np.pi * 0.508))
    m2_closed = nearest(closed_eigs, complex(-0.2, 2 * np.pi * 0.482))
    assert zeta(m2_closed) - zeta(m2_open) > 0.03
    est = min(r.estimates, key=lambda e: abs(e.eigenvalue - m2_closed))
    assert abs(est.damping_ratio - zeta(m2_closed)) <= ZETA_TOL
    assert abs(est.damping_ratio - zeta(m2_open)) > 0.03
    assert r.devices == ["svc"] and not r.placeholder


def test_cli_json_and_errors(tmp_path, capsys):
    from interarea.main import main

    rec = run_trip(tmp_path, ())
    assert main(["ringdown", str(rec), "--json", str(tmp_path / "r.json"), "--check"]) == 0
    out = capsys.readouterr().out
    assert "ringdown estimate" in out and "linear eigenvalue" in out
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["estimates"] and doc["matches"] and doc["linear_inter_area_modes"]
    assert doc["tolerances"] == {"freq_relative": 0.05, "damping_ratio": 0.02}
    assert len(doc["linear_inter_area_modes"]) == 4
    # a window inside the fault / before the events, a signal not recorded, a missing file
    assert main(["ringdown", str(rec), "--signals", "line_50_51.Q"]) == 2
    assert "is not recorded" in capsys.readouterr().err
    assert main(["ringdown", str(tmp_path / "nope.mcap")]) == 2
    assert main(["ringdown", str(rec), "--start", "40"]) == 2
    assert "holds 0 samples" in capsys.readouterr().err


def test_events_and_window_helpers():
    from interarea.bridge.ringdown import open_lines_after, window
    from interarea.core.errors import UserError

    ev = [{"time": 1.0, "action": "fault_on", "bus": 1}, {"time": 1.08, "action": "fault_off"},
          {"time": 1.08, "action": "open", "line": "line_1_2_1"}, {"time": 5.0, "action": "close",
                                                                 "line": "line_1_2_1"}]
    assert open_lines_after(ev, 2.0) == ["line_1_2_1"]
    assert open_lines_after(ev, 6.0) == []
    with pytest.raises(UserError, match="fault is still applied"):
        open_lines_after(ev, 1.05)
    t = np.arange(0, 3.0, 0.01)
    tw, yw, dt = window(t, np.vstack([t, t]), 1.0, None, 0.05)
    assert dt == pytest.approx(0.05) and tw[0] == pytest.approx(1.0) and yw.shape == (2, len(tw))
    t2 = np.r_[t[:150], t[150:] + 0.003]
    with pytest.raises(UserError, match="not uniformly spaced"):
        window(t2, np.vstack([t2]), 1.0, None, 0.05)
