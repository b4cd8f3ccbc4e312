"""Who may talk (issue 15): publishers not of the run change nothing and are listed in its faults."""

from __future__ import annotations

import json
import time

import numpy as np

from interarea.bridge.recording import read_recording

from ros_helpers import domain_id, interarea, ros_node, start_interarea, write_scenario


def _intruded_run(tmp_path, name: str, intruder: str, act):
    """A paced 8 s run of the paper's fault with an intruder node beside it; the recording and the run.

    ``act(probe, cmd, meas, alive)`` is the intruder's work, with its publishers on /csc/command_stamped
    and /csc/measurement, until ``alive()`` turns false. Asserts that the run completes and that its
    plant signals equal the in-process reference's to 1e-12 (the intruder changed nothing).
    """
    from std_msgs.msg import Float64MultiArray

    from interarea.wire.topics import reliable_qos

    sc = write_scenario(tmp_path / f"{name}.yaml", duration=8.0, realtime_factor=1.0)
    dom = domain_id()
    run = start_interarea("run", sc, "-o", tmp_path / f"{name}.mcap", "--domain-id", dom, "--no-progress", dom=dom)
    try:
        run.wait_for(rf"\[bridge\] {name}: ros2 lockstep", timeout=120)
        with ros_node(dom, intruder) as probe:
            cmd = probe.create_publisher(Float64MultiArray, "/csc/command_stamped", reliable_qos())
            meas = probe.create_publisher(Float64MultiArray, "/csc/measurement", reliable_qos())
            t_end = time.monotonic() + 60
            act(probe, cmd, meas, lambda: run.p.poll() is None and time.monotonic() < t_end)
        assert run.wait(timeout=60) == 0, run.text()
    finally:
        run.kill_all()
    ref = interarea("run", sc, "--no-ros", "-o", tmp_path / "ref.mcap", "--no-progress", dom=dom)
    assert ref.returncode == 0, ref.stderr
    a, b = read_recording(tmp_path / f"{name}.mcap"), read_recording(tmp_path / "ref.mcap")
    plant = [t for t in b.topics() if t.startswith("/plant/")]
    assert plant and sorted(plant) == sorted(t for t in a.topics() if t.startswith("/plant/"))
    for t in plant:
        va, vb = a.series(t)[1], b.series(t)[1]
        assert va.shape == vb.shape
        assert np.max(np.abs(va - vb)) <= 1e-12, t
    return a, run


def test_a_foreign_publisher_on_the_command_and_measurement_topics_changes_nothing_and_is_listed(tmp_path):
    from interarea.wire import cdr
    from interarea.wire.topics import COMMAND_LABEL, MEASUREMENT_LABEL

    def act(_probe, cmd, meas, alive):
        k = 0
        while alive():
            t = 0.01 * k
            # a command of every step number, without a run id and with a made-up one
            cmd.publish(cdr.cdr_float64_array(COMMAND_LABEL, (k, t, 0.3, 0)))
            cmd.publish(cdr.cdr_float64_array(COMMAND_LABEL, (k, t, -0.3, 0, 12345)))
            meas.publish(cdr.cdr_float64_array(MEASUREMENT_LABEL, (k, t, 0.01, 99.0, 0)))
            k += 1
            time.sleep(0.01)

    a, run = _intruded_run(tmp_path, "guarded", "intruder", act)
    faults = [json.loads(m.data) for _, m in a.of("/bridge/faults")]
    kinds = {(f["kind"], f["device"]) for f in faults}
    details = " | ".join(f["detail"] for f in faults)
    assert ("intruder", "csc") in kinds, details
    assert "commands without this run's id on /csc/command_stamped refused" in details
    assert "/intruder (gid " in details and "publishes on /csc/command_stamped: not of this run" in details
    assert "publishes on /csc/measurement: not of this run" in details
    assert "commands of another run (id 12345) on /csc/command_stamped dropped" in details
    # the node of the run ignored the intruder's measurements and said so
    assert "messages of another run (id 0) on /csc/measurement ignored" in run.text()


