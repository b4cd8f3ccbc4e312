"""Faults in a run: a controller node killed mid-run, real-time mode, the bridge itself killed."""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np

from interarea.bridge.recording import read_recording

from ros_helpers import domain_id, nodes_stopped_on_request, pid_alive, start_interarea, write_scenario


def test_node_killed_mid_run_is_a_recorded_fault(tmp_path):
    """Lockstep paced at real time so the kill lands mid-run: the bridge holds the signal and finishes."""
    # command_timeout 0.8 s: well above a stall of this 2-core machine under load (~0.3 s seen), which
    # must not make the nodes that are alive look lost.
    sc = write_scenario(tmp_path / "kill.yaml", duration=4.0, realtime_factor=1.0, command_timeout=0.8)
    dom = domain_id()
    out = tmp_path / "kill.mcap"
    run = start_interarea("run", sc, "-o", out, "--domain-id", dom, "--no-progress", dom=dom)
    try:
        run.wait_for(r"\[bridge\] kill: ros2 lockstep", timeout=90)
        time.sleep(1.2)
        pids = run.node_pids()
        os.kill(pids["svc"], signal.SIGKILL)
        rc = run.wait(timeout=60)
        assert rc == 12, run.text()                    # 10 + mask(svc)
        text = run.text()
        assert "FAULTS: svc_controller (exit status 12)" in text
        assert "svc: no command for step" in text and "marked lost, supplementary signal held" in text
        time.sleep(0.5)
        assert not any(pid_alive(p) for p in pids.values())   # the others were stopped at the end
    finally:
        run.kill_all()
    rec = read_recording(out)
    assert rec.truncated is None
    res = rec.metadata["run_result"]
    assert res["status"] == "completed with controller faults" and res["exit_status"] == "12"
    faults = [json.loads(m.data) for _, m in rec.of("/bridge/faults")]
    kinds = [(f["device"], f["kind"]) for f in faults]
    assert ("svc", "timeout") in kinds and all(d == "svc" for d, _ in kinds)
    t_fault = next(f["t"] for f in faults if f["kind"] == "timeout")
    assert 0.5 < t_fault < 3.9
    # the run went on to the end, the other devices answering every step
    t_clock = [t for t, _ in rec.of("/clock")]
    assert t_clock[-1] == 4_000_000_000
    assert len(rec.of("/csc/command_stamped")) == len(rec.of("/csc/measurement")) == 400
    n_svc = len(rec.of("/svc/command_stamped"))
    assert 30 < n_svc < 400
    # svc's input is held at its last command from the fault on
    t, u = rec.series("/plant/svc/u_ss")
    last_cmd = rec.arrays("/svc/command_stamped")[-1, 2]
    assert np.all(u[t >= t_fault] == last_cmd)
    assert any("svc link" in st.name and st.level == 2 for _, m in rec.of("/diagnostics") for st in m.status)


def test_realtime_mode_records_jitter_age_and_deadlines(tmp_path):
    sc = write_scenario(tmp_path / "rt.yaml", duration=1.5, mode="realtime", realtime_factor=1.0)
    dom = domain_id()
    out = tmp_path / "rt.mcap"
    run = start_interarea("run", sc, "-o", out, "--domain-id", dom, "--no-progress", dom=dom)
    try:
        assert run.wait(timeout=120) == 0, run.text()
        assert "jitter p99" in run.text()
    finally:
        run.kill_all()
    rec = read_recording(out)
    res = rec.metadata["run_result"]
    assert rec.metadata["run"]["link"] == "ros2 real time"
    assert {"jitter_ms_p99", "missed_deadlines", "max_command_age_steps"} <= set(res)
    timing = rec.arrays("/bridge/timing")
    assert timing.shape == (150, 8)                  # k, t, lateness, busy, roundtrip, 3 ages
    assert np.all(timing[:, 2] >= 0)                 # a step never starts before its deadline
    ages = timing[:, 5:]
    # the latest command is held: it answers the previous step (or an earlier one), never a future one
    assert np.nanmin(ages) >= 0 and np.nanmax(ages[10:]) >= 1
    stamped = rec.arrays("/csc/command_stamped")            # each command recorded once, when it arrived
    assert np.all(np.diff(stamped[:, 0]) > 0)
    applied = rec.series("/plant/csc/u_ss")[1]
    assert set(applied) <= set(stamped[:, 2]) | {0.0}      # what is applied is a received command, held


