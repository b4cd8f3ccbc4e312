"""The committed design: the verified controller file and its report.

This folder is installed as the data package ``interarea.committed_design``
(see ``pyproject.toml``), so that ``interarea run``, ``launch`` and
``evaluate`` find the committed design by default also from an installed
wheel (:func:`interarea.controllers.spec.committed_controller_file`).
Regenerate it with ``interarea design --out-dir docs/design --force``; do not
edit the files by hand.
"""
