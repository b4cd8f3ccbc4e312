"""The fault sweep (interarea.sweep.faults): the default space, a user's file, one fault run and classified.

Independent answers: loss of synchronism from a plain fmpy ``simulate_fmu`` of the plant FMU with
its own scheduled fault (``sched.*`` parameters: no bridge, no events, no controllers), the angles
read from its result; connectivity by a breadth-first search over the case's branches written
here; the settling metric against damped sinusoids whose envelope is known in closed form; the
time at a limit on a signal built with known stretches; the ROS 2 lockstep run against the
in-process one.
"""

from __future__ import annotations

import json
import math
import os
from collections import deque

import numpy as np
import pytest
import yaml

from interarea.controllers.spec import load_controller_file
from interarea.core.errors import UserError
from interarea.core.metrics import OSCILLATION_BAND_HZ, settling_after
from interarea.design.grid.case import load_case
from interarea.design.grid.opspec import OperatingPointSpec, post_fault_point
from interarea.plant_fmu.fmucache import operating_point_fmu
from interarea.sweep import faults as F
from interarea.wire.topics import signal_topic

from ros_helpers import cache_dir, domain_id

#: Bus 29 cleared by opening 28-29 (the default clearing there: its most loaded branch) at 700 MW:
#: G9 (at bus 61, behind 29) is pushed past 180 degrees within half a second of the clearing. The
#: network without 28-29 has a power flow (it is one of the linear space's evaluated outages).
LOST = {"name": "bus29-28", "tie_flow_mw": 700.0, "bus": 29, "duration_s": 0.08, "open": ["line_28_29"],
        "load_model": None, "outages": []}
#: Bus 52 cleared by opening 49-52 (issue 13's example): the open loop survives. (Opening 50-52, its
#: most loaded branch, leaves no post-fault power flow: ``no_power_flow``.)
KEPT = {"name": "bus52-49", "tie_flow_mw": 700.0, "bus": 52, "duration_s": 0.08, "open": ["line_49_52"],
        "load_model": None, "outages": []}


@pytest.fixture(scope="module", autouse=True)
def fmu_cache():
    """The FMUs of this module built into the test session's cache, not the user's."""
    old = os.environ.get("INTERAREA_CACHE")
    os.environ["INTERAREA_CACHE"] = str(cache_dir())
    yield
    if old is None:
        os.environ.pop("INTERAREA_CACHE", None)
    else:
        os.environ["INTERAREA_CACHE"] = old


@pytest.fixture(scope="module")
def controllers_yaml():
    return load_controller_file(None).text


def scheduled_fault_angles(fault: dict, stop_time: float) -> tuple[np.ndarray, dict]:
    """The open-loop fault run by fmpy alone: the FMU's own fault schedule, every machine's angle."""
    from fmpy import read_model_description, simulate_fmu

    fmu = str(operating_point_fmu({"tie_flow_mw": fault["tie_flow_mw"]}))
    md = read_model_description(fmu)
    angles = [v.name for v in md.modelVariables if v.name.startswith("G") and v.name.endswith(".delta")]
    (line,) = fault["open"]
    t_c = 1.0 + fault["duration_s"]
    r = simulate_fmu(fmu, fmi_type="CoSimulation", stop_time=stop_time, output_interval=0.01, output=angles,
                     start_values={"sched.fault_bus": fault["bus"], "sched.fault_start": 1.0,
                                   "sched.fault_duration": fault["duration_s"], "sched.trip_line": line,
                                   "sched.trip_time": t_c})
    return r["time"], {a: r[a] for a in angles}


# -- the space --------------------------------------------------------------------------------------

def connected(buses: list[int], edges: list[tuple[int, int]]) -> bool:
    """Breadth-first search: every bus reached from the first over ``edges``."""
    adj = {b: [] for b in buses}
    for a, b in edges:
        adj[a].append(b)
        adj[b].append(a)
    seen, todo = {buses[0]}, deque([buses[0]])
    while todo:
        for n in adj[todo.popleft()]:
            if n not in seen:
                seen.add(n)
                todo.append(n)
    return len(seen) == len(buses)


