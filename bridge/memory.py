"""A run's signals kept in memory: the recorder of a co-simulation that writes no file.

:class:`MemoryRecorder` takes the place of :class:`~interarea.bridge.recorder.Recorder`
in :class:`~interarea.bridge.core.CoSimulation` and keeps what the loop writes
on the plain signal topics (``/plant/<var>``: every recorded FMU output, the
inputs applied): the same values, at the same times, that a recording of the
run holds. Its :meth:`MemoryRecorder.series` reads like
:meth:`interarea.bridge.recording.Recording.series`, so code that measures a
run takes either. The other records (the clock, the measurements and stamped
commands, the events, the faults, the timing, the diagnostics) are dropped:
the loop's :class:`~interarea.bridge.core.RunResult` says what a caller needs
of them.
"""

from __future__ import annotations

import numpy as np


class MemoryRecorder:
    """The Float64 topics of one run, in memory.

    Parameters
    ----------
    topics : iterable of str, optional
        Keep only these topics (default: every Float64 topic written).
    """

    def __init__(self, topics=None):
        self._want = None if topics is None else set(topics)
        self._data: dict[str, tuple[list, list]] = {}

    # -- what CoSimulation writes -------------------------------------------------------------
    def float64(self, topic: str, t_ns: int, value: float) -> None:
        if self._want is not None and topic not in self._want:
            return
        ts, vs = self._data.setdefault(topic, ([], []))
        ts.append(t_ns)
        vs.append(value)

    def clock(self, t_ns: int) -> None:
        pass

    def array(self, topic: str, t_ns: int, label: str, values) -> None:
        pass

    def string(self, topic: str, t_ns: int, text: str) -> None:
        pass

    def message(self, topic: str, msgtype: str, t_ns: int, msg) -> None:
        pass

    def close(self, result: dict | None = None) -> None:
        pass

    # -- reading back -------------------------------------------------------------------------
    def topics(self) -> list[str]:
        """The topics kept, in first-write order."""
        return list(self._data)

    def series(self, topic: str) -> tuple[np.ndarray, np.ndarray]:
        """(t in s, value) of a topic, as :meth:`interarea.bridge.recording.Recording.series` gives it."""
        ts, vs = self._data.get(topic, ([], []))
        return np.array(ts, dtype=np.int64) / 1e9, np.array(vs, dtype=float)
