"""sweep/report.py: the criteria counted over a sweep document, the report's files, the figures.

The document is synthetic and follows the plan's keys exactly: each point and fault is
built to meet or break given criteria, so the expected counts are the ones written into
the fixture by hand (the comments add them up), not the code's output. The 5th percentile
and the median of mode 4 are worked out by hand from the values put in (0.01 .. 0.12).
"""

from __future__ import annotations

import struct

import pytest
from PIL import Image

from interarea.sweep.report import (
    FIGURE_BREAKS,
    FIGURE_DAMPING,
    FIGURE_SETTLING,
    summarize,
    write_report,
)

FREQS = (0.39, 0.52, 0.65, 0.80)


def point(name, cls, *, kind="outage", zetas=(0.15, 0.13, 0.20, 0.04), stable=True, sampled=True, loss=0.0,
          open_max=-0.01, closed_max=-0.02, reason=None, unstable=None):
    """A point result; ``loss`` goes to an other 0.1-2 Hz mode (1.2 Hz) and is the point's largest."""
    base = {"name": name, "kind": kind, "tie_flow_mw": 700.0, "load_model": None, "motor": False,
            "outages": [name.split()[-1]] if kind == "outage" else [], "class": cls, "reason": reason,
            "unstable": unstable, "seconds": 1.5}
    if cls == "no_power_flow":
        return {**base, "stable": None, "sampled_stable": None, "sampled_max_abs_z": None,
                "open_loop_max_real": None, "closed_loop_max_real": None, "modes": [], "other_modes": [],
                "max_damping_loss": None}
    if cls == "open_loop_unstable":
        return {**base, "stable": False, "sampled_stable": None, "sampled_max_abs_z": None,
                "open_loop_max_real": open_max, "closed_loop_max_real": closed_max, "modes": [], "other_modes": [],
                "max_damping_loss": None}
    modes = [{"number": n, "freq_hz": f, "damping_ratio": z, "open_loop_damping_ratio": z - 0.05 if n < 4 else z,
              "description": f"mode {n}"} for n, f, z in zip((1, 2, 3, 4), FREQS, zetas)]
    return {**base, "stable": stable, "sampled_stable": sampled, "sampled_max_abs_z": 0.999 if sampled else 1.002,
            "open_loop_max_real": open_max, "closed_loop_max_real": closed_max, "modes": modes,
            "other_modes": [{"freq_hz": 1.2, "damping_ratio": 0.1, "open_loop_damping_ratio": 0.1 + loss}],
            "max_damping_loss": loss}


def fault(name, cls, *, settle_with=8.0, settle_without=None, worse=False, longest=0.5, osc=(0.01, 0.2),
          reason=None):
    return {"name": name, "tie_flow_mw": 700.0, "bus": int(name.split()[-1]), "duration_s": 0.08,
            "open": ["line_49_52"], "load_model": None, "outages": [], "class": cls, "reason": reason,
            "settling_s": {"with": settle_with, "without": settle_without},
            "raw_settling_s": {"with": settle_with, "without": settle_without},
            "device_seconds_at_limit": {"csc.kc": 0.0, "svc.B": longest, "cps.phi": 0.0},
            "device_longest_at_limit_after_5s": {"csc.kc": 0.0, "svc.B": longest, "cps.phi": 0.0},
            "oscillation_at_15s": {"with": osc[0], "without": osc[1]}, "worse_than_open_loop": worse,
            "link": "in-process", "seconds": 2.0}


def mode4(i):
    """Mode 4's damping ratio at the i-th evaluated point: 0.01, 0.02, ..., 0.12."""
    return round(0.01 * (i + 1), 10)


