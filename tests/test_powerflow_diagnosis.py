"""Power-flow failures say why: the diagnosis checked against PYPOWER and hand formulas.

The reasons (``PowerFlowFailure.reason``) and the buses named are checked by
independent computations: PYPOWER's own continuation (warm-started from its
previous solution) on the same scale factor -- solvable up to the reported
margin, not a little beyond, and its fastest-falling voltage at the named
bus -- and V1*V2/X and area balances worked out from the raw TOML case.
"""

from __future__ import annotations

import copy
import re
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest
from pypower.api import ppoption, runpf
from pypower.idx_brch import F_BUS, PF, PT, T_BUS
from pypower.idx_bus import BUS_I, PD, QD, VA, VM
from pypower.idx_gen import PG

from interarea.core.errors import ConvergenceError
from interarea.design.grid.case import load_case
from interarea.design.grid.casegen import DEFAULT_CASE
from interarea.design.grid.network import DeviceSettings
from interarea.design.grid.pfdiagnosis import TIME_BUDGET_S, V_BOUND_PU, PowerFlowFailure, diagnose_power_flow, follow
from interarea.design.grid.powerflow import FlowTargets, power_flow_problem, solve_operating_point

from pypower_oracle import PYPOWER_OPTIONS, pypower_case, pypower_solve

RAW = tomllib.loads(DEFAULT_CASE.read_text())
BUS = {b["bus"]: b for b in RAW["bus"]}
X = {(br["from"], br["to"]): br["x_pu"] for br in RAW["branch"]}
MVA = RAW["base_mva"]
#: Near the nose the Jacobian is ill-conditioned; 1e-10 pu is what our own NR uses.
ORACLE = ppoption(PYPOWER_OPTIONS, PF_TOL=1e-10)
#: How far beyond the reported margin PYPOWER must already fail (scale units).
BEYOND = 0.02


# ---------------------------------------------------------------------------
# PYPOWER continuation and hand formulas (independent of interarea.design)
# ---------------------------------------------------------------------------

def _loading(ppc: dict, lam: float) -> dict:
    """Every scheduled injection times lam: loads (with the SVC's Q, a negative QD) and generation."""
    p = copy.deepcopy(ppc)
    p["bus"][:, PD] *= lam
    p["bus"][:, QD] *= lam
    p["gen"][:, PG] *= lam
    return p


def _run(ppc: dict, start: dict | None = None) -> dict | None:
    """PYPOWER solution (None if it does not converge), warm-started from ``start``'s voltages."""
    if start is not None:
        ppc = copy.deepcopy(ppc)
        ppc["bus"][:, VM] = start["bus"][:, VM]
        ppc["bus"][:, VA] = start["bus"][:, VA]
    res, ok = runpf(ppc, ORACLE)
    return res if ok else None


def _chain(make, params) -> list:
    """PYPOWER's own continuation: each point warm-started from the previous solution."""
    out, prev = [], None
    for t in params:
        prev = _run(make(t), prev)
        assert prev is not None, f"PYPOWER does not converge at {t:.4f}, inside the reported margin"
        out.append(prev)
    return out


def _drops(path: list) -> dict[int, float]:
    """Voltage change per bus over PYPOWER's last continuation step."""
    drop = path[-1]["bus"][:, VM] - path[-2]["bus"][:, VM]
    return dict(zip(path[-1]["bus"][:, BUS_I].astype(int).tolist(), drop))


def _fastest_falling(path: list) -> int:
    drops = _drops(path)
    return min(drops, key=drops.get)


def _falls_fastest(path: list, bus: int, rel: float = 0.01) -> bool:
    """True if ``bus`` falls within ``rel`` of the fastest (near-ties, e.g. 47/48, flip with the step)."""
    drops = _drops(path)
    return drops[bus] <= (1.0 - rel) * min(drops.values())


def _lowest(res: dict) -> int:
    return int(res["bus"][np.argmin(res["bus"][:, VM]), BUS_I])


def _nets_to_nyps_mw(res: dict) -> float:
    """Interchange from PYPOWER's branch flows, at the area-1 end of each tie."""
    total = 0.0
    for row in res["branch"]:
        f, t = int(row[F_BUS]), int(row[T_BUS])
        areas = BUS[f]["area"], BUS[t]["area"]
        if areas == (1, 2):
            total += row[PF]
        elif areas == (2, 1):
            total += row[PT]
    return total


