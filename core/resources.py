"""Where the data shipped with the package lives: the committed design.

``docs/design`` (the verified controller file, its report and ``design.json``)
is installed as the data package ``interarea.committed_design`` (see
``pyproject.toml``), so the same lookup finds it in a source checkout, an
editable install and a wheel.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def committed_design_dir() -> Path:
    """The folder of the committed design (``docs/design`` in a source tree)."""
    try:
        return Path(str(resources.files("interarea.committed_design")))
    except ModuleNotFoundError:   # a source tree imported without installing it
        return Path(__file__).resolve().parents[1] / "docs" / "design"
