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


#: SIGTERMs received while :func:`handling_sigterm` was active (their numbers).
RECEIVED: list[int] = []
#: Every SIGINT and SIGTERM that :func:`on_sigint` or :func:`on_sigterm` turned into an
#: interrupt: compared by :func:`unswallowed` and by the command line, which find the ones
#: that never arrived as an exception (see :func:`unswallowed`).
SEEN: list[int] = []


def on_sigterm(signum, frame):
    RECEIVED.append(signum)
    SEEN.append(signum)
    raise Terminated("terminated (SIGTERM)")


def on_sigint(signum, frame):
    SEEN.append(signum)
    signal.default_int_handler(signum, frame)  # raises KeyboardInterrupt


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
    # SIGINT keeps its meaning (KeyboardInterrupt), counted in SEEN; an ignored SIGINT (a
    # background job's) stays ignored
    old_int = signal.getsignal(signal.SIGINT)
    if old_int is signal.default_int_handler:
        signal.signal(signal.SIGINT, on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
        if old_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, old_int)


def held_signals() -> tuple[int, ...]:
    """The signals whose handler raises an interrupt in this thread now: SIGINT when
    Python's own handler is installed, SIGTERM when :func:`on_sigterm` is."""
    if threading.current_thread() is not threading.main_thread():
        return ()
    out = []
    if signal.getsignal(signal.SIGINT) in (signal.default_int_handler, on_sigint):
        out.append(signal.SIGINT)
    if hasattr(signal, "SIGTERM") and signal.getsignal(signal.SIGTERM) is on_sigterm:
        out.append(signal.SIGTERM)
    return tuple(out)


@contextlib.contextmanager
def holding():
    """Hold a Ctrl-C (SIGINT), and a SIGTERM where :func:`handling_sigterm` turns it into an
    interrupt, back until the block ends; yields a list of the signals that came (empty if
    none). Used where an interrupt must not cut a step in two: a batch of a sweep written
    and recorded as a whole, a finished run's files written together. Only where the
    handler would raise: in the main thread, with the signal not ignored (elsewhere the
    block runs as it is). A held SIGTERM is added to :data:`RECEIVED`, so that the command
    still exits 143."""
    held: list = []
    sigs = held_signals()
    if not sigs:
        yield held
        return
    old = {s: signal.signal(s, lambda signum, frame: held.append(signum)) for s in sigs}
    try:
        yield held
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if hasattr(signal, "SIGTERM") and signal.SIGTERM in held and signal.SIGTERM in old:
            RECEIVED.append(signal.SIGTERM)


def forget_unhandled_interrupt() -> None:
    """Clear CPython's "unhandled Ctrl-C" flag, so that a handled interrupt exits with the
    command's own status (130, 143) instead of the process killing itself with SIGINT.

    CPython (3.8 and later, Python/pythonrun.c ``run_eval_code_obj``) sets a flag when code
    run from a *string* (``exec(source)``, as numba and the printers run the generated
    glue) ends in :class:`KeyboardInterrupt`; ``Py_RunMain`` checks it after the program
    has exited and then re-sends SIGINT to the process, even though the interrupt was
    caught and handled further up. Measured: 4 of 16 Ctrl-Cs sent to ``python -m adaptctl
    run`` 0.4-0.65 s after the start (while kernels load) ended with status -2 after
    printing ``interrupted``. The same function clears the flag at the start of every such
    evaluation, and no Python API does it otherwise, so one constant, empty program is run
    from a string here (nothing read from outside is evaluated).
    """
    exec("pass", {})  # noqa: S102 - a constant; see the docstring


@contextlib.contextmanager
def unswallowed():
    """Re-raise, after the block, an interrupt that compiled code swallowed in it.

    numba and llvmlite call back into Python from C (llvmlite's object cache, ctypes
    callbacks) while a kernel compiles or loads from the cache. A Ctrl-C landing in such a
    callback raises there, and the callback can only print ``Exception ignored in ...``
    and drop it: the command went on as if nothing had been pressed (issue 27: 2 of 70
    early interrupts). Around those steps this compares :data:`SEEN` (every interrupt
    the handlers raised) before and after: when the block ends normally although one was
    raised in it, the interrupt is raised again here, where nothing swallows it. An
    interrupt that propagates out of the block as usual is left alone.
    """
    n = len(SEEN)
    yield
    if len(SEEN) > n:
        if signal.SIGTERM in SEEN[n:]:
            raise Terminated("terminated (SIGTERM) while kernels were compiled or loaded")
        raise KeyboardInterrupt("interrupted while kernels were compiled or loaded")
