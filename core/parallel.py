"""Independent pieces of the design run side by side in forked processes.

Why not ``concurrent.futures.ProcessPoolExecutor``: it pickles the function
it sends, and the design's pieces are closures over the stage's models and
its progress callback. A forked child inherits them as they are and only
its result travels back (pickled, through a pipe). The children also inherit
the parent's BLAS thread setting (:mod:`.blas`), and each piece is computed
exactly as it would be in the parent, so the outcome does not depend on the
number of workers -- only the wall time does.

``INTERAREA_DESIGN_WORKERS`` sets the number of processes (default: the
number of CPUs, at most 4; 1 runs everything in this process).
:func:`map_forked` with the default count runs up to 4 pieces one process
each even on fewer CPUs: the design's pieces take about equally long, so
three on two cores end in 1.5 rounds of CPU time where two workers take two
(``bench/design.py`` measures the design with workers against one process).
"""

# control: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import copyreg
import heapq
import io
import multiprocessing as mp
import os
import pickle
import time
import traceback
from multiprocessing.connection import wait

from interarea.core.errors import UserError


def default_workers() -> int:
    """Processes to use: ``$INTERAREA_DESIGN_WORKERS``, else the CPU count (at most 4)."""
    env = os.environ.get("INTERAREA_DESIGN_WORKERS", "").strip()
    if env:
        try:
            n = int(env)
        except ValueError:
            raise UserError(f"INTERAREA_DESIGN_WORKERS={env!r} must be a whole number") from None
        if n < 1:
            raise UserError(f"INTERAREA_DESIGN_WORKERS={n} must be at least 1")
        return n
    return max(1, min(4, os.cpu_count() or 1))


def _state_space(a, b, c, d, dt, inputs, outputs, states, name):
    import control as ct

    return ct.ss(a, b, c, d, dt, inputs=inputs, outputs=outputs, states=states, name=name)


def _reduce_state_space(sys):
    # python-control's StateSpace holds a lambda and does not pickle; its matrices and names do.
    return _state_space, (sys.A, sys.B, sys.C, sys.D, sys.dt, sys.input_labels, sys.output_labels,
                          sys.state_labels, sys.name)


def _dumps(obj) -> bytes:

    import control as ct

    buf = io.BytesIO()
    p = pickle.Pickler(buf)
    p.dispatch_table = copyreg.dispatch_table.copy()
    p.dispatch_table[ct.StateSpace] = _reduce_state_space
    p.dump(obj)
    return buf.getvalue()


def _answer(status: str, value, what: str):
    """A child's ``(status, value)``: the value, or the UserError / RuntimeError it stands for."""
    if status == "crash":
        raise RuntimeError(f"{what} failed in a forked process:\n{value}")
    if status == "user":
        return UserError(value)
    return value


def _child(fn, item, conn) -> None:
    try:
        out = ("ok", fn(item))
    except UserError as exc:
        out = ("user", str(exc))
    except BaseException:  # noqa: BLE001 - reported in the parent with the child's traceback
        out = ("crash", traceback.format_exc())
    try:
        try:
            data = _dumps(out)
        except Exception:  # noqa: BLE001 - an unpicklable result is a bug to report, not a hang
            data = _dumps(("crash", "the result cannot be sent back:\n" + traceback.format_exc()))
        conn.send_bytes(data)
    finally:
        conn.close()
        os._exit(0)       # no atexit handlers, no flushing of the parent's inherited buffers


