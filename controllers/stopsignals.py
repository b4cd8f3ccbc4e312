"""A node's SIGINT/SIGTERM, taken by the node itself rather than by rclpy.

Why not rclpy's handlers: on SIGINT they shut the context down from a thread
of their own and then raise ``KeyboardInterrupt`` in the main thread at some
later bytecode. A node caught between the two (publishing its diagnostics,
spinning the executor for its parameter services) finds its context gone
and fails with an exception (exit 1) instead of stopping; a second signal
during the cleanup ends it by ``KeyboardInterrupt`` (exit -2). Both were
seen as "not clean" stops of ``interarea launch`` on a loaded machine.

Here the two signals are blocked in every thread (the mask is set before
rclpy starts its middleware threads, which inherit it) and one thread waits
for them with ``sigwait``: it sets a flag and triggers guard conditions
that sit in the node's wait set, so the loop wakes at once, ends, and
cleans up; later signals are ignored (the launcher
escalates to SIGKILL if a node does not stop in time).
"""

from __future__ import annotations

import signal
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """Catch SIGINT/SIGTERM for this process; create it before ``rclpy.init``."""

    def __init__(self):
        self._event = threading.Event()
        self._lock = threading.Lock()
        self._guards: list = []
        signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        self._thread = threading.Thread(target=self._wait, name="stop-signals", daemon=True)
        self._thread.start()

    def _wait(self) -> None:
        while True:
            signal.sigwait(STOP_SIGNALS)
            with self._lock:
                self._event.set()
                for g in self._guards:
                    g.trigger()

    @property
    def requested(self) -> bool:
        """True once a stop signal arrived."""
        return self._event.is_set()

    def wake(self, guard) -> None:
        """Trigger ``guard`` (an rclpy GuardCondition) on a stop signal (at once if one already came)."""
        with self._lock:
            self._guards.append(guard)
            if self._event.is_set():
                guard.trigger()

    def forget(self, guard) -> None:
        """Stop triggering ``guard`` (before destroying it)."""
        with self._lock:
            if guard in self._guards:
                self._guards.remove(guard)
