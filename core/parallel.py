"""Independent pieces of the design side by side, on the worker processes of a Dask cluster.

A design run starts one local cluster (:func:`design_pool`, through
:func:`interarea.core.cluster.dask_client`, the engine of the robustness sweep
too) and hands the pool to the steps whose pieces are independent:

* :meth:`DaskPool.map` runs ``fn(item)`` for every item, one task each, the
  results in the order of the items (the W2 scales of a stage, the starts
  of the retuning);
* :meth:`DaskPool.split_terms` splits the terms of an objective that an
  optimizer calls thousands of times between this process and Dask actors:
  each actor receives its share of the terms (and the models in them) once
  and keeps it for the whole search, so every later call sends only ``x``
  straight to the actor's worker and brings back a few numbers.

The design's pieces are closures over the stage's models and its progress
callback; Dask pickles them with cloudpickle (closures by value). A
python-control StateSpace holds a lambda over itself, so this module
registers :func:`_reduce_state_space` with :mod:`copyreg` (its matrices and
names), in this process when a pool starts and in each worker before a
piece runs: every pickler honours it, Dask's and cloudpickle's included.
Every piece runs inside :func:`~interarea.core.blas.single_blas_thread`, as
the parent runs the design, and is computed exactly as it would be in the
parent, so the outcome does not depend on the number of workers -- only the
wall time does. What a piece's progress callback prints, it prints from the
worker process (whose standard streams are the parent's); what it records
in the parent's objects stays in the worker.

``INTERAREA_DESIGN_WORKERS`` sets the number of processes (default: the
number of CPUs, at most 4). With 1, :class:`InProcessPool` computes every
piece in this process and no cluster is started; tests and callers that
pass no pool get it too.
"""

# control, dask: imported inside the functions that use them, for start-up time (the commands
# and nodes that never start a pool do not load them).
from __future__ import annotations

import copyreg
import heapq
import os
import time
import traceback
from contextlib import ExitStack, contextmanager

from interarea.core.blas import single_blas_thread
from interarea.core.cluster import dask_client, map_ordered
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
    # python-control's StateSpace holds a lambda; its matrices and names pickle.
    return _state_space, (sys.A, sys.B, sys.C, sys.D, sys.dt, sys.input_labels, sys.output_labels,
                          sys.state_labels, sys.name)


def _register_state_space() -> None:
    """Pickle python-control's StateSpace through :func:`_reduce_state_space` in this process."""
    import control as ct

    copyreg.pickle(ct.StateSpace, _reduce_state_space)


def _outcome(call) -> tuple:
    """``call()`` as ``(status, value)``: ``ok`` and its result, ``user`` and a UserError's message,
    or ``crash`` and the traceback (reported in the parent)."""
    try:
        return "ok", call()
    except UserError as exc:
        return "user", str(exc)
    except BaseException:  # noqa: BLE001 - reported in the parent with the worker's traceback
        return "crash", traceback.format_exc()


def _answer(status: str, value, what: str):
    """A worker's ``(status, value)``: the value, or the UserError / RuntimeError it stands for."""
    if status == "crash":
        raise RuntimeError(f"{what} failed in a worker process:\n{value}")
    if status == "user":
        return UserError(value)
    return value


def _run_piece(piece: tuple) -> tuple:
    """Worker side of :meth:`DaskPool.map`: ``fn(item)`` of ``piece = (fn, item)``, as an outcome."""
    fn, item = piece
    _register_state_space()
    with single_blas_thread():
        return _outcome(lambda: fn(item))


def _in_process(fn, items: list) -> list:
    out = []
    for x in items:
        try:
            out.append(fn(x))
        except UserError as exc:
            out.append(exc)
    return out


class InProcessTerms:
    """The terms ``f_i(x)`` of an objective, all computed in this process (:meth:`InProcessPool.split_terms`)."""

    def __init__(self, terms):
        self.terms = list(terms)

    def values(self, x) -> list:
        """``[f_i(x) for each term]``, in order."""
        return [f(x) for f in self.terms]


class InProcessPool:
    """Every piece in this process: ``INTERAREA_DESIGN_WORKERS=1``, or a caller that starts no cluster."""

    workers = 1

    def map(self, fn, items) -> list:
        """``[fn(x) for x in items]``, each UserError in its result's place (see :meth:`DaskPool.map`)."""
        return _in_process(fn, list(items))

    @contextmanager
    def split_terms(self, terms):
        """An :class:`InProcessTerms` (the interface of :meth:`DaskPool.split_terms`)."""
        yield InProcessTerms(terms)


class _TermShare:
    """A Dask actor: one share of an objective's terms, kept on its worker for the whole search."""

    def __init__(self, terms: list):
        self.terms = terms
        _register_state_space()
        # One BLAS thread for the actor's life: entering the context (it looks the libraries up)
        # costs about as much as a term, so not once per call.
        self._blas = ExitStack()
        self._blas.enter_context(single_blas_thread())

    def values(self, x) -> tuple:
        return _outcome(lambda: [f(x) for f in self.terms])

    def __del__(self):
        self._blas.close()


def _balanced_shares(seconds: list[float], n: int) -> list[list[int]]:
    """Term indices in ``n`` shares of about equal time: longest first onto the least loaded share."""
    loads = [(0.0, k, []) for k in range(n)]
    for i in sorted(range(len(seconds)), key=lambda i: -seconds[i]):
        load, k, idx = heapq.heappop(loads)
        idx.append(i)
        heapq.heappush(loads, (load + seconds[i], k, idx))
    return [sorted(idx) for _, _, idx in sorted(loads, key=lambda t: t[1])]


