"""Progress through a compile: what is compiled, and the time it has taken, while it runs.

A new loop's glue compiles in 1-3 s and the integration driver, once per installation, in
about 20 s; a cached one loads in milliseconds. :func:`ticking` wraps such a step: if it is
still running after ``delay`` seconds (a cache load never is), the callback installed by
:func:`reporting_to` gets one line naming it, then the elapsed time every ``every``
seconds from a background thread (numba holds the interpreter only between its passes, so
the thread runs), and a last line with the total. Without a callback (the library's
default) nothing is said. The command line installs one that writes to stderr: updated in
place on a terminal, one line each in a file or a pipe.
"""

from __future__ import annotations

import contextlib
import contextvars
import threading
import time
from collections.abc import Callable, Iterator

_SINK: contextvars.ContextVar[Callable[[str, bool], None] | None] = contextvars.ContextVar(
    "adaptctl_compile_progress", default=None)


@contextlib.contextmanager
def reporting_to(callback: Callable[[str, bool], None] | None) -> Iterator[None]:
    """Within the block, compiles report to ``callback(line, final)`` (``final``: the
    step's last line)."""
    token = _SINK.set(callback)
    try:
        yield
    finally:
        _SINK.reset(token)


@contextlib.contextmanager
def ticking(what: str, delay: float = 1.0, every: float = 2.0) -> Iterator[None]:
    """Report ``what`` while the block runs longer than ``delay`` seconds (see above)."""
    say = _SINK.get()
    if say is None:
        yield
        return
    done = threading.Event()
    t0 = time.perf_counter()
    spoke = []

    def tick():
        if done.wait(delay):
            return  # finished quickly: a cache load, nothing to say
        spoke.append(True)
        say(f"compiling {what} ...", False)
        while not done.wait(every):
            say(f"compiling {what} ... {time.perf_counter() - t0:.0f} s", False)

    thread = threading.Thread(target=tick, name="adaptctl-compile-progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
        if spoke:
            say(f"compiled {what} in {time.perf_counter() - t0:.1f} s (cached for the next "
                "run)", True)
