"""The ANDES oracle of the NPCC case's dynamics (tests/andes_npcc.py), tested on ANDES alone.

What the FMU-against-ANDES comparison will rest on: that every ANDES machine is
one case machine, that the mode list is what ANDES' EIG found (in the band, one
per conjugate pair, of the state matrix the helper describes), and that ANDES'
own fault run is converged in its step to well within the comparison's 1 deg.

One ANDES system (and its EIG) per module, and two fault runs (the helper's
step and half of it) shared by the fault tests: about 15 s in all on one core.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from interarea.design.grid.case import load_case
from interarea.design.grid.psse import NPCC_CASE

import andes_npcc as oracle  # imports andes only when a function runs

pytest.importorskip("andes", reason="andes (the NPCC dynamics oracle) is not installed")

#: Largest change of any machine's angle when ANDES' step is halved (measured: 0.04 deg).
HALVING_TOL_DEG = 0.1


@pytest.fixture(scope="module")
def system():
    return oracle.load_npcc()


@pytest.fixture(scope="module")
def eig(system):
    return oracle.andes_eig(system)


@pytest.fixture(scope="module")
def table(eig):
    return oracle.andes_mode_table(eig=eig)


@pytest.fixture(scope="module")
def case_machines():
    return {m["machine"]: m for m in load_case(NPCC_CASE).machines}


@pytest.fixture(scope="module")
def fault_runs():
    """The proposed fault at the helper's step, and at half of it on the same times."""
    t, angles = oracle.andes_fault_run(*oracle.NPCC_TEST_FAULT)
    t_half, angles_half = oracle.andes_fault_run(*oracle.NPCC_TEST_FAULT, step=oracle.TDS_STEP / 2, times=t)
    return t, angles, t_half, angles_half


# ---------------------------------------------------------------------------
# The system and its machines
# ---------------------------------------------------------------------------

def test_the_system_is_solved_with_loads_to_become_impedances(system):
    assert system.PFlow.converged
    assert (system.PQ.config.p2z, system.PQ.config.q2z) == (1.0, 1.0)
    assert (system.GENROU.n, system.GENCLS.n, system.IEEEX1.n, system.TGOV1.n) == (27, 21, 24, 29)


def test_every_case_machine_is_one_andes_machine(system, case_machines):
    keys = oracle.machine_map(system)
    assert len(keys) == len(case_machines) == 48
    assert sorted(k.machine for k in keys.values()) == sorted(case_machines)
    for idx, key in keys.items():
        row = case_machines[key.machine]
        assert (key.bus, key.id, key.model) == (row["bus"], row["id"], row["model"]), idx
    # The case numbers its machines by the generator's place in the RAW, ANDES' StaticGen idx.
    gen = {str(i): g for mdl in (system.GENROU, system.GENCLS) for i, g in zip(mdl.idx.v, mdl.gen.v)}
    assert all(int(gen[idx]) == key.machine for idx, key in keys.items())
    assert [k.id for k in keys.values() if k.bus == 23] in (["1", "2"], ["2", "1"])   # two at one bus


def test_the_reference_is_the_machine_at_the_slack_bus(system, case_machines):
    ref = oracle.reference_machine(system)
    assert ref == 27 and case_machines[ref]["bus"] == 78 == system.Slack.bus.v[0]


def test_a_generator_the_case_does_not_have_is_refused(system):
    sub = system.PV.subidx.v
    saved = sub[0]
    try:
        sub[0] = 9
        with pytest.raises(ValueError, match=r"is no machine of the case"):
            oracle.machine_map(system)
    finally:
        sub[0] = saved
    assert len(oracle.machine_map(system)) == 48


# ---------------------------------------------------------------------------
# EIG: the state matrix and the modes
# ---------------------------------------------------------------------------

def test_eig_folds_the_zero_time_constant_exciter_states(eig):
    """382 states; IEEEX1's sensing lag (TR = 0) and lead-lag (TB = 0) become algebraic: 334 remain."""
    assert eig.n_dae_states == 382 and eig.a.shape == (334, 334) and len(eig.state_names) == 334
    assert Counter(n.split()[0] for n in eig.folded) == {"LS_y": 24, "LL_x": 24}
    assert all(" IEEEX1 " in n for n in eig.folded)
    kinds = Counter(" ".join(n.split()[:2]) for n in eig.state_names)
    assert kinds == {"delta GENROU": 27, "omega GENROU": 27, "e1q GENROU": 27, "e1d GENROU": 27,
                     "e2d GENROU": 27, "e2q GENROU": 27, "delta GENCLS": 21, "omega GENCLS": 21,
                     "vp IEEEX1": 24, "LA_y IEEEX1": 24, "W_x IEEEX1": 24,
                     "LAG_y TGOV1": 29, "LL_x TGOV1": 29}
    assert sorted(eig.rotor_states) == list(range(1, 49))
    for machine, (d, w) in eig.rotor_states.items():
        assert eig.state_names[d].startswith("delta ") and eig.state_names[w].startswith("omega "), machine


