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
#: Reduction names of ``summary_reductions`` -> the column names of ``summary.json`` (the
#: default 10 s window; :func:`red_column` names them for another window).
RED_COLUMN = {"rms_e": "rms_error_last_10s", "max_abs_e": "max_error_last_10s"}


def red_column(reduction: str, window: float = 10.0) -> str:
    """The ``runs.parquet`` column of a reduction: ``rms_e`` -> ``rms_error_last_10s`` over
    the default 10 s window, ``rms_error_last_2s`` over a 2 s one (``window`` by ``%g``);
    any other reduction keeps its name."""
    if reduction not in RED_COLUMN:
        return reduction
    return RED_COLUMN[reduction].replace("_10s", f"_{float(window):g}s")


def columns(theta_names: Sequence[str], swept: Sequence[str], reductions: Sequence[str],
            extra: Sequence[str] = (), window: float = 10.0) -> tuple[str, ...]:
    """The column names of ``runs.parquet``, in order (see the module docstring); ``extra``
    (a study's :class:`~adaptctl.analysis.metrics.TrajectoryMetrics`) after the reductions;
    ``window`` the error window that names ``rms_error_last_<window>s`` and its maximum."""
    return (("run", *swept, "status", "message")
            + tuple(red_column(r, window) for r in reductions) + tuple(extra)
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


def _read_part(path: Path, hint: str):
    """One part file as a table; a damaged one (truncated, not Parquet, unreadable) is a
    :class:`ParameterError` naming it."""
    import pyarrow.parquet as pq

    from adaptctl import io

    try:
        data = io.read_bytes(path)  # a regular file, not through a link, non-blocking
    except FileNotFoundError:
        raise ParameterError(f"{path} disappeared while it was read", hint=hint) from None
    except ParameterError as exc:
        raise ParameterError(exc.message, hint=hint) from None
    try:
        return pq.read_table(_io.BytesIO(data))
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds for a damaged file
        raise ParameterError(f"cannot read {path}: it is not a complete Parquet file "
                             f"({type(exc).__name__})", hint=hint) from None


def _read_parts(parts_dir: Path, schema, definition: SweepDefinition, text_cols) -> list:
    """The tables of the part files already written, checked against the definition."""
    hint = f"delete {parts_dir.parent} (or use another --out) to start the study over"
    tables, seen = [], set()
    if not parts_dir.is_dir():
        return tables
    for tmp in parts_dir.glob(".part-*.tmp"):  # a write that SIGKILL interrupted
        tmp.unlink(missing_ok=True)
    for path in sorted(parts_dir.glob("part-*.parquet")):
        t = _read_part(path, hint)
        if t.schema.names != schema.names:
            raise ParameterError(f"{path} has the columns {t.schema.names}, not those of "
                                 "this study", hint=hint)
        try:
            t = t.cast(schema)
        except Exception as exc:  # noqa: BLE001 - ArrowInvalid, ArrowNotImplementedError
            raise ParameterError(f"{path}: its columns do not have the types of this study "
                                 f"({type(exc).__name__})", hint=hint) from None
        runs = t.column("run").to_pylist()
        for i, r in enumerate(runs):
            if r is None or not 0 <= r < definition.n_runs:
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
    """The rows of a study directory's ``runs.parquet``, sorted by ``run`` (a pyarrow Table).

    Each part is read on its own (:func:`_read_part`), so that a damaged or foreign one is
    named in the message; every part must hold the columns ``run``, ``status`` and
    ``message`` and the same columns as the others.
    """
    import pyarrow as pa

    path = Path(out_dir) / PARTS
    if not path.exists():
        raise ParameterError(f"{path} does not exist", hint="run adaptctl sweep ... --out DIR")
    if path.is_symlink() or not path.is_dir():
        raise ParameterError(f"{path} is not a directory of part files",
                             hint=f"{path} was not written by adaptctl sweep")
    hint = "delete or restore the part, or run the study again into another --out"
    tables = []
    for part in sorted(path.glob("part-*.parquet")):
        t = _read_part(part, hint)
        missing = [c for c in ("run", "status", "message") if c not in t.schema.names]
        if missing:
            raise ParameterError(f"{part} has no column {missing[0]!r}: it is not a part "
                                 "of a study", hint=hint)
        if tables and t.schema.names != tables[0].schema.names:
            raise ParameterError(f"{part} has other columns than the parts before it",
                                 hint=hint)
        tables.append(t)
    if not tables:
        raise ParameterError(f"{path} holds no part files", hint="run adaptctl sweep ... --out DIR")
    try:
        table = pa.concat_tables(tables, promote_options="permissive")
        return table.sort_by("run")
    except Exception as exc:  # noqa: BLE001 - parts whose column types disagree
        raise ParameterError(f"the parts in {path} do not fit together "
                             f"({type(exc).__name__})", hint=hint) from None


def finished_rows(out_dir) -> tuple[bool, int]:
    """Whether ``out_dir`` (``None``: no directory) holds part files, and how many rows they
    hold: what a study resumes from and counts in its progress. A damaged part counts 0
    here; the sweep refuses it itself, naming it."""
    if out_dir is None or not any((Path(out_dir) / PARTS).glob("part-*.parquet")):
        return False, 0
    try:
        return True, read_runs(out_dir).num_rows
    except ParameterError:
        return True, 0
