"""The files of a sweep: ``runs.parquet/``, a directory of atomic Parquet part files.

Each part is one batch of finished runs, written to a hidden temporary name and renamed into
place (:func:`adaptctl.io.atomic_write_bytes`), so a SIGKILL loses at most the batch in
flight and never damages a written part; readers (pyarrow, pandas) ignore the hidden
temporaries. See :mod:`adaptctl.studies.sweep` for the columns.
"""

from __future__ import annotations

import io as _io
import os
from collections.abc import Sequence
from pathlib import Path

from adaptctl.errors import ParameterError
from adaptctl.studies.sweep_spec import SweepDefinition

PARTS = "runs.parquet"
#: Reduction names of ``summary_reductions`` -> the column names of ``summary.json``.
RED_COLUMN = {"rms_e": "rms_error_last_10s", "max_abs_e": "max_error_last_10s"}


def columns(theta_names: Sequence[str], swept: Sequence[str], reductions: Sequence[str],
            extra: Sequence[str] = ()) -> tuple[str, ...]:
    """The column names of ``runs.parquet``, in order (see the module docstring); ``extra``
    (a study's :class:`~adaptctl.studies.sweep.TrajectoryMetrics`) after the reductions."""
    return (("run", *swept, "status", "message")
            + tuple(RED_COLUMN.get(r, r) for r in reductions) + tuple(extra)
            + tuple(f"theta_hat.{k}" for k in theta_names)
            + tuple(f"theta_err.{k}" for k in theta_names) + ("steps",))


def _schema(cols, text_cols):
    import pyarrow as pa

    fields = []
    for c in cols:
        if c in ("run", "steps"):
            fields.append(pa.field(c, pa.int64()))
        elif c in ("status", "message") or c in text_cols:
            fields.append(pa.field(c, pa.string()))
        else:
            fields.append(pa.field(c, pa.float64()))
    return pa.schema(fields)


def _read_parts(parts_dir: Path, schema, definition: SweepDefinition, text_cols) -> list:
    """The tables of the part files already written, checked against the definition."""
    import pyarrow.parquet as pq

    hint = f"delete {parts_dir.parent} (or use another --out) to start the study over"
    tables, seen = [], set()
    if not parts_dir.exists():
        return tables
    for tmp in parts_dir.glob(".part-*.tmp"):  # a write that SIGKILL interrupted
        tmp.unlink(missing_ok=True)
    for path in sorted(parts_dir.glob("part-*.parquet")):
        try:
            t = pq.read_table(path)
        except Exception as exc:  # pyarrow raises several kinds for a damaged file
            raise ParameterError(f"cannot read {path}: {exc}", hint=hint) from None
        if t.schema.names != schema.names:
            raise ParameterError(f"{path} has the columns {t.schema.names}, not those of "
                                 "this study", hint=hint)
        t = t.cast(schema)
        runs = t.column("run").to_pylist()
        for i, r in enumerate(runs):
            if not 0 <= r < definition.n_runs:
                raise ParameterError(f"{path}: run {r} is not a run of this study", hint=hint)
            if r in seen:
                raise ParameterError(f"{path}: run {r} is already in another part", hint=hint)
            seen.add(r)
        point_cols = {k: t.column(k).to_pylist() for k in definition.names}
        for i, r in enumerate(runs):  # the rows were made by this definition
            expect = definition.point(r)
            for k, v in expect.items():
                if point_cols[k][i] != v:
                    raise ParameterError(f"{path}: run {r} has {k} = {point_cols[k][i]!r}, "
                                         f"but this study's run {r} has {v!r}", hint=hint)
        tables.append(t)
    return tables


def _write_part(parts_dir: Path, index: int, rows: list[dict], schema) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from adaptctl import io

    table = pa.Table.from_pylist(rows, schema=schema)
    buf = _io.BytesIO()
    pq.write_table(table, buf)
    path = parts_dir / f"part-{index:05d}.parquet"
    io.atomic_write_bytes(path, buf.getvalue())
    return path


def _next_part(parts: Path | None) -> int:
    idx = [int(p.name[5:10]) for p in parts.glob("part-*.parquet") if p.name[5:10].isdigit()]
    return max(idx) + 1 if idx else 0


def read_runs(out_dir: str | os.PathLike):
    """The rows of a study directory's ``runs.parquet``, sorted by ``run`` (a pyarrow Table)."""
    import pyarrow.parquet as pq

    path = Path(out_dir) / PARTS
    if not path.exists():
        raise ParameterError(f"{path} does not exist", hint="run adaptctl sweep ... --out DIR")
    return pq.read_table(path).sort_by("run")
