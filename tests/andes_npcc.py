"""ANDES as the test oracle for the dynamics of the NPCC 140-bus, 48-machine case.

The project's NPCC case (``design/grid/cases/npcc_140.toml``) is imported from
ANDES' copies of ``npcc.raw`` and ``npcc_full.dyr``; this module runs ANDES
itself on those same files and hands back what the plant FMU is compared with:

* :func:`andes_modes`: the oscillatory modes of ANDES' small-signal analysis
  (``EIG``) in a frequency band, as ``(frequency_hz, damping_ratio)``;
* :func:`andes_fault_run`: rotor angles of ANDES' time-domain simulation
  (``TDS``) of a three-phase fault, relative to the machine at the slack bus,
  keyed by the case's machine numbers;
* :func:`machine_map`: which ANDES device is which ``[[machine]]`` of the case.

It is a helper for tests (``tests/test_andes_npcc_oracle.py`` tests it), not
part of the package, and imports nothing of the project's dynamic models: only
the case loader, to name the machines as the case does.

What ANDES models, as far as a comparison needs to know (ANDES 2.0, checked in
its sources, ``andes/models``):

* machines: swing equation ``M dw/dt = tm - te - D (w - 1)`` with the torque
  ``te = psid iq - psiq id`` and the mechanical *torque* ``tm`` (no division
  by speed); stator flux without speed voltages (``Flux0``: w = 1 in the
  stator); ``d delta/dt = 2 pi fn (w - 1)``. GENROU's saturation is off in
  this data (every S10 = S12 = 0: ANDES corrects S12 to 1 and its quadratic fit
  then has B = 0). Every GENCLS has D = H (3.5 to 1000, on its 100 MVA base).
* IEEEX1 (ANDES derives it from its EXDC2): TR = 0, TB = TC = 0 for every
  exciter, so there is no sensing lag and no lead-lag (ANDES keeps their states
  with a zero time constant, i.e. algebraic); the output is ``vp`` itself (no
  speed factor); the regulator limits are VRMAX and VRMIN, fixed (ANDES
  declares them scaled by the terminal voltage, but the limit it computes stays
  at VRMAX, 4.26 while the bus voltage was 0.85 in a fault run; the C plant
  keeps them fixed too, docs/plant.md); saturation ``Se(vp) = B (vp - A)^2 /
  vp`` above A, A and B from
  (E1, SE1) = (2, 0.0016..0.0058) and (E2, SE2) = (3, 1.15..2.06): A = 1.94 to
  1.98, B = 3.1 to 5.9, active at the operating point for exciters 1, 2, 5, 6,
  9, 18 and 22. KE is 1.0 for five exciters and negative (-0.062 .. -0.02,
  self-excited) for the other 19.
* TGOV1 (on the 27 GENROU and on GENCLS machines 38 and 44): T2 = T3 = 6 s
  everywhere, so the lead-lag cancels (its state is an unobservable mode at
  -1/6 1/s); Dt = 0; T1 = 0.5 s, or 10 s on machines 9, 28, 31, 38 and 44.
* loads: constant power in the power flow; at the initialization of TDS and EIG
  ANDES turns every PQ load into a constant impedance at its solved voltage
  (``PQ`` config ``p2z = q2z = 1``, ANDES' default, kept here): the project's
  side has to use constant-impedance loads (``Case.with_load_model("ci")``,
  converted at the solved voltage) for the comparison.
* the network: ANDES adds 1e-8 to every series r and x
  (``tests/test_psse_import.py``).

ANDES is imported inside the functions (about a second); its first use
generates code under ``~/.andes``. Its log is held at ERROR while it runs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from interarea.design.grid.case import load_case
from interarea.design.grid.psse import NPCC_CASE, npcc_files
from interarea.design.grid.psse import quiet_andes as _quiet_andes


@dataclass(frozen=True)
class OracleGrid:
    """Which PSS/E pair ANDES reads and which case file names its machines (default: NPCC).

    ``files`` returns the (RAW, DYR) paths when called (ANDES' own copies need andes installed).
    The functions below take ``grid=`` for another pair imported the same way, e.g. the IEEE
    39-bus classical-machine files (tests/test_ieee39_classical.py); what the docstrings say of
    NPCC's data holds for NPCC only.
    """

    files: Callable[[], tuple[Path, Path]]
    case: Path


NPCC = OracleGrid(files=npcc_files, case=NPCC_CASE)

#: ANDES' power-flow tolerance here (its default, 1e-6, is coarser than the project's comparison).
PFLOW_TOL = 1e-12
#: The TDS step: ANDES' own angles change by 0.04 deg when it is halved (recommended fault).
TDS_STEP = 1 / 120
#: TDS Newton tolerance on the largest correction. ANDES' default, 1e-4, leaves up to 0.8 deg of
#: iteration noise in a fault near the exciter-limited New England machines (bus 13).
TDS_TOL = 1e-6
#: A mode is electromechanical when rotor angles and speeds hold at least this share of its
#: participation (the same test as design/linear/modal.py's MECH_SHARE_MIN).
MECH_SHARE_MIN = 0.5


class OracleFault(NamedTuple):
    """A fault for :func:`andes_fault_run` (``andes_fault_run(*NPCC_TEST_FAULT)``)."""

    bus: int
    t_on: float
    t_clear: float


#: The fault proposed for the FMU-against-ANDES test: bolted (xf = 1e-4 pu) at bus 85 (Lambton
#: 220 kV, the high side of machine 31, 1900 MVA GENROU without exciter), cleared after 0.1 s.
#: Largest swing 45.7 deg (machine 31), 16 machines swing by more than 10 deg; no IEEEX1 regulator
#: comes within 0.3 pu of its limit and no TGOV1 valve reaches one (the closest, machine 22's,
#: stays 0.04 pu below VMAX); exciters 6, 7 and 24 cross their saturation knee. The critical
#: clearing time is between 0.14 and 0.15 s.
NPCC_TEST_FAULT = OracleFault(bus=85, t_on=0.1, t_clear=0.2)


class MachineKey(NamedTuple):
    """A case ``[[machine]]`` row as the ANDES device it corresponds to."""

    machine: int     # the case's machine number (the generator's place in the RAW file)
    bus: int
    id: str          # PSS/E machine id
    model: str       # the case's model name: "genrou" or "gencls"


class AndesMode(NamedTuple):
    """One oscillatory eigenvalue of ANDES' EIG (the one with positive imaginary part)."""

    frequency_hz: float     # Im(lambda) / 2 pi (damped frequency)
    damping_ratio: float    # -Re(lambda) / |lambda|
    eigenvalue: complex
    mech_share: float       # participation share of all rotor angle and speed states
    machine: int            # the case machine whose angle and speed participate most


@dataclass
class AndesEig:
    """ANDES' small-signal model: its reduced state matrix and what was folded out.

    Attributes
    ----------
    a : ndarray (n, n)
        ``EIG.As``: ``T^-1 (fx - fy gy^-1 gx)``, every algebraic variable eliminated.
    state_names : list of str
        ANDES' names of the n states of ``a`` (``"delta GENROU 22"``, ...).
    eigenvalues : ndarray of complex
        ANDES' ``EIG.mu`` (the eigenvalues of ``a``).
    n_dae_states : int
        States of ANDES' DAE before EIG folds those with a zero time constant.
    folded : list of str
        Those states, treated as algebraic (here IEEEX1's ``LS_y``, TR = 0, and ``LL_x``, TB = 0).
    rotor_states : dict
        Case machine number -> (index of its angle, index of its speed) in ``a``.
    """

    a: np.ndarray
    state_names: list[str]
    eigenvalues: np.ndarray
    n_dae_states: int
    folded: list[str]
    rotor_states: dict[int, tuple[int, int]]




def load_npcc(*, faults: Sequence[dict] = (), genrou_saturation: tuple[float, float] | None = None,
              grid: OracleGrid = NPCC):
    """ANDES' system of the grid's RAW + DYR (default npcc.raw + npcc_full.dyr), set up, its power
    flow solved to 1e-12.

    ANDES' defaults are kept (``default_config=True``: no user ``andes.rc`` applies). In
    particular the PQ loads are constant power in the power flow and become constant impedances
    at the solved voltage when TDS or EIG initializes (``PQ`` config ``p2z = q2z = 1``): the
    project's side of a comparison uses constant-impedance loads converted at the solved voltage
    (``Case.with_load_model("ci")``).

    Parameters
    ----------
    faults : sequence of dict
        ``Fault`` devices to add before set-up (ANDES cannot add devices afterwards), each
        ``{"bus", "tf", "tc", "xf", "rf"}`` in ANDES' names (times s, impedances pu on 100 MVA).
    genrou_saturation : (S10, S12), optional
        Give every GENROU this saturation instead of the data's none (a variant that exercises
        the saturation terms; ANDES fits its quadratic ``Se = B (psi - A)^2 / psi`` to the pair).
    grid : OracleGrid
        The files to read (default NPCC's).

    Returns
    -------
    andes.system.System
        ``PFlow.converged`` is True.

    Raises
    ------
    RuntimeError
        If ANDES cannot set the system up, or its power flow does not converge.
    """
    import andes

    raw, dyr = grid.files()
    with _quiet_andes() as said:
        ss = andes.load(str(raw), addfile=str(dyr), no_output=True, default_config=True, setup=False)
        for k, fault in enumerate(faults):
            ss.add("Fault", {"idx": f"oracle_fault_{k + 1}", **fault})
        if genrou_saturation is not None:
            s10, s12 = (float(v) for v in genrou_saturation)
            n = len(ss.GENROU.S10.v)        # before set-up a parameter's values are a list
            ss.GENROU.S10.v[:] = [s10] * n
            ss.GENROU.S12.v[:] = [s12] * n
        if ss.setup() is False:
            raise RuntimeError(f"ANDES could not set up {Path(raw).name} + {Path(dyr).name}: {said.why()}")
        # What the docstring promises; ANDES' default, but a comparison rests on it.
        if (ss.PQ.config.p2z, ss.PQ.config.q2z) != (1.0, 1.0):
            raise RuntimeError(f"ANDES' PQ loads are not converted to constant impedance "
                               f"(p2z = {ss.PQ.config.p2z}, q2z = {ss.PQ.config.q2z})")
        ss.PFlow.config.tol = PFLOW_TOL
        ss.PFlow.config.max_iter = 50
        ss.PFlow.run()
    if not ss.PFlow.converged:
        raise RuntimeError(f"ANDES' power flow of {Path(raw).name} did not converge")
    return ss


def _machine_id(value) -> str:
    """A PSS/E machine id as text: ANDES reads ``'1 '`` (RAW) as the number 1 (or 1.0)."""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    return str(value).strip()


def machine_map(system, grid: OracleGrid = NPCC) -> dict[str, MachineKey]:
    """ANDES' synchronous machines (GENROU and GENCLS devices) -> the case's ``[[machine]]`` rows.

    A machine device names its generator (``gen``, a PV or Slack device); the generator's
    ``bus`` and ``subidx`` (the RAW's machine id) are the case row's ``bus`` and ``id``.

    Parameters
    ----------
    system : andes.system.System
        From :func:`load_npcc`.

    Returns
    -------
    dict
        ANDES device idx (``"GENROU_22"``) -> :class:`MachineKey`; one entry per case machine.

    Raises
    ------
    ValueError
        If the map is not one-to-one onto the case's machines, or a model disagrees.
    """
    gens = {}
    for mdl in (system.PV, system.Slack):
        for idx, bus, sub in zip(mdl.idx.v, mdl.bus.v, mdl.subidx.v):
            gens[idx] = (int(bus), _machine_id(sub))
    rows = {(int(m["bus"]), str(m["id"])): m for m in load_case(grid.case).machines}
    out = {}
    for mdl in _syngen_models(system):
        for idx, gen in zip(mdl.idx.v, mdl.gen.v):
            where = gens.get(gen)
            if where not in rows:
                raise ValueError(f"ANDES {idx}: generator {gen} at {where} is no machine of the case")
            row = rows[where]
            if row["model"] != mdl.class_name.lower():
                raise ValueError(f"ANDES {idx} is a {mdl.class_name}, case machine {row['machine']} "
                                 f"a {row['model']}")
            out[str(idx)] = MachineKey(int(row["machine"]), where[0], where[1], row["model"])
    numbers = [k.machine for k in out.values()]
    if len(set(numbers)) != len(numbers) or set(numbers) != {int(m["machine"]) for m in rows.values()}:
        raise ValueError(f"ANDES' {len(out)} machines do not map one-to-one onto the case's {len(rows)}")
    return out


def _syngen_models(system) -> list:
    """The machine models with devices; any but GENROU and GENCLS would be outside the comparison."""
    models = [m for m in system.SynGen.models.values() if m.n]
    other = sorted(m.class_name for m in models if m.class_name not in ("GENROU", "GENCLS"))
    if other:
        raise ValueError(f"ANDES has machine models the case cannot hold: {other}")
    return models


def reference_machine(system, grid: OracleGrid = NPCC) -> int:
    """The case machine number of the machine at the slack bus (78): machine 27, a GENCLS of
    H = 1000 s on 100 MVA, the reference of :func:`andes_fault_run`'s angles."""
    (slack_bus,) = [int(b) for b in system.Slack.bus.v]
    at_slack = [k.machine for k in machine_map(system, grid).values() if k.bus == slack_bus]
    if len(at_slack) != 1:
        raise ValueError(f"{len(at_slack)} machines at the slack bus {slack_bus}")
    return at_slack[0]


def andes_eig(system=None, grid: OracleGrid = NPCC) -> AndesEig:
    """Run ANDES' EIG and return its state matrix.

    How ANDES forms it (``andes/routines/eig.py``): EIG first initializes TDS (the loads become
    impedances) and takes one integration step at the equilibrium, then linearizes the DAE
    ``T x' = f(x, y), 0 = g(x, y)`` into ``As = T^-1 (fx - fy gy^-1 gx)``: every algebraic
    variable is eliminated, and states with a zero time constant are folded into the algebraic
    part first. Of ANDES' 382 states the 48 of IEEEX1's sensing lag (TR = 0) and lead-lag
    (TB = 0) are folded, leaving 334: per GENROU delta, omega, e1q, e1d, e2d, e2q (27 x 6); per
    GENCLS delta, omega (21 x 2); per IEEEX1 vp, LA_y, W_x (24 x 3); per TGOV1 LAG_y, LL_x
    (29 x 2). No state is dropped: every rotor angle is absolute, so a common rotation is an
    exact zero eigenvalue (ANDES: 2e-14); there is no zero speed mode (29 governors and the
    GENCLS damping hold the frequency). Also outside any band: a real eigenvalue of +0.0112 1/s
    (the two exciters at bus 23, machines 3 and 4, KE = -0.05, drifting against each other, a
    89 s time constant) and 29 at exactly -1/6 (TGOV1's cancelled lead-lag).

    Parameters
    ----------
    system : andes.system.System, optional
        From :func:`load_npcc` (not yet simulated); default a fresh one.
    grid : OracleGrid
        The files and case the system is of (default NPCC).
    """
    ss = system if system is not None else load_npcc(grid=grid)
    with _quiet_andes() as said:
        if not ss.EIG.run():
            raise RuntimeError(f"ANDES' EIG failed: {said.why()}")
    names = [str(n) for n in ss.EIG.x_name]
    pos = {n: k for k, n in enumerate(names)}
    dae_names = [str(n) for n in ss.dae.x_name]
    keys = machine_map(ss, grid)
    rotor = {}
    for mdl in _syngen_models(ss):
        for k, idx in enumerate(mdl.idx.v):
            rotor[keys[str(idx)].machine] = (pos[dae_names[mdl.delta.a[k]]], pos[dae_names[mdl.omega.a[k]]])
    return AndesEig(a=np.array(ss.EIG.As, dtype=float), state_names=names,
                    eigenvalues=np.asarray(ss.EIG.mu, dtype=complex), n_dae_states=int(ss.dae.n),
                    folded=[dae_names[i] for i in ss.EIG.zstate_idx], rotor_states=rotor)


def andes_mode_table(fmin: float = 0.1, fmax: float = 2.0, *, eig: AndesEig | None = None) -> list[AndesMode]:
    """The oscillatory modes of ANDES' EIG between fmin and fmax Hz, lowest frequency first.

    One entry per conjugate pair (the eigenvalue with Im > 0). In 0.1-2 Hz there are 61: 38
    electromechanical (``mech_share`` 0.74 to 0.995) and 23 of the exciters and rotor fluxes
    (``mech_share`` at most 0.08), among them three nearly critically damped pairs at 0.27-0.32
    Hz (damping 0.999: almost a double real root, whose frequency moves a lot for a small change
    of the model -- match those with care, or leave them out with ``electromechanical=True`` in
    :func:`andes_modes`).

    Participation is ``|v_k w_k|`` (right and left eigenvector entries, ``w^T v = 1``); a mode's
    ``mech_share`` is the sum over every rotor angle and speed state over the sum over all states,
    and ``machine`` the case machine whose angle and speed hold the most.

    Parameters
    ----------
    fmin, fmax : float
        Band, Hz (inclusive).
    eig : AndesEig, optional
        From :func:`andes_eig`; default a fresh run.
    """
    eig = eig if eig is not None else andes_eig()
    lam, v = np.linalg.eig(eig.a)
    w = np.linalg.inv(v)      # rows: left eigenvectors with w_i v_i = 1
    machines = sorted(eig.rotor_states)
    rotor_idx = np.array([eig.rotor_states[m] for m in machines])   # (machines, 2)
    out = []
    for i in np.flatnonzero(lam.imag > 0):
        f = lam[i].imag / (2 * np.pi)
        if not fmin <= f <= fmax:
            continue
        p = np.abs(v[:, i] * w[i, :])
        per_machine = p[rotor_idx].sum(axis=1)
        out.append(AndesMode(frequency_hz=float(f), damping_ratio=float(-lam[i].real / abs(lam[i])),
                             eigenvalue=complex(lam[i]), mech_share=float(per_machine.sum() / p.sum()),
                             machine=machines[int(np.argmax(per_machine))]))
    return sorted(out, key=lambda m: m.frequency_hz)


def andes_modes(fmin: float = 0.1, fmax: float = 2.0, *, electromechanical: bool = False,
                eig: AndesEig | None = None) -> list[tuple[float, float]]:
    """``(frequency_hz, damping_ratio)`` of ANDES' oscillatory modes in a band, by frequency.

    See :func:`andes_mode_table` (the same modes, with participation) and :func:`andes_eig` (how
    ANDES forms its state matrix). In 0.1-2 Hz: 61 modes, 38 of them electromechanical, from
    0.2341 Hz (damping 0.180) to 1.9391 Hz; the least damped are at 1.8461 Hz (0.0254), 1.6840
    Hz (0.0265), 1.5403 Hz (0.0325), 1.2870 Hz (0.0396), 1.0687 Hz (0.0405) and 0.6575 Hz
    (0.0438); eleven are below 0.06, seven below 0.05.

    Parameters
    ----------
    fmin, fmax : float
        Band, Hz (inclusive).
    electromechanical : bool
        Only the modes with at least ``MECH_SHARE_MIN`` of their participation in rotor angles
        and speeds.
    eig : AndesEig, optional
        From :func:`andes_eig`; default a fresh run.
    """
    return [(m.frequency_hz, m.damping_ratio) for m in andes_mode_table(fmin, fmax, eig=eig)
            if not electromechanical or m.mech_share >= MECH_SHARE_MIN]


def andes_fault_run(bus: int, t_on: float, t_clear: float, t_end: float = 5.0, rf: float = 0.0,
                    xf: float = 1e-4, step: float = TDS_STEP, *, tol: float = TDS_TOL,
                    times: Sequence[float] | None = None, grid: OracleGrid = NPCC,
                    ) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """Rotor angles of ANDES' TDS of a three-phase fault, relative to the machine at the slack bus.

    The fault is ANDES' ``Fault``: a shunt ``1 / (rf + j xf)`` (pu on 100 MVA) at ``bus`` from
    ``t_on`` to ``t_clear``, nothing tripped. ANDES integrates by the implicit trapezoidal rule
    with the step ``step``, which it shortens by itself next to the fault's switching times and
    for a few steps after them (its Newton-iteration heuristic), so its output times are not
    uniform.

    Step halving (the recommended fault :data:`NPCC_TEST_FAULT`, bus 85 cleared in 0.1 s, 5 s,
    every machine): 1/60 s -> 1/120 s changes the angles by 0.16 deg, 1/120 -> 1/240 s by 0.04
    deg, 1/240 -> 1/480 s by 0.01 deg (second order: the 1/120 s run is within about 0.05 deg of
    the limit). Where IEEEX1 regulators reach their limits (bus 13, New England), convergence is
    only first order and slower: 1/120 -> 1/240 s 0.14 deg, 1/240 -> 1/480 s 0.11 deg. A 5 s run
    takes about 3 s at 1/120 s (6 s at 1/240 s), one core.

    Parameters
    ----------
    bus : int
        Faulted bus (the case's and the RAW's number).
    t_on, t_clear : float
        Fault on and cleared, s.
    t_end : float
        End of the run, s.
    rf, xf : float
        Fault resistance and reactance, pu on 100 MVA (ANDES' default xf = 1e-4: bolted).
    step : float
        ANDES' (largest) integration step, s.
    tol : float
        ANDES' Newton tolerance on the largest correction per step.
    times : sequence of float, optional
        Return the angles at these times (linear interpolation between ANDES' points, within
        0.02 deg of ANDES' own curve at the default step) instead of at ANDES' own times.
    grid : OracleGrid
        The files and case (default NPCC; the angles are then of its 48 machines).

    Returns
    -------
    t : ndarray
        Times, s (ANDES' own, strictly increasing, from 0 to t_end; or ``times``).
    angles : dict
        Case machine number -> ``delta - delta_ref`` in degrees at ``t``, for all 48 machines,
        the reference (machine 27, slack bus 78) included as zeros. ANDES' delta is the q-axis
        angle of GENROU and the angle of the voltage behind x'd of GENCLS, in the network's
        synchronous frame; the initial values are the power flow's, so compare ``angles[m] -
        angles[m][0]`` if the plant's angle convention differs.

    Raises
    ------
    RuntimeError
        If ANDES does not reach t_end (loss of synchronism, ANDES' criterion of 180 deg, or
        non-convergence).
    """
    fault = {"bus": bus, "tf": float(t_on), "tc": float(t_clear), "rf": float(rf), "xf": float(xf)}
    ss = load_npcc(faults=[fault], grid=grid)
    cfg = ss.TDS.config
    cfg.tf, cfg.tstep, cfg.tol, cfg.no_tqdm = float(t_end), float(step), float(tol), 1
    with _quiet_andes() as said:
        ok = ss.TDS.run()
    t = np.asarray(ss.dae.ts.t, dtype=float)
    if not ok or ss.TDS.busted or t.size == 0 or t[-1] < t_end - 1e-9:
        reached = t[-1] if t.size else 0.0
        raise RuntimeError(f"ANDES' TDS of the fault at bus {bus} ({t_on}-{t_clear} s) stopped at "
                           f"{reached:.4f} s: {ss.TDS.err_msg or said.why()}")
    x = np.asarray(ss.dae.ts.x, dtype=float)
    keep = np.append(np.diff(t) > 0, True)   # a repeated time keeps its last (converged) point
    t, x = t[keep], x[keep]
    keys = machine_map(ss, grid)
    delta = {}
    for mdl in _syngen_models(ss):
        for k, idx in enumerate(mdl.idx.v):
            delta[keys[str(idx)].machine] = x[:, mdl.delta.a[k]]
    ref = delta[reference_machine(ss, grid)]
    angles = {m: np.degrees(d - ref) for m, d in sorted(delta.items())}
    if times is not None:
        tq = np.asarray(times, dtype=float)
        if tq.size and (tq.min() < t[0] - 1e-12 or tq.max() > t[-1] + 1e-12):
            raise ValueError(f"times outside ANDES' run [{t[0]}, {t[-1]}] s")
        angles = {m: np.interp(tq, t, a) for m, a in angles.items()}
        t = tq
    return t, angles
