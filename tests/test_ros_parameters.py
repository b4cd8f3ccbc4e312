"""The controller node's parameters: the start-up ones refuse a change at run time, with the reason;
``diagnostics_period`` takes a change at once (measured on the node's diagnostics), or refuses a bad
value with the reason."""

from __future__ import annotations

import math

from ros_helpers import call_service, domain_id, parameter_value, ros_node, start_node, stopped_on_request

#: Every start-up parameter the node declares, with a new value of the declared type (so that only
#: read-onlyness can make the change fail).
NEW_VALUES = {"device": "svc", "controller_file": "committed", "step_size": 0.05, "input_mode": "plain",
              "allow_fast_poles": True, "run_id": 42, "input_bias": 0.5}


def test_start_up_parameters_refuse_a_change_at_runtime():
    from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
    from rclpy.parameter import Parameter

    dom = domain_id()
    node_proc = start_node("csc", "--controllers", "placeholder", "--ros-args", "-p", "step_size:=0.02", dom=dom)
    try:
        node_proc.wait_for(r"csc: order", timeout=60)
        with ros_node(dom) as probe:
            srv = "/csc_controller"
            described = call_service(probe, DescribeParameters, f"{srv}/describe_parameters",
                              DescribeParameters.Request(names=list(NEW_VALUES)))
            assert [d.name for d in described.descriptors] == list(NEW_VALUES)
            assert all(d.read_only for d in described.descriptors)

            request = SetParameters.Request(
                parameters=[Parameter(name, value=v).to_parameter_msg() for name, v in NEW_VALUES.items()])
            results = call_service(probe, SetParameters, f"{srv}/set_parameters", request).results
            assert len(results) == len(NEW_VALUES)
            for name, r in zip(NEW_VALUES, results, strict=True):
                assert not r.successful, name
                assert "read-only" in r.reason and name in r.reason, (name, r.reason)

            got = call_service(probe, GetParameters, f"{srv}/get_parameters",
                        GetParameters.Request(names=list(NEW_VALUES))).values
            # the values the node was started with: the command line's, and the declared defaults
            values = dict(zip(NEW_VALUES, map(parameter_value, got), strict=True))
            assert math.isnan(values.pop("input_bias"))      # the default: the controller file's bias
            assert values == {"device": "csc", "controller_file": "placeholder", "step_size": 0.02,
                              "input_mode": "stamped", "allow_fast_poles": False, "run_id": 0}
        assert node_proc.p.poll() is None, node_proc.text()   # still serving
    finally:
        node_proc.p.send_signal(2)
        assert stopped_on_request(node_proc.wait(timeout=20))


def _diagnostics_times(probe, name: str, count: int, timeout: float) -> list[float]:
    """Arrival times (monotonic, s) of the next ``count`` diagnostics whose status is named ``name: ...``."""
    import time

    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    times: list[float] = []
    sub = probe.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: times.append(time.monotonic()) if any(st.name.startswith(name + ":") for st in m.status) else None,
        10)
    executor = SingleThreadedExecutor(context=probe.context)
    executor.add_node(probe)
    try:
        end = time.monotonic() + timeout
        while len(times) < count and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.remove_node(probe)
        probe.destroy_subscription(sub)
    assert len(times) >= count, f"{len(times)} diagnostics of {name} in {timeout} s"
    return times


def test_the_diagnostics_period_changes_at_run_time_and_bad_values_are_refused():
    import numpy as np
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    dom = domain_id()
    # Renamed: the diagnostics carry the node's name as it runs, not the device's default name.
    node_proc = start_node("csc", "--controllers", "placeholder", "--ros-args", "-r", "__node:=csc_renamed",
                           dom=dom)
    try:
        node_proc.wait_for(r"csc: order", timeout=60)
        with ros_node(dom) as probe:
            before = np.diff(_diagnostics_times(probe, "csc_renamed", 4, timeout=30))
            srv = "/csc_renamed/set_parameters"
            bad = call_service(probe, SetParameters, srv, SetParameters.Request(
                parameters=[Parameter("diagnostics_period", value=-1.0).to_parameter_msg()])).results[0]
            assert not bad.successful and "positive" in bad.reason
            ok = call_service(probe, SetParameters, srv, SetParameters.Request(
                parameters=[Parameter("diagnostics_period", value=0.2).to_parameter_msg()])).results[0]
            assert ok.successful, ok.reason
            _diagnostics_times(probe, "csc_renamed", 2, timeout=30)        # the change has taken effect
            after = np.diff(_diagnostics_times(probe, "csc_renamed", 11, timeout=30))
        # Stated tolerances: the default 1 s within 0.8-1.5 s, the new 0.2 s within 0.1-0.45 s (medians;
        # wall-clock periods on a loaded machine, the node's loop wakes at each deadline).
        assert 0.8 <= float(np.median(before)) <= 1.5, before
        assert 0.1 <= float(np.median(after)) <= 0.45, after
        assert node_proc.p.poll() is None, node_proc.text()
    finally:
        node_proc.p.send_signal(2)
        assert stopped_on_request(node_proc.wait(timeout=20))
