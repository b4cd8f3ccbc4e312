"""Modes from a recorded ringdown: the matrix pencil method.

After a disturbance, a signal of a linear(ized) system is a sum of damped
exponentials ``y(t_k) = sum_i R_i z_i^k`` with ``z_i = exp(lambda_i dt)``. The
matrix pencil method (Hua and Sarkar, IEEE Trans. ASSP 38(5), 1990) finds the
``z_i`` from the data alone:

1. stack a Hankel matrix of every channel (rows ``[y_k ... y_{k+L}]``), pencil
   parameter L between N/3 and N/2;
2. truncated SVD: keep the M singular values above ``sv_tol`` times the
   largest (the model order), right singular vectors V (L+1 by M);
3. ``V1`` = V without its last row, ``V2`` = V without its first row; the
   eigenvalues of ``pinv(V1) V2`` are the ``z_i``;
4. residues per channel by linear least squares on the Vandermonde matrix.

Several channels share the same modes and are fitted together. This is
written here because no well-kept Python library offers a multi-channel
matrix pencil with the model-order control needed; numpy/scipy supply the
linear algebra. The fit is checked: its relative residual is returned, and a
fit that explains less than ``MIN_FIT`` of the signal energy is reported as
unreliable by :func:`estimate_modes`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interarea.core.lti import damping_ratio, frequency_hz

#: Fraction of the signal energy a fit must explain to be trusted.
MIN_FIT = 0.99


@dataclass
class RingdownMode:
    """One estimated mode: eigenvalue, and its share of the fitted signal energy."""

    eigenvalue: complex
    freq_hz: float
    damping_ratio: float
    energy: float  # fraction of the fitted energy in the band carried by this mode (both conjugates)
    amplitude: np.ndarray  # |residue| per channel (both conjugates added)


@dataclass
class RingdownFit:
    modes: list[RingdownMode]
    order: int
    residual: float  # ||y - y_fit|| / ||y||
    reliable: bool


def matrix_pencil(y: np.ndarray, dt: float, *, order: int | None = None, sv_tol: float = 1e-4,
                  pencil: float = 0.4) -> tuple[np.ndarray, np.ndarray, float]:
    """Matrix-pencil fit of one or more channels sharing their modes.

    Parameters
    ----------
    y : ndarray (channels, samples) or (samples,)
        Uniformly sampled signals (deviations; remove the steady value first).
    dt : float
        Sample interval, s.
    order : int, optional
        Number of exponentials; by default chosen from the singular values.
    sv_tol : float
        Singular values below ``sv_tol * largest`` are noise (when ``order`` is None).
    pencil : float
        Pencil parameter as a fraction of the samples (0.33-0.5 is the usual range).

    Returns
    -------
    lam : ndarray of complex
        Continuous-time eigenvalues ``log(z)/dt``.
    res : ndarray (channels, order)
        Complex residues per channel.
    residual : float
        Relative 2-norm residual of the fit.
    """
    y = np.atleast_2d(np.asarray(y, dtype=float))
    nch, n = y.shape
    if n < 10:
        raise ValueError(f"a ringdown needs at least 10 samples, got {n}")
    if not np.all(np.isfinite(y)):
        raise ValueError("the ringdown contains non-finite samples")
    L = int(max(2, min(n - 2, round(pencil * n))))
    rows = n - L
    hank = np.vstack([np.lib.stride_tricks.sliding_window_view(ch, L + 1)[:rows] for ch in y])
    _, s, vh = np.linalg.svd(hank, full_matrices=False)
    if order is None:
        order = int(np.sum(s > sv_tol * s[0]))
    order = max(1, min(order, L))
    v = vh[:order].conj().T  # (L+1) x M
    v1, v2 = v[:-1], v[1:]
    z = np.linalg.eigvals(np.linalg.pinv(v1) @ v2)
    z = z[np.abs(z) > 1e-12]
    lam = np.log(z.astype(complex)) / dt
    k = np.arange(n)
    vander = z[None, :] ** k[:, None]  # n x M
    res, *_ = np.linalg.lstsq(vander, y.T.astype(complex), rcond=None)
    fit = (vander @ res).real.T
    residual = float(np.linalg.norm(y - fit) / max(np.linalg.norm(y), 1e-300))
    return lam, res.T, residual


def estimate_modes(y: np.ndarray, dt: float, *, band_hz: tuple[float, float] = (0.1, 2.0),
                   order: int | None = None, sv_tol: float = 1e-4, min_energy: float = 0.02
                   ) -> RingdownFit:
    """Dominant oscillatory modes of a ringdown, strongest first.

    Each channel's mean is removed first. Modes outside ``band_hz`` are
    dropped, and so are those carrying less than ``min_energy`` of the
    energy of the fitted modes *in the band*: after a large disturbance the
    slow real exponentials (field-flux decays, drifts) can carry most of a
    signal's energy, and a share of the total would then hide every
    oscillation behind them.
    """
    y = np.atleast_2d(np.asarray(y, dtype=float))
    y = y - y.mean(axis=1, keepdims=True)
    lam, res, residual = matrix_pencil(y, dt, order=order, sv_tol=sv_tol)
    n = y.shape[1]
    t = np.arange(n) * dt
    energies = []
    for i, li in enumerate(lam):
        sig = np.abs(res[:, i])[:, None] * np.exp(li.real * t)[None, :]
        energies.append(float(np.sum(sig ** 2)))
    freq = frequency_hz(lam)
    in_band = (np.abs(freq) >= band_hz[0]) & (np.abs(freq) <= band_hz[1])
    total = max(sum(e for e, b in zip(energies, in_band) if b), 1e-300)
    modes = []
    for i, li in enumerate(lam):
        f = frequency_hz(li)
        if f <= 0 or not (band_hz[0] <= f <= band_hz[1]):
            continue
        # A real signal has the conjugate pair: count both halves.
        e = 2 * energies[i] / total
        if e < min_energy:
            continue
        modes.append(RingdownMode(eigenvalue=complex(li), freq_hz=float(f),
                                  damping_ratio=damping_ratio(li), energy=e,
                                  amplitude=2 * np.abs(res[:, i])))
    modes.sort(key=lambda m: -m.energy)
    return RingdownFit(modes=modes, order=len(lam), residual=residual,
                       reliable=residual < np.sqrt(1 - MIN_FIT))
