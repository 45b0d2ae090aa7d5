"""Progress on stderr, the same way for every command: a tqdm bar on a terminal, lines in a
file or a pipe.

tqdm redraws its bar with carriage returns, which in a log file or a pipe run every frame
into one long line (``adaptctl sweep ... 2> log`` kept one frame every 10 s, all on one
line). :func:`bar` returns a tqdm bar when the stream is a terminal and a :class:`Lines`
otherwise: the same interface (``update``, ``set_postfix``, ``set_postfix_str``,
``set_description_str``, ``write``, ``close``), printed as separate lines, one when another
tenth of the total is done (at most one a second), one every 10 s when progress is slow,
and the last one. tqdm has no line mode of its own, hence this class.
"""

from __future__ import annotations

import math
import sys
import time


def is_terminal(stream) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # a closed stream
        return False


def bar(total: float, *, desc: str, unit: str, initial: float = 0, disable: bool = False,
        stream=None, **tqdm_options):
    """A progress bar over ``total`` units on ``stream`` (default stderr).

    Parameters
    ----------
    total : float
        The units of the whole work (runs, loops, seconds of simulated time).
    desc, unit : str
        What is counted, for the bar's label (``"sweep"``, ``"run"``).
    initial : float
        Units already done (a resumed study's finished runs).
    disable : bool
        No output at all (``--quiet``).
    **tqdm_options
        Passed to tqdm on a terminal (``bar_format``, ``leave``...); ignored by the lines.
    """
    stream = sys.stderr if stream is None else stream
    if disable or not is_terminal(stream):
        return Lines(total, desc=desc, unit=unit, initial=initial, stream=stream,
                     disable=disable)
    from tqdm import tqdm

    opts = {"dynamic_ncols": True, "mininterval": 0.5, "smoothing": 0.1, **tqdm_options}
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=stream, **opts)


class Lines:
    """tqdm's interface, as one line per tenth of the work (see the module docstring).

    Parameters
    ----------
    total : float
        The whole work; ``n`` counts what is done.
    desc, unit : str
        The line's label and unit: ``"  sweep: 40/100 runs (40 %), 3.2 s, ~4.8 s left"``.
    initial : float
        Already done when the bar opens (not counted in the rate).
    stream : file
        Where the lines go.
    disable : bool
        Print nothing.
    every : float
        The longest silence while work is going on [s].
    """

    def __init__(self, total: float, *, desc: str, unit: str, initial: float = 0,
                 stream=None, disable: bool = False, every: float = 10.0):
        self.total, self.n, self.desc, self.unit = float(total), float(initial), desc, unit
        self.stream = sys.stderr if stream is None else stream
        self.disable = disable
        self.every = every
        self.postfix = ""
        self._initial = float(initial)
        self._t0 = self._last = time.monotonic()
        self._next = self._tenth_after(self.n)
        self._closed = False
        self._said_end = False

    def _tenth_after(self, n: float) -> float:
        if not self.total > 0:
            return math.inf
        return (math.floor(n / self.total * 10 + 1e-9) + 1) / 10

    def update(self, n: float = 1) -> None:
        self.n += n
        frac = self.n / self.total if self.total > 0 else 1.0
        now = time.monotonic()
        if (frac >= 1.0 or (frac >= self._next and now - self._last >= 1.0)
                or now - self._last >= self.every):
            self._line(now)

    def _line(self, now: float) -> None:
        if self.disable:
            return
        done = self.n - self._initial
        el = now - self._t0
        frac = self.n / self.total if self.total > 0 else 1.0
        left = (f", ~{(self.total - self.n) * el / done:.0f} s left"
                if 0 < done and frac < 1.0 else "")
        post = f", {self.postfix}" if self.postfix else ""
        unit = self.unit if self.unit.endswith("s") or self.total == 1 else self.unit + "s"
        print(f"  {self.desc}: {_num(self.n)}/{_num(self.total)} {unit} "
              f"({100 * frac:.0f} %), {el:.1f} s{left}{post}", file=self.stream, flush=True)
        self._last = now
        self._next = self._tenth_after(self.n)
        self._said_end = frac >= 1.0

    def set_postfix(self, ordered_dict=None, refresh: bool = True, **kwargs) -> None:
        items = {**(ordered_dict or {}), **kwargs}
        self.postfix = ", ".join(f"{k}={v}" for k, v in items.items())

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        self.postfix = s

    def set_description_str(self, desc: str | None = None, refresh: bool = True) -> None:
        self.desc = desc or ""

    def refresh(self) -> None:
        pass

    def write(self, s: str, file=None) -> None:
        if not self.disable:
            print(s, file=self.stream if file is None else file, flush=True)

    def close(self) -> None:
        """The last line, unless the last update already said it all."""
        if self._closed:
            return
        self._closed = True
        if not self._said_end and self.n > self._initial:
            self._line(time.monotonic())

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _num(x: float) -> str:
    return f"{x:.0f}" if float(x).is_integer() else f"{x:.4g}"
