"""A keyed tag on every step-stamped message of a run: who may talk, beyond the run id (issue 15).

The run id in each message keeps runs apart, but anyone on the network can read
it and copy it. When a run starts its own nodes it also makes a secret key
(:func:`new_key`) and hands it to them in the environment (:data:`KEY_ENV`,
hex; not on the command line, which other users of the machine can list). The
bridge and the nodes then append to every measurement and command they send
an authenticator over its values (:func:`tag`) and refuse what does not carry
a valid one (:func:`verify`): a publisher that copies the run id but does not
know the key is refused and reported.

The tag is HMAC-SHA256 (Python's ``hmac``, OpenSSL underneath) of the
message's float64 values in little-endian order, truncated to 48 bits and
carried as one more float64 (an integer below 2**53 is exact there). 48 bits
make a blind forgery succeed once in 2.8e14 tries; a forged message is also
bound to its step (k is among the values), so a recorded one cannot be
replayed at another step. This is message authentication, not secrecy: the
values stay readable, as DDS Security's "sign" level would leave them.

Why by hand: DDS Security (SROS2) is the standard means, but the Fast DDS in
the PyPI wheels has no security plugins (docs/ros.md, *Who may talk*).
"""

from __future__ import annotations

import hmac
import os
import secrets
import struct

#: The environment variable a run's nodes get the run's key in (hex).
KEY_ENV = "INTERAREA_RUN_KEY"
#: Bytes of a key; bits of a tag.
KEY_BYTES = 32
TAG_BITS = 48


def new_key() -> bytes:
    """A fresh random key for one run."""
    return secrets.token_bytes(KEY_BYTES)


def key_from_environment(env=None) -> bytes | None:
    """The key in :data:`KEY_ENV` (None when unset or empty).

    Raises
    ------
    ValueError
        A value that is not the hex of a :data:`KEY_BYTES`-byte key.
    """
    text = (os.environ if env is None else env).get(KEY_ENV, "").strip()
    if not text:
        return None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"{KEY_ENV} is not hexadecimal") from None
    if len(key) != KEY_BYTES:
        raise ValueError(f"{KEY_ENV} holds {len(key)} bytes, not {KEY_BYTES}")
    return key


def tag(key: bytes, values) -> float:
    """The authenticator of ``values`` (floats) under ``key``, as a float64 holding a 48-bit integer."""
    data = struct.pack(f"<{len(values)}d", *values)
    digest = hmac.digest(key, data, "sha256")
    return float(int.from_bytes(digest[:TAG_BITS // 8], "little"))


def signed(key: bytes, values) -> tuple:
    """``values`` with their tag appended."""
    values = tuple(float(v) for v in values)
    return (*values, tag(key, values))


def verify(key: bytes, values, n: int) -> bool:
    """Whether ``values`` are ``n`` values followed by their valid tag under ``key``."""
    if len(values) != n + 1:
        return False
    want = struct.pack("<d", tag(key, values[:n]))
    return hmac.compare_digest(want, struct.pack("<d", float(values[n])))
