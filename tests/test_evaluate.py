"""interarea evaluate: continuation, the closed loop computed another way, the JSON's shape, row errors.

Expected values are computed independently of the code under test: the
closed-loop eigenvalues by python-control's ``feedback`` (not
:func:`close_loops`), crossing eigenvalue paths analytically, the reduced
(relative-angle) models of the motor and constant-current points against the
eigenvalues of the absolute-angle model.
"""

from __future__ import annotations

import json

import control as ct
import numpy as np
import pytest

from interarea.design.linear.continuation import track_eigenvalues
from interarea.design.robustness.paper_tables import ALL_ROWS, TABLE_V, TABLE_VI, TABLE_VII

from controller_files import write_washout_lag_file


def write_controllers(path, k=0.05, kc=-0.05):
    """A controller file of simple transfer functions (not the placeholder): washout-lag entries
    for the SVC on P 52-68 (K = 0.05 raises the damping of mode 2 at 700 MW) and the CSC."""
    return write_washout_lag_file(path, {"svc": k, "csc": kc}, limits={"svc": 0.05, "csc": 0.1})


def rot(lam: complex) -> np.ndarray:
    """Real 2x2 block with eigenvalues lam, conj(lam)."""
    return np.array([[lam.real, lam.imag], [-lam.imag, lam.real]])


def test_continuation_keeps_identity_when_frequencies_cross():
    # Two decoupled modes whose frequencies cross at k = 0.25 (different damping, so they never
    # collide): sorting the end eigenvalues by frequency would swap their names; the paths are known.
    def paths(k):
        return complex(-0.10, 3.0 + 2.0 * k), complex(-0.30, 3.5 - 2.0 * k)

    def a_of_k(k):
        a, b = paths(k)
        return np.block([[rot(a), np.zeros((2, 2))], [np.zeros((2, 2)), rot(b)]])

    start = np.array(paths(0.0))
    tr = track_eigenvalues(a_of_k, start)
    assert tr.end == pytest.approx(np.array(paths(1.0)), abs=1e-12)
    assert np.all(np.abs(tr.end - np.array(paths(1.0))) < 1e-12)
    # the path itself follows the analytic one at every accepted k
    for k, lam in zip(tr.path_k, tr.path):
        assert np.allclose(lam, paths(k), atol=1e-12)


def test_continuation_through_a_near_collision():
    # Coupled modes: an avoided crossing, eigenvalues of [[a(k), c], [c, b(k)]] in complex form.
    eps = 0.05

    def a_of_k(k):
        a = complex(-0.1, 3.0 + 2.0 * k)
        b = complex(-0.1, 4.0 - 2.0 * k)
        m = np.array([[a, eps], [eps, b]])
        # real form of the complex 2x2 system
        return np.block([[m.real, -m.imag], [m.imag, m.real]])

    start = np.linalg.eigvals(a_of_k(0.0))
    start = start[start.imag > 0]
    tr = track_eigenvalues(a_of_k, start)
    ev1 = np.linalg.eigvals(a_of_k(1.0))
    # each end value is an eigenvalue of A(1) and the two stay distinct
    for lam in tr.end:
        assert np.min(np.abs(ev1 - lam)) < 1e-10
    assert abs(tr.end[0] - tr.end[1]) > 0.05
    # an avoided crossing: each branch keeps its side (continuity), the lower stays lower
    lo, hi = sorted(start, key=lambda z: z.imag)
    i_lo = list(start).index(lo)
    assert tr.end[i_lo].imag < tr.end[1 - i_lo].imag


def small_plant(rng, n=8):
    from interarea.design.linear.linearize import LinearModel

    a = rng.normal(size=(n, n)) - 3.0 * np.eye(n)
    b = rng.normal(size=(n, 3))
    c = rng.normal(size=(3, n))
    return LinearModel(a=a, b=b, c=c, d=np.zeros((3, 3)), state_names=[f"x{i}" for i in range(n)],
                       input_names=["csc.u_ss", "svc.u_ss", "cps.u_ss"], output_names=["y0", "y1", "y2"],
                       x0=np.zeros(n), u0=np.zeros(3), y0=np.zeros(3))


