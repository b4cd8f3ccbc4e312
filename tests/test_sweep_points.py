"""The robustness sweep's linear space and the classification of its points (interarea.sweep.points).

Each classification is checked on a point whose answer is known independently of the code under
test: an outage that islands the network (a graph search of the case file's branches written
here), the outage of 41-40 whose open loop is unstable (the plant FMU linearized by
python-control's ``linearize``, participation factors from scipy's eigenvectors), the outage of
50-51 that has no power flow (PYPOWER fails too). The band modes followed into the closed loop
are checked against the closed loop of python-control's ``feedback`` and a brute-force tracking.
"""

from __future__ import annotations

import tempfile
import tomllib
from collections import defaultdict, deque
from ctypes import c_double
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from pypower.api import runpf

from interarea.controllers.spec import load_controller_file, parse_controller_text
from interarea.core.blas import single_blas_thread
from interarea.design.grid.case import load_case
from interarea.design.grid.casegen import DEFAULT_CASE
from interarea.design.grid.opspec import OperatingPointSpec
from interarea.plant_fmu.builder import build_fmu
from interarea.sweep.points import (
    CLASSES,
    DEFAULT_LOADINGS,
    default_points,
    evaluate_point,
    load_points_file,
    make_point,
)

from controller_files import washout_lag_file
from fmu_fixtures import Instance
from pypower_oracle import PYPOWER_OPTIONS, pypower_case

RAW = tomllib.loads(DEFAULT_CASE.read_text())


def raw_outage_names() -> list[str]:
    """Every circuit of the case file as an outage name, written from the raw TOML."""
    pairs = defaultdict(int)
    for br in RAW["branch"]:
        pairs[frozenset((br["from"], br["to"]))] += 1
    names = []
    for br in RAW["branch"]:
        base = f"{br['from']}-{br['to']}"
        names.append(f"{base}:{br.get('circuit', 1)}" if pairs[frozenset((br["from"], br["to"]))] > 1 else base)
    return names


def cut_off_buses(removed: int) -> set[int]:
    """Buses that lose every path to the swing bus when raw branch number ``removed`` is out (BFS)."""
    adj = defaultdict(list)
    for k, br in enumerate(RAW["branch"]):
        if k != removed:
            adj[br["from"]].append(br["to"])
            adj[br["to"]].append(br["from"])
    swing = next(b["bus"] for b in RAW["bus"] if b["type"] == "slack")
    seen, todo = {swing}, deque([swing])
    while todo:
        for nb in adj[todo.popleft()]:
            if nb not in seen:
                seen.add(nb)
                todo.append(nb)
    return {b["bus"] for b in RAW["bus"]} - seen


@pytest.fixture(scope="module")
def committed_text():
    return load_controller_file(None).text


def task(point, text, step=0.01):
    return {"point": point, "controllers_yaml": text, "step": step}


def test_default_space_has_every_outage_loading_load_model_and_the_motor():
    pts = default_points()
    names = [p["name"] for p in pts]
    assert len(set(names)) == len(names)
    outages = [p["outages"] for p in pts if p["kind"] == "outage"]
    assert outages == [[o] for o in raw_outage_names()]           # each circuit on its own, the ties too
    assert ["1-2:1"] in outages and ["1-2:2"] in outages and ["8-9"] in outages
    assert all(p["tie_flow_mw"] == 700.0 and p["load_model"] is None and not p["motor"]
               for p in pts if p["kind"] in ("base", "outage"))
    loads = sorted(p["tie_flow_mw"] for p in pts if p["kind"] in ("base", "loading"))
    assert loads == [100.0 * k for k in range(1, 11)] == list(DEFAULT_LOADINGS)
    assert [p["load_model"] for p in pts if p["kind"] == "load_model"] == ["ci", "cc", "cp", "pst"]
    (motor,) = [p for p in pts if p["kind"] == "motor"]
    assert motor["motor"] and motor["name"] == f"motor at bus {RAW['induction_motor']['bus']}"
    # the sample: 20 distinct combinations, reproducible, none islanding, none a one-at-a-time point
    sample = [p for p in pts if p["kind"] == "sample"]
    assert len(sample) == 20
    combos = {(p["outages"][0], p["tie_flow_mw"], p["load_model"]) for p in sample}
    assert len(combos) == 20
    index = {n: k for k, n in enumerate(raw_outage_names())}
    assert all(not cut_off_buses(index[o]) for o, _, _ in combos)
    assert not any(mw == 700.0 and m == "ci" for _, mw, m in combos)       # the case's loads are all ci
    assert default_points(sample=20, seed=1) == pts
    assert [p["name"] for p in default_points(sample=20, seed=2) if p["kind"] == "sample"] != \
           [p["name"] for p in sample]


