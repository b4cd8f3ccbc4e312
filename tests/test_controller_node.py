"""The controller node as a real process: refuses a bad file, answers each step, holds on NaN."""

from __future__ import annotations

import math
import subprocess
import time

import yaml

from interarea.controllers.spec import placeholder_controller_file
from interarea.wire import cdr
from interarea.wire.topics import FLAG_NONFINITE, FLAG_PING, MEASUREMENT_LABEL, reliable_qos

from ros_helpers import PYTHON, domain_id, ros_env, ros_node, start_node, stopped_on_request


def test_malformed_controller_file_refuses_to_start(tmp_path):
    doc = yaml.safe_load(placeholder_controller_file().read_text())
    doc["controllers"]["csc"]["B"] = [[0.1], [20.0], [3.0]]
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(doc))
    dom = domain_id()
    p = subprocess.run([PYTHON, "-m", "interarea.controllers.node", "--device", "csc", "--controllers", str(bad)],
                       env=ros_env(dom), capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert lines == [f"csc_controller: error: {bad}: controllers.csc.B: shape 3x1, expected 2x1 (one input)"]


def test_fast_pole_refused_via_ros_parameter():
    """-p step_size:=... is honoured; a step the controller cannot be run at is refused in one line."""
    dom = domain_id()
    p = subprocess.run([PYTHON, "-m", "interarea.controllers.node", "--device", "svc", "--controllers",
                        "placeholder", "--ros-args", "-p", "step_size:=0.2"], env=ros_env(dom), capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "svc controller pole -20 rad/s at step 0.2 s: |p|h = 4 > 2" in lines[0]


def test_answers_each_step_and_holds_on_nonfinite():
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray

    from interarea.wire.waitset import SubscriptionWaiter

    dom = domain_id()
    node_proc = start_node("csc", "--controllers", "placeholder", "--ros-args", "-p", "step_size:=0.02", dom=dom)
    try:
        with ros_node(dom) as node:
            pub = node.create_publisher(Float64MultiArray, "/csc/measurement", reliable_qos())
            sub = node.create_subscription(Float64MultiArray, "/csc/command_stamped", lambda m: None,
                                           reliable_qos(), raw=True)
            diag = node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: None, reliable_qos())
            waiter = SubscriptionWaiter(node, [sub, diag])
            answers, diags = {}, []

            def pump(timeout):
                for s, m in waiter.wait(timeout):
                    if s is sub:
                        v = cdr.parse_float64_array(m)[1]
                        answers[int(v[0])] = v
                    else:
                        diags.extend(m.status)

            t_end = time.monotonic() + 60
            while -1 not in answers:        # readiness ping, as the bridge does
                assert time.monotonic() < t_end, node_proc.text()
                if pub.get_subscription_count():
                    pub.publish(cdr.cdr_float64_array(MEASUREMENT_LABEL, (-1, 0.0, 0.0, math.nan)))
                pump(0.2)
            assert int(answers[-1][3]) & FLAG_PING
            ys = [11.5, 11.6, 11.8, math.nan, 11.7, 11.4]
            for k, y in enumerate(ys):
                pub.publish(cdr.cdr_float64_array(MEASUREMENT_LABEL, (k, 0.02 * k, 0.02, y)))
                t_end = time.monotonic() + 10
                while k not in answers:
                    assert time.monotonic() < t_end, f"no answer to step {k}"
                    pump(1.0)
            # exactly one answer per step, for that step, in order
            assert [int(answers[k][0]) for k in range(len(ys))] == list(range(len(ys)))
            assert answers[0][2] == 0.0                        # bias = the first sample
            assert answers[2][2] != answers[1][2]
            assert answers[3][2] == answers[2][2]              # NaN: command held
            assert int(answers[3][3]) & FLAG_NONFINITE
            assert not int(answers[4][3]) & FLAG_NONFINITE
            t_end = time.monotonic() + 10
            while not any("non-finite measurement nan at step 3" in st.message for st in diags):
                assert time.monotonic() < t_end, [st.message for st in diags]
                pump(0.5)
            st = next(st for st in diags if "non-finite" in st.message)
            assert st.level == b"\x01" and st.hardware_id == "csc"
            values = {kv.key: kv.value for kv in st.values}
            assert values["step_size"] == "0.02" and values["nonfinite_count"] == "1"
            assert values["placeholder"] == "True"
            waiter.destroy()
    finally:
        node_proc.p.send_signal(2)
        assert stopped_on_request(node_proc.wait(timeout=20))
    assert "command held" in node_proc.text()


def test_plain_input_mode_for_other_adapters():
    """input_mode plain: Float64 in on the signal topic, Float64 out on /<dev>/command, one per sample."""
    from std_msgs.msg import Float64

    from interarea.wire.waitset import SubscriptionWaiter

    dom = domain_id()
    node_proc = start_node("cps", "--controllers", "placeholder", "--ros-args", "-p", "input_mode:=plain", dom=dom,
                           console_script=False)
    try:
        with ros_node(dom) as node:
            pub = node.create_publisher(Float64, "/plant/line_37_65/P", reliable_qos())
            sub = node.create_subscription(Float64, "/cps/command", lambda m: None, reliable_qos(), raw=True)
            waiter = SubscriptionWaiter(node, [sub])
            t_end = time.monotonic() + 60
            while not (pub.get_subscription_count() and node.count_publishers("/cps/command")):
                assert time.monotonic() < t_end, node_proc.text()
                time.sleep(0.1)
            time.sleep(1.0)   # the node re-checks its plain listeners at 5 Hz
            got = []
            for k, y in enumerate([-30.0, -30.5, -31.0, -30.2]):
                pub.publish(cdr.cdr_float64(y))
                t_end = time.monotonic() + 10
                while len(got) <= k:
                    assert time.monotonic() < t_end, f"no command for sample {k}"
                    got += [cdr.parse_float64(m) for _s, m in waiter.wait(1.0)]
            assert len(got) == 4 and got[0] == 0.0 and got[1] != 0.0
            waiter.destroy()
    finally:
        node_proc.p.send_signal(2)
        assert stopped_on_request(node_proc.wait(timeout=20))


def test_stop_signals_in_quick_succession_stop_cleanly():
    """SIGINT, SIGTERM or both, a few ms apart, the second one during the cleanup: exit 0 every time.

    With rclpy's own handlers a second SIGINT 2-20 ms after the first ended the node by
    KeyboardInterrupt inside ``destroy_node`` (exit -2), which the launcher reports as not clean.
    """
    import signal

    dom = domain_id()
    for first, second, gap in ((signal.SIGINT, None, 0), (signal.SIGTERM, None, 0),
                               (signal.SIGINT, signal.SIGINT, 0.002), (signal.SIGINT, signal.SIGINT, 0.02),
                               (signal.SIGTERM, signal.SIGINT, 0.005)):
        p = start_node("svc", "--controllers", "placeholder", dom=dom)
        try:
            p.wait_for(r"svc: order 2", timeout=60)
            p.p.send_signal(first)
            if second is not None:
                time.sleep(gap)
                p.p.send_signal(second)
            rc = p.wait(timeout=20)
            assert stopped_on_request(rc), (first, second, gap, rc, p.text()[-2000:])
        finally:
            p.kill_all()
