"""SIGTERM handled like Ctrl-C, so that every command cleans up the same way.

Python turns SIGINT into :class:`KeyboardInterrupt`, and every command already handles
that: ``run`` writes the partial trajectory, a sweep or a study keeps its finished rows, a
temporary file is removed (:func:`adaptctl.io.atomic_writer`). SIGTERM's default action
ends the process at once instead, leaving hidden temporaries behind (``.trajectory.csv.*.tmp``
after every SIGTERM of ``run --out``). :func:`handling_sigterm` installs a handler that
raises :class:`Terminated`, a :class:`KeyboardInterrupt`, wherever the signal lands in the
main thread; the command line then exits with 143 (128 + SIGTERM) instead of 130.
"""

from __future__ import annotations

import contextlib
import signal
import threading


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived (raised by :func:`on_sigterm`)."""


#: Signals received while :func:`handling_sigterm` was active (their numbers).
RECEIVED: list[int] = []


def on_sigterm(signum, frame):
    RECEIVED.append(signum)
    raise Terminated("terminated (SIGTERM)")


@contextlib.contextmanager
def handling_sigterm():
    """Within the block (main thread only), SIGTERM raises :class:`Terminated`."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal,
                                                                              "SIGTERM"):
        yield
        return
    try:
        old = signal.signal(signal.SIGTERM, on_sigterm)
    except (ValueError, OSError):  # not allowed here (an embedded interpreter)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def held_signals() -> tuple[int, ...]:
    """The signals whose handler raises an interrupt in this thread now: SIGINT when
    Python's own handler is installed, SIGTERM when :func:`on_sigterm` is."""
    if threading.current_thread() is not threading.main_thread():
        return ()
    out = []
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        out.append(signal.SIGINT)
    if hasattr(signal, "SIGTERM") and signal.getsignal(signal.SIGTERM) is on_sigterm:
        out.append(signal.SIGTERM)
    return tuple(out)