def test_tracked_end_values_are_eigenvalues_of_the_loop_built_by_python_control():
    from interarea.design.linear.closedloop import close_loops
    from interarea.design.robustness.evaluate import LoopController

    rng = np.random.default_rng(7)
    lin = small_plant(rng)
    k1 = LoopController(np.array([[-1.0]]), np.array([[1.0]]), np.array([[2.0]]), np.array([[0.3]]))
    k2 = LoopController(np.array([[-2.0, 1.0], [0.0, -4.0]]), np.array([[0.0], [1.0]]),
                        np.array([[1.5, -0.5]]), np.array([[0.0]]))
    ctrls = {"csc": ("y1", k1), "cps": ("y2", k2)}
    start = np.linalg.eigvals(lin.a)
    start = start[start.imag >= 0]
    tr = track_eigenvalues(lambda k: close_loops(lin, {d: (s, c.scaled(k)) for d, (s, c) in ctrls.items()}).a,
                           start)
    # independent: python-control, the plant with a block-diagonal controller from (y1, y2) to (csc, cps)
    p = ct.ss(lin.a, lin.b, lin.c, lin.d)
    kk = ct.append(ct.ss(k1.A, k1.B, k1.C, k1.D), ct.ss(k2.A, k2.B, k2.C, k2.D))
    route_in = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])      # (y1, y2) from the plant outputs
    route_out = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])   # to (csc, cps)
    kbig = ct.ss(kk.A, kk.B @ route_in, route_out @ kk.C, route_out @ kk.D @ route_in)
    poles = ct.feedback(p, kbig, sign=+1).poles()
    for lam in tr.end:
        assert np.min(np.abs(poles - lam)) < 1e-8 * max(1.0, abs(lam))
    # and the labels agree with a brute-force tracking: 4000 uniform steps, nearest neighbour
    cur = start.copy()
    for k in np.linspace(0, 1, 4001)[1:]:
        ev = np.linalg.eigvals(close_loops(lin, {d: (s, c.scaled(k)) for d, (s, c) in ctrls.items()}).a)
        cur = np.array([ev[np.argmin(np.abs(ev - lam))] for lam in cur])
    assert np.allclose(tr.end, cur, atol=1e-8)


def test_sampled_loop_equals_python_control_discretization():
    """The loop as the co-simulation runs it: ZOH plant, Tustin controllers, u_k from y_k held over
    the step -- against python-control's c2d (zoh, tustin) and discrete feedback."""
    from interarea.design.robustness.evaluate import LoopController, sampled_loop_eigenvalues

    rng = np.random.default_rng(11)
    lin = small_plant(rng, n=6)
    k1 = LoopController(np.array([[-30.0, 80.0], [-80.0, -30.0]]), np.array([[1.0], [0.5]]),
                        np.array([[2.0, -1.0]]), np.array([[-0.4]]))
    k2 = LoopController(np.array([[-2.0]]), np.array([[1.0]]), np.array([[0.7]]), np.array([[0.1]]))
    ctrls = {"csc": ("y0", k1), "cps": ("y2", k2)}
    h = 0.01
    z = sampled_loop_eigenvalues(lin, ctrls, h)
    pd = ct.c2d(ct.ss(lin.a, lin.b, lin.c, lin.d), h, method="zoh")
    kk = ct.append(ct.c2d(ct.ss(k1.A, k1.B, k1.C, k1.D), h, method="tustin"),
                   ct.c2d(ct.ss(k2.A, k2.B, k2.C, k2.D), h, method="tustin"))
    route_in = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    route_out = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    kbig = ct.ss(kk.A, kk.B @ route_in, route_out @ kk.C, route_out @ kk.D @ route_in, h)
    ref = ct.feedback(pd, kbig, sign=+1).poles()
    for p in ref:
        assert np.min(np.abs(z - p)) < 1e-8
    # the sampled measurements are extra states: one eigenvalue at 0 per measured signal
    assert len(z) == len(ref) + 2 and np.sum(np.abs(z) < 1e-9) >= 2