def test_default_faults_every_bus_at_700_mw_and_a_seeded_sample_cleared_without_islanding():
    case = load_case()
    faults = F.default_faults(case, duration_s=0.08, loadings_sample=6, seed=3)
    buses = [b.number for b in case.buses]
    base = [f for f in faults if f["tie_flow_mw"] == 700.0]
    others = [f for f in faults if f["tie_flow_mw"] != 700.0]
    assert [f["bus"] for f in base] == buses
    assert len(others) == 6 and all(100 <= f["tie_flow_mw"] <= 1000 for f in others)
    assert len({f["name"] for f in faults}) == len(faults)
    assert all(f["duration_s"] == 0.08 for f in faults)
    # seeded: the same seed gives the same list, another seed another sample
    assert F.default_faults(case, loadings_sample=6, seed=3) == faults
    assert [f["name"] for f in F.default_faults(case, loadings_sample=6, seed=4)][len(buses):] != \
        [f["name"] for f in others]

    by_name = {br.name: br for br in case.branches}
    edges = [(br.from_bus, br.to_bus) for br in case.branches if br.in_service]
    flows = {}
    for f in faults:
        at_bus = [br for br in case.branches if br.in_service and f["bus"] in (br.from_bus, br.to_bus)]
        kept = [br for br in at_bus
                if connected(buses, [(x.from_bus, x.to_bus) for x in case.branches if x.in_service and x is not br])]
        if not f["open"]:
            # no opening: every branch at the bus is a bridge of the network graph
            assert not kept, f
            assert "without an opening" in f["note"]
            continue
        (name,) = f["open"]
        opened = by_name[name]
        rest = list(edges)
        rest.remove((opened.from_bus, opened.to_bus))
        assert connected(buses, rest), f
        assert opened in at_bus
        # the most loaded of the branches whose opening keeps the network connected
        tie = f["tie_flow_mw"]
        if tie not in flows:
            flows[tie] = OperatingPointSpec(tie_flow_mw=tie).solve(case)
        op = flows[tie]
        p = {id(br): abs(op.branch_flow(br.from_bus, br.to_bus, br.circuit).real) * case.base_mva for br in kept}
        # the most loaded of them after whose opening the network has a power flow: every more loaded
        # one has none (the same test the fault's run makes); when none has one, the most loaded
        heavier = [br for br in kept if p[id(br)] > p[id(opened)] + 1e-3]
        for br in heavier:
            with pytest.raises(UserError):
                post_fault_point(op, [br.label])
            assert br.label in f["note"] and "passed over" in f["note"], f
        if not heavier:
            assert "passed over" not in f["note"], f


# -- a user's file ---------------------------------------------------------------------------------

def test_load_faults_file_reads_exactly_the_faults_listed(tmp_path):
    listed = [{"name": "b52-49", "tie_flow_mw": 700, "bus": 52, "duration_s": 0.08, "open": ["line_49_52"]},
              {"name": "b1-none", "tie_flow_mw": 900.5, "bus": 1, "duration_s": 0.1, "open": [],
               "load_model": "cp", "outages": ["8-9"]}]
    path = tmp_path / "faults.yaml"
    path.write_text(yaml.safe_dump(listed))
    got = F.load_faults_file(path)
    assert [f["name"] for f in got] == ["b52-49", "b1-none"]
    for want, f in zip(listed, got):
        for k, v in want.items():
            assert f[k] == v, k
    assert got[0]["load_model"] is None and got[0]["outages"] == []


