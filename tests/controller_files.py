"""Controller files of simple transfer functions for the tests (not the placeholder, not a design).

Each entry is a washout of 10 s followed by a lag of 0.05 s and a gain K:
``K(s) = k * (10 s / (1 + 10 s)) * (1 / (1 + 0.05 s))``, in the state-space form the
controller file holds. With k = 0.05 on the SVC (P 52-68) it raises the damping of mode 2
at 700 MW, a well-known, small change the tests can compute independently.
"""

from __future__ import annotations

from pathlib import Path

SIGNALS = {"csc": "line_50_51.P", "svc": "line_52_68.P", "cps": "line_37_65.P"}


def washout_lag_file(gains: dict, limits: dict | None = None, method: str = "test: washout 10 s + lag 0.05 s") -> str:
    """The YAML text of a controller file with one washout-lag entry per device.

    Parameters
    ----------
    gains : dict
        ``device -> k``.
    limits : dict, optional
        ``device -> symmetric output limit`` (default 0.05).
    method : str
        The provenance line.
    """
    limits = limits or {}
    lines = ["format: interarea-controllers", "version: 1", 'created: "2026-12-13T00:00:00Z"',
             f'provenance: {{method: "{method}"}}', "controllers:"]
    for dev, k in gains.items():
        lim = limits.get(dev, 0.05)
        lines += [f"  {dev}:", f"    input: {SIGNALS[dev]}", f"    output: {dev}.u_ss",
                  "    A: [[-0.1, 0.0], [-20.0, -20.0]]", "    B: [[0.1], [20.0]]",
                  f"    C: [[0.0, {k}]]", "    D: [[0.0]]", "    input_bias: first",
                  f"    limits: {{min: {-lim}, max: {lim}}}", "    sample_time: 0.01", '    made_by: "test"']
    return "\n".join(lines) + "\n"


def write_washout_lag_file(path: Path, gains: dict, limits: dict | None = None) -> Path:
    """Write :func:`washout_lag_file` to ``path`` and return it."""
    path.write_text(washout_lag_file(gains, limits))
    return path
