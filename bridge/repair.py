"""A readable copy of an incomplete or damaged MCAP recording (``interarea inspect FILE --repair OUT``).

A bridge killed with SIGKILL leaves a file whose completed chunks are
readable by :func:`interarea.bridge.recording.read_recording`, but that has
no summary section, no footer and no closing magic, so tools that need them
(rosbags: "File end magic is invalid") cannot open it. :func:`repair` copies
every complete record up to the damage -- header, schemas, channels,
messages (their bytes as they are, not decoded and re-encoded), metadata,
attachments -- into a new file with a summary section and footer, and adds a
``repair`` metadata record saying from which file it comes and what was lost.

The records are found by :class:`~interarea.bridge.recording.RecordWalk`
(the same walk the reader does, so the copy holds exactly what ``inspect``
says was kept). They are written with the ``mcap`` package's writer, not the
bridge's :class:`~interarea.bridge.mcapwriter.McapWriter`: a repair is a
one-off copy where the speed that writer exists for does not matter, and the
library writer is independent of the code that wrote the damaged file (a bug
there is not copied into the repair), writes chunk, data-section and summary
CRCs, and takes any MCAP (attachments, other profiles), not only the subset
the recorder produces.
"""

# mcap: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass, field
from pathlib import Path

from interarea.bridge.recorder import CHUNK_SIZE
from interarea.bridge.recording import RecordWalk
from interarea.core.errors import UserError
from interarea.core.fileio import write_atomic
from interarea.core.version import __version__

#: Name of the metadata record the repair adds.
REPAIR_METADATA = "repair"


@dataclass
class RepairResult:
    """What :func:`repair` wrote.

    Attributes
    ----------
    source, output : str
    topics : dict[str, int]
        Messages copied per topic.
    t_last_ns : int or None
        Largest log time copied.
    metadata : dict[str, str]
        The ``repair`` metadata record written.
    """

    source: str
    output: str
    topics: dict = field(default_factory=dict)
    t_last_ns: int | None = None
    metadata: dict = field(default_factory=dict)

    @property
    def messages(self) -> int:
        return sum(self.topics.values())

    def summary_line(self) -> str:
        """One line for the user: where the copy is, what it holds, what was lost."""
        until = "" if self.t_last_ns is None else f", simulated time up to t = {self.t_last_ns / 1e9:.3f} s"
        n = len(self.topics)
        return (f"wrote {self.output}: a readable copy of {self.source} with {self.messages} messages on "
                f"{n} topic{'' if n == 1 else 's'}{until}; lost: {self.metadata['lost']}")


class _Copier:
    """Writes the records of a walk into an mcap ``Writer``, renumbering schemas and channels.

    The library writer numbers schemas and channels itself (1, 2, ... in
    registration order); the original ids are mapped to those.
    """

    def __init__(self, stream):
        from mcap.writer import CompressionType, Writer


        self.writer = Writer(stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD,
                             enable_data_crcs=True)
        self.schema_ids: dict[int, int] = {0: 0}   # schema id 0 = no schema, in any file
        self.channels: dict[int, tuple[int, str]] = {}  # original id -> (new id, topic)
        self.topics: dict[str, int] = {}
        self.t_last_ns: int | None = None
        self.orphans = 0            # messages of a channel whose record was not seen: not copied
        self._in_summary = False

    def copy(self, walk) -> None:
        """Copy the data-section records of ``walk`` (the summary section is rebuilt by the writer)."""
        from mcap.records import Attachment, Channel, DataEnd, Header, Message, Metadata, Schema

        handlers = {Header: self._header, Schema: self._schema, Channel: self._channel, Message: self._message,
                    Metadata: self._metadata, Attachment: self._attachment}
        for _offset, r in walk:
            if isinstance(r, DataEnd):
                self._in_summary = True   # what follows repeats the data section or indexes it
            if self._in_summary:
                continue
            h = handlers.get(type(r))
            if h is not None:
                h(r)

    def _header(self, r) -> None:
        self.writer.start(profile=r.profile, library=r.library)

    def _schema(self, r) -> None:
        if r.id not in self.schema_ids:
            self.schema_ids[r.id] = self.writer.register_schema(r.name, r.encoding, r.data)

    def _channel(self, r) -> None:
        if r.id not in self.channels:
            new = self.writer.register_channel(r.topic, r.message_encoding, self.schema_ids.get(r.schema_id, 0),
                                               dict(r.metadata))
            self.channels[r.id] = (new, r.topic)

    def _message(self, r) -> None:
        ch = self.channels.get(r.channel_id)
        if ch is None:
            self.orphans += 1
            return
        self.writer.add_message(ch[0], log_time=r.log_time, data=r.data, publish_time=r.publish_time,
                                sequence=r.sequence)
        self.topics[ch[1]] = self.topics.get(ch[1], 0) + 1
        self.t_last_ns = r.log_time if self.t_last_ns is None else max(self.t_last_ns, r.log_time)

    def _metadata(self, r) -> None:
        self.writer.add_metadata(r.name, dict(r.metadata))

    def _attachment(self, r) -> None:
        self.writer.add_attachment(r.create_time, r.log_time, r.name, r.media_type, r.data)