def test_load_faults_file_names_every_problem_on_a_line_of_its_own(tmp_path):
    case = load_case()
    radial = next(br for br in case.branches if 53 in (br.from_bus, br.to_bus))   # G1's step-up transformer
    entries = [
        {"name": "ok", "tie_flow_mw": 700, "bus": 52, "duration_s": 0.08, "open": ["line_49_52"]},
        {"name": "ok", "tie_flow_mw": "lots", "bus": 99, "duration_s": -0.1, "open": ["line_1_99"], "colour": 1},
        {"name": "islands", "tie_flow_mw": 700, "bus": 53, "duration_s": 0.08, "open": [radial.name]},
        {"name": "short", "bus": 1},
        "bus 7",
        {"name": "models", "tie_flow_mw": 700, "bus": 1, "duration_s": 0.08, "open": "line_1_2_1",
         "load_model": "zip", "outages": ["8-99"]},
    ]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(entries))
    with pytest.raises(UserError) as exc:
        F.load_faults_file(path)
    lines = str(exc.value).splitlines()
    want = [
        "faults[1] (ok): colour: unknown key",
        "faults[1] (ok): name: 'ok' is used by an earlier fault",
        "faults[1] (ok): tie_flow_mw: expected a finite number, found 'lots'",
        "faults[1] (ok): duration_s: expected a positive number, found -0.1",
        "faults[1] (ok): bus: 99 is not a bus of the case",
        "faults[1] (ok): open: 'line_1_99' is not a circuit of the case",
        f"faults[2] (islands): open: outage {radial.label} islands the network: bus(es) 53",
        "faults[3] (short): tie_flow_mw: missing",
        "faults[3] (short): duration_s: missing",
        "faults[3] (short): open: missing",
        "faults[4]: expected a mapping",
        "faults[5] (models): open: expected a list of circuit names",
        "faults[5] (models): load_model: load model 'zip' is not one of",
        "faults[5] (models): outages: branch '8-99': there is no branch between buses 8 and 99",
    ]
    assert len(lines) == len(want), "\n".join(lines)
    for w in want:
        assert sum(f"{path}: {w}" in line for line in lines) == 1, (w, lines)
    for text, msg in (("{name: x}", "expected a non-empty list of faults"), ("[", "not valid YAML"),
                      ("[]", "expected a non-empty list of faults")):
        path.write_text(text)
        with pytest.raises(UserError, match=msg):
            F.load_faults_file(path)
    with pytest.raises(UserError, match="cannot read the file"):
        F.load_faults_file(tmp_path / "missing.yaml")


# -- the measures on signals whose answer is known -----------------------------------------------------

def damped(t, amplitude, sigma, f_hz):
    return amplitude * np.exp(-sigma * t) * np.sin(2 * np.pi * f_hz * t)


def envelope_settling(amplitude, sigma, f_hz, t):
    """The 2 % settling of a damped sinusoid from its envelope: the band is 2 % of the largest
    deviation (found on a fine grid), the envelope enters it at ln(A / band) / sigma, and the last
    excursion outside it is a peak of |sin| within the half period before."""
    fine = np.linspace(0.0, t[-1], 200001)
    band = 0.02 * np.max(np.abs(damped(fine, amplitude, sigma, f_hz)))
    t_env = math.log(amplitude / band) / sigma
    return t_env - 0.5 / f_hz, t_env


def test_band_settling_of_a_damped_sinusoid_under_a_trend_and_a_fast_transient():
    t = np.arange(0.0, 29.0 + 1e-9, 0.01)
    swing = damped(t, 1.0, 0.3, 0.5)
    lo, hi = envelope_settling(1.0, 0.3, 0.5, t)
    # a field-flux-like trend (5 s) and a 3 Hz transient that outlasts the swing: both outside the band
    trend = 0.8 * (1.0 - np.exp(-t / 5.0)) + 2.0
    fast = 0.3 * np.exp(-0.15 * t) * np.sin(2 * np.pi * 3.0 * t)
    for y in (swing, swing + trend, swing + trend + fast):
        st = settling_after(t, y, 0.0, band_hz=OSCILLATION_BAND_HZ)
        assert lo - 0.05 <= st.after_s <= hi + 0.05, (st.after_s, lo, hi)
        assert abs(st.peak_deviation - np.max(np.abs(swing))) < 0.03
    # the trend-removed oscillation keeps the 3 Hz transient, which sets its settling: within 2 %
    # of the peak (about 1.1) only once 0.3 exp(-0.15 t) < 0.022, at about 17 s
    late = settling_after(t, swing + trend + fast, 0.0, trend_removed=True).after_s
    assert late is None or late > hi + 2.0, late
    with pytest.raises(ValueError, match="give one"):
        settling_after(t, swing, 0.0, trend_removed=True, band_hz=OSCILLATION_BAND_HZ)


class SyntheticRun:
    """A run's signals built here: ``series(topic)`` as a recording gives them."""

    def __init__(self, t, signals: dict):
        self.t = t
        self.signals = {signal_topic(k): v for k, v in signals.items()}

    def series(self, topic):
        return self.t, self.signals[topic]