@pytest.fixture
def doc():
    ev = []
    # 12 evaluated points:
    #   good x5 (one with mode 3 at exactly 0.10, one losing exactly 0.01: both meet),
    #   mode 2 at 0.09 x3 (break L1), sampled loop unstable x2 (break L2),
    #   loses 0.03 x1 (breaks L3), mode 1 at 0.05 and loses 0.02 x1 (breaks L1 and L3)
    # => L1 8 of 12, L2 10 of 12, L3 10 of 12.
    specs = ([("good a", {}), ("good b", {}), ("good c", {}), ("edge zeta 3", {"zetas": (0.15, 0.13, 0.10)}),
              ("edge loss", {"loss": 0.01})]
             + [(f"low2 {k}", {"zetas": (0.15, 0.09, 0.2)}) for k in "abc"]
             + [(f"sampled {k}", {"sampled": False}) for k in "ab"]
             + [("lossy", {"loss": 0.03}), ("low lossy", {"zetas": (0.05, 0.13, 0.2), "loss": 0.02})])
    for i, (name, kw) in enumerate(specs):
        z = kw.pop("zetas", (0.15, 0.13, 0.20))
        ev.append(point(f"{name} 1-2", "evaluated", zetas=(*z, mode4(i)), **kw))
    points = [
        point("islands 1-2", "no_power_flow", reason="islanding: buses 1 cut off"),
        point("collapse 3-4", "no_power_flow", reason="voltage collapse at bus 41"),
        point("supply 5-6", "no_power_flow", reason="bus 60 left without a feasible supply"),
        # 3 open-loop unstable: made worse (breaks L4), made better, left where it was (meets L4)
        point("worse 41-40", "open_loop_unstable", open_max=0.025, closed_max=0.031,
              unstable={"eigenvalue": [0.025, 0.0], "states": ["G9.delta", "G9.omega"]}),
        point("better 41-40", "open_loop_unstable", open_max=0.025, closed_max=0.020),
        point("same 41-40", "open_loop_unstable", open_max=0.025, closed_max=0.025),
        *ev,
    ]
    faults = [
        fault("no pf 1", "no_power_flow", settle_with=None, reason="islanding"),
        fault("no pf 2", "no_power_flow", settle_with=None, reason="islanding"),
        *(fault(f"ol lost {b}", "open_loop_loses_synchronism", settle_with=None) for b in (3, 4, 5)),
        # 1 lost with control: breaks F1, F2 (never settles), F3 (worse), F4 (20 s at a limit)
        fault("cl lost 6", "control_loses_synchronism", settle_with=None, settle_without=9.0, worse=True,
              longest=20.0, osc=(2.0, 0.2)),
        # 9 evaluated: good x5 (one settling at exactly 15 s, one 3.0 s at a limit: both meet),
        # slow x2 (break F2), worse x1 (breaks F3), stuck x1 (breaks F4)
        fault("good 7", "evaluated"), fault("good 8", "evaluated"), fault("good 9", "evaluated"),
        fault("edge settle 10", "evaluated", settle_with=15.0),
        fault("edge limit 11", "evaluated", longest=3.0),
        fault("never 12", "evaluated", settle_with=None),
        fault("slow 13", "evaluated", settle_with=20.0, settle_without=25.0),
        fault("worse 14", "evaluated", worse=True, osc=(0.5, 0.2)),
        fault("stuck 15", "evaluated", longest=4.0),
    ]
    # => F applies to 10 (9 evaluated + 1 lost with control): F1 9, F2 7, F3 8, F4 8.
    return {"format": "interarea-robustness", "version": 1,
            "controllers": {"path": "docs/design/controllers.yaml", "sha256": "ab" * 32, "placeholder": False},
            "options": {"loadings_mw": [100, 200], "load_models": ["ci", "cc"], "sample": 20, "seed": 1,
                        "fault_duration_s": 0.08, "run_s": 30.0},
            "points": points, "faults": faults,
            "ros_sample": [{"name": "good 7", "max_abs_difference": 0.0, "agrees": True},
                           {"name": "good 8", "max_abs_difference": 0.3, "agrees": False}],
            "workers": 2, "seconds": 12.5}


def by_id(summary):
    return {c["id"]: c for c in summary["criteria"]}


def test_classes_are_counted(doc):
    s = summarize(doc)
    assert s["points"] == {"total": 18, "no_power_flow": 3, "open_loop_unstable": 3, "evaluated": 12}
    assert s["faults"] == {"total": 15, "no_power_flow": 2, "open_loop_loses_synchronism": 3,
                           "control_loses_synchronism": 1, "evaluated": 9}