def _net_mw(buses) -> float:
    return sum(BUS[b]["p_gen_pu"] - BUS[b]["p_load_pu"] for b in buses) * MVA


def _component(start: int, removed: set) -> set:
    """Buses reached from ``start`` over the case's branches minus ``removed`` (unordered pairs)."""
    adj: dict[int, set] = {}
    for br in RAW["branch"]:
        if frozenset((br["from"], br["to"])) not in removed:
            adj.setdefault(br["from"], set()).add(br["to"])
            adj.setdefault(br["to"], set()).add(br["from"])
    seen, stack = {start}, [start]
    while stack:
        for w in adj.get(stack.pop(), ()):
            if w not in seen:
                seen.add(w)
                stack.append(w)
    return seen


def _lossless_nets_scale(tie_mw: float) -> float:
    """G1..G9 factor from the NETS balance without losses: sum(P_G1..G9) s - NETS load = tie."""
    nets = [b for b in RAW["bus"] if b["area"] == 1]
    scaled = set(RAW["dispatch"]["scaled_generator_buses"])
    g = sum(b["p_gen_pu"] for b in nets if b["bus"] in scaled)
    other = sum(b["p_gen_pu"] for b in nets if b["bus"] not in scaled) - sum(b["p_load_pu"] for b in nets)
    return (tie_mw / MVA - other) / g


def _cap_mw(pairs) -> float:
    """Sum of V1*V2/X over branches between PQ buses, at the voltage bound."""
    for pair in pairs:
        assert all(BUS[b]["type"] == "PQ" for b in pair)
    return sum(V_BOUND_PU ** 2 / X[pair] for pair in pairs) * MVA


# ---------------------------------------------------------------------------
# The failures, each solved (and diagnosed) once
# ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def case():
    return load_case()


def _fail(case, outages=(), **targets) -> tuple[PowerFlowFailure, float]:
    c = case.with_outages(list(outages)) if outages else case
    t0 = time.perf_counter()
    with pytest.raises(ConvergenceError) as info:
        solve_operating_point(c, FlowTargets(**targets))
    elapsed = time.perf_counter() - t0
    assert isinstance(info.value, PowerFlowFailure), str(info.value)
    return info.value, elapsed


_FAILURES: dict = {}


@pytest.fixture(scope="module")
def failure(case):
    def get(key):
        if key not in _FAILURES:
            tie, outages = key
            _FAILURES[key] = _fail(case, outages, tie_flow_mw=tie)
        return _FAILURES[key]
    return get


REPRODUCTIONS = [(700.0, ("50-52",)), (-5000.0, ()), (700.0, ("50-51",))]


# ---------------------------------------------------------------------------
# The three reproductions: a reason in words, one line, the old numbers kept
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("key", REPRODUCTIONS, ids=["700-out-50-52", "minus-5000", "700-out-50-51"])
def test_reproductions_say_voltage_collapse(failure, key):
    exc, elapsed = failure(key)
    msg = str(exc)
    assert exc.reason == "collapse" and msg.startswith("voltage collapse")
    assert "\n" not in msg
    assert exc.buses and all(re.search(rf"\b{b} \(\d\.\d\d pu\)", msg) for b in exc.buses)
    # The original numbers end the message and stay on the exception.
    assert re.search(r"\(Newton-Raphson: largest mismatch \S+ pu after \d+ iterations\)$", msg)
    assert exc.iterations == 30 and exc.mismatch > 1e-10
    # Bounded: far below the diagnosis's own budget (0.1-0.2 s here).
    assert elapsed < TIME_BUDGET_S


@pytest.mark.parametrize("outage, key", [("50-52", (50, 52, 1)), ("50-51", (50, 51, 1))])
def test_outage_collapse_margin_and_weakest_bus_agree_with_pypower(failure, outage, key):
    exc, _ = failure((700.0, (outage,)))
    lam = exc.loadable_fraction
    assert 0.5 < lam < 1.0
    assert f"about {100 * lam:.0f} %" in str(exc)
    assert f"outage {outage}" in str(exc)
    base, _ = pypower_case(DEFAULT_CASE, out_of_service=(key,))
    assert _run(base) is None, "PYPOWER converges where ours was said to have no solution"
    path = _chain(lambda t: _loading(base, t), np.r_[np.linspace(0.0, lam - 0.01, 12), lam])
    assert _run(_loading(base, lam + BEYOND), start=path[-1]) is None
    assert _fastest_falling(path) == exc.buses[0] == 49
    assert _falls_fastest(path, 49)
    assert _lowest(path[-1]) == exc.buses[0]


