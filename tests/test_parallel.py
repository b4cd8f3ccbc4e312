"""design/parallel.py: forked workers give what the loop in this process gives."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from interarea.core.errors import UserError
from interarea.core.parallel import default_workers, map_forked


def test_results_in_order_same_as_in_process_and_closures_work():
    rng = np.random.default_rng(0)
    mats = [rng.normal(size=(30, 30)) for _ in range(5)]       # captured by the closure, not pickled

    def eig_of(i):
        if i == 3:
            raise UserError("item 3 refused")
        return os.getpid(), np.sort_complex(np.linalg.eigvals(mats[i]))

    forked = map_forked(eig_of, range(5), workers=2)
    local = map_forked(eig_of, range(5), workers=1)
    assert isinstance(forked[3], UserError) and str(forked[3]) == "item 3 refused"
    assert isinstance(local[3], UserError)
    for i in (0, 1, 2, 4):
        assert np.array_equal(forked[i][1], local[i][1])
        assert np.array_equal(forked[i][1], np.sort_complex(np.linalg.eigvals(mats[i])))
        assert forked[i][0] != os.getpid() and local[i][0] == os.getpid()


def test_a_crash_in_a_worker_is_raised_with_its_traceback():
    def bad(i):
        return 1 / (i - 1)

    with pytest.raises(RuntimeError, match="ZeroDivisionError"):
        map_forked(bad, [0, 1, 2], workers=2)


def test_worker_count_from_the_environment(monkeypatch):
    monkeypatch.setenv("INTERAREA_DESIGN_WORKERS", "3")
    assert default_workers() == 3
    monkeypatch.setenv("INTERAREA_DESIGN_WORKERS", "0")
    with pytest.raises(UserError, match="at least 1"):
        default_workers()
    monkeypatch.setenv("INTERAREA_DESIGN_WORKERS", "two")
    with pytest.raises(UserError, match="whole number"):
        default_workers()


def test_an_unpicklable_result_is_reported_not_lost():
    with pytest.raises(RuntimeError, match="cannot be sent back"):
        map_forked(lambda i: (lambda: i), [0, 1], workers=2)


def test_state_space_results_come_back_whole():
    import control as ct

    def make(i):
        return {"K": ct.ss(ct.tf([1.0, i], [1.0, 2.0, 5.0]), inputs=["y"], outputs=["u"], name=f"K{i}")}

    for i, r in enumerate(map_forked(make, [1, 2], workers=2), start=1):
        want = make(i)["K"]
        got = r["K"]
        assert got.name == f"K{i}" and got.input_labels == ["y"] and got.output_labels == ["u"]
        for m in ("A", "B", "C", "D"):
            assert np.array_equal(getattr(got, m), getattr(want, m))


def test_forked_terms_give_the_in_process_values_in_order():
    """Each term a closure over its own matrix (a term's cost differs, so the split is uneven);
    every call after the first is answered by the helper for its share."""
    from interarea.core.parallel import ForkedTerms

    rng = np.random.default_rng(1)
    mats = [rng.normal(size=(10 + 10 * i, 10 + 10 * i)) for i in range(6)]
    terms = [lambda x, m=m: float(np.max(np.abs(np.linalg.eigvals(m * x[0] + x[1])))) for m in mats]
    xs = [np.array([1.0 + 0.1 * k, 0.5 * k]) for k in range(4)]
    with ForkedTerms(terms, workers=2) as forked:
        got = [forked.values(x) for x in xs]
        assert forked._helpers and len(forked._own) < len(terms)     # a share was handed out
        pids = {p.pid for p, _, _ in forked._helpers}
    assert os.getpid() not in pids
    for x, values in zip(xs, got):
        assert values == [f(x) for f in terms]                        # same numbers, same order


def test_forked_terms_report_a_helpers_error():
    from interarea.core.parallel import ForkedTerms

    def refuse(x):
        if x > 0:
            raise UserError("x must not be positive")
        return 0.0

    def crash(x):
        if x > 1:
            raise ZeroDivisionError("boom")
        return 1.0

    def slow(x):
        time.sleep(0.02)          # the longest term stays in this process (longest first)
        return 2.0

    terms = [refuse, crash, slow]
    with ForkedTerms(terms, workers=3) as forked:
        assert forked.values(-1.0) == [0.0, 1.0, 2.0]
        with pytest.raises(UserError, match="not be positive"):
            forked.values(0.5)
    with ForkedTerms([lambda x: slow(x) - 2.0, crash], workers=2) as forked:
        forked.values(0.0)
        with pytest.raises(RuntimeError, match="ZeroDivisionError: boom"):
            forked.values(2.0)


def test_default_count_runs_a_few_pieces_one_process_each(monkeypatch):
    """Three pieces with two workers allowed: all three run at once (each waits at a three-party
    barrier, which two at a time could never pass); with one worker, all in this process."""
    import multiprocessing as mp

    barrier = mp.get_context("fork").Barrier(3, timeout=20)

    def meet(i):
        barrier.wait()
        return os.getpid()

    monkeypatch.setenv("INTERAREA_DESIGN_WORKERS", "2")
    pids = map_forked(meet, range(3))
    assert len(set(pids)) == 3 and os.getpid() not in pids
    monkeypatch.setenv("INTERAREA_DESIGN_WORKERS", "1")
    assert map_forked(lambda i: os.getpid(), range(3)) == [os.getpid()] * 3
