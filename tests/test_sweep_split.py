"""sweep/split.py: the design/validation split of the linear space.

The expected design-set members are the operating points of the paper's Tables V-VII, listed
here by hand from the paper (not from the retuning's code): 100, 500, 700, 900 MW; constant
current and constant power loads; the motor at bus 41; the outages 8-9, 1-2:1 (one circuit of
the double tie) and 1-27. Constant impedance at 700 MW is the case's own mix, the 700 MW point.
"""

from __future__ import annotations

import pytest

from interarea.sweep.points import default_points, make_point
from interarea.sweep.split import SETS, Split

PAPER_POINTS = [
    make_point("a", "user", 100.0), make_point("b", "user", 500.0), make_point("c", "user", 700.0),
    make_point("d", "user", 900.0), make_point("e", "user", 700.0, load_model="cc"),
    make_point("f", "user", 700.0, load_model="cp"), make_point("g", "user", 700.0, load_model="ci"),
    make_point("h", "user", 700.0, motor=True), make_point("i", "user", 700.0, outages=["8-9"]),
    make_point("j", "user", 700.0, outages=["1-2:1"]), make_point("k", "user", 700.0, outages=["1-27"]),
]


@pytest.fixture(scope="module")
def split():
    return Split()


@pytest.fixture(scope="module")
def space():
    return default_points()


def test_the_papers_operating_points_are_in_the_design_set(split):
    for p in PAPER_POINTS:
        assert split.in_model_set(p) and split.set_of(p) == "design", p


def test_a_point_near_a_paper_point_is_not_taken_for_it(split):
    for p in (make_point("x", "user", 800.0), make_point("y", "user", 700.0, load_model="pst"),
              make_point("z", "user", 700.0, outages=["1-2:2"]),
              make_point("w", "user", 700.0, outages=["8-9", "1-27"])):
        assert not split.in_model_set(p)


def test_a_points_set_is_its_definitions_not_its_name_or_place(split, space):
    sets = [split.set_of(p) for p in space]
    assert sets == [split.set_of(p) for p in reversed(space)][::-1]
    for p in space[:40]:
        renamed = dict(p, name="my own name", kind="user")
        assert split.set_of(renamed) == split.set_of(p)
    # the outages' order does not matter either
    two = make_point("two", "user", 600.0, outages=["16-17", "8-9"])
    assert split.set_of(two) == split.set_of(dict(two, outages=["8-9", "16-17"]))


def test_about_the_fraction_of_the_other_points_is_validation(split, space):
    others = [p for p in space if not split.in_model_set(p)]
    share = sum(split.set_of(p) == "validation" for p in others) / len(others)
    # 111 Bernoulli(0.5) draws through SHA-256: 0.5 within five standard deviations (0.047)
    assert len(others) > 100 and abs(share - 0.5) < 0.24
    assert {split.set_of(p) for p in space} == set(SETS)


def test_the_seed_and_the_fraction_move_the_split(space):
    a, b = Split(seed=14), Split(seed=15)
    assert [a.set_of(p) for p in space] != [b.set_of(p) for p in space]
    none, every = Split(validation_fraction=0.0), Split(validation_fraction=1.0)
    assert all(none.set_of(p) == "design" for p in space)
    assert all(every.set_of(p) == ("design" if every.in_model_set(p) else "validation") for p in space)
    with pytest.raises(ValueError):
        Split(validation_fraction=1.5)