@pytest.mark.parametrize("tie", [-5000.0, 3000.0])
def test_dispatch_collapse_limit_agrees_with_pypower(failure, tie):
    exc, _ = failure((tie, ()))
    assert exc.reason == "collapse"
    assert "negative generation" not in str(exc)
    # Lossless NETS balance by hand: a positive factor, so not a negative-generation case.
    assert exc.required_scale == pytest.approx(_lossless_nets_scale(tie), rel=1e-12)
    assert exc.required_scale > 0
    s_lim = exc.scale_limit
    step = -0.01 if tie < 0 else 0.01
    path = _chain(lambda s: pypower_case(DEFAULT_CASE, gen_scale=s)[0],
                  np.r_[np.linspace(1.0, s_lim - step, 10), s_lim - step / 10, s_lim])
    assert _run(pypower_case(DEFAULT_CASE, gen_scale=s_lim + np.sign(step) * BEYOND)[0],
                start=path[-1]) is None
    # The interchange at the nose, from PYPOWER's flows, is the reported limit, short of the target.
    ic = _nets_to_nyps_mw(path[-1])
    assert ic == pytest.approx(exc.limit_mw, abs=0.1)
    assert f"about {exc.limit_mw:.0f} MW" in str(exc)
    assert (ic - tie) * np.sign(step) < 0
    # Buses 47 and 48 (a short double circuit) fall within 0.1 % of each other
    # going down: accept either, as long as PYPOWER's fastest is named.
    assert _falls_fastest(path, exc.buses[0])
    assert _fastest_falling(path) in exc.buses


# ---------------------------------------------------------------------------
# Bottlenecks: transfers above V1*V2/X, by hand
# ---------------------------------------------------------------------------

def test_radial_export_above_v1v2_over_x(case):
    """With 50-52 and 41-40 out, areas 3-5 hang on 49-52 alone."""
    exc, _ = _fail(case, ("50-52", "41-40"), tie_flow_mw=700.0)
    group = _component(52, {frozenset((50, 52)), frozenset((41, 40)), frozenset((49, 52))})
    assert group == {41, 42, 52, 66, 67, 68}
    assert exc.reason == "supply" and "no feasible export" in str(exc)
    assert set(exc.buses) == group and exc.branches == ["49-52"]
    need, cap = _net_mw(group), _cap_mw([(49, 52)])
    assert exc.transfer_mw == pytest.approx(need, abs=1e-6)
    assert exc.capacity_mw == pytest.approx(cap, rel=1e-9)
    assert need > cap
    assert _run(pypower_case(DEFAULT_CASE, out_of_service=((50, 52, 1), (41, 40, 1)))[0]) is None


def test_pocket_around_the_swing_bus(case):
    """With 36-37 out, the 6000 MW load at 37 and the swing bus are fed over 44-45 and 39-45 only."""
    exc, _ = _fail(case, ("36-37",), tie_flow_mw=700.0)
    pocket = _component(37, {frozenset((36, 37)), frozenset((44, 45)), frozenset((39, 45))})
    assert pocket == {37, 39, 43, 44, 65}
    assert exc.reason == "supply" and "no feasible supply at buses 37, 39, 43, 44" in str(exc)
    assert set(exc.buses) == pocket - {65} and set(exc.branches) == {"44-45", "39-45"}
    rest = set(BUS) - pocket
    need, cap = _net_mw(rest), _cap_mw([(44, 45), (39, 45)])
    assert exc.transfer_mw == pytest.approx(need, abs=1e-6)
    assert exc.capacity_mw == pytest.approx(cap, rel=1e-9)
    assert need > cap
    assert _run(pypower_case(DEFAULT_CASE, out_of_service=((36, 37, 1),))[0]) is None


