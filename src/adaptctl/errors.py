"""Errors raised by adaptctl.

Every error a user can provoke with bad input is an :class:`AdaptctlError`: its message
says what is wrong and how to fix it. The command line prints the message (never a
traceback) and exits with status 2.
"""

from __future__ import annotations


class AdaptctlError(ValueError):
    """A user-facing error: bad input, an unmet design assumption, a failed run.

    Parameters
    ----------
    message : str
        What is wrong.
    hint : str, optional
        How to fix it; appended to the message on its own line.
    """

    def __init__(self, message: str, hint: str | None = None):
        self.message = message
        self.hint = hint
        super().__init__(message if hint is None else f"{message}\n  hint: {hint}")


class DesignError(AdaptctlError):
    """A design assumption of the lecture is violated (non-Hurwitz polynomial, ...)."""


class ParameterError(AdaptctlError):
    """A parameter has an invalid value, an unknown name or a malformed literal."""


class SimulationError(AdaptctlError):
    """A simulation stopped early; the partial result is attached as ``.result``."""

    def __init__(self, message: str, result=None, hint: str | None = None):
        super().__init__(message, hint)
        self.result = result
