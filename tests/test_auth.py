"""The keyed tag of a run's messages (wire/auth.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from interarea.wire import auth


@pytest.mark.parametrize("seed", range(50))
def test_a_tag_verifies_and_any_change_of_a_value_breaks_it(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    values = list(rng.normal(size=n) * 10.0 ** rng.integers(-6, 7, size=n))
    i = int(rng.integers(0, n))
    key = bytes(range(32))
    msg = auth.signed(key, values)
    assert auth.verify(key, msg, n)
    t = msg[-1]
    assert t == int(t) and 0 <= t < 2**auth.TAG_BITS          # an exact integer in the float64
    j = i % n
    changed = list(msg)
    changed[j] = math.nextafter(changed[j], math.inf)         # the smallest change of one value
    assert not auth.verify(key, changed, n)
    assert not auth.verify(bytes(32), msg, n)                 # another key
    assert not auth.verify(key, msg[:-1], n)                  # no tag
    assert not auth.verify(key, (*msg[:-1], t + 1), n)        # another tag


def test_a_nan_value_is_tagged_by_its_bits():
    key = auth.new_key()
    msg = auth.signed(key, (-1, 0.0, 0.0, math.nan, 7))      # a ping carries NaN as its value
    assert auth.verify(key, msg, 5)
    assert len(auth.new_key()) == auth.KEY_BYTES and auth.new_key() != auth.new_key()


def test_the_key_from_the_environment_is_checked():
    key = auth.new_key()
    assert auth.key_from_environment({auth.KEY_ENV: key.hex()}) == key
    assert auth.key_from_environment({}) is None
    with pytest.raises(ValueError, match="not hexadecimal"):
        auth.key_from_environment({auth.KEY_ENV: "zz"})
    with pytest.raises(ValueError, match="holds 2 bytes, not 32"):
        auth.key_from_environment({auth.KEY_ENV: "abcd"})
