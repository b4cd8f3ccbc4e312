"""D30 (docs/design.md): would the controllers' structure hold the failing points if the optimizer saw them?

A bound, not a design: the retuning's model set (Tables V-VII) is given, besides its own points,
every linear point of the committed robustness baseline (docs/robustness/robustness.json) whose
modes 1-3 fall below zeta 0.10 with the committed controllers -- the design set's *and the
validation set's*, which no optimizer of the project may see. Then every evaluated point of the
baseline is judged again with the controllers so found (the sweep's own ``evaluate_point``).

If even this oracle cannot bring the failing points to zeta >= 0.10 while keeping the paper's
rows, no model set drawn from the design set can: the controllers' structure (fixed H-infinity
cores, a gain, a lead-lag, a washout and a pole-damping factor per device) cannot hold those
points and the paper's rows together.

Usage: ``.venv/bin/python experiments/d30_oracle_model_set.py [OUT_DIR]`` (about 5-10 min on 2
cores; OUT_DIR default /tmp/d30). Not part of the package: a measurement behind a decision record.
"""

from __future__ import annotations

import json
import sys
from multiprocessing import Pool
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = ROOT / "docs" / "robustness" / "robustness.json"
L1_ZETA = 0.10
ORACLE_TABLE = "oracle"


def failing_points(doc: dict) -> list[dict]:
    """The baseline's evaluated points whose modes 1-3 are not all at zeta >= 0.10."""
    return [p for p in doc["points"] if p["class"] == "evaluated"
            and min(m["damping_ratio"] for m in p["modes"][:3]) < L1_ZETA]


def l1(point_result: dict) -> bool:
    return point_result["class"] == "evaluated" and bool(point_result["stable"]) \
        and min(m["damping_ratio"] for m in point_result["modes"][:3]) >= L1_ZETA


def _evaluate(args):
    from interarea.sweep.points import evaluate_point

    point, yaml_text = args
    return evaluate_point({"point": point, "controllers_yaml": yaml_text, "step": 0.01})


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0] if argv else "/tmp/d30")
    doc = json.loads(BASELINE.read_text())
    extra = failing_points(doc)
    print(f"oracle model set: Tables V-VII + {len(extra)} failing points "
          f"({sum(p['set'] == 'validation' for p in extra)} of them from the validation set)", flush=True)

    from interarea.design.procedure import design_run
    from interarea.design.robustness.paper_tables import TableRow
    from interarea.sweep.points import point_spec

    by_name = {p["name"]: p for p in extra}
    rows = [TableRow(ORACLE_TABLE, p["name"], "-", p["tie_flow_mw"], p["load_model"], p["motor"],
                     None, ()) for p in extra]
    plain_rows, plain_op = design_run.model_set_rows, design_run.operating_point_of

    def model_set_rows(*a, **k):
        return plain_rows(*a, **k) + rows

    def operating_point_of(row, cache=None):
        # An oracle row is the sweep's point itself (its dispatch, loads and outages), solved as the sweep does.
        if row.table == ORACLE_TABLE:
            return point_spec(by_name[row.scenario]).solve()
        return plain_op(row, cache)

    design_run.model_set_rows = model_set_rows
    design_run.operating_point_of = operating_point_of
    from interarea.design.grid.opspec import OperatingPointSpec
    from interarea.design.procedure.sequential import DesignOptions

    # The design point of `interarea design` (the 700 MW base case) and its default options.
    path, _ = design_run.run_design(OperatingPointSpec(tie_flow_mw=700.0).solve(), DesignOptions(), out,
                                    force=True, progress=lambda m: print(m, flush=True))
    yaml_text = Path(path).read_text()

    points = [p for p in doc["points"] if p["class"] == "evaluated"]
    with Pool(2) as pool:
        results = pool.map(_evaluate, [({k: p[k] for k in ("name", "kind", "tie_flow_mw", "load_model", "motor",
                                                           "outages")}, yaml_text) for p in points])
    failing = {p["name"] for p in extra}
    for s in ("design", "validation"):
        idx = [i for i, p in enumerate(points) if p["set"] == s]
        was = sum(l1(points[i]) for i in idx)
        now = sum(l1(results[i]) for i in idx)
        fixed = [points[i]["name"] for i in idx if points[i]["name"] in failing and l1(results[i])]
        broke = [points[i]["name"] for i in idx if l1(points[i]) and not l1(results[i])]
        print(f"{s}: L1 {was}/{len(idx)} committed -> {now}/{len(idx)} oracle; "
              f"failing points fixed: {fixed}; newly failing: {broke}")
    for i, p in enumerate(points):
        if p["name"] in failing:
            z0 = [round(m["damping_ratio"], 3) for m in p["modes"][:3]]
            z1 = [round(m["damping_ratio"], 3) for m in results[i]["modes"][:3]]
            print(f"  {p['set'][:3]} {p['name']:<42} modes 1-3 {z0} -> {z1}")
    print(f"controllers: {path}; the paper's rows: `interarea evaluate --controllers {path}`")
    return 0


if __name__ == "__main__":
    sys.exit(main())
