"""The installed distribution's version (``0+unknown`` in a source tree that is not installed)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("interarea")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
