"""Node restart (issue 15): a node that dies is started again, and the run records the gap and the return."""

from __future__ import annotations

import json
import os
import signal
import time

from interarea.bridge.recording import read_recording
from interarea.controllers.launcher import RESPAWN_LIMIT
from interarea.core.metrics import settling_after
from interarea.wire.topics import signal_topic

from ros_helpers import domain_id, pid_alive, start_interarea

#: What the must-show allows after the node's return, s (the settling rule of `make demo`).
SETTLES_WITHIN_S = 15.0


def test_a_node_killed_at_10_s_of_the_papers_fault_comes_back_and_the_oscillation_still_settles(tmp_path):
    dom = domain_id()
    out = tmp_path / "respawn.mcap"
    # paced at real time, so that the kill lands near t = 10 s of simulated time
    run = start_interarea("run", "--realtime-factor", "1", "--respawn", "-o", out, "--domain-id", dom,
                          "--no-progress", dom=dom)
    try:
        run.wait_for(r"\[bridge\] paper_fault: ros2 lockstep", timeout=120)
        time.sleep(10.0)
        first = run.node_pids()["csc"]
        os.kill(first, signal.SIGKILL)
        assert run.wait(timeout=180) == 11, run.text()      # completed; csc missed commands: 10 + 1
    finally:
        run.kill_all()
    assert "csc_controller exited with status -9: starting it again (1 of at most" in run.text()
    assert run.node_pids()["csc"] != first                # the log's last "started" line is the new node
    rec = read_recording(out)
    assert rec.metadata["run_result"]["status"] == "completed with controller faults"
    assert json.loads(rec.metadata["run_result"]["node_respawns"])["csc_controller"] == 1
    faults = [json.loads(m.data) for _, m in rec.of("/bridge/faults")]
    kinds = [f["kind"] for f in faults if f["kind"] != "stale"]
    assert kinds[:1] == ["timeout"] and "respawned" in kinds and "recovered" in kinds, faults
    assert "intruder" not in kinds                        # the respawned node is recognized as the run's
    gap = next(f for f in faults if f["kind"] == "timeout")
    back = next(f for f in faults if f["kind"] == "recovered")
    assert 5.0 < gap["t"] < 20.0 and back["t"] >= gap["t"] and gap["device"] == back["device"] == "csc"
    # during the gap the csc input is held; after the return it follows the node again
    t, u = rec.series("/plant/csc/u_ss")
    held = u[(t > gap["t"]) & (t < back["t"])]
    assert held.size == 0 or (held == held[0]).all()
    for sig in ("line_8_9.P", "G1.delta", "G14.delta", "G15.delta", "G16.delta"):
        ts, y = rec.series(signal_topic(sig))
        s = settling_after(ts, y, back["t"], trend_removed=True)
        assert s.after_s is not None and s.after_s <= SETTLES_WITHIN_S, (sig, s.after_s)


def test_launch_respawn_starts_a_dead_node_again_and_gives_up_after_the_limit():
    dom = domain_id()
    launch = start_interarea("launch", "--devices", "svc", "--respawn", "--domain-id", dom, dom=dom)
    try:
        launch.wait_for(r"\[launch\] running", timeout=90)
        for k in range(1, RESPAWN_LIMIT + 2):
            pid = launch.node_pids()["svc"]
            os.kill(pid, signal.SIGKILL)
            if k <= RESPAWN_LIMIT:
                launch.wait_for(rf"\[launch\] started svc_controller \(pid \d+, ROS_DOMAIN_ID {dom}, respawn {k}\)",
                                timeout=60)
        assert launch.wait(timeout=60) == 12, launch.text()     # 10 + mask(svc): it stayed dead
    finally:
        launch.kill_all()
    assert f"starting it again ({RESPAWN_LIMIT} of at most {RESPAWN_LIMIT})" in launch.text()
    assert not any(pid_alive(p) for p in launch.node_pids().values())