class DaskTerms:
    """The terms ``f_i(x)`` of an objective, computed by this process and actors on the workers.

    The first call computes every term in this process and times it; the terms are then split
    into ``shares`` of about equal time (longest first onto the least loaded share), this
    process keeps the first share and each other goes, pickled once, to an actor on a worker of
    its own. For every later ``x`` this process sends ``x`` to the actors, computes its own share
    and collects theirs. :meth:`values` returns the terms in their order whatever the split, so
    a caller summing them gets the same number with any number of workers.
    """

    def __init__(self, client, terms, shares: int):
        self.client = client
        self.terms = list(terms)
        self.shares = shares
        self._own: list[int] = list(range(len(self.terms)))
        self._actors: list = []       # (actor future, actor, indices)
        self._timed = False

    def close(self) -> None:
        """Release the actors (their workers drop the terms)."""
        if self._actors:
            self.client.cancel([f for f, _, _ in self._actors])
        self._actors = []

    def _split(self, seconds: list[float]) -> None:
        shares = _balanced_shares(seconds, min(self.shares, len(self.terms)))
        self._own = shares[0]
        workers = sorted(self.client.scheduler_info(n_workers=-1)["workers"])
        futures = []
        for idx, worker in zip([s for s in shares[1:] if s], workers):
            fut = self.client.submit(_TermShare, [self.terms[i] for i in idx], actor=True, workers=[worker],
                                     allow_other_workers=False, pure=False)
            futures.append((fut, idx))
        self._actors = [(fut, fut.result(), idx) for fut, idx in futures]
        taken = {i for _, _, idx in self._actors for i in idx}
        self._own = sorted(set(self._own) | (set(range(len(self.terms))) - taken))   # shares without a worker

    def values(self, x) -> list:
        """``[f_i(x) for each term]``, in order."""
        if not self._timed:
            self._timed = True
            out, seconds = [], []
            for f in self.terms:
                t0 = time.perf_counter()
                out.append(f(x))
                seconds.append(time.perf_counter() - t0)
            if self.shares > 1 and len(self.terms) > 1:
                self._split(seconds)
            return out
        pending = [(actor.values(x), idx) for _, actor, idx in self._actors]
        out: list = [None] * len(self.terms)
        for i in self._own:
            out[i] = self.terms[i](x)
        for call, idx in pending:
            try:
                status, value = call.result()
            except Exception as exc:  # a lost worker or actor, reported as such
                raise RuntimeError(f"an objective term's actor did not answer: {exc!r}") from exc
            value = _answer(status, value, "an objective term")
            if isinstance(value, UserError):
                raise value
            for i, v in zip(idx, value):
                out[i] = v
        return out


class DaskPool:
    """Pieces on the worker processes of a Dask cluster (:func:`design_pool`).

    Parameters
    ----------
    client : dask.distributed.Client
    shares : int
        Into how many shares :meth:`split_terms` splits an objective's terms (this process
        computes one of them).
    """

    def __init__(self, client, shares: int):
        self.client = client
        self.shares = shares
        self.workers = len(client.scheduler_info(n_workers=-1)["workers"])

    def map(self, fn, items) -> list:
        """``[fn(x) for x in items]``, one task each on the workers (a single item in this process).

        Returns
        -------
        list
            In the order of ``items``: each result, or the :class:`UserError` its call raised
            (returned, not raised, so one failing piece does not hide the others).

        Raises
        ------
        RuntimeError
            A call failed with anything but a UserError (the worker's traceback in the message),
            or its worker died.
        """
        items = list(items)
        if len(items) <= 1:
            return _in_process(fn, items)
        try:
            answers = map_ordered(self.client, _run_piece, [(fn, x) for x in items])
        except Exception as exc:  # no answer: a result that does not pickle, a worker lost
            raise RuntimeError(f"a parallel design step ended without an answer: {exc}") from exc
        return [_answer(status, value, "a parallel design step") for status, value in answers]

    @contextmanager
    def split_terms(self, terms):
        """A :class:`DaskTerms` over ``terms``; its actors are released on exit."""
        split = DaskTerms(self.client, terms, self.shares)
        try:
            yield split
        finally:
            split.close()


@contextmanager
def design_pool(widest: int = 1):
    """The pool of one design run: a local Dask cluster, or this process alone.

    Parameters
    ----------
    widest : int
        Pieces of the run's widest step. The cluster has :func:`default_workers` processes and,
        with more than one, up to ``min(widest, 4)`` even on fewer CPUs: pieces that take about
        equally long end sooner one process each (three on two cores in 1.5 rounds of CPU time,
        where two processes take two rounds).

    Yields
    ------
    InProcessPool or DaskPool
        :class:`InProcessPool` (no cluster) when ``INTERAREA_DESIGN_WORKERS`` is 1.
    """
    n = default_workers()
    if n <= 1:
        yield InProcessPool()
        return
    import dask
    import distributed  # noqa: F401  (see below)

    _register_state_space()
    # distributed's defaults must be in dask's config before the setting below: leaving the block
    # restores the config as it found it, and a "distributed" section that did not exist then would
    # go whole, every later cluster of this process failing on a missing default.
    # An actor's calls go straight to its worker; by default they pass through the scheduler.
    with dask.config.set({"distributed.client.direct-to-workers": True}):
        with dask_client(workers=max(n, min(widest, 4))) as client:
            yield DaskPool(client, shares=n)