def test_pst_load_model_is_the_mix_of_pst_data16m():
    # PST's data16m.m load_con: every load bus "bus 0 0 .5 0" -- no constant power, 0.5 of the active
    # load constant current, no constant reactive current; the rest constant impedance.
    case = load_case().with_load_model("pst")
    assert all(b.load_p_mix == (0.5, 0.5, 0.0) and b.load_q_mix == (1.0, 0.0, 0.0) for b in case.buses)


def test_an_islanding_outage_has_no_power_flow(committed_text):
    islanding = {name: cut_off_buses(k) for k, name in enumerate(raw_outage_names()) if cut_off_buses(k)}
    assert "52-68" in islanding and islanding["52-68"] == {68}      # G16 hangs on its step-up alone
    for name, buses in islanding.items():
        res = evaluate_point(task(make_point(f"outage {name}", "outage", 700, outages=[name]), committed_text))
        assert res["class"] == "no_power_flow" and res["cause"] == "islanding", name
        shown = res["reason"].split("bus(es) ")[1].split(" lose")[0]
        named = {int(b) for b in shown.removesuffix(" ...").split(", ")}
        # the message names at most 12 buses (the swing's own step-up cuts off all the others)
        assert named == buses if len(buses) <= 12 else (len(named) == 12 and named <= buses), name
        assert res["modes"] == [] and res["stable"] is None


def test_the_outage_of_50_51_has_no_power_flow_and_pypower_fails_too(committed_text):
    res = evaluate_point(task(make_point("o", "outage", 700, outages=["50-51"]), committed_text))
    assert res["class"] == "no_power_flow" and res["cause"] == "collapse"
    assert "voltage collapse" in res["reason"] and "weakest buses are 49" in res["reason"]
    assert res["buses"][0] == 49
    # PYPOWER, at the scheduled dispatch (where the tie-flow iteration starts) and at the 700 MW one
    scale = OperatingPointSpec(tie_flow_mw=700).solve().dispatch_scale
    for s in (1.0, scale):
        ppc, _ = pypower_case(DEFAULT_CASE, gen_scale=s, out_of_service=((50, 51, 1),))
        _, ok = runpf(ppc, PYPOWER_OPTIONS)
        assert not ok, s


def fmu_state_matrix(op):
    """A of the plant FMU at ``op`` (absolute angles) by python-control's linearize of the FMU's
    Model Exchange derivatives, with the state names."""
    with tempfile.TemporaryDirectory() as tmp:
        inst = Instance(str(build_fmu(op, Path(tmp) / "p.fmu")), "me")
        try:
            inst.enter_continuous_time_mode(0.0)
            nx = inst.md.numberOfContinuousStates
            x0 = (c_double * nx)()
            inst.fmu.getContinuousStates(x0, nx)

            def rhs(t, x, u, params):
                inst.fmu.setContinuousStates((c_double * nx)(*x), nx)
                dx = (c_double * nx)()
                inst.fmu.getDerivatives(dx, nx)
                return np.array(dx)

            sys = ct.nlsys(rhs, None, inputs=0, outputs=nx, states=nx)
            lin = ct.linearize(sys, np.array(x0), [], eps=1e-7)
            names = [d.variable.derivative.name for d in inst.md.derivatives]
        finally:
            inst.close()
    return np.asarray(lin.A), names


