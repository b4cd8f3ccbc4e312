"""The controller file: the shipped placeholder loads; every kind of mistake gives one clear line."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from interarea.controllers.spec import (
    ControllerFileError,
    load_controller_file,
    parse_controller_text,
    placeholder_controller_file,
)

GOOD = {
    "format": "interarea-controllers", "version": 1, "created": "2026-12-13T10:00:00Z",
    "provenance": {"method": "test"},
    "controllers": {"csc": {"input": "line_50_51.P", "output": "csc.u_ss", "A": [[-1.0]], "B": [[1.0]],
                            "C": [[2.0]], "D": [[0.5]], "input_bias": 11.5, "limits": {"min": -0.1, "max": 0.1},
                            "sample_time": 0.01, "made_by": "test"}},
}


def _text(**changes) -> str:
    import copy

    doc = copy.deepcopy(GOOD)
    entry = doc["controllers"]["csc"]
    for k, v in changes.items():
        if k.startswith("top_"):
            if v is None:
                doc.pop(k[4:])
            else:
                doc[k[4:]] = v
        elif v is None:
            entry.pop(k)
        else:
            entry[k] = v
    return yaml.safe_dump(doc)


def test_placeholder_loads_and_is_labelled():
    f = load_controller_file(placeholder_controller_file())
    assert f.is_placeholder
    assert set(f.controllers) == {"csc", "svc", "cps"}
    assert f.controllers["csc"].input == "line_50_51.P"
    assert f.controllers["svc"].input == "line_52_68.P"
    assert f.controllers["cps"].input == "line_37_65.P"
    for spec in f.controllers.values():
        assert spec.order == 2
        assert spec.input_bias is None  # 'first'
        assert np.all(np.linalg.eigvals(spec.A).real < 0)
        assert spec.u_min < 0 < spec.u_max
    assert len(f.sha256) == 64


def test_good_file_values():
    f = parse_controller_text(_text(), "x.yaml")
    s = f.spec("csc")
    assert s.A.shape == (1, 1) and s.B.shape == (1, 1) and s.C.shape == (1, 1) and s.D.shape == (1, 1)
    assert s.input_bias == 11.5 and (s.u_min, s.u_max) == (-0.1, 0.1)


def test_static_gain_entry():
    f = parse_controller_text(_text(A=[], B=[], C=[]), "x.yaml")
    assert f.spec("csc").order == 0


@pytest.mark.parametrize("changes, fragment", [
    (dict(A=[[-1.0, 0.0]]), "controllers.csc.A: shape 1x2 is not square"),
    (dict(B=[[1.0], [2.0]]), "controllers.csc.B: shape 2x1, expected 1x1"),
    (dict(C=[[1.0, "x"]]), "controllers.csc.C[1][2]: 'x' is not a number"),
    (dict(D=[[float("nan")]]), "controllers.csc.D[1][1]: nan is not finite"),
    (dict(limits={"min": 0.1, "max": 0.2}), "controllers.csc.limits: min 0.1 and max 0.2 must satisfy"),
    (dict(limits={"min": -0.1}), "controllers.csc.limits: expected {min: ..., max: ...}"),
    (dict(output="svc.u_ss"), "controllers.csc.output: 'svc.u_ss'; the CSC controller drives csc.u_ss"),
    (dict(input="line 50"), "controllers.csc.input: 'line 50' is not an FMU output name"),
    (dict(input_bias="last"), "controllers.csc.input_bias: expected a number, found 'last' (or 'first')"),
    (dict(sample_time=-0.01), "controllers.csc.sample_time: -0.01 s must be positive"),
    (dict(made_by=None), "controllers.csc.made_by: missing"),
    (dict(gain=3), "controllers.csc.gain: unknown key"),
    (dict(fast_poles="ignore"), "controllers.csc.fast_poles: 'ignore' is not one of refuse, warn, residualize"),
    (dict(top_version=2), "version: this program reads version 1, found 2"),
    (dict(top_format="other"), "format: expected 'interarea-controllers'"),
    (dict(top_provenance=None), "provenance: expected a mapping"),
])
def test_each_problem_is_one_clear_line(changes, fragment):
    with pytest.raises(ControllerFileError) as ei:
        parse_controller_text(_text(**changes), "bad.yaml")
    lines = str(ei.value).splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("bad.yaml: ")
    assert fragment in lines[0]


def test_several_problems_one_line_each():
    with pytest.raises(ControllerFileError) as ei:
        parse_controller_text(_text(A=[[1.0, 2.0]], sample_time=0, top_version=3), "bad.yaml")
    assert len(ei.value.problems) == 3


def test_unknown_device_and_yaml_syntax(tmp_path):
    doc = yaml.safe_load(_text())
    doc["controllers"]["upfc"] = doc["controllers"].pop("csc")
    with pytest.raises(ControllerFileError, match="controllers.upfc: unknown device"):
        parse_controller_text(yaml.safe_dump(doc), "x.yaml")
    p = tmp_path / "broken.yaml"
    p.write_text("format: interarea-controllers\ncontrollers: [\n")
    with pytest.raises(ControllerFileError) as ei:
        load_controller_file(p)
    assert str(ei.value).startswith(f"{p}: not valid YAML at line")
    with pytest.raises(ControllerFileError, match="cannot read the file"):
        load_controller_file(tmp_path / "missing.yaml")


def test_missing_device_entry():
    f = parse_controller_text(_text(), "x.yaml")
    with pytest.raises(ControllerFileError, match="no entry for device 'svc'"):
        f.spec("svc")


@pytest.mark.parametrize("A, expect", [
    ([[-1.0]], []),                                             # stable: nothing to say
    ([[0.5]], ["pole 0.5+0j 1/s is unstable"]),                 # right half-plane
    ([[0.0]], ["lies on the imaginary axis"]),                  # an integrator
    ([[0.0, 2.0], [-2.0, 0.0]], ["lies on the imaginary axis"]),   # undamped resonance at 2 rad/s, one line
    ([[0.1, 2.0], [-2.0, 0.1]], ["pole 0.1+2j 1/s is unstable", "pole 0.1-2j 1/s is unstable"]),
])
def test_controller_poles_in_the_closed_right_half_plane_are_warned(A, expect):
    n = len(A)
    f = parse_controller_text(_text(A=A, B=[[1.0]] * n, C=[[1.0] * n]), "f.yaml")
    got = f.warnings()
    assert len(got) == len(expect), got
    for line, needle in zip(sorted(got), sorted(expect)):
        assert line.startswith("f.yaml: controllers.csc: pole") and needle in line, line