def lost_text(damage) -> str:
    """What the copy of a damaged file lacks, as a phrase."""
    rebuilt = "the summary section and footer are rebuilt"
    if damage is None:
        return f"nothing (the file was complete; {rebuilt})"
    tail = f"bytes {damage.offset}..{damage.size} ({damage.size - damage.offset} bytes)"
    if damage.all_messages:
        return f"{tail}, in the summary section: no message ({rebuilt})"
    if damage.kind == "incomplete" and not damage.record:
        return f"no byte of the file: it ends between two records, before its summary section ({rebuilt})"
    if damage.kind == "incomplete" and damage.record != "Chunk":
        return f"{tail}: the incomplete {damage.record} record at byte {damage.offset}, no message ({rebuilt})"
    if damage.kind == "incomplete":
        return f"{tail}: the incomplete Chunk at byte {damage.offset}, with its messages ({rebuilt})"
    return (f"{tail}: the damaged {damage.record} at byte {damage.offset} and everything after it, with their "
            f"messages (nothing is read past a damaged record; {rebuilt})")


def repair_metadata(src: Path, data: bytes, damage, copier: _Copier) -> dict[str, str]:
    """The ``repair`` metadata record: from which file, what was wrong, what was kept and lost."""

    md = {"source": str(src), "source_bytes": str(len(data)), "source_sha256": hashlib.sha256(data).hexdigest(),
          "damage": f"{damage.kind}: {damage.reason}" if damage else "none",
          "lost": lost_text(damage), "kept_messages": str(sum(copier.topics.values())),
          "kept_until_log_time_ns": "" if copier.t_last_ns is None else str(copier.t_last_ns),
          "repaired_by": f"interarea {__version__} (bridge/repair.py, mcap writer)"}
    if copier.orphans:
        md["not_copied"] = f"{copier.orphans} messages of channels whose Channel record is not in the file"
    return md


def repair(src, out) -> RepairResult:
    """Write a readable copy of a (possibly incomplete or damaged) MCAP file.

    Parameters
    ----------
    src : path
        The damaged file (it is only read).
    out : path
        The copy, written atomically (never a half-written file).

    Returns
    -------
    RepairResult

    Raises
    ------
    UserError
        If ``src`` is missing, or has no complete MCAP header (nothing to copy).
    """

    src, out = Path(src), Path(out)
    if not src.is_file():
        raise UserError(f"recording {src} does not exist")
    data = src.read_bytes()
    buf = io.BytesIO()
    walk = RecordWalk(io.BytesIO(data))
    copier = _Copier(buf)
    copier.copy(walk)
    if not walk.header_seen:
        why = walk.damage.reason if walk.damage else "no header"
        raise UserError(f"{src} holds no complete MCAP header ({why}): nothing to repair")
    md = repair_metadata(src, data, walk.damage, copier)
    copier.writer.add_metadata(REPAIR_METADATA, md)
    copier.writer.finish()
    write_atomic(out, buf.getvalue())
    return RepairResult(str(src), str(out), dict(copier.topics), copier.t_last_ns, md)