def test_the_outage_of_41_40_leaves_an_unstable_open_loop(committed_text):
    res = evaluate_point(task(make_point("o", "outage", 700, outages=["41-40"]), committed_text))
    assert res["class"] == "open_loop_unstable"
    lam = complex(*res["unstable"]["eigenvalue"])
    # independently: the FMU linearized by python-control, its angles made relative to G13 here
    # (z_k = delta_k - delta_13, delta_13 dropped: the common rotation's exact zero goes), and the
    # textbook participation factors |v_k w_k| from scipy's left and right eigenvectors
    a, names = fmu_state_matrix(OperatingPointSpec(tie_flow_mw=700, outages=("41-40",)).solve())
    r = names.index("G13.delta_abs")
    keep = [k for k in range(len(names)) if k != r]
    sel = np.eye(len(names))
    for k, n in enumerate(names):
        if n.endswith(".delta_abs"):
            sel[k, r] -= 1.0
    a_rel = sel[keep] @ a @ np.eye(len(names))[:, keep]
    ev, w, v = sla.eig(a_rel, left=True, right=True)
    i = int(np.argmax(ev.real))
    assert ev[i].real > 0.02 and abs(ev[i].imag) < 1e-9
    assert abs(lam - ev[i]) < 1e-3 and res["open_loop_max_real"] == lam.real
    p = np.abs(v[:, i] * np.conj(w[:, i]))
    top = [names[keep[k]] for k in np.argsort(-p)[:5]]
    assert res["unstable"]["states"][0] == top[0] == "G9.pss.x_w"
    assert len(set(res["unstable"]["states"]) & set(top)) >= 4
    # the loop was closed anyway (criterion L4 compares the real parts)
    assert res["stable"] is False and res["closed_loop_max_real"] > 0 and len(res["modes"]) == 4


def test_the_base_point_is_evaluated_as_interarea_evaluate_does(committed_text):
    from interarea.design.robustness.evaluate import evaluate
    from interarea.design.robustness.paper_tables import TABLE_V

    res = evaluate_point(task(make_point("700 MW", "base", 700), committed_text))
    assert res["class"] == "evaluated" and res["unstable"] is None and res["open_loop_max_real"] < 0
    row = next(r for r in TABLE_V if r.tie_flow_mw == 700)
    (ref,) = evaluate(parse_controller_text(committed_text), [row]).rows
    assert [m["number"] for m in res["modes"]] == [1, 2, 3, 4]
    for m, r in zip(res["modes"], ref.modes):
        assert (m["damping_ratio"], m["freq_hz"], m["open_loop_damping_ratio"]) == \
               (r.closed_zeta, r.closed_freq, r.open_zeta)
    assert res["stable"] is ref.stable is True and res["closed_loop_max_real"] == ref.max_real
    assert res["sampled_stable"] is ref.sampled.stable and res["sampled_max_abs_z"] == ref.sampled.max_abs
    assert res["other_modes"] and all(0.1 <= m["open_loop_freq_hz"] <= 2.0 for m in res["other_modes"])
    losses = [m["open_loop_damping_ratio"] - m["damping_ratio"] for m in res["modes"] + res["other_modes"]]
    assert res["max_damping_loss"] == max(losses)
    assert set(res) >= {"name", "class", "stable", "sampled_stable", "modes"} and res["class"] in CLASSES


