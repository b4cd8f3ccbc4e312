"""Scenario events are checked before anything starts: a bad bus or circuit, an islanding opening, two faults.

Before, each was found only when its event fired: the nodes had started, a
partial recording was marked error, and for a bad bus the message was
"fmi2SetInteger failed with status 3" without the bus.
"""

from __future__ import annotations

import pytest

from interarea.bridge.scenario import parse_scenario
from interarea.core.errors import UserError

from ros_helpers import domain_id, interarea, write_scenario

BASE = [{"time": 0.3, "action": "fault_on", "bus": 1}, {"time": 0.38, "action": "fault_off"}]


@pytest.mark.parametrize("events, needles", [
    ([{"time": 0.3, "action": "fault_on", "bus": 999}], ["fault.bus = 999", "not a bus of the case"]),
    (BASE + [{"time": 0.38, "action": "open", "line": "line_1_99"}], ["no circuit line_1_99"]),
    # bus 68 (G16) hangs on branch 52-68 alone (case data): opening it islands the machine
    (BASE + [{"time": 0.38, "action": "open", "line": "line_52_68"}], ["line_52_68", "68"]),
    ([{"time": 0.3, "action": "fault_on", "bus": 1}, {"time": 0.35, "action": "fault_on", "bus": 2}],
     ["fault_on at bus 2", "fault at bus 1 is on", "one fault at a time"]),
], ids=["bus 999", "no such circuit", "islanding opening", "second fault"])
def test_bad_events_are_refused_before_any_node_starts(tmp_path, events, needles):
    sc = write_scenario(tmp_path / "bad.yaml", events=events)
    out = tmp_path / "bad.mcap"
    r = interarea("run", sc, "-o", out, "--no-progress", dom=domain_id())
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("interarea run: error:")]
    assert len(lines) == 1, r.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert "[launch] started" not in r.stderr and not out.exists()


def test_a_fault_after_the_previous_one_is_cleared_is_fine():
    text = """format: interarea-scenario
version: 1
duration: 2.0
events:
  - {time: 0.5, action: fault_on, bus: 1}
  - {time: 0.6, action: fault_off}
  - {time: 0.9, action: fault_on, bus: 2}
  - {time: 1.0, action: fault_off}
  - {time: 1.1, action: fault_on, bus: 2}
  - {time: 1.1, action: fault_on, bus: 2}
"""
    sc = parse_scenario(text)
    assert [e.action for e in sc.events].count("fault_on") == 4
    with pytest.raises(UserError, match="fault_on at bus 3 at t = 1.2 s while the fault at bus 2 is on"):
        parse_scenario(text + "  - {time: 1.2, action: fault_on, bus: 3}\n")
