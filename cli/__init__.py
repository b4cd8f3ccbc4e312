"""interarea: H-infinity damping control of inter-area oscillations with FACTS devices.

The distribution's root package. Subpackages live in the repository's
top-level folders (see ``pyproject.toml``): ``interarea.design`` (design/),
``interarea.plant_fmu`` (plant_fmu/), ``interarea.controllers``
(controllers/), ``interarea.bridge`` (bridge/). This folder (cli/) holds the
command-line entry point and what every subpackage shares.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("interarea")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
