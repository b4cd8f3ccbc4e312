"""The design's reproducibility check: its perturbations reach the numerics, and its verdicts (issue 14).

The full check (five designs again) takes about 20 minutes; it is run by
``interarea design --check-reproducible`` and its result is committed in
docs/design/reproducibility.json. Here: each perturbation is applied where it
should be (compared with values computed independently: the case file read
without it, the solver constants, the thread count OpenBLAS reports), the
comparison of two designs on hand-made inputs, and a child design that fails.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math

import pytest

from interarea.core import perturbation
from interarea.core.errors import UserError
from interarea.sweep import reproducibility as rep
from tests.controller_files import washout_lag_file


def _set(monkeypatch, settings: dict | None):
    if settings is None:
        monkeypatch.delenv(perturbation.ENV, raising=False)
    else:
        monkeypatch.setenv(perturbation.ENV, json.dumps(settings))


@pytest.mark.parametrize("text", ["[1]", "not json", '{"blas_threads": 0}', '{"blas_threads": 1.5}',
                                  '{"blas_threads": true}', '{"dispatch_relative": 0.01}',
                                  '{"solver_tol_scale": 1e5}', '{"solver_tol_scale": NaN}', '{"threads": 2}'])
def test_a_malformed_perturbation_is_refused(text):
    with pytest.raises(UserError, match=perturbation.ENV):
        perturbation.parse(text)


def test_unset_means_unperturbed(monkeypatch):
    _set(monkeypatch, None)
    assert perturbation.current() == {}
    assert (perturbation.blas_threads(), perturbation.dispatch_factor(), perturbation.solver_tol_scale()) == (1, 1.0,
                                                                                                           1.0)


def test_the_dispatch_perturbation_scales_every_schedule(monkeypatch):
    from interarea.design.grid.case import load_case

    _set(monkeypatch, None)
    base = load_case()
    _set(monkeypatch, {"dispatch_relative": -1e-9})
    pert = load_case()
    assert pert.sha256 == base.sha256 and any("dispatch perturbed" in n for n in pert.notes)
    for b0, b1 in zip(base.buses, pert.buses):
        for f in ("p_gen_pu", "p_load_pu", "q_load_pu"):
            assert math.isclose(getattr(b1, f), getattr(b0, f) * (1 - 1e-9), rel_tol=1e-15, abs_tol=0.0)
        assert b1.q_gen_pu == b0.q_gen_pu and b1.v_pu == b0.v_pu
    moved = [b for b0, b in zip(base.buses, pert.buses) if b.p_load_pu != b0.p_load_pu]
    assert moved, "no load moved"


def test_the_solver_tolerances_are_scaled(monkeypatch):
    from interarea.design.synthesis import lmi_hinf as L

    _set(monkeypatch, {"solver_tol_scale": 10.0})
    opts = L._solver_options("CLARABEL", None, "min")
    feas = L._solver_options("CLARABEL", None, "feas")
    assert math.isclose(opts["tol_feas"], 1e-7, rel_tol=1e-12) and math.isclose(opts["tol_gap_abs"], 1e-7,
                                                                                   rel_tol=1e-12)
    assert math.isclose(feas["tol_gap_rel"], 1e-5, rel_tol=1e-12) and math.isclose(feas["tol_infeas_abs"], 1e-7,
                                                                                     rel_tol=1e-12)
    _set(monkeypatch, None)
    assert math.isclose(L._solver_options("CLARABEL", None, "min")["tol_feas"], 1e-8, rel_tol=1e-12)


def _openblas_thread_counts(set_to: int | None = None) -> list[int]:
    """What each OpenBLAS mapped into the process reports (after setting ``set_to`` threads on it
    itself), looked up here by its exported names."""
    import scipy.linalg  # noqa: F401  (load scipy's OpenBLAS too)

    with open("/proc/self/maps") as fh:
        paths = sorted({line.split()[-1] for line in fh if "openblas" in line.lower()})
    counts = []
    for p in paths:
        lib = ctypes.CDLL(p)
        for suffix in ("64_", ""):
            names = [f"{pre}openblas_{{}}_num_threads{suffix}" for pre in ("scipy_", "")]
            get = next((n.format("get") for n in names if hasattr(lib, n.format("get"))), None)
            if get is not None:
                if set_to is not None:
                    getattr(lib, get.replace("get", "set"))(set_to)
                f = getattr(lib, get)
                f.restype = ctypes.c_int
                counts.append(f())
                break
    return counts


def test_the_blas_perturbation_sets_the_thread_count(monkeypatch):
    from interarea.core.blas import single_blas_thread

    if not _openblas_thread_counts():
        # nothing to set: the check must refuse the BLAS perturbation rather than run unperturbed
        blas = next(p for p in rep.PERTURBATIONS if "blas_threads" in p.settings)
        with pytest.raises(UserError, match="no OpenBLAS"):
            rep.require_effective(blas)
        return
    for p in rep.PERTURBATIONS:
        rep.require_effective(p)      # every perturbation can act here
    # what each library takes when asked for 2 (a single-threaded build, scs's, stays at 1)
    can_take_2 = _openblas_thread_counts(set_to=2)
    _openblas_thread_counts(set_to=1)
    assert 2 in can_take_2
    _set(monkeypatch, {"blas_threads": 2})
    with single_blas_thread():
        assert _openblas_thread_counts() == can_take_2
    _set(monkeypatch, None)
    with single_blas_thread():
        assert set(_openblas_thread_counts()) == {1}


def test_a_perturbed_design_never_has_the_unperturbed_input_hash(monkeypatch):
    from interarea.design.grid.opspec import OperatingPointSpec
    from interarea.design.procedure.design_run import design_input_hash
    from interarea.design.procedure.sequential import DesignOptions

    _set(monkeypatch, None)
    op = OperatingPointSpec(tie_flow_mw=700.0).solve()
    plain = design_input_hash(op, DesignOptions())
    assert design_input_hash(op, DesignOptions()) == plain
    _set(monkeypatch, {"solver_tol_scale": 0.1})
    assert design_input_hash(op, DesignOptions()) != plain


def _controller_file(tmp_path, name, gains):
    p = tmp_path / name
    p.write_text(washout_lag_file(gains))
    return p


def test_the_response_difference_of_known_controllers(tmp_path):
    a = _controller_file(tmp_path, "a.yaml", {"csc": 1.0, "svc": 2.0})
    b = _controller_file(tmp_path, "b.yaml", {"csc": 1.005, "svc": 2.0})
    # the SVC entry of c in other state coordinates (x' = diag(2, 1) x): the same transfer function
    c = tmp_path / "c.yaml"
    c.write_text(washout_lag_file({"csc": 1.0, "svc": 2.0}).replace(
        "    A: [[-0.1, 0.0], [-20.0, -20.0]]\n    B: [[0.1], [20.0]]\n    C: [[0.0, 2.0]]",
        "    A: [[-0.1, 0.0], [-10.0, -20.0]]\n    B: [[0.2], [20.0]]\n    C: [[0.0, 2.0]]"))
    d = rep.response_difference(a, b)
    assert math.isclose(d["csc"], 0.005, rel_tol=1e-9) and d["svc"] < 1e-14
    assert rep.response_difference(a, c)["svc"] < 1e-12
    assert rep.response_difference(a, c)["csc"] < 1e-14


def _judgement(l1=30, rows=11):
    crit = {"L1": {"validation": {"meets": l1, "applies": 38}}, "L4": {"design": {"meets": 5, "applies": 7},
                                                                       "validation": {"meets": 6, "applies": 8}}}
    return {"criteria": crit, "paper_rows": {"meets": rows, "rows": 11}}


def _choices(w2=10.0):
    return {"csc": {"signal": "line_50_51.P", "w2_scale": 1.0, "controller_order": 3},
            "cps": {"signal": "line_37_65.P", "w2_scale": w2, "controller_order": 2}}


@pytest.mark.parametrize("other, reproduced, what", [
    ({"choices": _choices(), "judgement": _judgement(), "response_difference": {"csc": 1e-4, "cps": 2e-3}}, True, ""),
    ({"choices": _choices(100.0), "judgement": _judgement(), "response_difference": {"csc": 1e-4, "cps": 2e-3}},
     False, "choices"),
    ({"choices": _choices(), "judgement": _judgement(), "response_difference": {"csc": 1e-4, "cps": 0.2}},
     False, "responses"),
    ({"choices": _choices(), "judgement": _judgement(l1=29), "response_difference": {"csc": 1e-4, "cps": 1e-3}},
     False, "counts"),
    ({"choices": _choices(), "judgement": _judgement(rows=10), "response_difference": {"csc": 0.0, "cps": 0.0}},
     False, "counts"),
])
def test_compare_designs(other, reproduced, what):
    c = rep.compare_designs({"choices": _choices(), "judgement": _judgement()}, other)
    assert c["reproduced"] is reproduced
    assert c["choices_equal"] is (what != "choices")
    assert c["responses_within"] is (what != "responses")
    assert c["counts_equal"] is (what != "counts")
    if what == "choices":
        assert c["choices_differing"] == {"cps": {"w2_scale": [10.0, 100.0]}}


def test_the_design_options_go_to_the_child_unchanged():
    from interarea import cmd_design

    def parse(argv):
        parser = argparse.ArgumentParser()
        cmd_design.register(parser.add_subparsers())
        return parser.parse_args(["design", *argv])

    first = parse(["--tie-flow", "612.5", "--outage", "8-9", "--outage", "1-2:1", "--motor", "--load-model", "cp",
                   "--plant-order", "9", "--settling-time", "11.5", "--no-retune", "--signals", "residues",
                   "--out-dir", "/tmp/x", "--force", "--check-reproducible"])
    again = parse(cmd_design._design_args(first))
    keep = ("case", "tie_flow", "outage", "motor", "load_model", "csc_flow", "cps_flow", "signals",
            "input_disturbance", "plant_order", "controller_order", "settling_time", "min_damping", "step_size",
            "no_retune")
    assert {k: getattr(again, k) for k in keep} == {k: getattr(first, k) for k in keep}
    assert not again.force and not again.check_reproducible


def test_a_section_is_replaced_not_added_twice(tmp_path):
    from interarea.cmd_design import _put_section

    report = tmp_path / "report.md"
    report.write_text("# Design\n\ntext\n\n## Reproducibility: old\n\nold table\n\n## After\n\nkept\n")
    _put_section(report, "## Reproducibility: old\n\nnew table\n")
    _put_section(report, "## Reproducibility: old\n\nnewer table\n")
    text = report.read_text()
    assert text.count("## Reproducibility") == 1 and "newer table" in text and "old table" not in text
    assert "## After\n\nkept" in text and text.index("## After") < text.index("## Reproducibility")


def test_a_failing_child_design_is_reported_with_its_log(tmp_path):
    p = rep.Perturbation("solver-tol-x10", {"solver_tol_scale": 10.0}, "tolerances x 10")
    with pytest.raises(UserError, match=r"perturbation solver-tol-x10 failed \(exit 2\)[\s\S]*plant-order"):
        rep.design_in_child(p, ["--plant-order", "0"], tmp_path / "child", lambda m: None)
    assert (tmp_path / "child" / "design.log").is_file()


def test_the_markdown_names_every_run():
    j = {**_judgement(), "required_met": False}
    j["criteria"]["L1"]["validation"].update(share=30 / 38)
    runs = [{"name": p.name, "text": p.text, "judgement": j, "gammas": {"csc": 1.234375, "svc": 3.3125},
             "retune_objective": 1.7999,
             "response_difference": {"csc": 1e-3, "cps": None},
             "comparison": {"choices_equal": True, "choices_differing": {}, "reproduced": True}}
            for p in rep.PERTURBATIONS]
    text = rep.markdown({"base": {"judgement": j, "gammas": {"csc": 1.21875}}, "runs": runs,
                         "response_rtol": rep.RESPONSE_RTOL, "all_reproduced": True, "all_required_met": False})
    assert all(f"| {p.name} |" in text for p in rep.PERTURBATIONS)
    assert "| unperturbed | — | 1.2188 | — | — |" in text and "| 1.2344, 3.3125 | yes | 1.8 |" in text
    assert "L1 30/38" in text and "L4 5/7 (d), L4 6/8 (v)" in text and "1.0e-03, —" in text


def test_the_committed_check_is_of_the_committed_design_and_its_report_says_what_it_found():
    """docs/design/reproducibility.json judges docs/design/controllers.yaml, and report.md shows it as rendered."""
    import hashlib

    from interarea.core.resources import committed_design_dir

    folder = committed_design_dir()
    doc = json.loads((folder / "reproducibility.json").read_text(encoding="utf-8"))
    assert doc["base"]["controllers_sha256"] == hashlib.sha256((folder / "controllers.yaml").read_bytes()).hexdigest()
    assert [r["name"] for r in doc["runs"]] == [p.name for p in rep.PERTURBATIONS]
    assert rep.markdown(doc).strip() in (folder / "report.md").read_text(encoding="utf-8")
    # the verdicts follow from the records (not written by hand)
    for r in doc["runs"]:
        assert r["comparison"] == rep.compare_designs(doc["base"], r)
    assert doc["all_reproduced"] == all(r["comparison"]["reproduced"] for r in doc["runs"])


def test_a_blas_perturbation_without_openblas_is_refused(monkeypatch):
    from interarea.core import blas

    monkeypatch.setattr(blas, "_openblas_libs", lambda: [])
    by_name = {p.name: p for p in rep.PERTURBATIONS}
    with pytest.raises(UserError, match="no OpenBLAS"):
        rep.require_effective(by_name["blas-2"])
    rep.require_effective(by_name["dispatch+1e-9"])   # the others do not need it
