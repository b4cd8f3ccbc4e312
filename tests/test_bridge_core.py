"""The co-simulation loop against a small plant interface: events, step lengths, missing commands."""

from __future__ import annotations

import math

import numpy as np
import pytest

from interarea.bridge.core import Answer, CommandPolicy, CoSimulation, LinkNote, LocalLink
from interarea.bridge.recorder import Recorder
from interarea.bridge.recording import read_recording
from interarea.bridge.scenario import Event, load_scenario, parse_scenario
from interarea.controllers.discrete import DiscreteController
from interarea.controllers.spec import load_controller_file
from interarea.core.errors import UserError


class ToyPlant:
    """First-order plant per measured signal, driven by the sum of the supplementary inputs."""

    def __init__(self):
        self.x = 0.0
        self.u = [0.0, 0.0, 0.0]
        self.steps = []
        self.events = []
        self.vars = {}

    def output_reader(self, names):
        return lambda: [10.0 + self.x + i for i, _ in enumerate(names)]

    def input_writer(self, names):
        assert names == ["csc.u_ss", "svc.u_ss", "cps.u_ss"]

        def write(vals):
            self.u = list(vals)
        return write

    def apply_event(self, ev):
        self.events.append((ev.t_ns, ev.action))
        if ev.action == "fault_on":
            self.x -= 1.0

    def do_step(self, t, h):
        self.steps.append((t, h, tuple(self.u)))
        self.x += h * (-self.x + 5 * sum(self.u))


class DroppingLink(LocalLink):
    """Answers like the local link but loses one device's commands from a given step on."""

    mode = "test"

    def __init__(self, controllers, drop, from_k):
        super().__init__(controllers)
        self.drop, self.from_k, self.noted = drop, from_k, False

    def collect(self, k):
        ans, notes = super().collect(k)
        if k >= self.from_k:
            ans.pop(self.drop)
            if not self.noted:
                notes.append(LinkNote(self.drop, "timeout", f"no command for step {k}"))
                self.noted = True
        return ans, notes


def _scenario(**kw):
    text = """
format: interarea-scenario
version: 1
name: toy
step_size: 0.01
duration: 0.1
devices: [csc, svc]
events:
  - {time: 0.025, action: fault_on, bus: 1}
  - {time: 0.05, action: fault_off}
record: [G1.delta]
"""
    sc = parse_scenario(text, "toy.yaml")
    return sc.with_changes(**kw) if kw else sc


def _controllers(sc):
    f = load_controller_file()
    return {d: f.spec(d) for d in sc.devices}, {d: DiscreteController(f.spec(d), sc.step_size) for d in sc.devices}


def test_steps_land_on_events_and_commands_are_applied(tmp_path):
    sc = _scenario()
    specs, ctrls = _controllers(sc)
    plant = ToyPlant()
    rec = Recorder(tmp_path / "toy.mcap")
    res = CoSimulation(sc, plant, specs, LocalLink(ctrls), rec).run()
    rec.close()
    hs = [round(h, 12) for _t, h, _u in plant.steps]
    # 0.025 is off the 10 ms grid: the third step is shortened to 5 ms, then the grid restarts there
    assert hs[:4] == [0.01, 0.01, 0.005, 0.01]
    assert sum(hs) == pytest.approx(0.1, abs=1e-12)
    assert plant.events == [(25_000_000, "fault_on"), (50_000_000, "fault_off")]
    assert res.steps == len(plant.steps) and res.exit_status == 0
    # the CPS is out of the loop: its input stays 0; the others follow their controller
    assert all(u[2] == 0.0 for *_, u in plant.steps)
    assert any(u[0] != 0.0 for *_, u in plant.steps)
    r = read_recording(tmp_path / "toy.mcap")
    m = r.arrays("/csc/measurement")
    c = r.arrays("/csc/command_stamped")
    assert np.array_equal(m[:, 0], np.arange(len(m))) and np.array_equal(c[:, 0], m[:, 0])   # k answers k
    assert m[2, 2] == pytest.approx(0.005)                # h of the shortened step is announced
    assert [json["action"] for json in map(__import__("json").loads, (x.data for _, x in r.of("/scenario/events")))] \
        == ["fault_on", "fault_off"]
    assert len(r.of("/clock")) == res.steps + 1           # the final instant is recorded too


