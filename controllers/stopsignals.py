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

A node started by the launcher is also tied to the process that started it
(:func:`tie_to_parent`): when that process is gone -- killed with SIGKILL,
or exited after Ctrl-C before it could stop its nodes -- the node stops as
if it had received SIGTERM. Why a poll of ``getppid()`` and not Linux's
``PR_SET_PDEATHSIG``: the death signal fires when the *thread* that started
the child exits, which would stop the nodes of a launcher running in a
worker thread; a changed parent pid means only that the parent process is
gone (the orphan was adopted by init or a subreaper), and works on every
POSIX system.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Set by the launcher in each node's environment: the pid of the process that started it.
PARENT_PID_ENV = "INTERAREA_PARENT_PID"
#: After a stop request, how long a node may take before it prints every thread's stack (s): below
#: the launcher's STOP_GRACE_S, so that a hang is on record before the escalation kills the node.
STOP_DUMP_S = 7.0
#: How often a tied node checks that its parent is alive, s.
PARENT_POLL_S = 0.2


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
            self.request()

    def request(self) -> None:
        """Ask the node to stop, as a stop signal does."""
        with self._lock:
            if not self._event.is_set():
                # A node that has not stopped STOP_DUMP_S after the request says where it hangs (every
                # thread's stack on stderr) before the launcher's escalation ends it without a word.
                faulthandler.dump_traceback_later(STOP_DUMP_S, exit=False)
            self._event.set()
            for g in self._guards:
                g.trigger()

    @property
    def requested(self) -> bool:
        """True once a stop signal arrived."""
        return self._event.is_set()

    def wait(self, timeout: float) -> bool:
        """Block up to ``timeout`` s for a stop request; True if one came."""
        return self._event.wait(timeout)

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


def tie_to_parent(stop: StopSignals, say=None, environ=None) -> int | None:
    """Stop (``stop.request()``) once the process named by ``$INTERAREA_PARENT_PID`` is no longer the parent.

    Parameters
    ----------
    stop : StopSignals
    say : callable, optional
        Receives one line when the parent is found gone.
    environ : mapping, optional
        Default ``os.environ``.

    Returns
    -------
    int or None
        The parent pid watched, or None when the variable is not set (a node
        started by hand is not tied to anything).
    """
    text = (environ if environ is not None else os.environ).get(PARENT_PID_ENV, "").strip()
    if not text.isdigit():
        return None
    parent = int(text)

    def watch() -> None:
        while not stop.requested:
            if os.getppid() != parent:
                stop.request()            # first: the parent's end of our stderr pipe may be gone too
                if say is not None:
                    try:
                        say(f"the process that started this node (pid {parent}) is gone: stopping")
                    except OSError:       # BrokenPipeError: nobody reads our output any more
                        pass
                return
            stop.wait(PARENT_POLL_S)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    return parent
