"""The case file: generated from the PST data, its additions, and its validation."""

from __future__ import annotations

import json
import re

import pytest

from interarea.core.errors import UserError
from interarea.design.grid.case import load_case
from interarea.design.grid.casegen import DEFAULT_CASE, SOURCE_JSON, build_case_text


@pytest.fixture(scope="module")
def source():
    return json.loads(SOURCE_JSON.read_text())


@pytest.fixture(scope="module")
def case():
    return load_case()


def test_committed_case_is_what_the_generator_writes():
    assert DEFAULT_CASE.read_text() == build_case_text(SOURCE_JSON), \
        "design/grid/cases/nets_nyps_68.toml is stale: run python -m interarea.design.grid.casegen"


def test_buses_and_machines_carry_the_source_numbers(case, source):
    assert len(case.buses) == len(source["buses"]) == 68
    by_n = {b["bus"]: b for b in source["buses"]}
    for b in case.buses:
        s = by_n[b.number]
        assert (b.p_load_pu, b.q_load_pu, b.p_gen_pu, b.v_pu) == (
            s["p_load_pu"], s["q_load_pu"], s["p_gen_pu"], s["v_pu"])
    assert [m["x_d_st"] for m in case.machines] == [m["x_d_st"] for m in source["machines"]]
    assert [m["H"] for m in case.machines] == [m["H"] for m in source["machines"]]


def test_tie_1_2_is_two_circuits_with_twice_the_impedance(case, source):
    raw = next(b for b in source["branches"] if (b["from"], b["to"]) == (1, 2))
    circuits = [case.branches[i] for i in case.circuits(1, 2)]
    assert [c.circuit for c in circuits] == [1, 2]
    for c in circuits:
        assert c.r_pu == pytest.approx(2 * raw["r_pu"])
        assert c.x_pu == pytest.approx(2 * raw["x_pu"])
        assert c.b_pu == pytest.approx(raw["b_pu"] / 2)
    assert [c.name for c in circuits] == ["line_1_2_1", "line_1_2_2"]
    # The pair in parallel is electrically the data's single branch.
    y_pair = sum(1 / complex(c.r_pu, c.x_pu) for c in circuits)
    assert y_pair == pytest.approx(1 / complex(raw["r_pu"], raw["x_pu"]))


def test_double_circuits_of_the_data_are_numbered(case, source):
    assert len(case.branches) == len(source["branches"]) + 1
    for a, b in ((9, 30), (9, 36), (47, 48)):
        assert sorted(case.branches[i].circuit for i in case.circuits(a, b)) == [1, 2]
    assert case.branches[case.circuits(8, 9)[0]].name == "line_8_9"


def test_areas_follow_the_reference_grouping(case):
    area = {b.number: b.area for b in case.buses}
    assert {n for n, a in area.items() if a == 1} == set(range(2, 9)) | set(range(10, 30)) | set(range(53, 62))
    assert {n for n, a in area.items() if a == 2} == ({1, 9} | set(range(30, 41)) | set(range(43, 52))
                                                       | set(range(62, 66)))
    assert (area[41], area[66], area[42], area[67], area[52], area[68]) == (3, 3, 4, 4, 5, 5)
    ties = {frozenset((case.branches[i].from_bus, case.branches[i].to_bus)) for i in case.tie_branches(1, 2)}
    assert ties == {frozenset((1, 2)), frozenset((1, 27)), frozenset((8, 9))}


def test_paper_settings_of_the_facts_devices(case):
    assert (case.csc.from_bus, case.csc.to_bus, case.csc.kc) == (50, 52, 0.5)
    assert (case.svc.bus, case.svc.q_mvar) == (52, 117.0)
    assert (case.cps.from_bus, case.cps.to_bus, case.cps.phi_deg) == (37, 65, 10.0)
    assert case.slack_bus().number == 65
    assert all(b.load_p_mix == (1.0, 0.0, 0.0) and b.load_q_mix == (1.0, 0.0, 0.0) for b in case.buses)


def test_load_model_and_motor_copies(case):
    cp = case.with_load_model("cp")
    assert all(b.load_p_mix == (0.0, 0.0, 1.0) for b in cp.buses)
    assert case.buses[0].load_p_mix == (1.0, 0.0, 0.0)  # the original is untouched
    m = case.with_motor(True)
    assert m.motor.enabled and m.motor.bus == 41 and not case.motor.enabled
    with pytest.raises(UserError, match="not one of"):
        case.with_load_model("xx")
    with pytest.raises(UserError, match="no active load"):
        case.with_motor(True, bus=2)


def _edited(tmp_path, pattern, repl, count=1):
    text = DEFAULT_CASE.read_text()
    new, n = re.subn(pattern, repl, text, count=count)
    assert n == count, f"pattern {pattern!r} not found"
    path = tmp_path / "edited.toml"
    path.write_text(new)
    return path


@pytest.mark.parametrize("pattern, repl, message", [
    (r"\{ bus = 3, type = \"PQ\"", '{ bus = 2, type = "PQ"', r"duplicate bus number 2"),
    (r"\{ bus = 3, type = \"PQ\"", '{ bus = 3, type = "PX"', r"bus 3: type = 'PX' is not one of"),
    (r"\{ from = 3, to = 4,", "{ from = 3, to = 99,", r"branch 3-99:1: names bus 99, which is not in"),
    (r"(\{ from = 3, to = 4, circuit = 1, r_pu = 0.0013, x_pu = )0.0213", r"\g<1>-0.0213",
     r"branch 3-4:1: x_pu = -0.0213 must be positive \(a series capacitor is the \[facts.csc\]"),
    (r"p_load_pu = 3.22", "p_load_pu = nan", r"bus 3: 'p_load_pu' = nan is not finite"),
    (r"kc_min = 0.2", "kc_min = 0.9", r"\[facts.csc\]: kc_min = 0.9 is above kc_max = 0.8"),
    (r"B_min = -1.0", "B_min = 5.0", r"\[facts.svc\]: B_min = 5 is above B_max = 3"),
    (r"\nfrom = 50\nto = 52", "\nfrom = 50\nto = 49", r"no branch 50-49 circuit 1 to install the device in"),
    (r"load_p_z = 1.0, load_p_i = 0.0", "load_p_z = 1.0, load_p_i = 0.5", r"load mix .* = 1.5, must be 1"),
])
def test_bad_case_data_gives_one_clear_error(tmp_path, pattern, repl, message):
    path = _edited(tmp_path, pattern, repl)
    with pytest.raises(UserError, match=message):
        load_case(path)


def test_missing_and_malformed_case_files(tmp_path):
    with pytest.raises(UserError, match="No such file"):
        load_case(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("this is = = not toml")
    with pytest.raises(UserError, match="not valid TOML"):
        load_case(bad)
