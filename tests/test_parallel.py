"""core/parallel.py: the design's pieces on Dask workers give what the loop in this process gives."""

from __future__ import annotations

import os
import time
from contextlib import ExitStack

import numpy as np
import pytest

from interarea.core.blas import _openblas_libs
from interarea.core.errors import UserError
from interarea.core.parallel import DaskPool, InProcessPool, default_workers, design_pool

WORKER_COUNTS = (1, 2, 3)


@pytest.fixture(scope="module")
def pools():
    """A design pool for each worker count, all started as a design run starts its own.

    The clusters are started without the OpenBLAS thread variable Dask's nanny sets by default,
    so one BLAS thread in a task is the task's doing (test_the_blas_setting_holds_in_the_workers).
    """
    import dask
    import distributed  # noqa: F401  (its defaults first: the setting below overrides them)

    with ExitStack() as stack, pytest.MonkeyPatch.context() as mp:
        mp.delenv("OPENBLAS_NUM_THREADS", raising=False)
        stack.enter_context(dask.config.set({"distributed.nanny.pre-spawn-environ": {}}))
        out = {}
        for n in WORKER_COUNTS:
            mp.setenv("INTERAREA_DESIGN_WORKERS", str(n))
            out[n] = stack.enter_context(design_pool(widest=3))
        yield out


def _blas_threads() -> list[int]:
    return [get() for _, get in _openblas_libs()]


def test_one_worker_is_this_process_and_more_are_a_cluster(pools):
    assert isinstance(pools[1], InProcessPool)
    for n in (2, 3):
        assert isinstance(pools[n], DaskPool)
        assert pools[n].workers == 3          # the widest step's three pieces, one process each
        assert pools[n].shares == n


@pytest.mark.parametrize("n", WORKER_COUNTS)
def test_map_gives_the_in_process_results_in_order_and_closures_travel(pools, n):
    rng = np.random.default_rng(0)
    mats = [rng.normal(size=(30, 30)) for _ in range(5)]       # captured by the closure

    def eig_of(i):
        if i == 3:
            raise UserError("item 3 refused")
        return os.getpid(), np.sort_complex(np.linalg.eigvals(mats[i]))

    got = pools[n].map(eig_of, range(5))
    assert isinstance(got[3], UserError) and str(got[3]) == "item 3 refused"
    for i in (0, 1, 2, 4):
        assert np.array_equal(got[i][1], np.sort_complex(np.linalg.eigvals(mats[i])))
        assert (got[i][0] == os.getpid()) == (n == 1)


@pytest.mark.parametrize("n", WORKER_COUNTS)
def test_split_terms_give_the_in_process_values_in_order(pools, n):
    """Each term a closure over its own matrix (a term's cost differs, so the split is uneven);
    every call after the first is answered by this process and the actors, each for its share."""
    rng = np.random.default_rng(1)
    mats = [rng.normal(size=(10 + 10 * i, 10 + 10 * i)) for i in range(6)]
    terms = [lambda x, m=m: float(np.max(np.abs(np.linalg.eigvals(m * x[0] + x[1])))) for m in mats]
    xs = [np.array([1.0 + 0.1 * k, 0.5 * k]) for k in range(4)]
    with pools[n].split_terms(terms) as split:
        got = [split.values(x) for x in xs]
        if n > 1:
            assert len(split._actors) == n - 1 and len(split._own) < len(terms)   # shares handed out
    for x, values in zip(xs, got):
        assert values == [f(x) for f in terms]                        # same numbers, same order


def test_a_crash_in_a_worker_is_raised_with_its_traceback(pools):
    def bad(i):
        return 1 / (i - 1)

    with pytest.raises(RuntimeError, match="ZeroDivisionError: division by zero"):
        pools[2].map(bad, [0, 1, 2])


def test_a_result_that_cannot_travel_is_reported_not_lost(pools):
    import threading

    with pytest.raises(RuntimeError, match="(?i)serialize"):
        pools[2].map(lambda i: threading.Lock(), [0, 1])


def test_split_terms_report_a_terms_error(pools):
    def refuse(x):
        if x > 0:
            raise UserError("x must not be positive")
        return 0.0

    def crash(x):
        if x > 1:
            raise ZeroDivisionError("boom")
        return 1.0

    def slow(x):
        time.sleep(0.05)          # the longest term stays in this process (longest first)
        return 2.0

    with pools[3].split_terms([refuse, crash, slow]) as split:
        assert split.values(-1.0) == [0.0, 1.0, 2.0]
        assert split._own == [2]
        with pytest.raises(UserError, match="not be positive"):
            split.values(0.5)
    with pools[2].split_terms([lambda x: slow(x) - 2.0, crash]) as split:
        split.values(0.0)
        with pytest.raises(RuntimeError, match="ZeroDivisionError: boom"):
            split.values(2.0)


