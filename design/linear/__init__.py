"""Linear analysis: the plant FMU linearized at an operating point, its modes, residues and reductions.

Also closing decentralized loops, following eigenvalues into a closed loop
(continuation), and estimating modes from a recorded ringdown (matrix pencil).
"""
