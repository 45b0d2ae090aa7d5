"""What a run keeps: the recorded columns, and running reductions computed in the compiled loop.

A run records, at every save time, the states and signals it is asked for (by label, see
:meth:`adaptctl.sim.ClosedLoop.column`). With ``record="none"`` it stores no trajectory at
all and keeps only the final state and signals and the :class:`Reduction` s, so memory does
not grow with the horizon or with the number of weights.

Reductions are evaluated on the save grid, exactly the samples a recorded trajectory would
hold, so a summary-only run and a post-hoc summary of a recorded one agree (a test checks
it): ``max_abs`` (``max |a - b|``), ``mean_square`` and ``rms`` (over the samples),
``final``, ``time_ne`` (time with ``a != b``, e.g. ``psi != psi_s``: time saturated),
``integral_abs`` (``sum |a - b| dt``, right-endpoint rule on the grid), ``integral_square``
(``sum (a - b)^2 dt``, the same rule: the control energy for ``a = u``), ``max`` and ``min``
of ``a - b``, and ``last_outside``: the last save time with ``|a - b| > tol``, or the
window's first save time if there is none. ``last_outside`` is a settling time (the error
stays in the band ``tol`` after it) or a time to converge (``theta_hat.a`` against the true
``plant.a``); a value equal to the window's last save time means *not settled*.

``b`` is optional (0); it is a state or signal label or a loop parameter (``plant.a``: read
from the run's own parameter array, so a true value swept per run is compared per run),
plus a constant ``offset``: ``a - b - offset`` is reduced. Each runs over a window
``t0 <= t <= t1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adaptctl.errors import ParameterError

KINDS = {"max_abs": 0, "mean_square": 1, "rms": 1, "final": 2, "time_ne": 3,
         "integral_abs": 4, "max": 5, "min": 6, "integral_square": 7, "last_outside": 8}


@dataclass(frozen=True)
class Reduction:
    """A running reduction of ``a - b - offset`` over the save points in ``[t0, t1]``.

    Parameters
    ----------
    name : str
        Key in :attr:`SimulationResult.reductions`.
    kind : str
        One of ``max_abs, mean_square, rms, final, time_ne, integral_abs, max, min,
        integral_square, last_outside``.
    a : str
        A state or signal label (or a loop parameter).
    b : str, optional
        A second label or a loop parameter name (``a - b`` is reduced; for ``time_ne``,
        ``a != b`` is timed).
    t0, t1 : float
        Window.
    tol : float
        The band of ``last_outside`` (``|a - b - offset| > tol`` is outside); > 0.
    offset : float
        A constant added to ``b`` (a true parameter value that is not in the loop).
    """

    name: str
    kind: str
    a: str
    b: str | None = None
    t0: float = -math.inf
    t1: float = math.inf
    tol: float | None = None
    offset: float = 0.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ParameterError(f"reduction {self.name!r}: unknown kind {self.kind!r}",
                                 hint="one of: " + ", ".join(KINDS))
        if not (self.t0 <= self.t1):
            raise ParameterError(f"reduction {self.name!r}: window [{self.t0}, {self.t1}] is "
                                 "empty")
        if self.kind == "last_outside":
            if self.tol is None or not (isinstance(self.tol, (int, float))
                                        and math.isfinite(self.tol) and self.tol > 0):
                raise ParameterError(f"reduction {self.name!r}: last_outside needs a band "
                                     f"tol > 0, got {self.tol!r}", hint="e.g. tol=0.05")
        elif self.tol is not None:
            raise ParameterError(f"reduction {self.name!r}: tol is used by last_outside only")
        if not (isinstance(self.offset, (int, float)) and math.isfinite(self.offset)):
            raise ParameterError(f"reduction {self.name!r}: offset {self.offset!r} is not a "
                                 "finite number")

    def value(self, acc: float, cnt: float) -> float:
        if cnt == 0:
            return math.nan
        if self.kind == "mean_square":
            return float(acc / cnt)
        if self.kind == "rms":
            return math.sqrt(acc / cnt)
        return float(acc)


#: The band of ``settling_time`` (``|y - y_r| <= SETTLING_BAND`` from then on) in the loops'
#: :meth:`summary_reductions`, in the output's units.
SETTLING_BAND = 0.05


def tracking_reductions(loop, t_final: float, last: float = 10.0,
                        band: float = SETTLING_BAND, observer: str = "e_hat."
                        ) -> tuple[Reduction, ...]:
    """The tracking metrics every loop's ``summary_reductions`` shares.

    ``rms_e`` and ``max_abs_e`` (``e = y - y_r``) over ``[t_final - last, t_final]`` and
    ``max_abs_u`` over the run (the names behind ``summary.json``), then over the run:
    ``integral_abs_error`` (``int |e| dt``), ``peak_error`` (``max |e|``), ``settling_time``
    (the last save time with ``|e| > band``), ``control_energy`` (``int u^2 dt``) and
    ``peak_<state>`` (``max |x_hat_i|``) for every observer state whose label starts with
    ``observer`` (the peaking of a high-gain observer, Khalil, Lecture 4, slide 35).
    """
    t0 = float(t_final) - float(last)
    hats = tuple(s for s in loop.state_names if s.startswith(observer))
    return ((Reduction("rms_e", "rms", "y", "yr", t0=t0),
             Reduction("max_abs_e", "max_abs", "y", "yr", t0=t0),
             Reduction("max_abs_u", "max_abs", "u"),
             Reduction("integral_abs_error", "integral_abs", "y", "yr"),
             Reduction("peak_error", "max_abs", "y", "yr"),
             Reduction("settling_time", "last_outside", "y", "yr", tol=float(band)),
             Reduction("control_energy", "integral_square", "u"))
            + tuple(Reduction(f"peak_{h}", "max_abs", h) for h in hats))


def compile_reductions(loop, reductions) -> tuple[np.ndarray, ...]:
    """Arrays ``(kind, a, b, t0, t1, (tol, offset))`` for the driver, from :class:`Reduction` s."""
    reds = tuple(reductions or ())
    if not reds:  # the usual case, without the list comprehensions below
        z = np.zeros(0, dtype=np.int64)
        return z, z.copy(), z.copy(), np.zeros(0), np.zeros(0), np.zeros((0, 2))
    for r in reds:
        if not isinstance(r, Reduction):
            raise ParameterError(f"{r!r} is not a Reduction")
    names = [r.name for r in reds]
    if len(set(names)) != len(names):
        raise ParameterError("two reductions share a name")
    rk = np.array([KINDS[r.kind] for r in reds], dtype=np.int64)
    ra = np.array([_operand(loop, r.a) for r in reds], dtype=np.int64)
    rb = np.array([_operand(loop, r.b) if r.b is not None else -1 for r in reds],
                  dtype=np.int64)
    rt0 = np.array([r.t0 for r in reds], dtype=float)
    rt1 = np.array([r.t1 for r in reds], dtype=float)
    rc = np.array([(r.tol if r.tol is not None else 0.0, float(r.offset)) for r in reds],
                  dtype=float).reshape(len(reds), 2)
    return rk, ra, rb, rt0, rt1, rc


def _operand(loop, label: str) -> int:
    """The driver's index of ``label``: a column of ``[x | sig]``, or ``nx + NSIG + i`` for
    the loop parameter ``p[i]`` (``NSIG = max(nsig, 1)``, the module's signal buffer)."""
    if label in loop.labels:
        return loop.column(label)
    if label in loop.param_names:
        return loop.nx + max(loop.nsig, 1) + loop.param_index(label)
    return loop.column(label)  # the error, with the closest labels


def resolve_record(loop, record) -> tuple[list[str], list[str], bool, dict[str, str]]:
    """``(state labels, signal labels, store, aliases)`` for ``record`` (None, "all", "none" or labels).

    A label naming a value already recorded under another label (``u`` is the view
    ``z.1`` for ``m > 0``; ``v`` and ``psi_s`` are one value) is recorded once; ``aliases``
    maps it to the recorded label.
    """
    if isinstance(record, str):
        if record == "none":
            return [], [], False, {}
        if record == "all":  # views of states (u = z_1, a held v) as aliases
            labels = list(loop.state_names) + list(loop.signal_names) + list(loop.labels)
        else:
            raise ParameterError(f"record={record!r}: give 'all', 'none' or a list of labels")
    elif record is None:
        labels = list(loop.default_record)
    else:
        if not isinstance(record, (list, tuple)):
            raise ParameterError(f"record={record!r}: give None, 'all', 'none' or a list of "
                                 "labels")
        labels = []
        for r in record:
            if not isinstance(r, str):
                raise ParameterError(f"record entries are labels (str), got {r!r}")
            labels.append(r)
    xs, ss, by_col, aliases = [], [], {}, {}
    nx = loop.nx
    for lab in labels:
        col = loop.column(lab)
        if col in by_col:
            if by_col[col] != lab:
                aliases[lab] = by_col[col]
            continue
        by_col[col] = lab
        (xs if col < nx else ss).append(lab)
    return xs, ss, True, aliases
