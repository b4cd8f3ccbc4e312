"""Node restart (issue 15): a node that dies is started again, and the run records the gap and the return."""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np

from interarea.bridge.recording import read_recording
from interarea.cmd_demo import fault_clearing_time
from interarea.controllers.launcher import RESPAWN_LIMIT
from interarea.core.metrics import settling_after
from interarea.wire.topics import signal_topic

from ros_helpers import domain_id, pid_alive, start_interarea

#: What the must-show allows after the node's return, s: the fault's oscillation back inside its 2 %
#: band (the settling rule of `make demo`, band from the clearing) within this long.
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
    tc = fault_clearing_time(rec)
    for sig in ("line_8_9.P", "G1.delta", "G14.delta", "G15.delta", "G16.delta"):
        ts, y = rec.series(signal_topic(sig))
        after = back_in_the_faults_band_after(settling_after(ts, y, tc, trend_removed=True), back["t"])
        assert after is not None and after <= SETTLES_WITHIN_S, (sig, after)


def back_in_the_faults_band_after(fault, t_return: float) -> float | None:
    """Seconds from ``t_return`` until the fault's oscillation is inside the fault's own 2 % band for good.

    ``fault`` is the settling of the oscillation from the clearing (:func:`settling_after` with the trend
    removed, the rule of ``make demo``): its band is 2 % of the fault's largest deviation. 0 when the
    oscillation is inside it from the return on; None when it is outside at the end of the run.

    Why not the 2 % rule on the window after the return alone: by then the oscillation has mostly
    decayed, and a band of 2 % of what is left measures the decay of that remainder, not what the
    restart did. On the same run without any kill (`make demo`'s recording, 2026-12-24) that rule
    gives 14-18 s from t0 = 10-14 s for the angles -- a run in which nothing happened would fail it.
    """
    dev = np.abs(fault.y - fault.stats.final)
    outside = np.nonzero((fault.t >= t_return - 1e-9) & (dev > fault.stats.band))[0]
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    return None if last == fault.t.size - 1 else float(fault.t[last + 1] - t_return)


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
