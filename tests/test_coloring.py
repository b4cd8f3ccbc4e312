"""Column colouring for finite-difference Jacobians (design/linear/coloring.py).

Oracles: colourings checked by brute force over the rows; an analytic
Jacobian of a synthetic sparse function; the dense linearization of the
68-bus FMU (design/linear/linearize.py), one column at a time.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from interarea.core.errors import UserError
from interarea.design.linear.coloring import (
    color_columns,
    colored_jacobian,
    coloring_is_valid,
    fmu_jacobian_pattern,
    jacobian_pattern,
    linearize_fmu_colored,
)


def valid_by_rows(pattern, groups) -> bool:
    """Independent check: in every row, the nonzero columns have distinct colours."""
    p = np.asarray(pattern.toarray() if sp.issparse(pattern) else pattern, bool)
    return all(len(set(groups[np.flatnonzero(row)])) == np.count_nonzero(row) for row in p)


@pytest.mark.parametrize("name, pattern, expected", [
    ("diagonal", np.eye(30), 1),
    ("tridiagonal", np.eye(30) + np.eye(30, k=1) + np.eye(30, k=-1), 3),
    ("band of half-width 3", sum(np.eye(40, k=k) for k in range(-3, 4)), 7),
    ("dense", np.ones((12, 12)), 12),
    ("arrow (one dense row)", np.eye(20) + np.eye(20)[[0]].T @ np.ones((1, 20)), 20),
    ("4 dense 5 x 5 blocks", np.kron(np.eye(4), np.ones((5, 5))), 5),
])
def test_colours_of_known_structures(name, pattern, expected):
    groups = color_columns(pattern)
    assert valid_by_rows(pattern, groups) and coloring_is_valid(pattern, groups)
    # every one of these reaches the lower bound: the largest number of nonzeros in a row
    assert groups.max() + 1 == expected == int(np.max(np.count_nonzero(pattern, axis=1)))


@pytest.mark.parametrize("seed", range(5))
def test_colourings_of_random_patterns_are_valid(seed):
    p = sp.random(200, 150, density=0.03, random_state=seed, format="csc") != 0
    groups = color_columns(p)
    assert valid_by_rows(p, groups)
    assert groups.max() + 1 >= int(np.max(np.diff(p.tocsr().indptr)))
    bad = groups.copy()
    # merging the colours of two columns that share a row breaks it, and the check says so
    row = int(np.argmax(np.diff(p.tocsr().indptr)))
    j1, j2 = p.tocsr()[row].indices[:2]
    bad[j2] = bad[j1]
    assert not coloring_is_valid(p, bad) and not valid_by_rows(p, bad)


def sparse_function(n, seed):
    """f(x) = S sin(x) + c * x^3 with a sparse S: J = S diag(cos x) + diag(3 c x^2) (analytic)."""
    rng = np.random.default_rng(seed)
    s = sp.random(n, n, density=4.0 / n, random_state=seed, format="csr") + sp.identity(n)
    c = rng.uniform(0.5, 2.0, n)

    def f(x):
        return s @ np.sin(x) + c * x**3

    def jac(x):
        return (s @ sp.diags(np.cos(x)) + sp.diags(3 * c * x**2)).toarray()

    return f, jac, (s != 0).astype(bool)


def test_the_colored_jacobian_equals_the_analytic_one():
    n = 400
    f, jac, pattern = sparse_function(n, seed=1)
    x0 = np.random.default_rng(2).uniform(-1, 1, n)
    cj = colored_jacobian(f, x0, pattern, 1e-5)
    exact = jac(x0)
    assert np.max(np.abs(cj.jac.toarray() - exact)) <= 1e-8 * np.max(np.abs(exact))
    assert valid_by_rows(pattern, cj.groups)
    assert cj.evaluations == 2 * cj.n_groups + 2 and cj.n_groups < n // 10
    assert cj.probe_error < 1e-8


def test_a_pattern_that_misses_an_entry_is_caught():
    n = 200
    f, jac, pattern = sparse_function(n, seed=3)
    x0 = np.random.default_rng(4).uniform(-1, 1, n)
    exact = jac(x0)
    lil = pattern.tolil()
    i, j = np.unravel_index(np.argmax(np.abs(exact - np.diag(np.diag(exact)))), exact.shape)
    lil[i, j] = False                       # drop the largest off-diagonal entry
    with pytest.raises(UserError, match="misses dependencies"):
        colored_jacobian(f, x0, lil.tocsc(), 1e-5)


def test_pattern_thresholds():
    j = np.array([[1.0, 1e-9, 0.0], [0.0, 2.0, -1e-3]])
    assert jacobian_pattern(j).toarray().tolist() == [[True, True, False], [False, True, True]]
    assert jacobian_pattern(j, rel_tol=1e-6).toarray().tolist() == [[True, False, False], [False, True, True]]


@pytest.fixture(scope="module")
def fmu700(tmp_path_factory):
    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.plant_fmu.builder import build_fmu

    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    return build_fmu(op, tmp_path_factory.mktemp("fmu") / "plant700.fmu")


def test_the_colored_fmu_linearization_equals_the_dense_one(fmu700):
    from interarea.design.linear.linearize import linearize_fmu

    outputs = ["line_50_51.P", "line_52_68.P", "line_37_65.P"]
    dense = linearize_fmu(fmu700, outputs)
    pattern = fmu_jacobian_pattern(dense)
    lin, cj = linearize_fmu_colored(fmu700, outputs, pattern=pattern)
    n = dense.n_states
    density = pattern.nnz / np.prod(pattern.shape)
    print(f"68-bus FMU: [A; C] {pattern.shape}, {density:.1%} structural nonzeros, "
          f"{cj.n_groups} groups for {n} states")
    assert valid_by_rows(pattern, cj.groups)
    assert cj.n_groups < n
    for name in "abcd":
        x, y = getattr(dense, name), getattr(lin, name)
        assert np.max(np.abs(x - y)) <= 1e-9 * max(np.max(np.abs(x)), 1e-300), name
    assert lin.state_names == dense.state_names and lin.step_check.keys() == dense.step_check.keys()
    with pytest.raises(UserError, match="the pattern is"):
        linearize_fmu_colored(fmu700, outputs[:1], pattern=pattern)
