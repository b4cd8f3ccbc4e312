"""docs/robustness/: the committed baseline is the committed design over the default space, as reported.

The issue asks for the report of the committed design over the default space, committed under
docs/. What can go stale is checked here without running the sweep (2 min): that the JSON is of
the committed controller file (its sha256), that its points and faults are the default space
as :func:`default_points` and :func:`default_faults` build it today (names and definitions, in
order), and that ``report.md`` is what :mod:`interarea.sweep.report` writes from that JSON.
A change of the design, of the space or of the report then fails here until the baseline is
generated again (``interarea robustness --out-dir docs/robustness``, docs/robustness.md).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from interarea.controllers.spec import load_controller_file
from interarea.sweep.faults import default_faults
from interarea.sweep.points import POINT_KEYS, default_points
from interarea.sweep.report import FIGURE_BREAKS, FIGURE_DAMPING, FIGURE_SETTLING, report_markdown, summarize

BASELINE = Path(__file__).resolve().parents[1] / "docs" / "robustness"


@pytest.fixture(scope="module")
def doc():
    return json.loads((BASELINE / "robustness.json").read_text(encoding="utf-8"))


def test_the_baseline_is_of_the_committed_controller_file(doc):
    assert doc["format"] == "interarea-robustness"
    assert doc["controllers"]["sha256"] == load_controller_file("committed").sha256
    assert doc["controllers"]["placeholder"] is False


def test_the_baseline_covers_the_default_space(doc):
    o = doc["options"]
    assert (o["points_file"], o["faults_file"]) == (None, None)
    points = default_points(sample=o["sample"], seed=o["seed"])
    assert [{k: p[k] for k in POINT_KEYS} for p in doc["points"]] == points
    faults = default_faults(duration_s=o["fault_duration_s"], loadings_sample=o["fault_sample"], seed=o["seed"])
    fault_keys = ("name", "tie_flow_mw", "bus", "duration_s", "open", "load_model", "outages")
    assert [{k: f[k] for k in fault_keys} for f in doc["faults"]] == [{k: f[k] for k in fault_keys} for f in faults]
    # the defaults of the command (cli/cmd_robustness.py), not a smaller sweep
    assert (o["sample"], o["seed"], o["fault_sample"], o["fault_duration_s"], o["run_s"], o["step"]) == \
        (20, 1, 10, 0.08, 30.0, 0.01)
    assert o["ros_sample"] == 2 and len(doc["ros_sample"]) == 2


def test_the_committed_report_is_the_report_of_the_committed_json(doc):
    figures = {name: (BASELINE / name if (BASELINE / name).is_file() else None)
               for name in (FIGURE_DAMPING, FIGURE_SETTLING, FIGURE_BREAKS)}
    assert (BASELINE / "report.md").read_text(encoding="utf-8") == report_markdown(doc, summarize(doc), figures)