def test_fault_measures_of_known_swings_with_and_without_control():
    t_c, step = 1.08, 0.01
    t = np.round(np.arange(0.0, 30.0 + 1e-9, step), 9)
    after = np.clip(t - t_c, 0.0, None)

    def run(sigma):
        return SyntheticRun(t, {n: 0.5 + damped(after, 1.0 + i, sigma, 0.4 + 0.1 * i)
                                for i, n in enumerate(F.SETTLING_SIGNALS)})

    well, poorly = run(0.35), run(0.05)
    per = F.signal_measures(well, poorly, t_c, step)
    window = after[t >= t_c]
    for i, n in enumerate(F.SETTLING_SIGNALS):
        a, f = 1.0 + i, 0.4 + 0.1 * i
        lo, hi = envelope_settling(a, 0.35, f, window)
        assert lo - 0.05 <= per[n]["settling_s"]["with"] <= hi + 0.05, n
        # 2 % of the peak at sigma = 0.05 is reached after ln(50) / 0.05 = 78 s: not within the run
        assert per[n]["settling_s"]["without"] is None, n
        # amplitude at 15 s after the clearing (the largest over one period of 0.15 Hz from there),
        # relative to the peak without control, of the swings themselves
        peak = np.max(np.abs(damped(np.linspace(0, 10, 100001), a, 0.05, f)))
        late = np.linspace(15.0, 15.0 + 1 / 0.15, 100001)
        for label, sigma in (("with", 0.35), ("without", 0.05)):
            want = np.max(np.abs(damped(late, a, sigma, f))) / peak
            assert per[n]["oscillation_at_15s"][label] == pytest.approx(want, rel=0.05), (n, label)
        assert per[n]["worse_than_open_loop"] is False
    # the other way round, control leaves the larger oscillation at 15 s
    swapped = F.signal_measures(poorly, well, t_c, step)
    assert all(swapped[n]["worse_than_open_loop"] for n in F.SETTLING_SIGNALS)
    # both settled long before 15 s: a larger remainder under 2 % of the peak is not "worse"
    fast, faster = run(1.0), run(1.5)
    assert not any(F.signal_measures(fast, faster, t_c, step)[n]["worse_than_open_loop"]
                   for n in F.SETTLING_SIGNALS)


def test_time_at_a_limit_and_the_longest_stretch_after_5_s():
    lo, hi = -1.0, 3.0                        # range 4: "at a limit" within 0.004 of one
    t = np.round(np.arange(0.0, 30.0 + 1e-9, 0.01), 9)
    y = np.full(t.size, 1.0)
    stretches = [(2.0, 4.0, hi), (4.5, 5.8, lo), (8.0, 11.5, hi - 0.003), (20.0, 21.0, lo + 0.001)]
    for a, b, v in stretches:
        y[(t >= a - 1e-9) & (t < b - 1e-9)] = v
    y[(t >= 25.0) & (t < 27.0)] = hi - 0.005  # just outside the 0.1 % band: not at the limit
    total, longest = F.limit_seconds(t, y, lo, hi)
    assert total == pytest.approx(2.0 + 1.3 + 3.5 + 1.0, abs=1e-9)
    assert longest == pytest.approx(3.5, abs=1e-9)
    # a stretch across 5 s counts from 5 s on
    _, longest_early = F.limit_seconds(t, np.where((t >= 4.0) & (t < 6.2), hi, 1.0), lo, hi)
    assert longest_early == pytest.approx(1.2, abs=1e-9)
    # at the limit to the end: the last sample is the end instant and lasts nothing
    total_end, longest_end = F.limit_seconds(t, np.where(t >= 10.0, lo, 0.0), lo, hi)
    assert total_end == pytest.approx(20.0, abs=1e-9) and longest_end == pytest.approx(20.0, abs=1e-9)


# -- faults through the co-simulation ----------------------------------------------------------------

def test_a_fault_the_open_loop_does_not_survive(controllers_yaml):
    t, angles = scheduled_fault_angles(LOST, stop_time=4.0)
    g9 = angles["G9.delta"]
    assert np.max(np.abs(g9)) > math.pi           # past 180 degrees from G13 ...
    assert g9[-1] > 2 * math.pi                    # ... and still running away: a pole slipped
    first = t[np.argmax(np.abs(g9) > math.pi)]
    res = F.evaluate_fault({"fault": LOST, "controllers_yaml": controllers_yaml, "run_s": 4.0, "step": 0.01,
                            "link": "local"})
    assert res["class"] == "open_loop_loses_synchronism", res["reason"]
    assert res["reason"].startswith("open loop: G9 is")
    t_said = float(res["reason"].split("at t = ")[1].split(" s")[0])
    assert abs(t_said - first) <= 0.02, (t_said, first)
    assert res["settling_s"]["without"] is None and res["worse_than_open_loop"] is None
    assert res["link"] == "in-process" and res["seconds"] > 0


