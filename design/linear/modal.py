"""Modal analysis of a linear model: eigenvalues, mode shapes, participation, inter-area modes.

For ``dx/dt = A x`` with right eigenvectors ``v_i`` (``A v_i = lambda_i v_i``)
and left eigenvectors ``w_i`` (``w_i^H A = lambda_i w_i^H``) scaled so that
``w_i^H v_i = 1``:

* damping ratio ``zeta_i = -Re(lambda_i) / |lambda_i|``, frequency
  ``f_i = Im(lambda_i) / (2 pi)`` Hz;
* participation factor of state k in mode i: ``p_ki = |v_ki w_ki^*|``,
  normalized so that the largest in each mode is 1 (Perez-Arriaga, Verghese
  and Schweppe, 1982);
* speed mode shape: the components of ``v_i`` on the rotor-speed states.

Inter-area modes are found automatically: an oscillatory, electromechanical
mode between ``INTER_AREA_BAND_HZ`` whose speed mode shape splits the
machines that take a significant part in it into two coherent groups lying in
different areas. Electromechanical means that the rotor angle and speed
states hold at least ``MECH_SHARE_MIN`` of the mode's participation (the sum
of ``|v_ki w_ki|`` over those states over the sum over all states): exciter
modes of the DC1 exciters fall in the same band and their speed shapes can
look like swings, but they live in the field and exciter states.
The grouping rotates the mode shape so that its largest component is real
and positive and puts every machine whose component has a magnitude of at
least ``SHAPE_THRESHOLD`` of the largest into the group of the sign of its
real part. A mode whose two groups share no area is named "A vs B" by the
areas' names; a mode whose groups lie in one area is local.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from interarea.core.lti import damping_ratio, frequency_hz

#: Frequency band searched for inter-area modes (Hz).
INTER_AREA_BAND_HZ = (0.1, 1.0)
#: A machine takes part in a mode's swing if its speed component is at least
#: this fraction of the largest one.
SHAPE_THRESHOLD = 0.1
#: Least share of a mode's participation in angle and speed states for it to
#: count as electromechanical.
MECH_SHARE_MIN = 0.5


@dataclass
class Mode:
    """One eigenvalue with what it means physically."""

    index: int
    eigenvalue: complex
    damping_ratio: float
    freq_hz: float
    inter_area: bool = False
    description: str = ""
    groups: tuple[list[str], list[str]] = field(default_factory=lambda: ([], []))
    dominant_states: list[str] = field(default_factory=list)
    mech_share: float | None = None

    def to_json(self) -> dict:
        return {"real": float(self.eigenvalue.real), "imag": float(self.eigenvalue.imag),
                "freq_hz": float(self.freq_hz), "damping_ratio": float(self.damping_ratio),
                "inter_area": bool(self.inter_area), "description": self.description,
                "groups": [list(self.groups[0]), list(self.groups[1])],
                "dominant_states": list(self.dominant_states),
                "mech_share": None if self.mech_share is None else float(self.mech_share)}


@dataclass
class ModalAnalysis:
    """Eigen-decomposition of A with its modes.

    Attributes
    ----------
    eigenvalues : ndarray of complex
    right, left : ndarray
        Columns are right / left eigenvectors with ``left[:, i]^H right[:, i] = 1``.
    participation : ndarray
        ``participation[k, i]``: state k in mode i, largest per mode = 1.
    modes : list of Mode
        One entry per eigenvalue with Im >= 0 (conjugates are implied).
    state_names : list of str
    """

    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray
    participation: np.ndarray
    modes: list[Mode]
    state_names: list[str]

    def inter_area_modes(self) -> list[Mode]:
        """Inter-area modes, lowest frequency first."""
        return sorted((m for m in self.modes if m.inter_area), key=lambda m: m.freq_hz)

    def speed_shape(self, mode: Mode, speed_states: dict[str, int]) -> dict[str, complex]:
        """Speed mode shape of a mode: machine name -> complex component, largest = 1."""
        vec = self.right[:, mode.index]
        comp = {name: vec[k] for name, k in speed_states.items()}
        ref = max(comp.values(), key=abs)
        return {name: c / ref for name, c in comp.items()}


def eigen_decomposition(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues, right and left eigenvectors with ``w_i^H v_i = 1``.

    Raises
    ------
    ValueError
        If A has a defective (non-diagonalizable) eigenvalue, in which case
        residues and participation factors are not defined; the check is the
        conditioning of the eigenvector matrix.
    """
    lam, w, v = sla.eig(a, left=True, right=True)
    scale = np.einsum("ij,ij->j", np.conj(w), v)  # w_i^H v_i
    if np.any(np.abs(scale) < 1e-12 * np.linalg.norm(w, axis=0) * np.linalg.norm(v, axis=0)):
        raise ValueError("A has a (nearly) defective eigenvalue: left and right eigenvectors are orthogonal")
    w = w / np.conj(scale)
    return lam, v, w


