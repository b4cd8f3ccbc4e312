"""interarea: H-infinity damping control of inter-area oscillations with FACTS devices.

The distribution's root package and its command line (``interarea``, one
module ``cmd_*`` per subcommand, registered in ``main``): the top layer,
which may import every other. The layers live in the repository's top-level
folders (see ``pyproject.toml`` and ``docs/architecture.md``):
``interarea.core`` (core/), ``interarea.design`` (design/),
``interarea.plant_fmu`` (plant_fmu/), ``interarea.wire`` (wire/),
``interarea.controllers`` (controllers/), ``interarea.bridge`` (bridge/).
"""

from interarea.core.version import __version__  # noqa: F401  (interarea --version, the public name)
