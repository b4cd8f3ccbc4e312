"""The committed design is the controller file a newcomer gets: run, launch, evaluate, nodes, a wheel.

The placeholder (a washout and a lead-lag, not a design) only when asked
for by name. The expected file is identified by its own bytes
(``hashlib`` over ``docs/design/controllers.yaml``), not by the project's
lookup.
"""

from __future__ import annotations

import hashlib
import json
import signal
import subprocess
import sys
from pathlib import Path

from interarea.bridge.recording import read_recording

from ros_helpers import REPO, domain_id, interarea, start_interarea, write_scenario

COMMITTED = REPO / "docs" / "design" / "controllers.yaml"
PLACEHOLDER = REPO / "controllers" / "placeholder_controllers.yaml"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_the_default_is_the_committed_design_and_the_placeholder_is_asked_for_by_name():
    from interarea.controllers.spec import load_controller_file

    default = load_controller_file()
    assert Path(default.path).resolve() == COMMITTED.resolve() and default.sha256 == _sha(COMMITTED)
    assert not default.is_placeholder
    assert load_controller_file("committed").sha256 == _sha(COMMITTED)
    named = load_controller_file("placeholder")
    assert named.sha256 == _sha(PLACEHOLDER) and named.is_placeholder


def test_run_uses_the_committed_design_by_default(tmp_path):
    sc = write_scenario(tmp_path / "default.yaml", duration=0.5)           # no controllers key
    r = interarea("run", sc, "--no-ros", "-o", tmp_path / "d.mcap", "--no-progress", dom=domain_id())
    assert r.returncode == 0, r.stderr
    run = read_recording(tmp_path / "d.mcap").metadata["run"]
    assert run["controllers_sha256"] == _sha(COMMITTED) and run["controllers_placeholder"] == "False"
    r = interarea("run", sc, "--no-ros", "--controllers", "placeholder", "-o", tmp_path / "p.mcap",
                  "--no-progress", dom=domain_id())
    assert r.returncode == 0, r.stderr
    run = read_recording(tmp_path / "p.mcap").metadata["run"]
    assert run["controllers_sha256"] == _sha(PLACEHOLDER) and run["controllers_placeholder"] == "True"


def test_the_shipped_scenarios_name_their_controllers():
    from interarea.bridge.scenario import load_scenario

    assert load_scenario().controllers is None                      # the paper's run: the committed design
    ref = load_scenario(REPO / "bridge" / "scenarios" / "reference_short.yaml")
    assert ref.controllers == "placeholder"                         # the reference recording's file, by name


def test_evaluate_uses_the_committed_design_by_default(tmp_path):
    out = tmp_path / "ev.json"
    # run in another folder: there is no out/design/ there to fall back on
    r = subprocess.run([sys.executable, "-m", "interarea", "evaluate", "--tables", "V", "--scenario", "700 MW",
                        "--step", "0", "--json", str(out)], capture_output=True, text=True, timeout=300,
                       cwd=str(tmp_path))
    assert r.returncode == 0, r.stderr
    ctrl = json.loads(out.read_text())["controllers"]
    assert ctrl["sha256"] == _sha(COMMITTED) and ctrl["placeholder"] is False
    assert "PLACEHOLDER" not in r.stderr


def test_launched_nodes_load_the_committed_design_by_default():
    dom = domain_id()
    p = start_interarea("launch", "--devices", "csc", "--domain-id", dom, dom=dom)
    try:
        m = p.wait_for(r"\[csc_controller\].*file (\S+) \(sha256 (\w+)(, PLACEHOLDER)?\)", timeout=90)
        assert Path(m.group(1)).resolve() == COMMITTED.resolve() and _sha(COMMITTED).startswith(m.group(2))
        assert m.group(3) is None
        p.wait_for(r"\[launch\] running", timeout=90)
        p.p.send_signal(signal.SIGINT)
        assert p.wait(timeout=60) == 0, p.text()
    finally:
        p.kill_all()


def test_help_texts_name_the_default_and_no_issue_numbers():
    for cmd in ("run", "launch", "evaluate"):
        r = subprocess.run([sys.executable, "-m", "interarea", cmd, "--help"], capture_output=True, text=True,
                           timeout=60)
        text = " ".join(r.stdout.split())
        assert r.returncode == 0 and "committed design" in text, (cmd, text)
        assert "issue" not in text.lower(), (cmd, text)


def test_a_recording_without_its_file_falls_back_to_the_committed_design_only_when_it_ran_it():
    """replay and ringdown use the file a recording embeds; for one that embeds none, the committed
    design when the recorded hash says it ran, else nothing (they then ask for a file)."""
    from interarea.controllers.spec import recorded_controller_file

    text = PLACEHOLDER.read_text()
    assert recorded_controller_file({"controllers": {"yaml": text}}).sha256 == _sha(PLACEHOLDER)
    ran_committed = {"run": {"controllers_sha256": _sha(COMMITTED)}}
    assert recorded_controller_file(ran_committed).sha256 == _sha(COMMITTED)
    assert recorded_controller_file({"run": {"controllers_sha256": _sha(PLACEHOLDER)}}) is None
    assert recorded_controller_file({}) is None
