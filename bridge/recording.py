"""Reading a run back from MCAP, including a file whose writer was killed.

The reader walks the records in file order with the ``mcap`` library's stream
reader (it does not need the summary section), decodes every message with
``mcap-ros2-support``, and stops cleanly at the first damaged or missing byte:
what the completed chunks hold is returned and ``truncated`` says the rest is
lost. Messages come in the order they were written, which for the project's
recordings is simulation-time order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from interarea.errors import UserError


@dataclass
class Recording:
    """Everything in one MCAP file.

    Attributes
    ----------
    path : str
    profile : str
    messages : list of (topic, schema name, log_time_ns, decoded message)
    metadata : dict[str, dict[str, str]]
    statistics : object or None
        The MCAP Statistics record (None when the file was not closed).
    truncated : str or None
        Why reading stopped early (None for a complete file).
    """

    path: str
    profile: str = ""
    messages: list = field(default_factory=list)
    metadata: dict = field(default_factory=dict)
    statistics: object | None = None
    truncated: str | None = None
    channels: dict = field(default_factory=dict)  # topic -> (schema name, channel metadata)

    def topics(self) -> dict[str, int]:
        """Topic -> message count, in first-appearance order."""
        out: dict[str, int] = {}
        for topic, *_ in self.messages:
            out[topic] = out.get(topic, 0) + 1
        return out

    def of(self, topic: str) -> list:
        """(log_time_ns, message) of one topic."""
        return [(t, m) for tp, _s, t, m in self.messages if tp == topic]

    def series(self, topic: str) -> tuple[np.ndarray, np.ndarray]:
        """(t in s, value) of a std_msgs/Float64 topic."""
        rows = self.of(topic)
        return (np.array([t for t, _ in rows], dtype=np.int64) / 1e9,
                np.array([m.data for _, m in rows], dtype=float))

    def arrays(self, topic: str) -> np.ndarray:
        """Rows of a Float64MultiArray topic (n_messages x n_values)."""
        rows = [list(m.data) for _, m in self.of(topic)]
        if not rows:
            return np.zeros((0, 0))
        width = max(len(r) for r in rows)
        return np.array([r + [np.nan] * (width - len(r)) for r in rows], dtype=float)

    def duration_s(self) -> float:
        if not self.messages:
            return 0.0
        ts = [m[2] for m in self.messages]
        return (max(ts) - min(ts)) * 1e-9


def read_recording(path: str | Path, topics=None) -> Recording:
    """Read and decode an MCAP recording.

    Parameters
    ----------
    path : str or Path
    topics : iterable of str, optional
        Only decode these topics (others are skipped, not decoded).

    Returns
    -------
    Recording

    Raises
    ------
    UserError
        If the file is missing or is not MCAP at all.
    """
    from mcap.exceptions import McapError
    from mcap.reader import breakup_chunk
    from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema, Statistics
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    if not path.is_file():
        raise UserError(f"recording {path} does not exist")
    want = set(topics) if topics is not None else None
    rec = Recording(path=str(path))
    schemas: dict[int, Schema] = {}
    chans: dict[int, Channel] = {}
    decoders: dict[int, object] = {}
    factory = DecoderFactory()

    def handle(r) -> None:
        if isinstance(r, Schema):
            schemas[r.id] = r
        elif isinstance(r, Channel):
            chans[r.id] = r
            sch = schemas.get(r.schema_id)
            rec.channels[r.topic] = (sch.name if sch else "", dict(r.metadata))
        elif isinstance(r, Message):
            ch = chans.get(r.channel_id)
            if ch is None:
                return
            if want is not None and ch.topic not in want:
                return
            dec = decoders.get(ch.id)
            if dec is None:
                dec = factory.decoder_for(ch.message_encoding, schemas.get(ch.schema_id))
                decoders[ch.id] = dec
            sch = schemas.get(ch.schema_id)
            rec.messages.append((ch.topic, sch.name if sch else "", r.log_time, dec(r.data)))
        elif isinstance(r, Metadata):
            rec.metadata[r.name] = dict(r.metadata)
        elif isinstance(r, Statistics):
            rec.statistics = r
        elif isinstance(r, Header):
            rec.profile = r.profile

    with open(path, "rb") as fh:
        try:
            reader = StreamReader(fh, skip_magic=False, emit_chunks=True)
            for r in reader.records:
                if isinstance(r, Chunk):
                    for inner in breakup_chunk(r, validate_crc=True):
                        handle(inner)
                else:
                    handle(r)
        except (McapError, EOFError, ValueError, OSError, KeyError, Exception) as exc:  # noqa: BLE001
            if not rec.messages and not rec.metadata and not rec.profile:
                raise UserError(f"{path} is not a readable MCAP file ({type(exc).__name__}: {exc})") from None
            rec.truncated = f"{type(exc).__name__}: {exc}".strip()
    if rec.statistics is None and rec.truncated is None:
        rec.truncated = "no summary section (the writer did not finish)"
    return rec
