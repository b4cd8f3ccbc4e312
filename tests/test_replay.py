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
    # Not bit-exact: the recording was made on another machine (other CPU, compiler, BLAS), whose
    # rounding differs. The commands are O(1e-2) and each step is a few dozen multiply-adds, so
    # rounding leaves them equal to ~1e-16; 1e-12 is far above that and far below the 1e-9 the
    # replay allows (a 1 % change of one gain moves them by more than 1e-6, see the next test).
    for ln in lines:
        assert "200 steps, largest |u_replay - u_recorded| = " in ln, ln
        diff = float(ln.split("= ")[1].split()[0])
        assert diff <= 1e-12, ln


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
