"""What a hostile user does to a run: SIGKILL, Ctrl-C while the nodes start, two quick Ctrl-C, a second run.

Each test reproduces a defect of issue 11 (orphaned nodes, a recording cut
by a second signal, two runs in one ROS domain steering each other) and
checks what must happen instead. The runs are paced at real time so that a
signal lands mid-run; no test asserts wall time, only what the processes and
the recordings show.
"""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest

from interarea.bridge.recording import read_recording

from ros_helpers import domain_id, interarea, nodes_stopped_on_request, pid_alive, start_interarea, write_scenario

#: How long after its parent died a node may still be alive (issue 11: "no node survives 5 s later").
ORPHAN_GRACE_S = 5.0


def _wait_gone(pids, grace: float = ORPHAN_GRACE_S) -> list[int]:
    """The pids still alive after ``grace`` s."""
    t_end = time.monotonic() + grace
    while time.monotonic() < t_end:
        alive = [p for p in pids if pid_alive(p)]
        if not alive:
            return []
        time.sleep(0.1)
    return [p for p in pids if pid_alive(p)]


def _rosbags_messages(path) -> dict:
    """Topic -> message count, read by rosbags (an MCAP reader independent of the project's)."""
    from rosbags.highlevel import AnyReader

    counts: dict = {}
    with AnyReader([path]) as reader:
        for conn, _t, _raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts


def test_sigkill_of_the_run_leaves_no_node_running(tmp_path):
    sc = write_scenario(tmp_path / "long.yaml", duration=30.0, realtime_factor=1.0)
    dom = domain_id()
    run = start_interarea("run", sc, "-o", tmp_path / "killed.mcap", "--domain-id", dom, "--no-progress", dom=dom)
    try:
        run.wait_for(r"\[bridge\] long: ros2 lockstep", timeout=90)
        pids = run.node_pids()
        assert sorted(pids) == ["cps", "csc", "svc"] and all(pid_alive(p) for p in pids.values())
        time.sleep(1.0)
        run.p.send_signal(signal.SIGKILL)
        run.p.wait(timeout=10)
        assert _wait_gone(pids.values()) == [], "controller nodes outlived the killed run"
    finally:
        run.kill_all()
    # what the killed bridge recorded is readable up to its last complete chunk, and a repaired copy
    # opens in rosbags (which needs the summary and footer the killed writer never wrote)
    rec = read_recording(tmp_path / "killed.mcap")
    assert rec.truncated is not None and rec.of("/clock")
    r = interarea("inspect", tmp_path / "killed.mcap", "--repair", tmp_path / "repaired.mcap", dom=domain_id())
    assert r.returncode == 0, r.stderr
    counts = _rosbags_messages(tmp_path / "repaired.mcap")
    assert counts == rec.topics()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_nodes_start_stops_them(tmp_path, sig):
    sc = write_scenario(tmp_path / "start.yaml", duration=5.0)
    dom = domain_id()
    run = start_interarea("run", sc, "-o", tmp_path / "start.mcap", "--domain-id", dom, "--no-progress", dom=dom)
    try:
        run.wait_for(r"\[launch\] started cps_controller", timeout=90)   # the last one: none is up yet
        pids = run.node_pids()
        run.p.send_signal(sig)
        rc = run.wait(timeout=60)
        assert rc == 130, run.text()
        assert _wait_gone(pids.values()) == [], run.text()
        assert "nodes answering" not in run.text()
    finally:
        run.kill_all()


