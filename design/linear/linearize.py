"""Linearization of the plant FMU through its Model Exchange interface.

The design package never keeps a second copy of the plant's equations: A, B,
C, D come from the FMU itself, by central differences around the operating
point the FMU initializes to::

    A[:, j] = (f(x + h_j e_j, u) - f(x - h_j e_j, u)) / (2 h_j)
    C[:, j] = (g(x + h_j e_j, u) - g(x - h_j e_j, u)) / (2 h_j)

and likewise B, D for the inputs. Steps are scaled per state,
``h_j = rel_step * max(|x_j|, nominal_j)``. The FMU state is saved once with
``fmi2GetFMUstate`` and restored with ``fmi2SetFMUstate`` after every
perturbation, so no re-instantiation is needed. The derivative is checked by
step halving: the Jacobians at h and h/2 must agree to ``STEP_CHECK_TOL``
relative to the largest entry of each block, or the linearization says so. A
block below ``ZERO_BLOCK`` (absolute) at both steps is zero: with constant-
current or constant-power loads the FMU solves its load buses by a converged
iteration (1e-12 pu), so a block that is zero in the model -- ``D``, the
supplementary inputs reach no output directly -- comes out as rounding noise
of ~1e-8, and comparing noise with noise says nothing.

Angle reference: the machine rotor angles enter the equations only as
differences, so a common rotation of the whole system is an exact zero
eigenvalue. :func:`relative_angle_model` removes it explicitly: the reference
machine's angle state is dropped and the other angles become angles relative
to it. With the induction-motor load the rotation also turns the motor's
internal EMF (``motor.E_re``, ``motor.E_im``, in the network's synchronous
frame): ``dE = j E eps``, and :func:`common_rotation` includes it.
"""

# control: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from interarea.core.errors import UserError
from interarea.plant_fmu.instance import FmuInstance

#: Central-difference step, relative to max(|x|, nominal).
REL_STEP = 1e-5
#: Relative agreement required between the Jacobians at h and h/2.
STEP_CHECK_TOL = 1e-5
#: A Jacobian block whose entries stay below this (absolute) at both steps is zero.
ZERO_BLOCK = 1e-6
#: Largest |A s| / max|A| (and likewise for C) accepted for the common-rotation symmetry s.
SYMMETRY_TOL = 1e-6

DEVICE_INPUTS = ("csc.u_ss", "svc.u_ss", "cps.u_ss")


