"""Writing results: ``trajectory.csv``, ``summary.json`` and figures.

Column contract of ``trajectory.csv`` (stable; users' scripts rely on it)::

    t, y, yr, u, [v,] theta_hat.<name> (one per estimated parameter), e_hat.1 ... e_hat.n

``v = u^(m)`` (the controller's output, slide 5) is written only for models with ``m > 0``;
for ``m = 0`` it equals ``u`` and the columns are those of the first release.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from adaptctl.sim import SimulationResult


def trajectory_columns(result: SimulationResult) -> list[str]:
    n = result.e_hat.shape[1]
    has_v = any(s.startswith("z.") for s in result.state_names)
    return (["t", "y", "yr", "u"] + (["v"] if has_v else [])
            + [f"theta_hat.{k}" for k in result.theta_names]
            + [f"e_hat.{i + 1}" for i in range(n)])


def trajectory_table(result: SimulationResult) -> tuple[list[str], np.ndarray]:
    """The contract columns and their data, shape (N, ncols)."""
    cols = trajectory_columns(result)
    data = np.column_stack([result.t] + [result.signal(c) for c in cols[1:]])
    return cols, data


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".part")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_trajectory(result: SimulationResult, path: str | os.PathLike) -> Path:
    path = Path(path)
    cols, data = trajectory_table(result)
    tmp = path.with_suffix(".csv.part")
    np.savetxt(tmp, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
    os.replace(tmp, path)
    return path


def write_summary(summary: dict, path: str | os.PathLike) -> Path:
    path = Path(path)
    _atomic_write(path, json.dumps(summary, indent=2, default=_jsonable) + "\n")
    return path


def _jsonable(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")
