"""Errors the user can fix, as opposed to bugs.

Every command catches :class:`UserError` at the top and prints its message as
one line, without a traceback, and exits with status 2. Raise it for bad
input: a case that names a missing bus, a non-finite value, an outage that
islands the network, a solver that did not converge on the user's request.
"""


class UserError(Exception):
    """An error caused by the user's input; its message says what and which."""


class ConvergenceError(UserError):
    """An iterative solver stopped without meeting its tolerance."""

    def __init__(self, message: str, iterations: int | None = None, mismatch: float | None = None):
        super().__init__(message)
        self.iterations = iterations
        self.mismatch = mismatch