def test_every_band_mode_is_followed_into_the_closed_loop():
    from interarea.design.linear.closedloop import close_loops
    from interarea.design.linear.plant import linear_plant
    from interarea.design.robustness.evaluate import BAND_HZ, EXTRA_OUTPUTS, closed_loop_modes, loop_controllers

    cfile = parse_controller_text(washout_lag_file({"svc": 0.05, "csc": -0.05}))
    ctrls = loop_controllers(cfile)
    op = OperatingPointSpec(tie_flow_mw=700).solve()
    lin = linear_plant(op, list(dict.fromkeys([s for s, _ in ctrls.values()] + list(EXTRA_OUTPUTS))))
    plain = closed_loop_modes(lin, op.case, ctrls)
    lm = closed_loop_modes(lin, op.case, ctrls, band_hz=BAND_HZ)
    assert [m.closed_loop for m in lm.modes] == [m.closed_loop for m in plain.modes]   # the tables' modes unchanged
    # the band modes start at every open-loop eigenvalue of 0.1-2 Hz but the inter-area ones
    ev = np.linalg.eigvals(lin.a)
    f = ev.imag / (2 * np.pi)
    band = ev[(f >= 0.1) & (f <= 2.0)]
    named = [m.open_loop for m in lm.modes]
    expected = sorted((lam for lam in band if min(abs(lam - n) for n in named) > 1e-9), key=lambda z: z.imag)
    got = sorted((m.open_loop for m in lm.band_modes), key=lambda z: z.imag)
    assert len(got) == len(expected) > 10 and np.allclose(got, expected, atol=1e-9)
    # ... and end at distinct eigenvalues of the closed loop computed by python-control's feedback
    plant = ct.ss(lin.a, lin.b, lin.c, lin.d)
    devs = list(ctrls)
    kk = ct.append(*(ct.ss(c.A, c.B, c.C, c.D) for _, c in ctrls.values()))
    route_in = np.zeros((len(devs), len(lin.output_names)))
    route_out = np.zeros((len(lin.input_names), len(devs)))
    for j, d in enumerate(devs):
        route_in[j, lin.output_names.index(ctrls[d][0])] = 1.0
        route_out[lin.input_names.index(f"{d}.u_ss"), j] = 1.0
    kbig = ct.ss(kk.A, kk.B @ route_in, route_out @ kk.C, route_out @ kk.D @ route_in)
    poles = ct.feedback(plant, kbig, sign=+1).poles()
    ends = np.array([m.closed_loop for m in lm.modes + lm.band_modes])
    for lam in ends:
        assert np.min(np.abs(poles - lam)) < 1e-8 * max(1.0, abs(lam))
    assert len({(round(z.real, 9), round(z.imag, 9)) for z in ends}) == len(ends)
    # ... the same labels as a brute-force nearest-neighbour tracking in 200 uniform steps
    cur = np.array([m.open_loop for m in lm.modes + lm.band_modes])
    with single_blas_thread():   # threads of a BLAS only spin on these small matrices
        for k in np.linspace(0, 1, 201)[1:]:
            evk = np.linalg.eigvals(close_loops(lin, {d: (s, c.scaled(k)) for d, (s, c) in ctrls.items()}).a)
            cur = np.array([evk[np.argmin(np.abs(evk - lam))] for lam in cur])
    assert np.allclose(ends, cur, atol=1e-8)


def test_a_points_file_gives_exactly_its_points(tmp_path):
    f = tmp_path / "points.yaml"
    f.write_text("- {name: base, tie_flow_mw: 700}\n"
                 "- {name: two out, tie_flow_mw: 500.0, load_model: pst, motor: true, outages: ['1-2:1', '8-9']}\n")
    pts = load_points_file(f)
    assert pts == [make_point("base", "user", 700.0),
                   make_point("two out", "user", 500.0, load_model="pst", motor=True, outages=["1-2:1", "8-9"])]


@pytest.mark.parametrize("text, message", [
    ("- {name: a, tie_flow_mw: 700, colour: red}\n", "unknown key 'colour'"),
    ("- {tie_flow_mw: 700}\n", "missing 'name'"),
    ("- {name: a}\n", "missing 'tie_flow_mw'"),
    ("- {name: a, tie_flow_mw: 700}\n- {name: a, tie_flow_mw: 600}\n", "used twice"),
    ("- {name: a, tie_flow_mw: .nan}\n", "not a finite number"),
    ("- {name: a, tie_flow_mw: 700, load_model: zip}\n", "load_model 'zip' is not one of ci, cc, cp, pst"),
    ("- {name: a, tie_flow_mw: 700, outages: ['8-99']}\n", "no branch between buses 8 and 99"),
    ("- {name: a, tie_flow_mw: 700, motor: 1}\n", "motor = 1 is not true or false"),
    ("{name: a}\n", "expected a non-empty list"),
], ids=["key", "name", "flow", "twice", "nan", "model", "outage", "motor", "not-a-list"])
def test_a_bad_points_file_is_refused_with_the_entry_named(tmp_path, text, message):
    from interarea.core.errors import UserError

    f = tmp_path / "points.yaml"
    f.write_text(text)
    with pytest.raises(UserError, match=message):
        load_points_file(f)
