"""Figures of the design package (matplotlib, Agg backend: no screen needed)."""

# matplotlib: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


AREA_COLORS = {"NETS": "tab:blue", "NYPS": "tab:red", "Area 3": "tab:green",
               "Area 4": "tab:purple", "Area 5": "tab:orange"}


def plot_mode_shape(title: str, shape: dict[str, complex], machine_area: dict[str, str],
                    path: str | Path) -> Path:
    """Compass plot of a speed mode shape, one arrow per machine, coloured by area."""
    plt = _pyplot()
    fig = plt.figure(figsize=(5.2, 5.2))
    ax = fig.add_subplot(projection="polar")
    seen = set()
    for name, c in shape.items():
        area = machine_area[name]
        color = AREA_COLORS.get(area, "gray")
        label = area if area not in seen else None
        seen.add(area)
        ax.annotate("", xy=(np.angle(c), abs(c)), xytext=(0, 0),
                    arrowprops=dict(arrowstyle="->", color=color, lw=1.5))
        if abs(c) > 0.15:
            ax.text(np.angle(c), abs(c) * 1.06, name, fontsize=7, ha="center", va="center")
        ax.plot([], [], color=color, label=label)
    ax.set_rmax(1.15)
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.12, -0.12), fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_sigma(curves: list[tuple[str, np.ndarray, np.ndarray, str]], title: str, path: str | Path,
               band_hz: tuple[float, float] | None = None) -> Path:
    """Gain plots |G(j 2 pi f)| in dB against frequency in Hz.

    ``curves``: (label, f_hz, magnitude, linestyle).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for label, f, mag, style in curves:
        ax.semilogx(f, 20 * np.log10(np.maximum(mag, 1e-300)), style, label=label)
    if band_hz:
        ax.axvspan(*band_hz, color="0.92", zorder=0)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("gain (dB)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
