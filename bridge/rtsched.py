"""Real-time scheduling for a real-time run: SCHED_FIFO, locked memory, no garbage-collector pauses.

What real-time ROS 2 control loops do (the ROS 2 real-time working group's
guidance), as far as CPython lets a process do it:

* **SCHED_FIFO** at a given priority for this process's main thread, set
  before ``rclpy.init`` and before the nodes are started: the DDS threads
  made afterwards inherit it (glibc's default ``PTHREAD_INHERIT_SCHED``), and
  so do the node processes (the policy survives ``fork`` and ``exec``). A busy
  loop of normal priority then cannot delay a step, a message or a node.
  Needs ``CAP_SYS_NICE`` (root) or an ``RLIMIT_RTPRIO`` at least that high.
* **Locked memory** (``mlockall(MCL_CURRENT | MCL_FUTURE)``): no page of the
  process is paged out or faulted in late. Needs ``CAP_IPC_LOCK`` or a large
  enough ``RLIMIT_MEMLOCK``.
* **No allocation in the loop** is out of reach in CPython (every float is an
  object); what can be done is to keep the cyclic garbage collector from
  stopping a step: ``gc.freeze()`` moves what exists to a permanent
  generation and ``gc.disable()`` stops collections for the run (reference
  counting still frees the loop's short-lived objects).

Each measure is tried on its own; :func:`apply` returns one line per measure
saying whether it took effect or why not, and the run records them. The
SCHED_FIFO threads sleep between steps (the pacing waits, the DDS threads
block on sockets), so they take only what a step needs.
"""

from __future__ import annotations

import ctypes
import gc
import os

#: The priority ``--rt-priority`` takes when given without a value would be too easy to get wrong;
#: this is the range Linux offers SCHED_FIFO.
PRIORITY_RANGE = (1, 99)
_MCL_CURRENT, _MCL_FUTURE = 1, 2


def apply(priority: int, lock_memory: bool = True, freeze_gc: bool = True) -> list[str]:
    """Put this process in real-time mode; one line per measure (``"... : ok"`` or the reason it was not).

    Raises
    ------
    ValueError
        A priority outside :data:`PRIORITY_RANGE`.
    """
    lo, hi = PRIORITY_RANGE
    if not lo <= int(priority) <= hi:
        raise ValueError(f"real-time priority {priority!r} must lie in {lo}..{hi}")
    out = []
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        out.append(f"SCHED_FIFO priority {int(priority)}: ok")
    except (PermissionError, OSError) as exc:
        out.append(f"SCHED_FIFO priority {int(priority)}: not permitted here ({exc.strerror or exc}; needs "
                   f"CAP_SYS_NICE or RLIMIT_RTPRIO >= {int(priority)})")
    if lock_memory:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            out.append("mlockall(MCL_CURRENT | MCL_FUTURE): ok")
        else:
            err = ctypes.get_errno()
            out.append(f"mlockall: not permitted here ({os.strerror(err)}; needs CAP_IPC_LOCK or a larger "
                       f"RLIMIT_MEMLOCK)")
    if freeze_gc:
        gc.collect()
        gc.freeze()
        gc.disable()
        out.append("garbage collector frozen and disabled for the run: ok")
    return out


def restore() -> None:
    """Back to normal scheduling and collection (the memory stays locked until the process ends)."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError:
        pass
    gc.unfreeze()
    gc.enable()