def test_a_fault_the_open_loop_survives(controllers_yaml):
    t, angles = scheduled_fault_angles(KEPT, stop_time=30.0)
    assert t[-1] == pytest.approx(30.0)
    assert max(np.max(np.abs(v)) for v in angles.values()) < math.pi
    res = F.evaluate_fault({"fault": KEPT, "controllers_yaml": controllers_yaml, "run_s": 30.0, "step": 0.01,
                            "link": "local"})
    assert res["class"] in ("evaluated", "control_loses_synchronism"), res["reason"]
    assert res["open_loop_device_seconds_at_limit"] is not None
    for key in ("name", "tie_flow_mw", "bus", "duration_s", "open", "class", "reason", "settling_s",
                "raw_settling_s", "device_seconds_at_limit", "device_longest_at_limit_after_5s",
                "oscillation_at_15s", "worse_than_open_loop", "control_keeps_synchronism", "link", "seconds"):
        assert key in res, key
    for dev in ("csc.kc", "svc.B", "cps.phi"):
        total, longest = res["device_seconds_at_limit"][dev], res["device_longest_at_limit_after_5s"][dev]
        assert 0.0 <= longest <= total <= 30.0 and longest <= 25.0
    for side in ("with", "without"):
        for key in ("settling_s", "raw_settling_s"):
            v = res[key][side]
            assert v is None or 0.0 <= v <= 30.0 - 1.08
    assert res["oscillation_at_15s"]["without"] is not None
    assert json.loads(json.dumps(res)) == res      # JSON-ready as it is


def test_no_power_flow_a_transfer_beyond_reach_a_clearing_that_islands_or_collapses(controllers_yaml):
    radial = next(br for br in load_case().branches if 53 in (br.from_bus, br.to_bus))
    for fault, words in ((dict(KEPT, name="far", tie_flow_mw=5000.0), "voltage collapse"),
                         (dict(KEPT, name="island", bus=53, open=[radial.name]), "the clearing islands the network"),
                         # the linear space's outage 45-51 at 700 MW: a voltage collapse (docs/robustness)
                         (dict(KEPT, name="collapse", bus=45, open=["line_45_51"]),
                          "no operating point after the clearing (45-51 out): voltage collapse")):
        res = F.evaluate_fault({"fault": fault, "controllers_yaml": controllers_yaml, "run_s": 3.0, "step": 0.01})
        assert res["class"] == "no_power_flow" and words in res["reason"], res["reason"]
        assert res["settling_s"] == {"with": None, "without": None} and res["device_seconds_at_limit"] is None


def test_the_ros2_lockstep_link_gives_the_in_process_result(controllers_yaml):
    task = {"fault": KEPT, "controllers_yaml": controllers_yaml, "run_s": 3.0, "step": 0.01}
    local = F.evaluate_fault(dict(task, link="local"))
    ros = F.evaluate_fault(dict(task, link="ros", domain_id=domain_id()))
    assert (local["link"], ros["link"]) == ("in-process", "ros2 lockstep")
    assert ros["link_faults"] == []
    assert ros["class"] == local["class"]

    def numbers(x, path=""):
        if isinstance(x, dict):
            return {k2: v2 for k, v in x.items() if k not in ("seconds", "link")
                    for k2, v2 in numbers(v, f"{path}/{k}").items()}
        return {path: x}

    a, b = numbers(local), numbers(ros)
    assert a.keys() == b.keys()
    swings = [k for k in a if k.endswith("/peak_oscillation/with")]
    assert swings and all(a[k] > 0 for k in swings)    # the controlled run moved: something to compare
    for k in a:
        if isinstance(a[k], float) and isinstance(b[k], float):
            assert abs(a[k] - b[k]) <= 1e-9, k
        else:
            assert a[k] == b[k], k
    assert F.result_difference(local, ros) <= 1e-9