def test_two_quick_interrupts_leave_a_complete_recording(tmp_path):
    sc = write_scenario(tmp_path / "twice.yaml", duration=30.0, realtime_factor=1.0)
    dom = domain_id()
    out = tmp_path / "twice.mcap"
    run = start_interarea("run", sc, "-o", out, "--domain-id", dom, "--no-progress", dom=dom)
    try:
        run.wait_for(r"\[bridge\] twice: ros2 lockstep", timeout=90)
        pids = run.node_pids()
        time.sleep(1.0)
        run.p.send_signal(signal.SIGINT)
        time.sleep(0.05)
        run.p.send_signal(signal.SIGINT)
        rc = run.wait(timeout=60)
        assert rc == 130, run.text()
        assert _wait_gone(pids.values()) == []
    finally:
        run.kill_all()
    rec = read_recording(out)
    assert rec.truncated is None, rec.truncated
    assert rec.metadata["run_result"]["status"] == "interrupted"
    counts = _rosbags_messages(out)        # rosbags needs the footer and summary: the file was closed
    assert counts["/clock"] == len(rec.of("/clock")) > 10


def _recorded_run(rec) -> dict:
    """The plant signals and command values of a recording (the run-id column left out)."""
    out = {}
    for t in rec.topics():
        if t.startswith("/plant/"):
            out[t] = rec.series(t)[1]
        elif t.endswith(("/command_stamped", "/measurement")):
            out[t] = rec.arrays(t)[:, :4]
    return out


def test_a_second_run_in_the_same_domain_is_refused_and_the_first_is_not_disturbed(tmp_path):
    dom = domain_id()
    first = write_scenario(tmp_path / "first.yaml", duration=20.0, realtime_factor=1.0)
    second = write_scenario(tmp_path / "second.yaml", duration=2.0)
    a = start_interarea("run", first, "-o", tmp_path / "first.mcap", "--domain-id", dom, "--no-progress", dom=dom)
    b = None
    try:
        a.wait_for(r"\[bridge\] first: ros2 lockstep", timeout=90)
        b = start_interarea("run", second, "-o", tmp_path / "second.mcap", "--domain-id", dom, "--no-progress",
                            dom=dom)
        rc_b = b.wait(timeout=120)
        assert rc_b == 2, b.text()
        assert f"ROS domain {dom}" in b.text() and "cannot share one domain" in b.text(), b.text()
        assert not (tmp_path / "second.mcap").exists()
        assert _wait_gone(b.node_pids().values()) == []
        rc_a = a.wait(timeout=120)
        assert rc_a == 0, a.text()
    finally:
        a.kill_all()
        if b is not None:
            b.kill_all()
    # The first run is exactly what it would have been alone: its in-process reference.
    ref = interarea("run", first, "--no-ros", "-o", tmp_path / "ref.mcap", "--no-progress", dom=dom)
    assert ref.returncode == 0, ref.stderr
    got = _recorded_run(read_recording(tmp_path / "first.mcap"))
    want = _recorded_run(read_recording(tmp_path / "ref.mcap"))
    assert sorted(got) == sorted(want)
    for t in want:
        assert got[t].shape == want[t].shape and want[t].size, t
        # same machine, same FMU and controllers: only the transport differs (tolerance: rounding noise)
        assert np.max(np.abs(got[t] - want[t])) <= 1e-12, t


def test_a_run_on_nodes_busy_with_another_run_is_refused(tmp_path):
    """Nodes of `interarea launch` serve one run at a time: a second bridge is told so at once."""
    dom = domain_id()
    first = write_scenario(tmp_path / "first.yaml", duration=20.0, realtime_factor=1.0)
    second = write_scenario(tmp_path / "second.yaml", duration=2.0)
    nodes = start_interarea("launch", "--domain-id", dom, dom=dom)
    a = b = None
    try:
        nodes.wait_for(r"\[launch\] running", timeout=90)
        a = start_interarea("run", first, "--no-launch", "-o", tmp_path / "first.mcap", "--domain-id", dom,
                            "--no-progress", dom=dom)
        a.wait_for(r"\[bridge\] first: ros2 lockstep", timeout=90)
        b = start_interarea("run", second, "--no-launch", "-o", tmp_path / "second.mcap", "--domain-id", dom,
                            "--no-progress", dom=dom)
        assert b.wait(timeout=120) == 2, b.text()
        assert "cannot share one domain" in b.text(), b.text()
        assert a.wait(timeout=120) == 0, a.text()
    finally:
        for p in (a, b):
            if p is not None:
                p.kill_all()
        nodes.kill_all()
    rec = read_recording(tmp_path / "first.mcap")
    assert rec.metadata["run_result"]["status"] == "completed"
    cmds = rec.arrays("/csc/command_stamped")
    assert len(cmds) == 2000 and np.all(cmds[:, 4] == int(rec.metadata["run"]["run_id"]))


