"""``interarea design`` ends its report with the design and validation sets side by side (issue 14).

The design itself is not run here (3 min): cli/cmd_design._validate is called on the committed
controller file with the linear space cut to three points whose sets are known independently of
the split's hash (the 700 MW point and 900 MW are the paper's, so in the design set; 52-68 out
islands G16, so it has no power flow and no criterion applies to it).
"""

from __future__ import annotations

import json

from interarea import cmd_design
from interarea.design.procedure.design_run import COMMITTED_DESIGN
from interarea.sweep import points as point_sweep


def test_the_report_ends_with_both_sets_and_the_points_are_kept(tmp_path, monkeypatch):
    three = [point_sweep.make_point("700 MW", "base", 700.0), point_sweep.make_point("900 MW", "loading", 900.0),
             point_sweep.make_point("outage 52-68", "outage", 700.0, outages=["52-68"])]
    monkeypatch.setattr(point_sweep, "default_points", lambda *a, **k: list(three))
    monkeypatch.setenv("INTERAREA_CACHE", str(tmp_path / "cache"))
    (tmp_path / "report.md").write_text("# Design report\n\nbody\n")
    said = []
    cmd_design._validate(COMMITTED_DESIGN / "controllers.yaml", tmp_path, said.append)
    doc = json.loads((tmp_path / "validation.json").read_text())
    assert [p["name"] for p in doc["points"]] == ["700 MW", "900 MW", "outage 52-68"]
    assert [p["set"] for p in doc["points"]][:2] == ["design", "design"]
    assert doc["points"][2]["class"] == "no_power_flow" and doc["faults"] == []
    text = (tmp_path / "report.md").read_text()
    assert text.startswith("# Design report\n\nbody\n\n## The design set and the validation set")
    assert "| L2 | closed loop stable, continuous and sampled at the co-simulation step | 2 of 2 (100.0 %) | — |" \
        in text
    assert any("validation:" in m for m in said)