def participation_factors(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """|v_ki conj(w_ki)|, each column scaled to a maximum of 1."""
    p = np.abs(v * np.conj(w))
    return p / np.maximum(p.max(axis=0, keepdims=True), 1e-300)


def modal_analysis(a: np.ndarray, state_names: list[str], *,
                   speed_states: dict[str, int] | None = None,
                   machine_area: dict[str, str] | None = None,
                   mechanical_states: list[int] | None = None,
                   band_hz: tuple[float, float] = INTER_AREA_BAND_HZ,
                   threshold: float = SHAPE_THRESHOLD,
                   mech_share_min: float = MECH_SHARE_MIN) -> ModalAnalysis:
    """Eigen-analysis of A with participation factors and inter-area classification.

    Parameters
    ----------
    a : ndarray (n, n)
        State matrix.
    state_names : list of str
        Name of each state (for dominant-state reports).
    speed_states : dict, optional
        Machine name -> index of its rotor-speed state. Needed to classify
        inter-area modes.
    machine_area : dict, optional
        Machine name -> area name.
    mechanical_states : list of int, optional
        Indices of the rotor angle and speed states; if given, a mode must
        have at least ``mech_share_min`` of its participation there to be
        classified as inter-area.
    band_hz : (float, float)
        Frequency band of inter-area candidates.
    threshold : float
        Relative speed-shape magnitude for a machine to count in a group.
    mech_share_min : float
        See ``mechanical_states``.

    Returns
    -------
    ModalAnalysis
    """
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] != len(state_names):
        raise ValueError(f"A is {a.shape}, with {len(state_names)} state names")
    if not np.all(np.isfinite(a)):
        raise ValueError("A has non-finite entries")
    lam, v, w = eigen_decomposition(a)
    part = participation_factors(v, w)
    modes = []
    for i in range(len(lam)):
        if lam[i].imag < 0:
            continue
        m = Mode(index=int(i), eigenvalue=complex(lam[i]), damping_ratio=damping_ratio(lam[i]),
                 freq_hz=frequency_hz(lam[i]))
        top = np.argsort(part[:, i])[::-1][:4]
        m.dominant_states = [state_names[k] for k in top if part[k, i] > 0.2]
        if mechanical_states is not None:
            raw = np.abs(v[:, i] * np.conj(w[:, i]))
            m.mech_share = float(raw[list(mechanical_states)].sum() / max(raw.sum(), 1e-300))
        if speed_states and machine_area and band_hz[0] <= m.freq_hz <= band_hz[1]:
            _classify(m, v[:, i], speed_states, machine_area, threshold)
            if m.inter_area and m.mech_share is not None and m.mech_share < mech_share_min:
                m.inter_area = False
                m.description = (f"non-electromechanical ({m.mech_share:.0%} in angles and speeds), "
                                 f"speed shape {m.description}")
        modes.append(m)
    modes.sort(key=lambda m: (m.freq_hz, m.eigenvalue.real))
    return ModalAnalysis(eigenvalues=lam, right=v, left=w, participation=part, modes=modes,
                         state_names=list(state_names))


def _classify(mode: Mode, vec: np.ndarray, speed_states: dict[str, int],
              machine_area: dict[str, str], threshold: float) -> None:
    comp = {name: vec[k] for name, k in speed_states.items()}
    ref = max(comp.values(), key=abs)
    if abs(ref) == 0.0:
        return
    rot = {name: c / ref for name, c in comp.items()}  # largest component = 1
    big = {name: c for name, c in rot.items() if abs(c) >= threshold}
    pos = [n for n, c in big.items() if c.real >= 0]
    neg = [n for n, c in big.items() if c.real < 0]
    mode.groups = (pos, neg)
    if not pos or not neg:
        mode.description = "non-swing (speed shape of one sign)"
        return
    areas_pos = _ordered_areas(pos, rot, machine_area)
    areas_neg = _ordered_areas(neg, rot, machine_area)
    if set(areas_pos) & set(areas_neg) and len(set(areas_pos) | set(areas_neg)) == 1:
        mode.description = f"local, within {areas_pos[0]}"
        return
    # Name each side by its areas, in order of swing amplitude; an area on
    # both sides is listed where its larger component is.
    left = [a for a in areas_pos if a not in areas_neg or _area_weight(a, pos, rot, machine_area)
            >= _area_weight(a, neg, rot, machine_area)]
    right = [a for a in areas_neg if a not in left]
    if not left or not right:
        mode.description = f"local, within {', '.join(areas_pos)}"
        return
    mode.inter_area = True
    mode.description = f"{' + '.join(left)} vs {' + '.join(right)}"


def _area_weight(area: str, group: list[str], rot: dict, machine_area: dict) -> float:
    return sum(abs(rot[n]) for n in group if machine_area[n] == area)


def _ordered_areas(group: list[str], rot: dict, machine_area: dict) -> list[str]:
    weights: dict[str, float] = {}
    for n in group:
        weights[machine_area[n]] = weights.get(machine_area[n], 0.0) + abs(rot[n])
    return sorted(weights, key=lambda a: -weights[a])