def test_a_node_answers_another_runs_ping_as_busy_and_takes_a_new_run_when_the_first_is_over():
    """The node's side of the run id (controllers/node.py), driven by a probe in this process."""
    import math

    from interarea.wire import cdr
    from interarea.wire.topics import FLAG_BUSY, FLAG_PING, MEASUREMENT_LABEL

    from ros_helpers import node_probe, ros_node, start_node

    dom = domain_id()
    node = start_node("csc", dom=dom)
    try:
        with ros_node(dom) as probe:
            pub, waiter = node_probe(probe)

            def ask(values, timeout=30.0):
                """Publish until an answer to this (k, run) comes back; the answer's values."""
                t_end = time.monotonic() + timeout
                while time.monotonic() < t_end:
                    pub.publish(cdr.cdr_float64_array(MEASUREMENT_LABEL, values))
                    for _s, raw in waiter.wait(0.2):
                        v = cdr.parse_float64_array(raw)[1]
                        if v[0] == values[0] and v[4] == values[4]:
                            return v
                raise AssertionError(f"no answer to {values}; node output:\n{node.text()}")

            try:
                first, second = 1234, 98765
                v = ask((-1, 0.0, 0.0, math.nan, first))
                assert int(v[3]) == FLAG_PING                      # the first run is taken
                assert ask((0, 0.0, 0.01, 11.0, first))[3] == 0
                v = ask((-1, 0.0, 0.0, math.nan, second))          # while the first is live: busy
                assert int(v[3]) == FLAG_PING | FLAG_BUSY
                time.sleep(1.5)                                    # the first run is silent now
                v = ask((-1, 0.0, 0.0, math.nan, second))
                assert int(v[3]) == FLAG_PING
                assert ask((0, 0.0, 0.01, 11.0, second))[3] == 0
            finally:
                waiter.destroy()
        assert "messages of another run (id 98765)" in node.text()
    finally:
        node.kill_all()


def test_a_node_of_a_run_that_sees_another_runs_steps_says_so_in_its_ping_answer():
    """FLAG_SHARED (controllers/node.py): the sign that reaches a bridge however discovery is ordered."""
    import math

    from interarea.controllers.node import SHARED_RECENT
    from interarea.wire import cdr
    from interarea.wire.topics import FLAG_PING, FLAG_SHARED, MEASUREMENT_LABEL

    from ros_helpers import node_probe, ros_node, start_node

    dom = domain_id()
    mine, other = 4321, 56789
    node = start_node("csc", "--ros-args", "-p", f"run_id:={mine}", dom=dom)
    try:
        with ros_node(dom) as probe:
            pub, waiter = node_probe(probe)

            def ping(timeout=30.0):
                t_end = time.monotonic() + timeout
                while time.monotonic() < t_end:
                    pub.publish(cdr.cdr_float64_array(MEASUREMENT_LABEL, (-1, 0.0, 0.0, math.nan, mine)))
                    for _s, raw in waiter.wait(0.2):
                        v = cdr.parse_float64_array(raw)[1]
                        if v[0] == -1 and v[4] == mine:
                            return int(v[3])
                raise AssertionError(f"no ping answer; node output:\n{node.text()}")

            try:
                assert ping() == FLAG_PING                        # nothing foreign seen yet
                pub.publish(cdr.cdr_float64_array(MEASUREMENT_LABEL, (0, 0.0, 0.01, 11.0, other)))
                t_end = time.monotonic() + 30.0
                while "messages of another run" not in node.text() and time.monotonic() < t_end:
                    time.sleep(0.05)
                assert ping() == FLAG_PING | FLAG_SHARED          # another run's step, just now
                time.sleep(SHARED_RECENT + 0.5)                   # that run has fallen silent
                assert ping() == FLAG_PING
            finally:
                waiter.destroy()
    finally:
        node.kill_all()


