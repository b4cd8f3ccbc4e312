"""``bench/scaling.py`` stays runnable: its grid rows name variables their FMUs have, and its checks judge.

The benchmark itself is not run (minutes); each grid case's FMU is built (the compiled binary is
cached) and its model description read, so that a renamed variable or machine shows here, not at
the end of a benchmark run.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench" / "scaling.py"


@pytest.fixture(scope="module")
def scaling():
    spec = importlib.util.spec_from_file_location("bench_scaling", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod         # dataclasses look their module up there
    try:
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.modules.pop(spec.name, None)


def test_every_grid_case_names_variables_of_its_fmu(scaling, tmp_path):
    from fmpy import read_model_description

    from interarea.design.linear.linearize import DEVICE_INPUTS
    from interarea.design.linear.plant import reference_machine

    for k, case in enumerate(scaling.GRID_CASES):
        op = case.solve(case.load())
        fmu = scaling.build_fmu(op, tmp_path / f"grid{k}.fmu")
        md = read_model_description(str(fmu))
        names = {v.name: v.causality for v in md.modelVariables}
        for out in case.outputs:
            assert names.get(out) == "output", (case.name, out)
        assert names.get(case.channel[0]) == "input" and case.channel[0] in DEVICE_INPUTS, case.name
        assert case.channel[1] in case.outputs, case.name
        assert f"{reference_machine(op.case)}.delta_abs" in names, case.name
        assert scaling.initial_derivative(fmu) < 1e-8, case.name


def test_growth_exponent_fits_a_power_law(scaling):
    n = np.array([100.0, 300.0, 1000.0])
    assert scaling.growth_exponent(n, 2e-3 * n**2.5) == pytest.approx(2.5)
    assert math.isnan(scaling.growth_exponent([100], [1.0]))
    assert scaling.growth_exponent([100, 200, 400], [None, 1.0, 2.0]) == pytest.approx(1.0)


def test_agreement_flags_name_each_pair_beyond_its_tolerance(scaling):
    ok = {"lin_agree": 0.0, "eig_counts": (15, 15, 5e-15), "hsv_agree": 5e-8, "bound_agree": 1e-6,
          "reduced_agree": 1e-9}
    assert scaling.agreement_flags(ok) == []
    bad = dict(ok, eig_counts=(15, 14, 5e-15), bound_agree=1.5e-4, lin_agree=float("nan"))
    flags = scaling.agreement_flags(bad)
    assert len(flags) == 3
    assert flags[0].startswith("linearization") and flags[1].startswith("band modes 14 of 15")
    assert flags[2].startswith("bound")
