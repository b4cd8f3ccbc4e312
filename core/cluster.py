"""Where independent work runs: a Dask cluster, local by default or an existing scheduler.

The robustness sweep (and any other work made of independent, picklable
tasks) runs on ``dask.distributed``: a :class:`~dask.distributed.LocalCluster`
of worker processes on this machine by default (one thread each: the tasks
are numerical Python that holds the GIL), or the scheduler at an address the
user gives (``dask scheduler`` and ``dask worker ADDRESS`` processes, on one
machine or several; see docs/robustness.md). :func:`map_ordered` returns the
results in the order of the inputs, so what a caller computes from them does
not depend on the number of workers or on which finished first.
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager

from interarea.core.errors import UserError


def default_worker_count() -> int:
    """Worker processes of a local cluster: the CPU count (at least 1)."""
    return max(1, os.cpu_count() or 1)


@contextmanager
def _environment_kept():
    """This process's environment as it was before the block.

    Dask's nanny writes its ``distributed.nanny.pre-spawn-environ`` (``OMP_NUM_THREADS=1``,
    ``OPENBLAS_NUM_THREADS=1``, ...) into ``os.environ`` to hand it to the worker processes it
    spawns, and leaves it there: every process this one starts afterwards (the ROS 2 nodes of a
    sweep's sample, a later cluster) would inherit it. The workers are spawned inside the block.
    """
    before = dict(os.environ)
    try:
        yield
    finally:
        for key in set(os.environ) - set(before):
            del os.environ[key]
        for key, value in before.items():
            if os.environ.get(key) != value:
                os.environ[key] = value


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client: on a new local cluster of ``workers`` processes, or on ``scheduler``.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the local cluster (default :func:`default_worker_count`);
        ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``).

    Yields
    ------
    dask.distributed.Client

    Raises
    ------
    UserError
        A bad worker count, or a scheduler that cannot be reached.
    """
    from dask.distributed import Client, LocalCluster  # distributed costs ~1 s to import

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise UserError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    else:
        n = default_worker_count() if workers is None else int(workers)
        if n < 1:
            raise UserError(f"--workers {workers}: at least one worker is needed")
        # Loopback only: nothing listens beyond this machine. The scheduler's HTTP server (dashboard,
        # health) always starts; on a free port, not 8787, so two clusters side by side do not collide.
        with _environment_kept():
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def map_ordered(client, fn, items, *, done=None) -> list:
    """``[fn(item) for item in items]`` on the cluster, in the order of ``items``.

    Parameters
    ----------
    client : dask.distributed.Client
    fn : callable
        A module-level function (it is pickled by reference).
    items : list
        Picklable arguments, one task each.
    done : callable, optional
        Called with (index, result) as each task finishes, in completion order (progress).

    Returns
    -------
    list
        The results, in the order of ``items``.
    """
    from dask.distributed import as_completed

    items = list(items)
    if not items:
        return []
    futures = client.map(fn, items, pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    results: list = [None] * len(items)
    for fut in as_completed(futures):
        i = index[fut.key]
        results[i] = fut.result()
        if done is not None:
            done(i, results[i])
    return results
