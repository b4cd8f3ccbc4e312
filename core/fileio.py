"""Writing output files whole or not at all."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from interarea.core.errors import UserError


def write_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write a file through a temporary sibling and rename it into place.

    A crash or an error never leaves a half-written file under ``path``.
    """
    path = Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UserError(f"cannot write {path}: folder {parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def write_json(path: str | Path, obj) -> Path:
    """Write ``obj`` as indented JSON, atomically."""
    return write_atomic(path, json.dumps(obj, indent=1) + "\n")
