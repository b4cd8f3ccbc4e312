"""A user's list file (``--points FILE``, ``--faults FILE``): read as a non-empty YAML list, or refused in one line."""

from __future__ import annotations

from pathlib import Path

import yaml

from interarea.core.errors import UserError


def read_yaml_list(path: str | Path, label: str, entries: str) -> list:
    """The YAML list in ``path``.

    Parameters
    ----------
    path : str or Path
    label : str
        How the messages name the file (``"--points points.yaml"``).
    entries : str
        What an entry holds, for the message of a file that is not a list
        (``"points (each with name, tie_flow_mw, ...)"``).

    Raises
    ------
    UserError
        A file that cannot be read, is not valid YAML, or is not a non-empty list.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise UserError(f"{label}: cannot read the file: {exc.strerror or exc}") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise UserError(f"{label}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(doc, list) or not doc:
        raise UserError(f"{label}: expected a non-empty list of {entries}")
    return doc