def test_each_criterion_counts_the_items_built_to_meet_it(doc):
    c = by_id(summarize(doc))
    expected = {"L1": (12, 8), "L2": (12, 10), "L3": (12, 10), "L4": (3, 2),
                "F1": (10, 9), "F2": (10, 7), "F3": (10, 8), "F4": (10, 8)}
    assert {k: (c[k]["applies"], c[k]["meets"]) for k in expected} == expected
    assert all(c[k]["breaks"] == c[k]["applies"] - c[k]["meets"] and c[k]["not_judged"] == 0 for k in expected)
    assert c["L1"]["share"] == pytest.approx(8 / 12) and c["L1"]["goal"] == 0.95 and c["L1"]["goal_met"] is False
    assert c["F2"]["share"] == pytest.approx(0.7) and c["F2"]["goal_met"] is False
    assert c["L3"]["goal"] is None and c["L3"]["goal_met"] is None


def test_a_missing_value_is_not_judged_rather_than_guessed(doc):
    p = next(p for p in doc["points"] if p["name"] == "good a 1-2")
    p["sampled_stable"] = None
    c = by_id(summarize(doc))["L2"]
    assert (c["applies"], c["meets"], c["breaks"], c["not_judged"]) == (12, 9, 2, 1)


def test_distributions_per_mode(doc):
    d = {m["mode"]: m for m in summarize(doc)["damping"]}
    assert all(d[n]["points"] == 12 for n in (1, 2, 3, 4))
    assert d[1]["closed_loop"]["min"] == pytest.approx(0.05)
    assert d[2]["closed_loop"]["min"] == pytest.approx(0.09)
    assert d[2]["below_zeta_min"] == 3 and d[1]["below_zeta_min"] == 1 and d[3]["below_zeta_min"] == 0
    # 0.01 .. 0.12: the median is (0.06 + 0.07) / 2; the 5th percentile sits 0.05 * 11 = 0.55 of the
    # way from the first value to the second: 0.01 + 0.55 * 0.01.
    assert d[4]["closed_loop"]["median"] == pytest.approx(0.065)
    assert d[4]["closed_loop"]["p5"] == pytest.approx(0.0155)
    assert d[1]["open_loop"]["min"] == pytest.approx(0.0)          # 0.05 - 0.05


def test_the_worst_points_and_faults(doc):
    s = summarize(doc)
    names = [r["name"] for r in s["worst_points_damping"]]
    assert len(names) == 10
    assert names[:4] == ["low lossy 1-2", "low2 a 1-2", "low2 b 1-2", "low2 c 1-2"]
    assert names[4] == "edge zeta 3 1-2"
    assert s["worst_points_damping"][0]["mode"] == 1
    assert s["worst_points_damping"][1]["margin"] == pytest.approx(-0.01)
    assert [r["name"] for r in s["worst_points_loss"][:3]] == ["lossy 1-2", "low lossy 1-2", "edge loss 1-2"]
    assert s["worst_points_loss"][0]["freq_hz"] == 1.2
    settling = [r["name"] for r in s["worst_faults_settling"]]
    assert settling[:4] == ["cl lost 6", "never 12", "slow 13", "edge settle 10"]
    assert len(settling) == 10                                     # every judged fault: 10 of them
    assert [r["name"] for r in s["worst_faults_oscillation"][:2]] == ["cl lost 6", "worse 14"]


def test_what_each_item_breaks(doc):
    s = summarize(doc)
    breaking = {r["name"]: set(r["breaks"]) for r in s["breaking_points"]}
    assert breaking == {"low2 a 1-2": {"L1"}, "low2 b 1-2": {"L1"}, "low2 c 1-2": {"L1"},
                        "sampled a 1-2": {"L2"}, "sampled b 1-2": {"L2"}, "lossy 1-2": {"L3"},
                        "low lossy 1-2": {"L1", "L3"}, "worse 41-40": {"L4"}}
    faults = {r["name"]: set(r["breaks"]) for r in s["breaking_faults"]}
    assert faults == {"cl lost 6": {"F1", "F2", "F3", "F4"}, "never 12": {"F2"}, "slow 13": {"F2"},
                      "worse 14": {"F3"}, "stuck 15": {"F4"}}
    assert s["ros_sample"] == {"runs": 2, "agree": 1}


