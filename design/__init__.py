"""The offline design package, in the order of the paper's method.

``grid``: the case file, the network and the power flow with the FACTS
devices. ``linear``: the FMU linearized at an operating point, modes and
residues, balanced truncation, closed loops and eigenvalue continuation.
``synthesis``: the mixed-sensitivity weights, the LMI H-infinity synthesis
and controller reduction. ``robustness``: the closed loop over the paper's
Tables V-VII, the fault as a linear transient. ``procedure``: the sequential
decentralized design, its retuning over a model set, and the report.
"""
