"""Writing results: ``trajectory.csv``, ``summary.json`` and figures.

Column contract of ``trajectory.csv`` (stable; users' scripts rely on it)::

    t, y, yr, u, theta_hat.<name> (one per estimated parameter), e_hat.1 ... e_hat.n
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from adaptctl.sim import SimulationResult


def trajectory_columns(result: SimulationResult) -> list[str]:
    n = result.e_hat.shape[1]
    return (["t", "y", "yr", "u"] + [f"theta_hat.{k}" for k in result.theta_names]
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