def test_eig_outside_the_band_a_zero_a_slow_exciter_drift_and_cancelled_governor_lead_lags(eig):
    lam = eig.eigenvalues
    assert np.sum(np.abs(lam) < 1e-8) == 1                     # the common rotation (absolute angles)
    (unstable,) = lam[lam.real > 1e-6]
    assert abs(unstable.imag) == 0.0 and unstable.real == pytest.approx(0.0112, abs=1e-4)
    assert np.sum(np.abs(lam + 1 / 6) < 1e-9) == 29            # TGOV1 T2 = T3 = 6 s


def test_modes_are_andes_eigenvalues_in_the_band_one_per_pair(eig, table):
    modes = oracle.andes_modes(eig=eig)
    assert modes == [(m.frequency_hz, m.damping_ratio) for m in table]
    assert len(modes) == 61
    assert all(0.1 <= f <= 2.0 for f, _ in modes)
    assert [f for f, _ in modes] == sorted(f for f, _ in modes)
    assert all(0.0 < z < 1.0 for _, z in modes)                 # all damped, all oscillatory
    lam = eig.eigenvalues
    for m in table:
        assert m.eigenvalue.imag > 0
        assert np.min(np.abs(lam - m.eigenvalue)) < 1e-9         # ANDES' own EIG.mu
        assert m.frequency_hz == pytest.approx(m.eigenvalue.imag / (2 * np.pi), rel=1e-12)
        assert m.damping_ratio == pytest.approx(-m.eigenvalue.real / abs(m.eigenvalue), rel=1e-12)
    # every pair with its frequency in the band is there, once
    inband = lam[(lam.imag > 0) & (lam.imag / (2 * np.pi) >= 0.1) & (lam.imag / (2 * np.pi) <= 2.0)]
    assert len(inband) == len(table)


def test_electromechanical_modes_are_told_apart_by_rotor_participation(eig, table):
    shares = sorted(m.mech_share for m in table)
    em = oracle.andes_modes(electromechanical=True, eig=eig)
    assert len(em) == 38
    # a clear gap: exciter and flux modes below 0.1, swings above 0.7
    assert max(s for s in shares if s < oracle.MECH_SHARE_MIN) < 0.1
    assert min(s for s in shares if s >= oracle.MECH_SHARE_MIN) > 0.7
    least = min(em, key=lambda fz: fz[1])
    assert least == (pytest.approx(1.8461, abs=1e-4), pytest.approx(0.0254, abs=1e-4))
    assert sum(z < 0.05 for _, z in em) == 7


def test_a_narrower_band_is_a_subset(eig):
    wide = oracle.andes_modes(eig=eig)
    narrow = oracle.andes_modes(0.5, 1.0, eig=eig)
    assert narrow and set(narrow) <= set(wide) and all(0.5 <= f <= 1.0 for f, _ in narrow)


# ---------------------------------------------------------------------------
# TDS: the fault run
# ---------------------------------------------------------------------------

def test_the_fault_run_covers_every_machine_relative_to_the_slack_machine(fault_runs):
    t, angles, _, _ = fault_runs
    assert sorted(angles) == list(range(1, 49))
    assert t[0] == 0.0 and t[-1] == pytest.approx(5.0, abs=1e-9) and np.all(np.diff(t) > 0)
    assert all(a.shape == t.shape for a in angles.values())
    assert np.all(angles[27] == 0.0)


def test_the_fault_run_is_flat_before_the_fault_and_swings_after(fault_runs):
    t, angles, _, _ = fault_runs
    bus, t_on, _ = oracle.NPCC_TEST_FAULT
    before = t < t_on - 1e-9
    assert np.count_nonzero(before) > 5
    assert max(np.max(np.abs(a[before] - a[0])) for a in angles.values()) < 1e-6
    swing = {m: float(np.max(np.abs(a - a[0]))) for m, a in angles.items()}
    assert max(swing, key=swing.get) == 31                      # the machine behind bus 85
    assert 40.0 < swing[31] < 50.0
    assert sum(s > 10.0 for s in swing.values()) >= 12


def test_halving_andes_step_moves_no_angle_by_more_than_the_tolerance(fault_runs):
    t, angles, t_half, angles_half = fault_runs
    assert np.array_equal(t_half, t)
    worst = max(float(np.max(np.abs(angles[m] - angles_half[m]))) for m in angles)
    assert worst < HALVING_TOL_DEG, f"ANDES' angles move by {worst:.3f} deg when its step is halved"


def test_a_fault_that_loses_synchronism_is_refused():
    """Bus 85 cleared after 0.15 s is beyond the critical clearing time (0.14-0.15 s)."""
    with pytest.raises(RuntimeError, match=r"fault at bus 85 .* stopped at 0\.\d+ s: Violated stability"):
        oracle.andes_fault_run(85, 0.1, 0.25, t_end=2.0, step=1 / 60)


def test_times_outside_the_run_are_refused():
    with pytest.raises(ValueError, match=r"times outside ANDES' run"):
        oracle.andes_fault_run(85, 0.1, 0.2, t_end=0.3, step=1 / 60, times=[0.0, 0.5])
