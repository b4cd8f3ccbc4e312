"""Real-time scheduling of a real-time run (bridge/rtsched.py; issue 15)."""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys

import pytest

from interarea.bridge import rtsched
from interarea.bridge.recording import read_recording

from ros_helpers import REPO, domain_id, interarea, write_scenario


def test_each_measure_says_why_it_did_not_take_effect(monkeypatch):
    def refuse(*_a):
        raise PermissionError(1, "Operation not permitted")

    class NoLock:
        def mlockall(self, flags):
            return -1

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    monkeypatch.setattr(rtsched.ctypes, "CDLL", lambda *a, **k: NoLock())
    monkeypatch.setattr(rtsched.ctypes, "get_errno", lambda: 1)
    try:
        lines = rtsched.apply(40)
        assert not gc.isenabled()
    finally:
        rtsched.restore()
    assert gc.isenabled()
    assert lines[0] == ("SCHED_FIFO priority 40: not permitted here (Operation not permitted; needs CAP_SYS_NICE "
                        "or RLIMIT_RTPRIO >= 40)")
    assert lines[1].startswith("mlockall: not permitted here (Operation not permitted")
    assert lines[2] == "garbage collector frozen and disabled for the run: ok"
    with pytest.raises(ValueError, match="must lie in 1..99"):
        rtsched.apply(0)


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO and mlockall need root here")
def test_as_root_the_process_and_the_threads_it_starts_run_sched_fifo():
    code = ("import os, threading; from interarea.bridge import rtsched; lines = rtsched.apply(20); "
            "seen = []; t = threading.Thread(target=lambda: seen.append(os.sched_getscheduler(0))); t.start(); "
            "t.join(); print(lines); print(os.sched_getscheduler(0) == os.SCHED_FIFO, seen[0] == os.SCHED_FIFO, "
            "os.sched_getparam(0).sched_priority)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=str(REPO), timeout=60)
    assert r.returncode == 0, r.stderr
    lines, flags = r.stdout.strip().splitlines()
    assert "SCHED_FIFO priority 20: ok" in lines and "mlockall(MCL_CURRENT | MCL_FUTURE): ok" in lines
    assert flags.split() == ["True", "True", "20"]


def test_a_run_records_the_measures_and_refuses_a_bad_priority(tmp_path):
    sc = write_scenario(tmp_path / "rt.yaml", duration=0.5, mode="realtime", realtime_factor=1.0)
    r = interarea("run", sc, "--no-ros", "--rt-priority", "10", "-o", tmp_path / "rt.mcap", "--no-progress",
                  dom=domain_id())
    assert r.returncode == 0, r.stderr
    measures = json.loads(read_recording(tmp_path / "rt.mcap").metadata["run"]["realtime_measures"])
    assert measures[0].startswith("SCHED_FIFO priority 10: ")
    assert "[bridge] real time: SCHED_FIFO priority 10: " in r.stderr
    bad = interarea("run", sc, "--no-ros", "--rt-priority", "100", "-o", tmp_path / "x.mcap", dom=domain_id())
    assert bad.returncode == 2 and "--rt-priority: real-time priority 100 must lie in 1..99" in bad.stderr
