"""Deliberate perturbations of the design's numerics, for its reproducibility check (issue 14).

``interarea design --check-reproducible`` designs the controllers again in
child processes, each under one perturbation that should change nothing but
the last bits of the arithmetic, and judges whether the outcome holds
(``sweep/reproducibility.py``). The child reads its perturbation from the
environment variable :data:`ENV`, a JSON object, so that every process of
the design sees it: the Dask workers of the retuning are started by the
child and inherit its environment. Keys (each optional):

``blas_threads``
    OpenBLAS threads in the design's numerics (:func:`interarea.core.blas.single_blas_thread`),
    instead of 1. Threads change the order of floating-point sums in BLAS.
``dispatch_relative``
    Every bus's scheduled generation and load, active and reactive, times
    ``1 + dispatch_relative`` when the case is read (``design.grid.case.load_case``).
``solver_tol_scale``
    The conic solver's tolerances (gap, feasibility, infeasibility) times this factor
    (``design.synthesis.lmi_hinf``).

Unset (the normal case), nothing is perturbed. A malformed value is refused
with :class:`~interarea.core.errors.UserError`, never ignored: a check that
silently ran unperturbed would prove nothing.
"""

from __future__ import annotations

import json
import math
import os

from interarea.core.errors import UserError

#: The environment variable that carries the perturbation (a JSON object).
ENV = "INTERAREA_DESIGN_PERTURBATION"

#: Keys, and the check each value must pass.
_KEYS = {
    "blas_threads": (lambda v: isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 64,
                     "an integer 1..64"),
    "dispatch_relative": (lambda v: isinstance(v, (int, float)) and math.isfinite(v) and abs(v) < 1e-3,
                          "a number of magnitude below 1e-3"),
    "solver_tol_scale": (lambda v: isinstance(v, (int, float)) and math.isfinite(v) and 1e-3 <= v <= 1e3,
                         "a number in [1e-3, 1e3]"),
}


def parse(text: str) -> dict:
    """The perturbation a JSON text describes, checked.

    Raises
    ------
    UserError
        Not a JSON object, an unknown key, or a value out of its range.
    """
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserError(f"{ENV}: not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise UserError(f"{ENV}: must be a JSON object, not {type(doc).__name__}")
    for key, value in doc.items():
        if key not in _KEYS:
            raise UserError(f"{ENV}: unknown key {key!r} (known: {', '.join(_KEYS)})")
        ok, what = _KEYS[key]
        if not ok(value):
            raise UserError(f"{ENV}: {key} = {value!r}: must be {what}")
    return doc


def current() -> dict:
    """The perturbation of this process ({} when :data:`ENV` is unset or empty)."""
    text = os.environ.get(ENV, "").strip()
    return parse(text) if text else {}


def blas_threads() -> int:
    """OpenBLAS threads for the design's numerics: 1 unless perturbed."""
    return int(current().get("blas_threads", 1))


def dispatch_factor() -> float:
    """Factor on every scheduled generation and load: 1 unless perturbed."""
    return 1.0 + float(current().get("dispatch_relative", 0.0))


def solver_tol_scale() -> float:
    """Factor on the conic solver's tolerances: 1 unless perturbed."""
    return float(current().get("solver_tol_scale", 1.0))
