"""H-infinity synthesis: the mixed-sensitivity setup and weights, the LMI solution, controller reduction."""
