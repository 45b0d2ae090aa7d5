"""Metrics computed from a run's recorded trajectories, after the run.

:class:`TrajectoryMetrics` is what a scenario (``Scenario.sweep_metrics``) or a study (the
epsilon study of Khalil's slides 22, 25 and 47) hands to :func:`adaptctl.studies.sweep.sweep`
when a metric needs the trajectory rather than a reduction inside the compiled loop. It
lives here, below both :mod:`adaptctl.scenarios` and :mod:`adaptctl.studies`, so that the
scenarios never import the studies (the studies import the scenarios, not the reverse).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["TrajectoryMetrics"]


@dataclass(frozen=True)
class TrajectoryMetrics:
    """Metrics a study computes after each run from its recorded trajectories.

    The sweep's own metrics are reductions inside the compiled loop; a study whose metrics
    compare a run with something outside it (the epsilon study compares each
    output-feedback run with the state-feedback run of the same ``d``) records the few
    labels it needs on the save grid instead, and ``compute`` turns them into columns in
    the main process as each chunk of runs comes back (locally or from Dask).

    Attributes
    ----------
    columns : tuple of str
        The float columns ``compute`` fills, after the sweep's metrics in ``runs.parquet``.
    record : tuple of str
        The labels recorded for every run (shape (R, N) per chunk in memory, never on disk).
    compute : callable(point, t, traj, row) -> dict
        ``point`` the run's swept values, ``t`` the save grid, ``traj`` label -> ndarray
        (NaN after an early stop), ``row`` the row so far; returns the new columns and
        optionally a replacement ``status`` (``row["wall_s"]`` is the run's seconds in the
        compiled loop).
    spec : dict
        JSON-able settings of ``compute``, stored in ``study.json`` (a resumed study with
        other settings is refused).
    """

    columns: tuple[str, ...]
    record: tuple[str, ...]
    compute: Callable
    spec: dict = field(default_factory=dict)