@pytest.mark.parametrize("policy", ["hold", "zero"])
def test_missing_commands_are_held_or_zeroed_and_recorded(tmp_path, policy):
    sc = _scenario(on_timeout=policy, duration_ns=200_000_000)
    specs, ctrls = _controllers(sc)
    plant = ToyPlant()
    rec = Recorder(tmp_path / "drop.mcap")
    res = CoSimulation(sc, plant, specs, DroppingLink(ctrls, "svc", 8), rec).run()
    rec.close()
    assert res.fault_devices == ["svc"] and res.exit_status == 12
    svc = [u[1] for *_, u in plant.steps]
    expected = svc[7] if policy == "hold" else 0.0
    assert all(v == expected for v in svc[8:])
    r = read_recording(tmp_path / "drop.mcap")
    faults = [__import__("json").loads(m.data) for _, m in r.of("/bridge/faults")]
    assert faults[0]["device"] == "svc" and faults[0]["kind"] == "timeout" and faults[0]["k"] == 8
    assert len(r.of("/svc/command_stamped")) == 8         # nothing invented for the missing steps


def test_scenario_file_validation(tmp_path):
    sc = load_scenario()
    assert sc.name == "paper_fault" and sc.duration == 30.0 and sc.step_size == 0.01
    assert sc.events == (Event(1_000_000_000, "fault_on", bus=1), Event(1_080_000_000, "fault_off"),
                         Event(1_080_000_000, "open", line="line_1_2_1"))
    assert sc.operating_point == {"tie_flow_mw": 700} and sc.devices == ("csc", "svc", "cps")
    bad = """format: interarea-scenario
version: 1
duration: 2
mode: fast
events: [{time: 3, action: fault_on, bus: 1}, {time: 1, action: open}]
"""
    with pytest.raises(UserError) as ei:
        parse_scenario(bad, "bad.yaml")
    lines = str(ei.value).splitlines()
    assert lines == ["bad.yaml: mode: 'fast' is not lockstep or realtime",
                     "bad.yaml: events[0].time: 3 must be a number within [0, duration = 2] s",
                     "bad.yaml: events[1]: action open takes time, line; found ['action', 'time']"]
    assert math.isclose(parse_scenario("format: interarea-scenario\nversion: 1\nmode: realtime\n").realtime_factor, 1.0)


@pytest.mark.parametrize("policy", ["hold", "zero"])
def test_command_policy(policy):
    """This step's command is applied; an older one (real time) is held and aged; none holds or zeroes."""
    p = CommandPolicy(["csc", "svc"], policy)
    assert p.apply(0, {"csc": Answer(0, 0.0, 0.1, 0), "svc": Answer(0, 0.0, -0.2, 0)}) == []
    assert p.inputs() == [0.1, -0.2, 0.0]                       # the CPS, out of the loop, stays 0
    # step 1: the CSC's latest command answers step 0 again (real time), the SVC has none
    assert p.apply(1, {"csc": Answer(0, 0.0, 0.1, 0)}) == []
    assert p.inputs() == [0.1, -0.2 if policy == "hold" else 0.0, 0.0]
    # step 4: a command of step 2 (age 2); a non-finite one for step 4 is reported, never applied
    invalid = p.apply(4, {"csc": Answer(2, 0.02, 0.3, 0), "svc": Answer(4, 0.04, math.nan, 1)})
    assert invalid == [("svc", "non-finite command nan for step 4")]
    assert p.inputs() == [0.3, -0.2 if policy == "hold" else 0.0, 0.0]
    # a non-finite command of an earlier step holds the last good value, whatever the policy
    assert p.apply(5, {"csc": Answer(3, 0.03, math.inf, 0)}) == []
    assert p.applied["csc"] == 0.3
    assert p.max_age == {"csc": 2, "svc": 0}