def test_state_space_results_and_arguments_come_back_whole(pools):
    import control as ct

    base = ct.ss(ct.tf([1.0, 3.0], [1.0, 2.0, 5.0]), inputs=["y"], outputs=["u"], name="base")

    def make(i):
        return {"K": ct.ss(ct.tf([1.0, i], [1.0, 2.0, 5.0]), inputs=["y"], outputs=["u"], name=f"K{i}"),
                "base": base}

    for i, r in enumerate(pools[2].map(make, [1, 2]), start=1):
        for got, want in ((r["K"], make(i)["K"]), (r["base"], base)):
            assert got.name == want.name and got.input_labels == ["y"] and got.output_labels == ["u"]
            for m in ("A", "B", "C", "D"):
                assert np.array_equal(getattr(got, m), getattr(want, m))


def test_the_blas_setting_holds_in_the_workers():
    """One OpenBLAS thread in every task and every actor's term, though the workers start
    with OpenBLAS's own default (a thread per CPU).

    A cluster of its own, as the ``pools`` fixture starts one: an actor of an earlier test
    keeps one BLAS thread on its worker until the worker drops it, which it does in its own
    time after the cancel (harmless in a design, where every piece wants one thread, but it
    would decide the "outside" measurement here).
    """
    import dask
    import distributed  # noqa: F401  (its defaults first: the setting below overrides them)

    with ExitStack() as stack, pytest.MonkeyPatch.context() as mp:
        mp.delenv("OPENBLAS_NUM_THREADS", raising=False)
        mp.setenv("INTERAREA_DESIGN_WORKERS", "2")
        stack.enter_context(dask.config.set({"distributed.nanny.pre-spawn-environ": {}}))
        pool = stack.enter_context(design_pool(widest=3))
        outside = pool.client.run(_blas_threads)
        if (os.cpu_count() or 1) > 1:
            assert all(max(v) > 1 for v in outside.values())      # the cluster did not set it
        inside = pool.map(lambda i: _blas_threads(), range(3))
        assert all(v and set(v) == {1} for v in inside)
        with pool.split_terms([lambda x: time.sleep(0.05) or 0.0,
                               lambda x: float(max(_blas_threads()))]) as split:
            split.values(0.0)
            assert split.values(0.0) == [0.0, 1.0]


def test_pieces_run_at_once_one_process_each(pools, tmp_path):
    """Three pieces on the cluster of two workers' setting: all three run at once (each waits
    until the three have started, which two at a time could never do)."""

    def meet(i):
        (tmp_path / f"{i}.started").touch()
        deadline = time.monotonic() + 30
        while len(list(tmp_path.glob("*.started"))) < 3:
            if time.monotonic() > deadline:
                raise UserError("the three pieces did not run at once")
            time.sleep(0.01)
        return os.getpid()

    pids = pools[2].map(meet, range(3))
    assert len(set(pids)) == 3 and os.getpid() not in pids


def test_worker_count_from_the_environment(monkeypatch):
    monkeypatch.setenv("INTERAREA_DESIGN_WORKERS", "3")
    assert default_workers() == 3
    monkeypatch.setenv("INTERAREA_DESIGN_WORKERS", "0")
    with pytest.raises(UserError, match="at least 1"):
        default_workers()
    monkeypatch.setenv("INTERAREA_DESIGN_WORKERS", "two")
    with pytest.raises(UserError, match="whole number"):
        default_workers()


def test_a_local_cluster_leaves_this_processs_environment_as_it_was():
    """Dask's nanny writes OMP_NUM_THREADS=1 and the like into os.environ to spawn its workers;
    the processes this one starts later (a sweep's ROS 2 nodes) must not inherit that."""
    import dask

    from interarea.core.cluster import dask_client

    before = dict(os.environ)
    # Dask's default nanny setting (the module's ``pools`` fixture clears it for its clusters)
    with dask.config.set({"distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1}}):
        with dask_client(workers=1) as client:
            assert dict(os.environ) == before
            in_worker = client.run(lambda: os.environ.get("OMP_NUM_THREADS"))
    assert dict(os.environ) == before
    assert list(in_worker.values()) == ["1"]        # the workers still get the nanny's setting


def test_a_cluster_after_a_design_pool_in_the_same_process(monkeypatch):
    """A design pool's temporary Dask setting must not take distributed's defaults with it: the
    validation sweep after a design starts its own cluster in the same process (interarea design)."""
    import subprocess
    import sys

    code = ("import os; os.environ['INTERAREA_DESIGN_WORKERS'] = '2'\n"
            "from interarea.core.parallel import design_pool\n"
            "from interarea.core.cluster import dask_client\n"
            "with design_pool(widest=2) as pool: assert pool.map(abs, [-1, -2]) == [1, 2]\n"
            "with dask_client(workers=1) as c: assert c.submit(abs, -3).result() == 3\n"
            "print('ok')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]
