"""The controller node's parameters are start-up only: a change at runtime is refused, with the reason."""

from __future__ import annotations

from ros_helpers import domain_id, ros_node, start_node

#: Every parameter the node declares, with a new value of the declared type (so that only
#: read-onlyness can make the change fail).
NEW_VALUES = {"device": "svc", "controller_file": "committed", "step_size": 0.05, "input_mode": "plain",
              "allow_fast_poles": True, "diagnostics_period": 0.5, "run_id": 42}


def _call(node, srv_type, name: str, request):
    from rclpy.executors import SingleThreadedExecutor

    client = node.create_client(srv_type, name)
    try:
        assert client.wait_for_service(timeout_sec=30), f"no service {name}"
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        try:
            future = client.call_async(request)
            executor.spin_until_future_complete(future, timeout_sec=30)
        finally:
            executor.remove_node(node)
        assert future.done(), f"{name}: no answer"
        return future.result()
    finally:
        node.destroy_client(client)


def _value(p):
    """The Python value of an rcl_interfaces/ParameterValue."""
    from rcl_interfaces.msg import ParameterType

    return {ParameterType.PARAMETER_BOOL: p.bool_value, ParameterType.PARAMETER_INTEGER: p.integer_value,
            ParameterType.PARAMETER_DOUBLE: p.double_value, ParameterType.PARAMETER_STRING: p.string_value}[p.type]


def test_start_up_parameters_refuse_a_change_at_runtime():
    from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
    from rclpy.parameter import Parameter

    dom = domain_id()
    node_proc = start_node("csc", "--controllers", "placeholder", "--ros-args", "-p", "step_size:=0.02", dom=dom)
    try:
        node_proc.wait_for(r"csc: order", timeout=60)
        with ros_node(dom) as probe:
            srv = "/csc_controller"
            described = _call(probe, DescribeParameters, f"{srv}/describe_parameters",
                              DescribeParameters.Request(names=list(NEW_VALUES)))
            assert [d.name for d in described.descriptors] == list(NEW_VALUES)
            assert all(d.read_only for d in described.descriptors)

            request = SetParameters.Request(
                parameters=[Parameter(name, value=v).to_parameter_msg() for name, v in NEW_VALUES.items()])
            results = _call(probe, SetParameters, f"{srv}/set_parameters", request).results
            assert len(results) == len(NEW_VALUES)
            for name, r in zip(NEW_VALUES, results, strict=True):
                assert not r.successful, name
                assert "read-only" in r.reason and name in r.reason, (name, r.reason)

            got = _call(probe, GetParameters, f"{srv}/get_parameters",
                        GetParameters.Request(names=list(NEW_VALUES))).values
            # the values the node was started with: the command line's, and the declared defaults
            assert dict(zip(NEW_VALUES, map(_value, got), strict=True)) == {
                "device": "csc", "controller_file": "placeholder", "step_size": 0.02, "input_mode": "stamped",
                "allow_fast_poles": False, "diagnostics_period": 1.0, "run_id": 0}
        assert node_proc.p.poll() is None, node_proc.text()   # still serving
    finally:
        node_proc.p.send_signal(2)
        assert node_proc.wait(timeout=20) == 0
