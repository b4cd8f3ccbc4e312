"""CDR of the project's messages: hand-written for the hot-path types, rclpy's serializer for the rest.

rclpy converts a Python message to C and back on every publish and take,
several times on every step. The bridge and the nodes therefore publish
serialized bytes and use raw subscriptions, encoding and decoding the few
layouts of every step (Float64, Float64MultiArray, Clock, String) with
``struct``: little-endian plain CDR with its 4-byte
encapsulation header, the encoding rosbag2 records. ``bench/ros_hotpath.py``
(part 1) times each against rclpy's ``serialize_message`` /
``deserialize_message``; they are kept because it finds them several times
faster. Tests check the bytes decode, with rclpy's and with the independent
rosbags/mcap-ros2 decoders, to the values written. Any other message goes
through rclpy's serializer (:func:`cdr_of`; rclpy imported there, for the
start-up time of the processes that never need it).
"""

# rclpy: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import functools
import struct

_HDR = b"\x00\x01\x00\x00"
_F64 = struct.Struct("<d")


def cdr_float64(value: float) -> bytes:
    """CDR of std_msgs/Float64."""
    return _HDR + _F64.pack(value)


def cdr_clock(t_ns: int) -> bytes:
    """CDR of rosgraph_msgs/Clock at ``t_ns`` nanoseconds."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return _HDR + struct.pack("<iI", sec, nsec)


def _pad(n: int, align: int) -> int:
    return (-n) % align


@functools.lru_cache(maxsize=64)
def _array_prefix(label: str, n: int) -> bytes:
    """Layout part of a Float64MultiArray with one labelled dimension and n values."""
    lab = label.encode() + b"\x00"
    body = struct.pack("<I", 1) + struct.pack("<I", len(lab)) + lab
    body += b"\x00" * _pad(len(body), 4)
    body += struct.pack("<III", n, n, 0)   # size, stride, data_offset
    body += struct.pack("<I", n)           # length of data
    body += b"\x00" * _pad(len(body), 8)
    return _HDR + body


def cdr_float64_array(label: str, values) -> bytes:
    """CDR of std_msgs/Float64MultiArray with ``dim = [(label, n, n)]``, ``data = values``."""
    vals = [float(v) for v in values]
    return _array_prefix(label, len(vals)) + struct.pack(f"<{len(vals)}d", *vals)


def cdr_string(text: str) -> bytes:
    """CDR of std_msgs/String."""
    b = text.encode() + b"\x00"
    return _HDR + struct.pack("<I", len(b)) + b


def parse_float64_array(data: bytes) -> tuple[str, tuple]:
    """Decode the CDR of a std_msgs/Float64MultiArray with at most one dimension -> (label, values).

    Used on the hot path in place of rclpy's deserializer (raw subscriptions);
    a generic layout with several dimensions returns the first label.
    """
    if data[:4] != _HDR:
        raise ValueError("not little-endian plain CDR")
    body = memoryview(data)[4:]
    off = 0
    (ndim,) = struct.unpack_from("<I", body, off)
    off += 4
    label = ""
    for i in range(ndim):
        (ln,) = struct.unpack_from("<I", body, off)
        off += 4
        if i == 0:
            label = bytes(body[off:off + ln - 1]).decode()
        off += ln
        off += _pad(off, 4)
        off += 8  # size, stride
    off += 4      # data_offset
    (n,) = struct.unpack_from("<I", body, off)
    off += 4
    off += _pad(off, 8)
    return label, struct.unpack_from(f"<{n}d", body, off)


def parse_float64(data: bytes) -> float:
    """Decode the CDR of a std_msgs/Float64."""
    return _F64.unpack_from(data, 4)[0]


def cdr_of(msg) -> bytes:
    """CDR of any rclpy message (rclpy's serializer)."""
    from rclpy.serialization import serialize_message

    return serialize_message(msg)
