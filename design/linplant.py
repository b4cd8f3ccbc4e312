"""The linear plant for evaluation: every operating point of the paper's Tables V-VII.

:func:`interarea.design.analysis.linear_plant` covers the design's base case.
Two operating points of the robustness tables need more, and this module
supplies it without a second copy of the equations (it still linearizes the
plant FMU through Model Exchange, :func:`~interarea.design.linearize.linearize_fmu`):

* **Step check with zero blocks.** With constant-current or constant-power
  loads the FMU solves its load buses by a chord-Newton iteration (converged
  to 1e-12 pu), so a Jacobian block that is zero in the model -- ``D``: the
  supplementary inputs reach no output directly -- comes out as rounding
  noise of ~1e-8, and a check relative to that block's own largest entry
  fails (noise against noise). Here each block of the Jacobians at h and h/2
  must agree to ``STEP_CHECK_TOL`` relative to its largest entry, unless the
  block is below ``ZERO_BLOCK`` (absolute) at both steps, which is zero.
* **Angle reference with the induction motor.** The motor's internal EMF
  (``motor.E_re``, ``motor.E_im``) lives in the network's synchronous frame,
  so a common shift ``eps`` of every rotor angle leaves the equations
  unchanged only together with the rotation ``dE = j E eps`` of that EMF. The
  exact symmetry vector ``s`` (ones on the rotor angles, ``(-E_im, E_re)`` on
  the motor) is checked (``A s = 0``, ``C s = 0``) and removed: the new
  states are ``z_k = x_k - s_k x_ref`` for every state but the reference
  angle (G13's). Without the motor this is exactly
  :func:`~interarea.design.linearize.relative_angle_model`.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from interarea.errors import UserError

from .linearize import REL_STEP, STEP_CHECK_TOL, LinearModel, linearize_fmu

#: A Jacobian block whose entries stay below this (absolute) at both steps is zero.
ZERO_BLOCK = 1e-6
#: Largest |A s| / max|A| (and likewise for C) accepted for the common-rotation symmetry.
SYMMETRY_TOL = 1e-6


def linearize_checked(fmu_path, outputs: list[str], rel_step: float = REL_STEP) -> LinearModel:
    """Linearize the FMU at h and h/2 and check the agreement block by block.

    Parameters
    ----------
    fmu_path : path
    outputs : list of str
    rel_step : float

    Returns
    -------
    LinearModel
        The h/2 Jacobians (absolute angles), ``step_check`` filled in.

    Raises
    ------
    UserError
        A non-zero block that changes by more than ``STEP_CHECK_TOL`` under halving.
    """
    full = linearize_fmu(fmu_path, outputs, check=False, rel_step=rel_step)
    half = linearize_fmu(fmu_path, outputs, check=False, rel_step=rel_step / 2)
    check, bad = {}, {}
    for name in "abcd":
        x, y = getattr(full, name), getattr(half, name)
        top = float(np.max(np.abs(y))) if y.size else 0.0
        if y.size == 0 or max(top, float(np.max(np.abs(x)))) < ZERO_BLOCK:
            check[name.upper()] = 0.0
            continue
        check[name.upper()] = rel = float(np.max(np.abs(x - y)) / top)
        if rel > STEP_CHECK_TOL:
            bad[name.upper()] = rel
    if bad:
        raise UserError(f"linearization did not converge under step halving: relative change "
                        f"{ {k: float(f'{v:.3g}') for k, v in bad.items()} } above {STEP_CHECK_TOL:g}")
    return replace(half, step_check=check,
                   notes=half.notes + [f"step check: blocks below {ZERO_BLOCK:g} taken as zero"])


def common_rotation(lin: LinearModel, angle_pattern: str = r"G\d+\.delta_abs") -> np.ndarray:
    """The state direction of a common rotation of every angle (motor EMF included)."""
    s = np.zeros(lin.n_states)
    for k, n in enumerate(lin.state_names):
        if re.fullmatch(angle_pattern, n):
            s[k] = 1.0
    names = lin.state_names
    if "motor.E_re" in names and "motor.E_im" in names:
        i, j = names.index("motor.E_re"), names.index("motor.E_im")
        s[i], s[j] = -lin.x0[j], lin.x0[i]  # d(E_re + j E_im) = j (E_re + j E_im) eps
    return s


def relative_angles(lin: LinearModel, reference: str = "G13") -> LinearModel:
    """Remove the common-rotation zero mode (see the module docstring).

    Parameters
    ----------
    lin : LinearModel
        In the FMU's absolute angles.
    reference : str
        Machine whose angle state is dropped.

    Raises
    ------
    UserError
        If the model is not invariant under the common rotation.
    """
    ref = f"{reference}.delta_abs"
    if ref not in lin.state_names:
        raise UserError(f"no angle state {ref} for the reference machine")
    s = common_rotation(lin)
    leak = max(np.max(np.abs(lin.a @ s)) / max(np.max(np.abs(lin.a)), 1.0),
               np.max(np.abs(lin.c @ s)) / max(np.max(np.abs(lin.c)), 1.0) if lin.c.size else 0.0)
    if leak > SYMMETRY_TOL:
        raise UserError(f"the model depends on the absolute rotor angle (relative residue {leak:.1e}); "
                        f"cannot remove the angle reference")
    n = lin.n_states
    r = lin.state_names.index(ref)
    keep = [k for k in range(n) if k != r]
    # x = T z + s x_r  with T = I[:, keep];  z = S x,  S = (I - s e_r^T)[keep, :].
    t = np.eye(n)[:, keep]
    proj = np.eye(n)
    proj[:, r] -= s
    sel = proj[keep, :]
    names = [re.sub(r"\.delta_abs$", f".delta_rel_{reference}", lin.state_names[k]) for k in keep]
    return replace(lin, a=sel @ lin.a @ t, b=sel @ lin.b, c=lin.c @ t, state_names=names, x0=sel @ lin.x0,
                   notes=lin.notes + [f"common rotation removed, angles relative to {reference} "
                                      f"(residue {leak:.1e})"])


def plant_model(op, outputs: list[str]) -> LinearModel:
    """Linear model of the plant FMU at ``op`` in relative angles, for any operating point.

    Parameters
    ----------
    op : PowerFlowResult
    outputs : list of str
        FMU outputs for C and D (the controllers' signals, the tie flows ...).
    """
    from interarea.plant_fmu.builder import build_fmu

    with tempfile.TemporaryDirectory(prefix="interarea-eval-") as tmp:
        fmu = build_fmu(op, Path(tmp) / "plant.fmu")
        lin = linearize_checked(fmu, outputs)
    return relative_angles(lin)
