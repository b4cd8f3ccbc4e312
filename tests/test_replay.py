"""Replay of the committed reference recording through new nodes: passes as is, fails for a changed controller."""

from __future__ import annotations

from pathlib import Path

import yaml

from interarea.bridge.recording import read_recording
from ros_helpers import REPO, domain_id, interarea

REFERENCE = REPO / "recordings" / "reference_short.mcap"


def test_reference_recording_is_a_run_of_the_project():
    assert REFERENCE.stat().st_size < 1_000_000
    rec = read_recording(REFERENCE)
    assert rec.truncated is None
    run = rec.metadata["run"]
    assert run["link"] == "ros2 lockstep" and run["devices"] == "csc,svc,cps" and run["scenario"] == "reference_short"
    assert rec.metadata["run_result"]["status"] == "completed"
    assert "PLACEHOLDER" in rec.metadata["controllers"]["yaml"]


def test_replay_passes_on_the_reference_recording():
    dom = domain_id()
    r = interarea("replay", REFERENCE, "--domain-id", dom, dom=dom, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.strip().splitlines()
    assert [ln.split(":")[0:2] for ln in lines] == [["replay csc", " PASS"], ["replay svc", " PASS"],
                                                    ["replay cps", " PASS"]]
    assert all("200 steps, largest |u_replay - u_recorded| = 0" in ln for ln in lines)


def test_replay_fails_when_the_controller_file_changes(tmp_path: Path):
    rec = read_recording(REFERENCE)
    doc = yaml.safe_load(rec.metadata["controllers"]["yaml"])
    doc["controllers"]["svc"]["D"] = [[doc["controllers"]["svc"]["D"][0][0] * 1.01]]   # 1 % more gain
    changed = tmp_path / "changed.yaml"
    changed.write_text(yaml.safe_dump(doc))
    dom = domain_id()
    r = interarea("replay", REFERENCE, "--devices", "svc,cps", "--controllers", changed, "--domain-id", dom,
                  dom=dom, timeout=120)
    assert r.returncode == 1, r.stdout + r.stderr
    lines = r.stdout.strip().splitlines()
    assert lines[0].startswith("replay svc: FAIL: 200 steps, largest |u_replay - u_recorded| = ")
    assert "beyond the tolerance 1e-09" in lines[0]
    assert lines[1].startswith("replay cps: PASS")