def map_forked(fn, items, workers: int | None = None) -> list:
    """``[fn(x) for x in items]``, up to ``workers`` at a time in forked processes.

    Returns
    -------
    list
        In the order of ``items``: each result, or the :class:`UserError`
        its call raised (returned, not raised, so one failing piece does not
        hide the others).

    Raises
    ------
    RuntimeError
        A call failed with anything but a UserError (the child's traceback
        in the message), or a child died without an answer.
    """
    items = list(items)
    if workers is None:
        workers = default_workers()
        workers = max(workers, min(len(items), 4)) if workers > 1 else 1
    if workers <= 1 or len(items) <= 1 or "fork" not in mp.get_all_start_methods():
        out = []
        for x in items:
            try:
                out.append(fn(x))
            except UserError as exc:
                out.append(exc)
        return out
    ctx = mp.get_context("fork")
    results: list = [None] * len(items)
    pending = list(enumerate(items))
    running: dict = {}

    def collect(i):
        proc, conn = running.pop(i)
        try:
            status, value = pickle.loads(conn.recv_bytes())
        except EOFError:
            status, value = "crash", f"worker for item {i} exited with status {proc.exitcode} and no answer"
        finally:
            conn.close()
            proc.join()
        results[i] = _answer(status, value, "a parallel design step")


    while pending or running:
        while pending and len(running) < workers:
            i, x = pending.pop(0)
            recv, send = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_child, args=(fn, x, send), daemon=True)
            proc.start()
            send.close()
            running[i] = (proc, recv)
        ready = wait([c for _, c in running.values()])
        for i in [i for i, (_, c) in running.items() if c in ready]:
            collect(i)
    return results


def _term_worker(terms, indices, conn) -> None:
    try:
        while True:
            x = conn.recv()
            if x is None:
                break
            try:
                out = ("ok", [terms[i](x) for i in indices])
            except UserError as exc:
                out = ("user", str(exc))
            except BaseException:  # noqa: BLE001 - reported in the parent with the child's traceback
                out = ("crash", traceback.format_exc())
            conn.send(out)
    except EOFError:
        pass
    finally:
        conn.close()
        os._exit(0)


class ForkedTerms:
    """The terms ``f_i(x)`` of an objective, computed by this process and forked helpers.

    An optimizer calls the objective thousands of times, each a sum of independent
    terms (one per operating point); a fork per call would cost more than the call.
    Here the helpers are forked once, after the first call has timed every term in
    this process, and each keeps a fixed share of the terms (longest first onto the
    least loaded process); for every later ``x`` this process sends ``x``, computes
    its own share, and collects theirs. :meth:`values` returns the terms in their
    order whatever the split, so a caller summing them gets the same number with any
    number of workers.

    Use as a context manager (the helpers stop on exit).
    """

    def __init__(self, terms, workers: int | None = None):
        self.terms = list(terms)
        self.workers = default_workers() if workers is None else workers
        if "fork" not in mp.get_all_start_methods():
            self.workers = 1
        self._own: list[int] = list(range(len(self.terms)))
        self._helpers: list = []      # (process, connection, indices)
        self._timed = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        for proc, conn, _ in self._helpers:
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            conn.close()
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()
        self._helpers = []

    def _split(self, seconds: list[float]) -> None:

        n = min(self.workers, len(self.terms))
        loads = [(0.0, k, []) for k in range(n)]
        for i in sorted(range(len(seconds)), key=lambda i: -seconds[i]):
            load, k, idx = heapq.heappop(loads)
            idx.append(i)
            heapq.heappush(loads, (load + seconds[i], k, idx))
        shares = [sorted(idx) for _, _, idx in sorted(loads, key=lambda t: t[1])]
        self._own = shares[0]
        ctx = mp.get_context("fork")
        for idx in shares[1:]:
            if not idx:
                continue
            mine, theirs = ctx.Pipe(duplex=True)
            proc = ctx.Process(target=_term_worker, args=(self.terms, idx, theirs), daemon=True)
            proc.start()
            theirs.close()
            self._helpers.append((proc, mine, idx))

    def values(self, x) -> list[float]:
        """``[f_i(x) for each term]``, in order."""

        if not self._timed:
            self._timed = True
            out, seconds = [], []
            for f in self.terms:
                t0 = time.perf_counter()
                out.append(f(x))
                seconds.append(time.perf_counter() - t0)
            if self.workers > 1 and len(self.terms) > 1:
                self._split(seconds)
            return out
        for _, conn, _ in self._helpers:
            conn.send(x)
        out: list = [None] * len(self.terms)
        for i in self._own:
            out[i] = self.terms[i](x)
        for proc, conn, idx in self._helpers:
            try:
                status, value = conn.recv()
            except EOFError:
                raise RuntimeError(f"an objective helper exited with status {proc.exitcode} and no answer") from None
            value = _answer(status, value, "an objective term")
            if isinstance(value, UserError):
                raise value
            for i, v in zip(idx, value):
                out[i] = v
        return out