def test_zero_gain_controllers_leave_the_open_loop_modes(tmp_path):
    from interarea.controllers.spec import load_controller_file
    from interarea.design.robustness.evaluate import evaluate

    cfile = load_controller_file(write_controllers(tmp_path / "zero.yaml", k=0.0, kc=0.0))
    ev = evaluate(cfile, [TABLE_V[2]])
    (row,) = ev.rows
    assert row.error is None and len(row.modes) == 4
    for m in row.modes:
        assert abs(m.closed_loop - m.open_loop) < 1e-9 * abs(m.open_loop)


@pytest.fixture(scope="module")
def ev_json(tmp_path_factory):
    """The full evaluation of a simple two-controller file, through the command line."""
    from interarea.main import main

    d = tmp_path_factory.mktemp("evaluate")
    path = d / "ev.json"
    assert main(["evaluate", "--controllers", str(write_controllers(d / "c.yaml")), "--json", str(path)]) == 0
    return json.loads(path.read_text()), d


def test_json_has_the_documented_shape(ev_json):
    doc, _ = ev_json
    rows = doc["rows"]
    assert [r["table"] for r in rows].count("V") == 4
    assert [r["table"] for r in rows].count("VI") == 4
    assert [r["table"] for r in rows].count("VII") == 3
    assert [r["scenario"] for r in rows] == [r.scenario for r in ALL_ROWS]
    assert doc["controllers"]["devices"] == ["svc", "csc"] and "continuation" in doc["method"]
    for r, tr in zip(rows, ALL_ROWS):
        assert r["error"] is None, r["error"]
        assert len(r["modes"]) == 4 and len(r["open_loop_modes"]) == 4
        for m in r["modes"]:
            assert {"freq_hz", "damping_ratio"} <= set(m)
            lam = complex(m["real"], m["imag"])
            assert m["freq_hz"] == pytest.approx(lam.imag / (2 * np.pi))
            assert m["damping_ratio"] == pytest.approx(-lam.real / abs(lam))
        # numbered by open-loop frequency
        f_open = [m["freq_hz"] for m in r["open_loop_modes"]]
        assert f_open == sorted(f_open)
        assert [(p["damping_ratio"], p["freq_hz"]) for p in r["paper_modes"]] == list(tr.paper)
        assert r["stable"] is (r["max_real_part"] < 0)
        assert r["passed"] is all(r["checks"].values()) and len(r["checks"]) == 6
        assert r["sampled"]["step_s"] == 0.01 and r["sampled"]["stable"] is (r["sampled"]["max_abs_z"] < 1)
    # the paper's table values in the data module, spot-checked against the printed tables
    assert TABLE_V[0].paper[0] == (0.3362, 0.2610) and TABLE_VI[2].paper[1] == (0.1858, 0.4214)
    assert TABLE_VII[0].paper_label == "60-61" and TABLE_VII[0].outage == "8-9"


def test_closed_loop_modes_are_eigenvalues_of_the_loop_computed_another_way(ev_json):
    """700 MW row: the loop closed by python-control instead of close_loops and continuation."""
    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.design.linear.plant import linear_plant, modes_of

    doc, _ = ev_json
    row = next(r for r in doc["rows"] if r["table"] == "V" and r["scenario"] == "700 MW")
    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700))
    lin = linear_plant(op, ["line_52_68.P", "line_50_51.P"])
    # open loop: the same modes, by frequency
    inter = modes_of(lin, op.case).inter_area_modes()
    assert [m.freq_hz for m in inter] == pytest.approx([m["freq_hz"] for m in row["open_loop_modes"]], rel=1e-6)
    assert [m.damping_ratio for m in inter] == pytest.approx(
        [m["damping_ratio"] for m in row["open_loop_modes"]], abs=1e-6)
    # closed loop: python-control feedback of the 2-input 2-output plant with diag(K_svc, K_csc)
    g = lin.state_space(["svc.u_ss", "csc.u_ss"], ["line_52_68.P", "line_50_51.P"])
    a = np.array([[-0.1, 0.0], [-20.0, -20.0]])
    b = np.array([[0.1], [20.0]])
    k = ct.append(ct.ss(a, b, [[0.0, 0.05]], 0.0), ct.ss(a, b, [[0.0, -0.05]], 0.0))
    poles = ct.feedback(g, k, sign=+1).poles()
    for m in row["modes"]:
        lam = complex(m["real"], m["imag"])
        assert np.min(np.abs(poles - lam)) < 1e-6 * abs(lam)


