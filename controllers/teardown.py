"""A bound on a node's middleware teardown: the process ends even if the teardown deadlocks.

Why: the Fast DDS 2.14 of the ROS 2 Jazzy wheels can deadlock while it deletes
a node's DDS participant. Caught under gdb on this machine (a loaded run,
about one node stop in a hundred): rmw_fastrtps' ``destroy_participant``
calls ``DomainParticipant::set_listener(nullptr)``, which waits for the
listener callbacks in flight to end while it holds the participant's lock,
and a receive thread, handling another participant's endpoint going away at
the same moment (the run's other nodes stop together), sits in such a
callback waiting for that same lock. Neither moves again, and the node's
main thread is inside ``rcl_node_fini`` holding the GIL, so no Python thread
can act: the launcher's escalation killed the node (exit -9) after its
10 s grace, and a clean stop was reported as unclean.

What the bound does: before the teardown (``destroy_node``, ``rclpy.shutdown``)
it arms two timers that need no Python thread to fire. At ``limit`` s,
``faulthandler`` (a C thread) prints every thread's Python stack on stderr,
so what hung is on record; ``DUMP_MARGIN_S`` later, ``SIGALRM`` reaches a C
signal handler that is libc's ``_exit`` itself, which ends the process at
once with status ``SIGALRM`` (14 on Linux, :data:`TEARDOWN_CUT_STATUS`). A
teardown that finishes (the usual case, a few milliseconds) leaves the
process to exit 0 before either fires. ctypes installs the handler because
Python's own handlers run only in the main thread between bytecodes, which
is exactly what a deadlock in native code holding the GIL never reaches.

What a cut costs: the node's publishers and subscriptions are already
destroyed (rclpy destroys them before the node handle, and the peers see
them go), but the participant's goodbye is not sent, so the peers drop it
when its lease expires (Fast DDS's default, 20 s).
"""

from __future__ import annotations

import ctypes
import faulthandler
import signal
import sys

#: The status of a node whose teardown was cut: the handler is ``_exit(signum)``.
TEARDOWN_CUT_STATUS = int(signal.SIGALRM)
#: How long a node's middleware teardown may take before it is cut, s (it takes milliseconds).
TEARDOWN_LIMIT_S = 3.0
#: Between the stack dump and the cut, s: time for the dump to reach the pipe.
DUMP_MARGIN_S = 0.25


def bound_teardown(limit_s: float = TEARDOWN_LIMIT_S) -> bool:
    """End this process with :data:`TEARDOWN_CUT_STATUS` if it is still alive ``limit_s`` s from now.

    Call it right before tearing the middleware down; nothing cancels it (an
    interpreter that hangs in its finalization after the teardown is cut as
    well). The Python stacks of every thread go to stderr just before the cut.

    Parameters
    ----------
    limit_s : float
        Seconds from now; must be positive.

    Returns
    -------
    bool
        True when armed; False where the platform has no ``SIGALRM`` or no C
        library to take ``_exit`` from (the teardown is then unbounded).
    """
    if not limit_s > 0:
        raise ValueError(f"limit_s must be positive, got {limit_s!r}")
    if not hasattr(signal, "setitimer"):
        return False
    try:
        libc = ctypes.CDLL(None)
        exit_now = ctypes.cast(libc._exit, ctypes.c_void_p)
        libc.signal.argtypes = [ctypes.c_int, ctypes.c_void_p]
        libc.signal.restype = ctypes.c_void_p
    except (OSError, AttributeError):
        return False
    sys.stdout.flush()          # a cut skips the interpreter's own flush: what was printed so far gets out
    sys.stderr.flush()
    faulthandler.dump_traceback_later(limit_s, exit=False)
    if libc.signal(int(signal.SIGALRM), exit_now) == ctypes.c_void_p(-1).value:   # SIG_ERR
        faulthandler.cancel_dump_traceback_later()
        return False
    signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGALRM])
    signal.setitimer(signal.ITIMER_REAL, limit_s + DUMP_MARGIN_S)
    return True


def stopped_on_request(status: int) -> bool:
    """Whether a node's exit status means it stopped when asked: 0, or its teardown was cut."""
    return status in (0, TEARDOWN_CUT_STATUS)
