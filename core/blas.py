"""One BLAS thread for many small dense problems.

The evaluation computes hundreds of eigen-decompositions of ~140 x 140
matrices. OpenBLAS threads buy nothing at that size, and on a shared 2-core
machine whose other core is busy they cost a lot (they spin waiting for each
other): ``bench/ros_hotpath.py`` measures it, and docs/design.md (decision
D8) says what it does to the design's reproducibility. :func:`single_blas_thread` sets the thread
count of every OpenBLAS loaded in the process (numpy's and scipy's wheels
each bring one) through its ``*_set_num_threads`` entry point, as
threadpoolctl does, and restores it afterwards. Without OpenBLAS it does
nothing.
"""

# numpy, scipy: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import ctypes
from contextlib import contextmanager

from interarea.core.perturbation import blas_threads

_SET = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
        "openblas_set_num_threads")
_GET = ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads", "openblas_get_num_threads64_",
        "openblas_get_num_threads")


def _openblas_libs() -> list:
    """(set, get) function pairs of the OpenBLAS libraries mapped into this process."""
    import numpy  # noqa: F401  (load the libraries first)
    import scipy.linalg  # noqa: F401

    paths = []
    try:
        with open("/proc/self/maps") as fh:
            for line in fh:
                part = line.split()
                if len(part) >= 6 and "openblas" in part[-1].lower() and part[-1] not in paths:
                    paths.append(part[-1])
    except OSError:
        return []
    out = []
    for p in paths:
        try:
            lib = ctypes.CDLL(p)
        except OSError:
            continue
        setf = next((getattr(lib, s) for s in _SET if hasattr(lib, s)), None)
        getf = next((getattr(lib, s) for s in _GET if hasattr(lib, s)), None)
        if setf is not None and getf is not None:
            getf.restype = ctypes.c_int
            out.append((setf, getf))
    return out


@contextmanager
def single_blas_thread():
    """Run the block with one OpenBLAS thread; the previous counts are restored.

    One, unless the design's reproducibility check perturbs the count
    (:func:`interarea.core.perturbation.blas_threads`).
    """
    threads = blas_threads()
    libs = _openblas_libs()
    before = [g() for _, g in libs]
    for s, _ in libs:
        s(threads)
    try:
        yield
    finally:
        for (s, _), n in zip(libs, before):
            s(int(n))
