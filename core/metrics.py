"""Numbers read off a sampled signal: range, final value, 2 % settling time, the oscillation.

:func:`signal_stats` summarizes a signal; :func:`oscillation` removes its slow
trend; :func:`band_oscillation` keeps only a band of frequencies (the
electromechanical swings, without the slow trend nor the fast device and
exciter transients); :func:`settling_after` is the 2 % settling measured from
an instant (a fault's clearing), of the signal or of one of those
oscillations: the one rule the demo applies to the recordings, the fault
transient to its linear prediction and the fault sweep to its runs.
"""

# scipy: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SignalStats:
    """Summary of one sampled signal.

    Attributes
    ----------
    n : int
    t_start, t_end : float
        s.
    minimum, maximum, final : float
        ``final`` is the mean over the last ``tail_s`` seconds.
    settling_time : float or None
        Time (s, on the recording's clock) after which the signal stays within
        ``band`` of its final value for good; None when it never does before
        the end (still oscillating), 0-ish for a flat signal.
    band : float
        Half-width of the settling band: 2 % of the largest deviation from
        the final value.
    """

    n: int
    t_start: float
    t_end: float
    minimum: float
    maximum: float
    final: float
    settling_time: float | None
    band: float


def signal_stats(t, y, fraction: float = 0.02, tail_s: float = 1.0, final: float | None = None) -> SignalStats:
    """Range, final value and settling time of a signal.

    The band is ``fraction`` (2 %) of the peak deviation ``max |y - y_final|``
    -- the usual definition for a disturbance response, whose initial and
    final values are close, so a band relative to the final value itself
    would say nothing about the oscillation. The signal is "settled" from
    the first sample after its last excursion outside the band; if the last
    sample is outside, it has not settled within the record.

    Parameters
    ----------
    t, y : array_like
        Times (s) and values; non-finite values are ignored.
    fraction : float
    tail_s : float
        Window at the end over which the final value is averaged.
    final : float, optional
        The value the signal settles to when it is known by construction (a
        band-passed signal: 0), instead of that average: the tail of a signal
        still oscillating at the end averages to anything up to its amplitude.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    if y.size == 0:
        return SignalStats(0, np.nan, np.nan, np.nan, np.nan, np.nan, None, np.nan)
    if final is None:
        tail = t >= t[-1] - tail_s
        final = float(np.mean(y[tail]))
    final = float(final)
    dev = np.abs(y - final)
    peak = float(dev.max())
    band = fraction * peak
    if peak == 0.0:
        settle = float(t[0])
    else:
        outside = np.nonzero(dev > band)[0]
        last = int(outside[-1])
        settle = None if last == y.size - 1 else float(t[last + 1])
    return SignalStats(int(y.size), float(t[0]), float(t[-1]), float(y.min()), float(y.max()), final, settle, band)


#: Corner (Hz) below which a signal counts as trend, not oscillation: under the slowest
#: inter-area mode (0.3-0.5 Hz here), above the field-flux decays of the machines on constant
#: field voltage (G10-G16: real modes of 5-15 s that no damping controller moves).
TREND_CORNER_HZ = 0.15
#: Odd-extension padding of the trend filter at each end, s.
PAD_S = 10.0


def oscillation(t, y, corner_hz: float = TREND_CORNER_HZ) -> np.ndarray:
    """The signal minus its slow trend: ``y - lowpass(y)``.

    The trend is a zero-phase 4th-order Butterworth low-pass at ``corner_hz``
    (scipy ``butter`` + ``filtfilt``, so the oscillation is not shifted in
    time), the ends padded by odd extension over ``PAD_S`` (10 s): with
    scipy's default of 15 samples a trend that starts with a jump (the fault
    clearing) leaks ~2 % of the swing's amplitude into the oscillation near
    the ends; with 10 s, 0.2 % (tests/test_oscillation.py). Needs a uniformly
    sampled signal.

    Parameters
    ----------
    t, y : array_like
        Uniform times (s) and values.
    corner_hz : float
    """
    from scipy.signal import butter, filtfilt

    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    dt = _uniform_step(t, y, "oscillation()")
    nyq = 0.5 / dt
    b, a = butter(4, corner_hz / nyq)
    return y - filtfilt(b, a, y, padlen=min(y.size - 1, int(round(PAD_S / dt))))


def _uniform_step(t: np.ndarray, y: np.ndarray, who: str) -> float:
    """The sampling step of a uniformly sampled signal of at least 30 samples; ValueError otherwise."""
    dt = np.diff(t)
    if y.size < 30 or np.max(np.abs(dt - dt.mean())) > 1e-6 * max(dt.mean(), 1e-12):
        raise ValueError(f"{who} needs at least 30 uniformly spaced samples")
    return dt.mean()


#: The band (Hz) of the electromechanical oscillations the fault sweep measures (issue 13): from the
#: trend corner (:data:`TREND_CORNER_HZ`, below the slowest inter-area mode) to 1.5 Hz, above the
#: inter-area modes and most local ones, below the exciters' and the devices' own transients.
OSCILLATION_BAND_HZ = (TREND_CORNER_HZ, 1.5)


def band_oscillation(t, y, band_hz: tuple[float, float] = OSCILLATION_BAND_HZ) -> np.ndarray:
    """The signal's oscillation within a band of frequencies: ``bandpass(y)``.

    A zero-phase 4th-order Butterworth band-pass (4th order at each edge, as
    the trend filter of :func:`oscillation`; scipy ``butter`` in second-order
    sections + ``sosfiltfilt``: the band's lower edge is 0.3 % of the Nyquist
    frequency at a 10 ms step, where the transfer-function form loses its
    accuracy), the ends padded by odd extension over :data:`PAD_S` as in
    :func:`oscillation`. Below the band goes the trend (as in
    :func:`oscillation`); above it the fast transients that a trend-removed
    signal keeps (exciters, the devices' own lags, the fault's first
    instants), which would otherwise set the settling of a signal whose
    swing has long decayed. Needs a uniformly sampled signal.

    Parameters
    ----------
    t, y : array_like
        Uniform times (s) and values.
    band_hz : (float, float)
        Lower and upper edge, Hz (-3 dB each way, -6 dB through both passes).
    """
    from scipy.signal import butter, sosfiltfilt

    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    dt = _uniform_step(t, y, "band_oscillation()")
    lo, hi = band_hz
    if not 0.0 < lo < hi < 0.5 / dt:
        raise ValueError(f"band {band_hz!r} Hz must satisfy 0 < low < high < the Nyquist frequency {0.5 / dt:g} Hz")
    sos = butter(4, [lo, hi], btype="bandpass", output="sos", fs=1.0 / dt)
    return sosfiltfilt(sos, y, padtype="odd", padlen=min(y.size - 1, int(round(PAD_S / dt))))


@dataclass(frozen=True)
class Settling:
    """2 % settling of a signal over ``t >= t0``, measured from ``t0`` (:func:`settling_after`).

    Attributes
    ----------
    t0 : float
        The instant it is measured from, s.
    stats : SignalStats
        Of the window ``t >= t0`` (of the oscillation when the trend was removed).
    t, y : numpy.ndarray
        The window's times and values (the oscillation when the trend was removed).
    """

    t0: float
    stats: SignalStats
    t: np.ndarray
    y: np.ndarray

    @property
    def after_s(self) -> float | None:
        """Settling time after ``t0`` (s); None when the signal has not settled by the end."""
        st = self.stats.settling_time
        return None if st is None else float(st - self.t0)

    @property
    def peak_deviation(self) -> float:
        """Largest ``|y - final|`` over the window."""
        return float(np.max(np.abs(self.y - self.stats.final)))

    def tail_fraction(self, t1: float) -> float:
        """Largest ``|y - final|`` over ``t >= t1`` as a fraction of :attr:`peak_deviation` (0 for a flat signal)."""
        peak = self.peak_deviation
        tail = self.t >= t1 - 1e-9
        return float(np.max(np.abs(self.y[tail] - self.stats.final))) / peak if peak > 0 else 0.0


def settling_after(t, y, t0: float, *, trend_removed: bool = False,
                   band_hz: tuple[float, float] | None = None) -> Settling:
    """2 % settling of a signal after the instant ``t0`` (:func:`signal_stats` over ``t >= t0``).

    Parameters
    ----------
    t, y : array_like
        Times (s) and values.
    t0 : float
        The instant, s (samples from ``t0 - 1e-9`` on count: a sample on the instant is in).
    trend_removed : bool
        Measure the :func:`oscillation` of the window (its trend below
        :data:`TREND_CORNER_HZ` removed) instead of the signal itself; needs
        uniform samples.
    band_hz : (float, float), optional
        Measure the :func:`band_oscillation` of the window in this band
        (e.g. :data:`OSCILLATION_BAND_HZ`) instead, about 0 (a band-pass
        passes no constant: its final value is 0 by construction); needs
        uniform samples; not together with ``trend_removed``.

    Returns
    -------
    Settling
    """
    if trend_removed and band_hz is not None:
        raise ValueError("settling_after: trend_removed and band_hz are two different oscillations; give one")
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    sel = t >= t0 - 1e-9
    t, y = t[sel], y[sel]
    if band_hz is not None:
        y = band_oscillation(t, y, band_hz)
        return Settling(t0=t0, stats=signal_stats(t, y, final=0.0), t=t, y=y)
    if trend_removed:
        y = oscillation(t, y)
    return Settling(t0=t0, stats=signal_stats(t, y), t=t, y=y)