def test_not_a_sweep_document_is_refused(doc):
    with pytest.raises(ValueError, match="not a robustness sweep"):
        summarize({**doc, "format": "interarea-evaluate"})
    doc["points"][0]["class"] = "unknown"
    with pytest.raises(ValueError, match="unknown class"):
        summarize(doc)


def png_size(path):
    """Width and height from a PNG's signature and IHDR chunk (read by hand, not by the writer)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_write_report_writes_the_report_and_valid_figures(doc, tmp_path):
    files = write_report(doc, tmp_path / "report")
    names = [f.name for f in files]
    assert names == ["report.md", FIGURE_DAMPING, FIGURE_SETTLING, FIGURE_BREAKS]
    for f in files[1:]:
        w, h = png_size(f)
        assert w > 100 and h > 100
        with Image.open(f) as im:
            im.verify()                                           # the whole file decodes
    text = files[0].read_text()
    for f in files[1:]:
        assert f"]({f.name})" in text
    assert "docs/design/controllers.yaml" in text and "ab" * 32 in text
    # every item that breaks a criterion is listed with what it breaks, in the document's words
    assert "L1: mode 2 ζ 0.0900" in text and "L1: mode 1 ζ 0.0500; L3: loses 0.0200 of ζ" in text
    assert "F1: loses synchronism with control" in text
    assert "F4: svc.B at a limit 4.0 s in a row after 5 s" in text
    assert "L4: largest real part 0.025 → 0.031 1/s" in text
    for r in summarize(doc)["breaking_points"] + summarize(doc)["breaking_faults"]:
        assert f"| {r['name']} |" in text
    # the classes without an evaluation, with their reasons
    assert "voltage collapse at bus 41" in text and "| ol lost 4 |" in text
    assert "G9.delta, G9.omega" in text
    # the criteria table: L1 applies to 12, 8 meet it, 4 break it, 66.7 %, goal 95 % not met
    assert "| L1 | modes 1–3 ζ ≥ 0.10 | 12 evaluated points | 8 | 4 | 66.7 % | 95 % **not met** |" in text


def test_a_sweep_without_faults_has_no_fault_figure(doc, tmp_path):
    out = tmp_path / "r"
    write_report(doc, out)
    assert (out / FIGURE_SETTLING).exists()
    files = write_report({**doc, "faults": [], "ros_sample": []}, out)
    assert [f.name for f in files] == ["report.md", FIGURE_DAMPING, FIGURE_BREAKS]
    assert not (out / FIGURE_SETTLING).exists()                  # the previous sweep's figure is gone
    assert "worst faults" not in files[0].read_text()


def test_a_sweep_where_everything_holds(doc, tmp_path):
    good = [p for p in doc["points"] if p["name"].startswith("good")]
    files = write_report({**doc, "points": good, "faults": [], "ros_sample": []}, tmp_path)
    assert [f.name for f in files] == ["report.md", FIGURE_DAMPING]
    assert "Every point and fault meets every criterion" in files[0].read_text()


def test_the_criteria_per_set_of_the_split(doc):
    """The 12 evaluated points alternate design/validation (even index design): L1's breakers are
    "low2 a/b/c" (indices 5-7) and "low lossy" (11), so design 6 - 1 = 5 of 6 meet it (index 6
    breaks) and validation 6 - 3 = 3 of 6 (5, 7, 11); the goal is judged on the validation set."""
    from interarea.sweep.report import split_markdown

    evaluated = [p for p in doc["points"] if p["class"] == "evaluated"]
    for i, p in enumerate(evaluated):
        p["set"] = "design" if i % 2 == 0 else "validation"
    for p in doc["points"]:
        p.setdefault("set", "design")
    l1 = by_id(summarize(doc))["L1"]
    assert (l1["by_set"]["design"]["meets"], l1["by_set"]["design"]["applies"]) == (5, 6)
    assert (l1["by_set"]["validation"]["meets"], l1["by_set"]["validation"]["applies"]) == (3, 6)
    assert l1["goal_met"] is False and l1["meets"] == 8
    text = split_markdown(dict(doc, options={**doc["options"], "split_seed": 14}))
    assert "| L1 | modes 1–3 ζ ≥ 0.10 | 5 of 6 (83.3 %) | 3 of 6 (50.0 %) | 95 % **not met** |" in text
    assert "F1" not in text and "split seed 14" in text
