"""Whether the documented limits on a command's cost are lifted (``--force``).

A light module (no numpy) so that the command line can set it for every command. The
limits themselves live where they are checked: ``scenarios.base.MAX_STEPS`` (an RK4 run's
steps) and ``studies.sweep_spec.MAX_RUNS`` (a sweep's runs). The machine's memory is a
limit ``--force`` never lifts.
"""

from __future__ import annotations

import contextlib
import contextvars

_FORCED = contextvars.ContextVar("adaptctl_forced", default=False)


def forced() -> bool:
    """Whether the documented limits are lifted here."""
    return _FORCED.get()


@contextlib.contextmanager
def forcing(enabled: bool = True):
    """Within the block, the documented limits on cost are lifted (``--force``)."""
    token = _FORCED.set(bool(enabled))
    try:
        yield
    finally:
        _FORCED.reset(token)
