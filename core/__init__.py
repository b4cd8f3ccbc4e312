"""The core layer: what every other layer shares, importing nothing of the project.

Errors the user can fix (``errors``), atomic file writes (``fileio``), the
project's version (``version``), small LTI helpers such as the damping ratio
(``lti``), numbers read off sampled signals -- range, settling, the
oscillation without its slow trend (``metrics``) -- and how work is spread
over processes and BLAS threads (``parallel``, ``blas``).

Layers of the project, each importing only those below it (an import-linter
contract, ``tests/test_architecture.py``, keeps it so): core -> design.grid
-> plant_fmu -> design.linear -> design.synthesis -> design.robustness ->
design.procedure -> wire -> controllers -> bridge -> the command line.
"""
