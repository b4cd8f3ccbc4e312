"""The ``--devices LIST`` option shared by launch, run, evaluate and replay."""

from __future__ import annotations

from interarea.core.errors import UserError
from interarea.wire.topics import parse_devices


def devices_option(text: str | None, allow_none: bool = False) -> list[str] | None:
    """``--devices csc,svc`` -> ``["csc", "svc"]`` in the project's order.

    Parameters
    ----------
    text : str or None
        The option's value; None (option not given) gives None.
    allow_none : bool
        Accept ``none`` for no device (open loop), giving ``[]``.

    Raises
    ------
    UserError
        ``--devices: ...`` naming the bad device.
    """
    if text is None:
        return None
    if allow_none and text.strip() == "none":
        return []
    try:
        return parse_devices(text)
    except ValueError as exc:
        raise UserError(f"--devices: {exc}") from None
