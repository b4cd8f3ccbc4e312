"""Writing a run to MCAP the way rosbag2 does.

* ``ros2`` profile, ``ros2msg`` schemas, ``cdr`` message encoding, one
  channel per topic with its ``offered_qos_profiles`` (rosbag2's YAML) in the
  channel metadata, so ROS 2 tools, Foxglove and ``rosbags`` open the file;
* log time = publish time = simulation time (ns);
* run metadata (scenario, FMU and controller-file hashes, project version) as
  MCAP Metadata records written *first*, so they survive a crash; a closing
  ``run_result`` record and the Statistics record are written at the end;
* small zstd chunks flushed to disk as each completes: a bridge killed with
  SIGKILL leaves a file whose completed chunks are readable (the reader in
  :mod:`interarea.bridge.recording` reads up to the damage).

Records are written by :mod:`interarea.bridge.mcapwriter` (see there why not
the ``mcap`` package's writer); the ``mcap`` package reads them back.
"""

from __future__ import annotations

import os
from pathlib import Path

from interarea.bridge.mcapwriter import McapWriter
from interarea.core.version import __version__
from interarea.wire import cdr, msgdefs

#: Chunk size, bytes: about half a second of a three-device run per chunk, so a killed
#: run loses well under a second of data.
CHUNK_SIZE = 64 * 1024

#: rosbag2's serialization of a Reliable / Volatile / KeepLast QoS (Jazzy spelling, with the
#: "unspecified" infinite durations).
_QOS_YAML = """- history: keep_last
  depth: {depth}
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false
"""


def qos_yaml(depth: int = 100) -> str:
    """``offered_qos_profiles`` text of the project's reliable QoS."""
    return _QOS_YAML.format(depth=depth)


class Recorder:
    """An MCAP file being written.

    Parameters
    ----------
    path : str or Path
        Written in place (a crash leaves the completed chunks readable).
    metadata : dict[str, dict[str, str]]
        MCAP Metadata records written at the start (name -> string map).

    Notes
    -----
    ``write_*`` take the simulation time in integer nanoseconds.
    """

    def __init__(self, path, metadata: dict | None = None):
        self.path = Path(path)
        self._fh = open(self.path, "wb")
        self._writer = McapWriter(self._fh, profile="ros2", library=f"interarea {__version__}",
                                  chunk_size=CHUNK_SIZE)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        for name, data in (metadata or {}).items():
            self.add_metadata(name, data)
        self._closed = False

    def add_metadata(self, name: str, data: dict) -> None:
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def channel(self, topic: str, msgtype: str) -> int:
        """Channel id of ``topic`` (registered with its schema on first use)."""
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(msgtype)
            if sid is None:
                sid = len(self._schemas) + 1
                self._writer.register_schema(sid, msgtype, "ros2msg", msgdefs.schema_text(msgtype).encode())
                self._schemas[msgtype] = sid
            cid = len(self._channels) + 1
            self._writer.register_channel(cid, sid, topic, "cdr", {"offered_qos_profiles": qos_yaml()})
            self._channels[topic] = cid
            self._seq[cid] = 0
        return cid

    def write(self, topic: str, msgtype: str, t_ns: int, data: bytes) -> None:
        """Write one CDR message."""
        cid = self._channels.get(topic) or self.channel(topic, msgtype)
        seq = self._seq[cid] = self._seq[cid] + 1
        self._writer.add_message(cid, seq, t_ns, t_ns, data)

    def float64(self, topic: str, t_ns: int, value: float) -> None:
        self.write(topic, msgdefs.FLOAT64, t_ns, cdr.cdr_float64(value))

    def array(self, topic: str, t_ns: int, label: str, values) -> None:
        self.write(topic, msgdefs.FLOAT64_ARRAY, t_ns, cdr.cdr_float64_array(label, values))

    def clock(self, t_ns: int) -> None:
        self.write("/clock", msgdefs.CLOCK, t_ns, cdr.cdr_clock(t_ns))

    def string(self, topic: str, t_ns: int, text: str) -> None:
        self.write(topic, msgdefs.STRING, t_ns, cdr.cdr_string(text))

    def message(self, topic: str, msgtype: str, t_ns: int, msg) -> None:
        """Write an rclpy message object (serialized by rclpy)."""
        self.write(topic, msgtype, t_ns, cdr.cdr_of(msg))

    def close(self, result: dict | None = None) -> None:
        """Write the closing metadata, the summary and the Statistics record."""
        if self._closed:
            return
        self._closed = True
        if result:
            self.add_metadata("run_result", result)
        self._writer.finish()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
