"""The plant FMU of an operating point spec, built once and cached.

An FMU built by :func:`~interarea.plant_fmu.builder.build_fmu` for the
operating point a scenario's ``operating_point`` block names
(:class:`~interarea.design.grid.opspec.OperatingPointSpec`), kept under
``$INTERAREA_CACHE/fmu`` (default ``~/.cache/interarea/fmu``) by the hash of
the compiled model (:func:`~interarea.plant_fmu.builder.binary_hash`) and the
block itself: a new model or another point gives a new file, never a stale one.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path

from interarea.design.grid.opspec import OperatingPointSpec
from interarea.plant_fmu.builder import binary_hash, build_fmu


def cache_root() -> Path:
    """``$INTERAREA_CACHE`` (when set and not empty), else ``~/.cache/interarea``."""
    return Path(os.environ.get("INTERAREA_CACHE") or Path.home() / ".cache" / "interarea")


def operating_point_fmu(block: Mapping, progress=None) -> Path:
    """Path of the plant FMU for an ``operating_point`` block, built (and cached) if need be.

    Parameters
    ----------
    block : mapping
        A scenario's ``operating_point`` block (:meth:`OperatingPointSpec.from_mapping`).
    progress : callable, optional
        One-line progress messages.

    Raises
    ------
    UserError
        An unsolvable operating point or a failed build.
    """
    key = hashlib.sha256((binary_hash() + json.dumps(dict(block), sort_keys=True)).encode()).hexdigest()
    out = cache_root() / "fmu" / f"NetsNyps68-{key[:16]}.fmu"
    if out.is_file():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    if progress:
        progress(f"building the plant FMU for operating point {block}")
    op = OperatingPointSpec.from_mapping(block).solve()
    # Built under a name of this process's own, then renamed: two runs building the same point
    # at once each write their own file and the last rename wins (both hold the same model).
    tmp = out.with_suffix(f".{os.getpid()}.tmp")
    try:
        build_fmu(op, tmp, progress=progress)
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out