@dataclass
class LinearModel:
    """dx/dt = A x + B u, y = C x + D u around an operating point (deviations).

    Attributes
    ----------
    a, b, c, d : ndarray
    state_names, input_names, output_names : list of str
    x0, u0, y0 : ndarray
        The operating point.
    step_check : dict
        Largest relative difference between the Jacobians at h and h/2, per block.
    notes : list of str
        How the model was made (reference machine, steps, ...).
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    state_names: list[str]
    input_names: list[str]
    output_names: list[str]
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    step_check: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def n_states(self) -> int:
        return self.a.shape[0]

    def state_space(self, inputs: list[str] | None = None, outputs: list[str] | None = None):
        """python-control StateSpace for chosen inputs and outputs (all by default)."""
        import control

        ii = [self.input_names.index(n) for n in (inputs or self.input_names)]
        oo = [self.output_names.index(n) for n in (outputs or self.output_names)]
        return control.ss(self.a, self.b[:, ii], self.c[oo, :], self.d[np.ix_(oo, ii)])

    def mechanical_states(self) -> list[int]:
        """Indices of the rotor angle and speed states (``G<k>.delta*``, ``G<k>.omega``)."""
        return [k for k, n in enumerate(self.state_names)
                if re.fullmatch(r"G\d+\.(delta\w*|omega)", n)]

    def speed_states(self) -> dict[str, int]:
        """Machine name -> index of its rotor-speed state (states named ``G<k>.omega``)."""
        out = {}
        for k, n in enumerate(self.state_names):
            m = re.fullmatch(r"(G\d+)\.omega", n)
            if m:
                out[m.group(1)] = k
        return out


def _open_model_exchange(fmu_path: Path, start_values: dict | None = None) -> FmuInstance:
    """A Model Exchange instance in continuous-time mode at t = 0, ``start_values`` set at initialization."""
    inst = FmuInstance(fmu_path, "me", "linearize")
    try:
        inst.initialize(start_values)
        inst.enter_continuous_time_mode(0.0)
    except UserError:
        inst.close()
        raise
    return inst


def linearize_fmu(fmu_path: str | Path, outputs: list[str], inputs: list[str] = DEVICE_INPUTS, *,
                  start_values: dict | None = None, rel_step: float = REL_STEP,
                  check: bool = True) -> LinearModel:
    """Linearize an FMU (Model Exchange) at its initial operating point.

    Parameters
    ----------
    fmu_path : path
        The plant FMU (its resources hold the operating point).
    outputs : list of str
        Output variable names (e.g. ``line_50_51.P``).
    inputs : list of str
        Real input variable names; default the three supplementary inputs.
    start_values : dict, optional
        Parameters or inputs to set during initialization.
    rel_step : float
        Central-difference step relative to max(|x_j|, nominal_j).
    check : bool
        Step-halving check: repeat at h/2 and require agreement to
        ``STEP_CHECK_TOL``; raises if the derivatives are not converged.

    Returns
    -------
    LinearModel
        In the FMU's own (absolute-angle) states; see :func:`relative_angle_model`.

    Raises
    ------
    UserError
        Unknown variable names, or Jacobians that do not converge under step halving.
    """
    inst = _open_model_exchange(Path(fmu_path), start_values)
    try:
        out_vr = [inst.vr(n) for n in outputs]
        in_vr = [inst.vr(n) for n in inputs]
        nx = inst.n_states
        x0 = inst.states()
        u0 = inst.get_reals(in_vr)
        f0 = inst.derivatives()
        y0 = inst.get_reals(out_vr)
        saved = inst.fmu.getFMUstate()
        scale = np.maximum(np.abs(x0), np.abs(inst.nominals()))
        scale_u = np.maximum(np.abs(u0), 1.0)

        def jacobians(step):
            a = np.empty((nx, nx))
            c = np.empty((len(outputs), nx))
            for j in range(nx):
                h = step * scale[j]
                cols = []
                for sign in (+1.0, -1.0):
                    inst.fmu.setFMUstate(saved)
                    xp = x0.copy()
                    xp[j] += sign * h
                    inst.set_states(xp)
                    cols.append((inst.derivatives(), inst.get_reals(out_vr)))
                a[:, j] = (cols[0][0] - cols[1][0]) / (2 * h)
                c[:, j] = (cols[0][1] - cols[1][1]) / (2 * h)
            b = np.empty((nx, len(inputs)))
            d = np.empty((len(outputs), len(inputs)))
            for j, vr in enumerate(in_vr):
                h = step * scale_u[j]
                cols = []
                for sign in (+1.0, -1.0):
                    inst.fmu.setFMUstate(saved)
                    inst.fmu.setReal([vr], [u0[j] + sign * h])
                    cols.append((inst.derivatives(), inst.get_reals(out_vr)))
                b[:, j] = (cols[0][0] - cols[1][0]) / (2 * h)
                d[:, j] = (cols[0][1] - cols[1][1]) / (2 * h)
            inst.fmu.setFMUstate(saved)
            return a, b, c, d

        a, b, c, d = jacobians(rel_step)
        step_check = {}
        if check:
            halves = jacobians(rel_step / 2)
            for name, full, half in zip("ABCD", (a, b, c, d), halves):
                top = float(np.max(np.abs(half))) if half.size else 0.0
                if half.size == 0 or max(top, float(np.max(np.abs(full)))) < ZERO_BLOCK:
                    step_check[name] = 0.0
                    continue
                step_check[name] = float(np.max(np.abs(full - half)) / top)
            a, b, c, d = halves
            bad = {k: v for k, v in step_check.items() if v > STEP_CHECK_TOL}
            if bad:
                raise UserError(f"linearization did not converge under step halving: relative "
                                f"change {bad} above {STEP_CHECK_TOL:g} (step {rel_step:g})")
        inst.fmu.freeFMUstate(saved)
        notes = [f"central differences, h = {rel_step / (2 if check else 1):g} * max(|x|, nominal)",
                 f"largest derivative at the operating point {np.max(np.abs(f0)):.1e}"]
        return LinearModel(a=a, b=b, c=c, d=d, state_names=inst.state_names,
                           input_names=list(inputs), output_names=list(outputs),
                           x0=x0, u0=u0, y0=y0, step_check=step_check, notes=notes)
    finally:
        inst.close()


def common_rotation(lin: LinearModel, angle_pattern: str = r"G\d+\.delta_abs") -> np.ndarray:
    """The state direction of a common rotation of the whole system.

    Ones on the rotor angles; with the induction motor, ``(-E_im, E_re)`` on
    its internal EMF, since ``d(E_re + j E_im) = j (E_re + j E_im) eps``.

    Parameters
    ----------
    lin : LinearModel
        In the FMU's absolute angles.
    angle_pattern : str
        Regular expression matching the angle states.
    """
    s = np.zeros(lin.n_states)
    for k, n in enumerate(lin.state_names):
        if re.fullmatch(angle_pattern, n):
            s[k] = 1.0
    names = lin.state_names
    if "motor.E_re" in names and "motor.E_im" in names:
        i, j = names.index("motor.E_re"), names.index("motor.E_im")
        s[i], s[j] = -lin.x0[j], lin.x0[i]
    return s


#: A relative angle state of :func:`relative_angle_model`: ``G<k>.delta_rel_<reference>``.
_REL_ANGLE = re.compile(r"(G\d+)\.delta_rel_(G\d+)")


def relative_angle_model(lin: LinearModel, reference: str = "G13") -> LinearModel:
    """Remove the common-rotation zero mode: angles relative to one machine.

    With ``s`` the common-rotation direction (:func:`common_rotation`) and
    ``r`` the reference machine's angle state, the new states are
    ``z_k = x_k - s_k x_r`` for every k but r: angles relative to the
    reference (and, with the motor, its EMF in the reference's frame). With
    ``x = T z + s x_r`` (``T`` = identity without column r) and ``z = S x``
    (``S = (I - s e_r^T)`` without row r), ``A_r = S A T``, ``B_r = S B``,
    ``C_r = C T``. This is exact because the rotation changes neither the
    derivatives nor the outputs (``A s = 0``, ``C s = 0``); the function
    checks that property and says so if it does not hold.

    Parameters
    ----------
    lin : LinearModel
        In the FMU's absolute angles.
    reference : str
        Reference machine name (G13, the NYPS swing machine, by default).

    Raises
    ------
    UserError
        No angle state for the reference, or a model that is not invariant
        under the common rotation.
    """
    ref = f"{reference}.delta_abs"
    if ref not in lin.state_names:
        raise UserError(f"no angle state for reference machine {reference}")
    s = common_rotation(lin)
    leak = max(np.max(np.abs(lin.a @ s)) / max(np.max(np.abs(lin.a)), 1.0),
               np.max(np.abs(lin.c @ s)) / max(np.max(np.abs(lin.c)), 1.0) if lin.c.size else 0.0)
    if leak > SYMMETRY_TOL:
        raise UserError(f"the model depends on the absolute rotor angle (relative residue {leak:.1e}); "
                        f"cannot remove the angle reference")
    n = lin.n_states
    r = lin.state_names.index(ref)
    keep = [k for k in range(n) if k != r]
    t = np.eye(n)[:, keep]
    proj = np.eye(n)
    proj[:, r] -= s
    sel = proj[keep, :]
    names = [re.sub(r"\.delta_abs$", f".delta_rel_{reference}", lin.state_names[k]) for k in keep]
    return replace(lin, a=sel @ lin.a @ t, b=sel @ lin.b, c=lin.c @ t, state_names=names, x0=sel @ lin.x0,
                   notes=lin.notes + [f"angles relative to {reference}: its angle state removed "
                                      f"(common-rotation zero mode; residue {leak:.1e})"])


def relative_state(lin: LinearModel, read) -> np.ndarray:
    """A state of the FMU in the coordinates of a :func:`relative_angle_model`: ``z = S x``.

    Parameters
    ----------
    lin : LinearModel
        The relative-angle model (its state names say the reference).
    read : callable
        ``read(names) -> values`` of the FMU's (absolute) state variables.

    Raises
    ------
    UserError
        A model with the induction motor: its EMF's share of the common
        rotation depends on the absolute equilibrium, which the relative
        model no longer holds.
    """
    if "motor.E_re" in lin.state_names:
        raise UserError("relative_state does not handle the induction motor's EMF")
    angles = [i for i, n in enumerate(lin.state_names) if _REL_ANGLE.fullmatch(n)]
    refs = {_REL_ANGLE.fullmatch(lin.state_names[i]).group(2) for i in angles}
    if len(refs) != 1:
        raise UserError(f"not a relative-angle model (reference machines found: {sorted(refs) or 'none'})")
    ref = refs.pop()
    names = [_REL_ANGLE.sub(r"\1.delta_abs", n) for n in lin.state_names] + [f"{ref}.delta_abs"]
    x = np.asarray(read(names), dtype=float)
    z = x[:-1].copy()
    z[angles] -= x[-1]
    return z
