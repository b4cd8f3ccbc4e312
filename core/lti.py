"""Small helpers on eigenvalues of linear time-invariant systems: damping ratio, frequency.

One definition for the whole project (the damping ratio was written in
about ten places, with conventions that had started to drift).
"""

from __future__ import annotations

import math

import numpy as np


def damping_ratio(lam, at_origin: float = 1.0):
    """Damping ratio ``zeta = -Re(lam) / |lam|`` of an eigenvalue or an array of them.

    Parameters
    ----------
    lam : complex or array_like of complex
        Eigenvalue(s), 1/s.
    at_origin : float
        The value returned for ``lam = 0``, where the ratio is undefined. The
        default 1 counts a pole at the origin (the common-speed mode, an
        integrator) as not oscillatory, so it never shows as a poorly damped
        mode; a caller that wants it to count as undamped passes 0.

    Returns
    -------
    float or numpy.ndarray
        A float for a scalar argument, else an array of the argument's shape.
    """
    if np.ndim(lam) == 0:
        z = complex(lam)
        mag = abs(z)
        return float(at_origin) if mag == 0.0 else -z.real / mag
    p = np.asarray(lam, dtype=complex)
    mag = np.abs(p)
    out = np.full(p.shape, float(at_origin))
    nz = mag > 0
    out[nz] = -p.real[nz] / mag[nz]
    return out


def frequency_hz(lam):
    """Oscillation frequency ``Im(lam) / 2 pi`` of an eigenvalue (or array), Hz."""
    if np.ndim(lam) == 0:
        return complex(lam).imag / (2 * math.pi)
    return np.asarray(lam, dtype=complex).imag / (2 * math.pi)
