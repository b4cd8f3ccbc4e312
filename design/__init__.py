"""Offline design package: case data, power flow, linearization, modal analysis, model reduction, H-infinity synthesis."""
