"""`interarea powerflow` as a user runs it: output, JSON, and one-line errors that write nothing."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from interarea.design.grid.casegen import DEFAULT_CASE


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "interarea", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def test_help_lists_commands_and_options():
    top = run_cli("--help")
    assert top.returncode == 0 and "powerflow" in top.stdout
    sub = run_cli("powerflow", "--help")
    for opt in ("--case", "--tie-flow", "--outage", "--load-model", "--json", "--csc-flow"):
        assert opt in sub.stdout


def test_json_output_has_the_documented_fields(tmp_path):
    out = tmp_path / "pf.json"
    r = run_cli("powerflow", "--tie-flow", "700", "--json", str(out))
    assert r.returncode == 0, r.stderr
    assert "NETS -> NYPS interchange:    700.00 MW" in r.stdout
    rec = json.loads(out.read_text())
    for key in ("buses", "branches", "ties_mw", "nets_to_nyps_mw", "areas", "dispatch_scale",
                "iterations", "max_mismatch_pu"):
        assert key in rec
    assert len(rec["buses"]) == 68 and len(rec["branches"]) == 87
    assert set(rec["buses"][0]) >= {"bus", "v_pu", "angle_deg"}
    assert set(rec["branches"][0]) >= {"from", "to", "circuit", "p_from_mw", "q_from_mvar",
                                       "p_to_mw", "q_to_mvar"}
    assert abs(rec["nets_to_nyps_mw"] - 700.0) < 0.1
    assert rec["max_mismatch_pu"] < 1e-9
    # Bus power balance from the JSON alone: the injection at every bus equals
    # the sum of the branch flows leaving it.
    leaving = {b["bus"]: 0.0 for b in rec["buses"]}
    for br in rec["branches"]:
        leaving[br["from"]] += br["p_from_mw"]
        leaving[br["to"]] += br["p_to_mw"]
    for b in rec["buses"]:
        inj = b["p_gen_mw"] - b["p_load_mw"]
        assert inj == pytest.approx(leaving[b["bus"]], abs=1e-6), f"bus {b['bus']}"


@pytest.mark.parametrize("args, message", [
    (["--outage", "52-68"], r"islands the network: bus\(es\) 68"),
    (["--outage", "4-77"], r"no branch between buses 4 and 77"),
    (["--tie-flow", "9000"], r"after \d+ iterations, largest error [\d.]+ MW"),
    (["--csc-flow", "800"], r"out of reach within kc limits"),
    (["--case", "missing.toml"], r"case file missing.toml"),
])
def test_bad_input_one_line_no_traceback_nothing_written(tmp_path, args, message):
    out = tmp_path / "pf.json"
    r = run_cli("powerflow", *args, "--json", str(out), cwd=tmp_path)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("interarea")]
    assert len(lines) == 1 and re.search(message, lines[0]), r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_bad_case_file_via_cli(tmp_path):
    text = DEFAULT_CASE.read_text().replace("{ bus = 3, type", "{ bus = 2, type", 1)
    case = tmp_path / "dup.toml"
    case.write_text(text)
    r = run_cli("powerflow", "--case", str(case))
    assert r.returncode == 2 and "duplicate bus number 2" in r.stderr and "Traceback" not in r.stderr