def test_cli_table_text_and_reduced_work(tmp_path, capsys):
    """One device, one row: the pipeline on reduced work; bad selections stop with one line."""
    from interarea.main import main

    c = write_controllers(tmp_path / "c.yaml")
    assert main(["evaluate", "--controllers", str(c), "--devices", "svc", "--scenario", "700 MW",
                 "--json", str(tmp_path / "one.json")]) == 0
    out = capsys.readouterr().out
    assert "Table V" in out and "700 MW" in out and "paper (closed)" in out
    doc = json.loads((tmp_path / "one.json").read_text())
    assert len(doc["rows"]) == 1 and doc["controllers"]["devices"] == ["svc"]
    m2 = doc["rows"][0]["modes"][1]
    assert m2["damping_ratio"] > doc["rows"][0]["open_loop_modes"][1]["damping_ratio"] + 0.02
    assert main(["evaluate", "--controllers", str(c), "--tables", "IX"]) == 2
    assert "not one of V, VI, VII" in capsys.readouterr().err
    assert main(["evaluate", "--controllers", str(c), "--devices", "cps"]) == 2
    assert "no entry for device 'cps'" in capsys.readouterr().err


def test_a_failing_operating_point_is_a_row_message():
    from dataclasses import replace

    from interarea.controllers.spec import load_controller_file
    from interarea.design.robustness.evaluate import evaluate

    bad = replace(TABLE_V[0], scenario="50 GW", tie_flow_mw=50000.0)
    ev = evaluate(load_controller_file(), [bad, TABLE_VII[2]])
    assert ev.rows[0].error is not None and ev.rows[0].error.startswith("power flow failed:")
    assert "\n" not in ev.rows[0].error
    assert ev.rows[1].error is None                     # the next row still runs
    j = ev.to_json()["rows"][0]
    assert j["modes"] == [] and j["passed"] is False and j["error"] == ev.rows[0].error


def test_motor_and_constant_current_plants_linearize():
    """The two points a plain angle shift cannot handle: the motor's EMF rotates with the angles; CC
    loads' D block is rounding noise. The reduced model keeps every eigenvalue but the common-rotation zero."""
    import tempfile
    from pathlib import Path

    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.design.linear.linearize import common_rotation, linearize_fmu, relative_angle_model
    from interarea.plant_fmu.builder import build_fmu

    for case in (load_case().with_motor(True), load_case().with_load_model("cc")):
        op = solve_operating_point(case, FlowTargets(tie_flow_mw=700))
        with tempfile.TemporaryDirectory() as tmp:
            full = linearize_fmu(build_fmu(op, Path(tmp) / "p.fmu"), ["line_8_9.P"])
        s = common_rotation(full)
        assert np.max(np.abs(full.a @ s)) < 1e-6 * np.max(np.abs(full.a))
        red = relative_angle_model(full)
        assert red.n_states == full.n_states - 1
        ev_full = np.linalg.eigvals(full.a)
        ev_red = np.linalg.eigvals(red.a)
        # Removing the common rotation takes one zero away: the absolute-angle model has the double
        # zero of common angle and common speed (a Jordan block, numerically split to ~1e-4), the
        # reduced one only the common speed; every other eigenvalue is kept.
        small = 1e-2
        assert np.sum(np.abs(ev_full) < small) == 2 and np.sum(np.abs(ev_red) < small) == 1
        rest = ev_full[np.abs(ev_full) >= small]
        kept = ev_red[np.abs(ev_red) >= small]
        assert len(rest) == len(kept)
        for lam in kept:
            assert np.min(np.abs(rest - lam)) < 1e-6 * max(1.0, abs(lam))
