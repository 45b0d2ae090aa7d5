"""Simulation results with named views."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adaptctl.errors import ParameterError


@dataclass(frozen=True)
class SimulationResult:
    """A trajectory on the save grid, with named states and signals.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Save times actually reached (the grid up to a stop, plus the last good time).
    states : ndarray, shape (N, nx)
    signals : ndarray, shape (N, nsig)
    state_names, signal_names : tuple of str
    status : str
        ``"ok"``, ``"nonfinite"``, ``"bound"``, ``"step_underflow"``, ``"max_steps"``,
        ``"stalled"``, ``"wall_time"`` or ``"interrupted"``.
    message : str
        Human-readable account of how the run ended.
    wall_time : float
        Seconds spent in the compiled integrator (excludes compilation and I/O).
    stats : dict
        ``steps``, ``rhs_evaluations``, ``rejected_steps``, ``method``, ``h``.
    reductions : dict
        The running reductions asked for (:mod:`adaptctl.sim.recording`), by name.
    final_state : ndarray, shape (nx,)
        The whole state at the last time reached (recorded or not).
    all_state_names : tuple of str
        Names of ``final_state``'s entries.
    aliases : dict
        Labels recorded under another label (same value), e.g. ``u -> z.1`` for ``m > 0``.
    views : dict
        The loop's named views (``ClosedLoop.result_views``, declared by an assembly through
        its roles): ``estimates`` (parameter name -> label), ``observer`` (the labels of the
        observer's estimate ``e_hat``), ``output`` and ``reference``. Without views (a
        result made by hand) they follow the package's naming: estimates are states
        ``theta_hat.<name>``, observer estimates ``e_hat.<i>``, ``y`` and ``yr``.
    """

    t: np.ndarray
    states: np.ndarray
    signals: np.ndarray
    state_names: tuple[str, ...]
    signal_names: tuple[str, ...]
    status: str = "ok"
    message: str = "completed"
    wall_time: float = 0.0
    stats: dict = field(default_factory=dict)
    theta_names: tuple[str, ...] = ()
    reductions: dict = field(default_factory=dict)
    final_state: np.ndarray | None = None
    all_state_names: tuple[str, ...] = ()
    aliases: dict = field(default_factory=dict)
    views: dict = field(default_factory=dict)

    def __post_init__(self):
        if not self.theta_names:
            if self.views.get("estimates"):
                th = tuple(self.views["estimates"])
            else:
                th = tuple(s[len("theta_hat."):] for s in self.state_names
                           if s.startswith("theta_hat."))
            object.__setattr__(self, "theta_names", th)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def state(self, name: str) -> np.ndarray:
        """Trajectory of one state, shape (N,)."""
        name = self.aliases.get(name, name)
        try:
            return self.states[:, self.state_names.index(name)]
        except ValueError:
            if name in self.all_state_names:
                raise ParameterError(f"state {name!r} was not recorded in this run",
                                     hint="pass record=[...] including it to simulate") from None
            raise ParameterError(f"unknown state {name!r}",
                                 hint="valid: " + ", ".join(self.state_names)) from None

    def signal(self, name: str) -> np.ndarray:
        """Trajectory of a signal (``u``, ``y``, ``yr``, ``e.1``, ...) or a state, shape (N,)."""
        name = self.aliases.get(name, name)
        if name in self.signal_names:
            return self.signals[:, self.signal_names.index(name)]
        if name in self.state_names or name in self.all_state_names:
            return self.state(name)
        raise ParameterError(f"unknown or unrecorded signal {name!r}",
                             hint="valid: " + ", ".join(self.signal_names + self.state_names))

    @property
    def estimates(self) -> dict[str, np.ndarray]:
        """The parameter estimates' trajectories keyed by parameter name (the loop's
        ``estimates`` view: the law's ``theta_hat`` entries)."""
        labels = self.views.get("estimates") or {}
        return {n: self.signal(labels.get(n, f"theta_hat.{n}")) for n in self.theta_names}

    @property
    def e_hat(self) -> np.ndarray:
        """The observer's estimate of the tracking error ``e_hat.1..n`` (the loop's
        ``observer`` view), shape (N, n)."""
        labels = self.views.get("observer")
        if labels is None:
            cols = [i for i, s in enumerate(self.state_names) if s.startswith("e_hat.")]
            return self.states[:, cols]
        if not labels:
            return np.empty((self.t.size, 0))
        return np.column_stack([self.signal(lab) for lab in labels])

    @property
    def tracking_error(self) -> np.ndarray:
        """``e = y - y_r`` (the loop's ``output`` and ``reference`` views), shape (N,).

        A property, as ``estimates`` and ``e_hat`` (it was a method before 0.2)."""
        return (self.signal(self.views.get("output", "y"))
                - self.signal(self.views.get("reference", "yr")))

    def window(self, t0: float, t1: float = np.inf) -> np.ndarray:
        """Boolean mask of samples with ``t0 <= t <= t1``."""
        return (self.t >= t0) & (self.t <= t1)