def test_a_run_is_refused_when_another_runs_commands_reach_its_bridge(tmp_path):
    """The sign of the CI failure of 2026-12-17: the other bridge not yet discovered, its nodes' commands seen."""
    from std_msgs.msg import Float64MultiArray

    from interarea.wire import cdr
    from interarea.wire.topics import COMMAND_LABEL, reliable_qos

    from ros_helpers import ros_node

    dom = domain_id()
    # 10 s simulated, about a second of lockstep: time for the bridge to discover the probe. With
    # 1 s (0.1 s of wall time) an unloaded run once ended before it had seen a foreign command.
    sc = write_scenario(tmp_path / "s.yaml", duration=10.0)
    with ros_node(dom) as probe:
        pub = probe.create_publisher(Float64MultiArray, "/svc/command_stamped", reliable_qos())
        # A guard of several Fast DDS announcement periods (3 s), so the probe is discovered before the
        # first step even when its first announcements led to no match (in a CI run of the suite the
        # default guard once ended before the bridge had seen the probe's commands: exit 0, not 2).
        run = start_interarea("run", sc, "-o", tmp_path / "s.mcap", "--domain-id", dom, "--no-progress",
                              "--discovery-guard", "10", dom=dom)
        try:
            k, t_end = 0, time.monotonic() + 120.0
            while run.p.poll() is None and time.monotonic() < t_end:   # a live run's node: a command per 10 ms
                pub.publish(cdr.cdr_float64_array(COMMAND_LABEL, (k, 0.01 * k, 0.0, 0.0, 777)))
                k += 1
                time.sleep(0.01)
            assert run.wait(timeout=60) == 2, run.text()
        finally:
            run.kill_all()
    assert "another run's messages reach svc_controller" in run.text(), run.text()
    assert "cannot share one domain" in run.text()
    assert not (tmp_path / "s.mcap").exists()


def test_the_recording_names_the_run_id_and_every_message_carries_it(tmp_path):
    sc = write_scenario(tmp_path / "ids.yaml", duration=0.5)
    dom = domain_id()
    r = interarea("run", sc, "-o", tmp_path / "ids.mcap", "--domain-id", dom, "--no-progress", dom=dom)
    assert r.returncode == 0, r.stderr
    rec = read_recording(tmp_path / "ids.mcap")
    run_id = int(rec.metadata["run"]["run_id"])
    assert 0 < run_id < 2**31
    for d in ("csc", "svc", "cps"):
        m, c = rec.arrays(f"/{d}/measurement"), rec.arrays(f"/{d}/command_stamped")
        assert m.shape[1] == c.shape[1] == 5
        assert np.all(m[:, 4] == run_id) and np.all(c[:, 4] == run_id)
    labels = {rec.of(t)[0][1].layout.dim[0].label for t in ("/csc/measurement", "/csc/command_stamped")}
    assert labels == {"k,t,h,y,run", "k,t,u,flags,run"}
    assert nodes_stopped_on_request(json.loads(rec.metadata["run_result"]["node_exit_status"]))


def test_run_refuses_a_discovery_guard_that_is_not_a_duration(capsys):
    """``interarea run --discovery-guard``: a negative or infinite window is bad input (exit 2)."""
    from interarea.main import main

    for bad in ("-1", "inf", "nan"):
        assert main(["run", "--discovery-guard", bad, "--no-progress"]) == 2
        assert "--discovery-guard" in capsys.readouterr().err