def test_bridge_killed_leaves_readable_recording(tmp_path):
    sc = write_scenario(tmp_path / "crash.yaml", duration=30.0, realtime_factor=5.0)
    dom = domain_id()
    out = tmp_path / "crash.mcap"
    run = start_interarea("run", sc, "-o", out, "--domain-id", dom, "--no-progress", dom=dom)
    try:
        run.wait_for(r"\[bridge\] crash: ros2 lockstep", timeout=90)
        t_end = time.monotonic() + 30
        while out.stat().st_size < 150_000:           # a few chunks on disk
            assert time.monotonic() < t_end and run.p.poll() is None
            time.sleep(0.1)
        run.p.send_signal(signal.SIGKILL)
        run.wait(timeout=10)
    finally:
        run.kill_all()                                 # its orphaned nodes too
    rec = read_recording(out)
    assert rec.truncated is not None and rec.statistics is None
    assert rec.metadata["run"]["scenario"] == "crash"   # metadata written first survives
    assert "run_result" not in rec.metadata
    clock = [t for t, _ in rec.of("/clock")]
    assert len(clock) > 100 and clock == sorted(clock) and clock[-1] < 30_000_000_000
    m = rec.arrays("/csc/measurement")
    c = rec.arrays("/csc/command_stamped")
    assert np.array_equal(m[: len(c), 0], c[:, 0])
    # mcap's own stream reader agrees on what the complete chunks hold
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader

    n = 0
    with open(out, "rb") as fh:
        try:
            for _sch, ch, _msg in NonSeekingReader(fh).iter_messages(log_time_order=False):
                n += ch.topic == "/clock"
        except (McapError, EOFError, Exception):  # noqa: BLE001 - a cut file ends in any error; count what came
            pass
    assert n == len(clock)


def test_sigterm_closes_the_recording_and_stops_the_nodes(tmp_path):
    sc = write_scenario(tmp_path / "term.yaml", duration=30.0, realtime_factor=2.0)
    dom = domain_id()
    out = tmp_path / "term.mcap"
    run = start_interarea("run", sc, "-o", out, "--domain-id", dom, "--no-progress", dom=dom)
    try:
        run.wait_for(r"\[bridge\] term: ros2 lockstep", timeout=90)
        time.sleep(1.0)
        pids = run.node_pids()
        run.p.send_signal(signal.SIGTERM)
        assert run.wait(timeout=30) == 130
        assert "interarea run: interrupted" in run.text()
        assert not any(pid_alive(p) for p in pids.values())
    finally:
        run.kill_all()
    rec = read_recording(out)
    assert rec.truncated is None
    res = rec.metadata["run_result"]
    assert res["status"] == "interrupted"
    assert nodes_stopped_on_request(json.loads(res["node_exit_status"]))


def test_a_late_command_is_stale_and_never_applied(tmp_path):
    """A stand-in csc node (this test) answers step 5 after the timeout: the bridge holds its signal, drops
    every late answer as stale, and re-admits the node at the next probe step (every 100 steps)."""
    from std_msgs.msg import Float64MultiArray

    from interarea.wire import cdr
    from interarea.wire.topics import COMMAND_LABEL, FLAG_PING, reliable_qos
    from interarea.wire.waitset import SubscriptionWaiter

    from ros_helpers import ros_node

    sc = write_scenario(tmp_path / "late.yaml", duration=1.2, devices=["csc"], command_timeout=0.3, events=[],
                        realtime_factor=1.0)
    dom = domain_id()
    out = tmp_path / "late.mcap"
    with ros_node(dom, "csc_controller") as node:
        pub = node.create_publisher(Float64MultiArray, "/csc/command_stamped", reliable_qos())
        sub = node.create_subscription(Float64MultiArray, "/csc/measurement", lambda m: None, reliable_qos(),
                                       raw=True)
        waiter = SubscriptionWaiter(node, [sub])
        # a controller of another tool, which does not echo the run id: admitted by --accept-unstamped
        run = start_interarea("run", sc, "--no-launch", "-o", out, "--domain-id", dom, "--no-progress",
                              "--accept-unstamped", dom=dom)
        try:
            while run.p.poll() is None:
                for _s, raw in waiter.wait(0.1):
                    # a controller of another tool: reads k, t, h, y and does not echo the run id
                    k, t, _h, _y = cdr.parse_float64_array(raw)[1][:4]
                    if k == -1:
                        pub.publish(cdr.cdr_float64_array(COMMAND_LABEL, (k, t, 0.0, FLAG_PING)))
                        continue
                    if k == 5:
                        time.sleep(0.5)          # longer than command_timeout
                    pub.publish(cdr.cdr_float64_array(COMMAND_LABEL, (k, t, 0.001 * (k + 1), 0)))
            assert run.wait() == 11, run.text()  # 10 + mask(csc)
        finally:
            waiter.destroy()
            run.kill_all()
    rec = read_recording(out)
    faults = [json.loads(m.data) for _, m in rec.of("/bridge/faults")]
    assert (faults[0]["k"], faults[0]["kind"]) == (5, "timeout")
    assert faults[-1]["kind"] == "recovered"
    r = faults[-1]["k"]                               # answered the current step again (at a probe
    assert 5 < r <= 100                               # step at the latest: every 100 steps)
    stale = faults[1:-1]
    assert stale and all(f["kind"] == "stale" for f in stale)
    assert "command for step 5 arrived at step" in stale[0]["detail"]
    u = rec.series("/plant/csc/u_ss")[1]
    assert u[4] == 0.005
    assert np.all(u[5:r] == 0.005)                    # held: no late answer is ever applied
    assert np.allclose(u[r:120], 0.001 * (np.arange(r, 120) + 1), rtol=0, atol=0)  # each step's own answer
    ks = rec.arrays("/csc/command_stamped")[:, 0]
    assert list(ks[:5]) == [0, 1, 2, 3, 4] and ks[5] == r
