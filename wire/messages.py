"""Building the ROS messages of the project's topics (see :mod:`interarea.wire.topics`)."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String


def float64(value: float) -> Float64:
    return Float64(data=float(value))


def stamped(label: str, values) -> Float64MultiArray:
    """A Float64MultiArray with one dimension labelled ``label`` (e.g. ``"k,t,h,y"``)."""
    m = Float64MultiArray()
    vals = [float(v) for v in values]
    m.layout.dim = [MultiArrayDimension(label=label, size=len(vals), stride=len(vals))]
    m.data = vals
    return m


def clock(t_ns: int) -> Clock:
    m = Clock()
    m.clock.sec, m.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
    return m


def string(text: str) -> String:
    return String(data=text)


def diagnostics(stamp_ns: int, statuses) -> DiagnosticArray:
    """DiagnosticArray from (level, name, message, hardware_id, {key: value}) tuples."""
    arr = DiagnosticArray()
    arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    for level, name, message, hw, values in statuses:
        st = DiagnosticStatus(level=bytes([int(level)]), name=name, message=message, hardware_id=hw)
        st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        arr.status.append(st)
    return arr


OK, WARN, ERROR, STALE = 0, 1, 2, 3