def test_a_controller_of_another_tool_is_refused_with_a_hint_unless_admitted(tmp_path):
    from std_msgs.msg import Float64MultiArray

    from interarea.wire import cdr
    from interarea.wire.topics import COMMAND_LABEL, FLAG_PING, reliable_qos
    from interarea.wire.waitset import SubscriptionWaiter

    sc = write_scenario(tmp_path / "tool.yaml", duration=0.3, devices=["csc"], events=[])
    dom = domain_id()
    with ros_node(dom, "csc_controller") as node:
        pub = node.create_publisher(Float64MultiArray, "/csc/command_stamped", reliable_qos())
        sub = node.create_subscription(Float64MultiArray, "/csc/measurement", lambda m: None, reliable_qos(),
                                       raw=True)
        waiter = SubscriptionWaiter(node, [sub])
        try:
            for extra, rc_want in (([], 2), (["--accept-unstamped"], 0)):
                run = start_interarea("run", sc, "--no-launch", "-o", tmp_path / f"t{rc_want}.mcap", "--domain-id",
                                      dom, "--no-progress", *extra, dom=dom)
                try:
                    while run.p.poll() is None:
                        for _s, raw in waiter.wait(0.1):
                            k, t = cdr.parse_float64_array(raw)[1][:2]     # answers without the run id
                            flags = FLAG_PING if k == -1 else 0
                            pub.publish(cdr.cdr_float64_array(COMMAND_LABEL, (k, t, 0.0, flags)))
                    assert run.wait() == rc_want, run.text()
                finally:
                    run.kill_all()
                if rc_want == 2:
                    assert "csc_controller answer(s) the ping without this run's id" in run.text(), run.text()
                    assert "--accept-unstamped admits it" in run.text()
        finally:
            waiter.destroy()


def test_a_publisher_that_copies_the_run_id_is_refused_by_bridge_and_node_and_listed(tmp_path):
    """The run id can be read off the wire; the run's key (wire/auth.py) cannot."""
    from std_msgs.msg import Float64MultiArray

    from interarea.wire import cdr
    from interarea.wire.topics import COMMAND_LABEL, MEASUREMENT_LABEL_SIGNED, reliable_qos
    from interarea.wire.waitset import SubscriptionWaiter

    def act(probe, cmd, meas, alive):
        listen = probe.create_subscription(Float64MultiArray, "/csc/measurement", lambda m: None,
                                           reliable_qos(), raw=True)
        waiter = SubscriptionWaiter(probe, [listen])
        try:
            while alive():
                for _s, raw in waiter.wait(0.05):
                    label, v = cdr.parse_float64_array(raw)
                    if label != MEASUREMENT_LABEL_SIGNED or v[0] < 0 or v[3] == 99.0:
                        continue
                    k, t, h, _y, run_id, tag = v
                    # the bridge's step copied: run id right, command made up; tag missing or reused
                    cmd.publish(cdr.cdr_float64_array(COMMAND_LABEL, (k, t, 0.3, 0, run_id)))
                    cmd.publish(cdr.cdr_float64_array(COMMAND_LABEL, (k, t, -0.3, 0, run_id, tag)))
                    meas.publish(cdr.cdr_float64_array(MEASUREMENT_LABEL_SIGNED, (k + 1, t, h, 99.0, run_id, tag)))
        finally:
            waiter.destroy()

    a, run = _intruded_run(tmp_path, "spoof", "spoofer", act)
    details = " | ".join(json.loads(m.data)["detail"] for _, m in a.of("/bridge/faults"))
    assert "commands with this run's id but without a valid tag on /csc/command_stamped refused" in details
    assert "/spoofer (gid " in details
    assert "measurements with this run's id but without a valid tag on /csc/measurement ignored" in run.text()