def test_tie_flow_beyond_the_ties(failure):
    exc, _ = failure((9000.0, ()))
    msg = str(exc)
    assert exc.reason == "supply" and "no feasible export from the NETS buses" in msg
    assert set(exc.branches) == {"1-2:1", "1-2:2", "8-9", "1-27"}
    cap = (2 * V_BOUND_PU ** 2 / X[(1, 2)] + V_BOUND_PU ** 2 / X[(8, 9)] + V_BOUND_PU ** 2 / X[(1, 27)]) * MVA
    assert exc.capacity_mw == pytest.approx(cap, rel=1e-9)
    assert exc.transfer_mw == pytest.approx(9000.0, abs=1e-6) and 9000.0 > cap
    # The outer iteration's numbers are still there, as the CLI test expects.
    assert re.search(r"after \d+ iterations, largest error [\d.]+ MW", msg)


def test_import_above_the_nets_load_needs_negative_generation(failure):
    exc, _ = failure((-6000.0, ()))
    s = _lossless_nets_scale(-6000.0)
    assert s < 0
    assert exc.reason == "dispatch" and "negative generation" in str(exc)
    assert exc.required_scale == pytest.approx(s, rel=1e-12)
    assert f"scaled by about {s:.2f}" in str(exc)


# ---------------------------------------------------------------------------
# Honesty, bounds, and the happy path
# ---------------------------------------------------------------------------

def test_no_cause_found_is_said(case):
    """A solvable point handed to the diagnosis: the continuation reaches 100 %, no reason invented."""
    prob = power_flow_problem(case, DeviceSettings.from_case(case), 1.0)
    fake = ConvergenceError("power flow did not converge: largest mismatch 1.0 pu after 30 iterations",
                            iterations=30, mismatch=1.0)
    exc = diagnose_power_flow(prob, fake)
    assert exc.reason == "unknown" and "no cause was found" in str(exc)
    assert exc.loadable_fraction == 1.0 and exc.iterations == 30


def test_continuation_stops_at_its_deadline(case):
    prob = power_flow_problem(case, DeviceSettings.from_case(case), 1.0)
    path = follow(prob, lambda lam: lam * prob.sbus, 0.0, 1.0, prob.v_flat, deadline=time.monotonic())
    assert path.status == "budget" and path.solves == 1


def test_solvable_cases_unaffected_and_never_diagnosed(case, monkeypatch):
    import interarea.design.grid.pfdiagnosis as diag

    def boom(*args, **kwargs):
        raise AssertionError("the diagnosis ran on a converging case")
    monkeypatch.setattr(diag, "diagnose_power_flow", boom)
    monkeypatch.setattr(diag, "diagnose_targets", boom)
    res = solve_operating_point(case.with_outages(["1-2:1"]), FlowTargets(tie_flow_mw=700.0))
    assert res.nets_to_nyps_mw == pytest.approx(700.0, abs=0.1)
    oracle = pypower_solve(DEFAULT_CASE, gen_scale=res.dispatch_scale, out_of_service=((1, 2, 1),))
    idx = res.case.bus_index()
    for b, (vm, va) in oracle["buses"].items():
        assert res.vm[idx[b]] == pytest.approx(vm, abs=1e-6)
        assert res.va_deg[idx[b]] == pytest.approx(va, abs=1e-4)
    for k, i in enumerate(res.branch_index):
        br = res.case.branches[i]
        pf, qf, pt, qt = oracle["flows"][(br.from_bus, br.to_bus, br.circuit)]
        got = np.array([res.s_from[k].real, res.s_from[k].imag, res.s_to[k].real, res.s_to[k].imag]) * MVA
        assert np.allclose(got, [pf, qf, pt, qt], atol=1e-4), br.label


# ---------------------------------------------------------------------------
# The CLI: one line, status 2, the reason in words
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("args, words", [
    (["--tie-flow", "700", "--outage", "50-52"], [r"^interarea powerflow: error: voltage collapse",
                                                  r"outage 50-52", r"weakest buses are 49 "]),
    (["--tie-flow", "-5000"], [r"voltage collapse", r"interchange reaches only about -\d+ MW",
                               r"weakest buses are \d+ "]),
    (["--tie-flow", "700", "--outage", "50-51"], [r"voltage collapse", r"outage 50-51",
                                                  r"weakest buses are 49 "]),
])
def test_cli_reproductions_one_line_with_reason(tmp_path, args, words):
    r = subprocess.run([sys.executable, "-m", "interarea", "powerflow", *args, "--json", "pf.json"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("interarea")]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert re.search(w, lines[0]), lines[0]
    assert not (tmp_path / "pf.json").exists()
