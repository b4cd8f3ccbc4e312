"""The ``--controllers`` option of the commands that close the loops: a file, or a name of the two shipped ones."""

from __future__ import annotations

import argparse

#: How the option reads, for every command that takes it.
CONTROLLERS_HELP = "controller file, or 'committed' (the default: the committed design, docs/design/controllers.yaml)"


def add_controllers_option(p: argparse.ArgumentParser, more: str = "") -> None:
    """``--controllers FILE|committed|placeholder``, default None (the committed design, as
    :func:`interarea.controllers.spec.load_controller_file` resolves it); ``more`` ends the help."""
    p.add_argument("--controllers", default=None, metavar="FILE",
                   help=f"{CONTROLLERS_HELP} or 'placeholder'{more}")
