"""``adaptctl report DIR``: one self-contained HTML page for a sweep or for a single run.

For a sweep directory (``study.json`` and ``runs.parquet/`` of ``adaptctl sweep``,
``docs/sweeps.md``) the page shows the study definition, the distribution of every metric
over the runs that completed, every metric against every swept parameter, the worst runs by
a metric with their trajectories, and the runs that failed with their messages. The worst
runs' trajectories come from ``DIR/trajectories/run-NNNNNN.csv`` where the sweep kept them;
the others are simulated again: a run is a pure function of ``study.json`` and its index
(:func:`adaptctl.studies.sweep.rerun`).

For a run directory (``trajectory.csv`` and ``summary.json`` of ``adaptctl run --out``) it
shows the scenario's figure (``figure.png`` where ``--plot`` wrote it, otherwise drawn
again from ``trajectory.csv``), the summary's numbers, the parameters and the design
constants.

The figures are PNG embedded as base64 ``data:`` URLs and the style sheet is inline, so the
page needs no other file and no network. Every string read from a file is escaped
(:func:`html.escape`), and the page is written atomically
(:func:`adaptctl.io.atomic_write_text`).
"""

from __future__ import annotations

import html
import io as _io
import json
import math
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from adaptctl.errors import AdaptctlError, ParameterError
from adaptctl.report import figures

__all__ = ["write_report", "main"]

REPORT = "report.html"
#: How many failed runs the failures table lists (the count is always given).
MAX_FAILURES = 200
#: The most runs a scatter figure draws (evenly spaced by run index beyond it).
MAX_POINTS = 50_000


def _silent(text: str) -> None:
    """The default ``progress`` of :func:`write_report`: says nothing."""


_PNG = b"\x89PNG\r\n\x1a\n"

_STYLE = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1250px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
td, th { border: 1px solid #ccc; padding: 2px 6px; text-align: left; vertical-align: top; }
th { background: #f0f0f0; } td.num { text-align: right; font-family: monospace; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; font-size: 0.8em; }
img { max-width: 100%; display: block; margin: 0.4em 0; }
.note { color: #666; font-size: 0.85em; }
"""


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _num(v) -> str:
    if isinstance(v, bool) or v is None:
        return _e(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return "NaN" if math.isnan(v) else f"{float(v):.6g}"
    return _e(v)


def _item(x):
    return x.item() if hasattr(x, "item") else x


def _img(b64: str, alt: str) -> str:
    return f'<img src="data:image/png;base64,{b64}" alt="{_e(alt)}">'


def _table(header, rows) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = []
    for row in rows:
        cells = []
        for v in row:
            numeric = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
                v, bool)
            cells.append(f'<td class="num">{_num(v)}</td>' if numeric else f"<td>{_e(v)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def _page(title: str, sections: list[str]) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{_e(title)}</title><style>{_STYLE}</style></head><body>"
            f"<h1>{_e(title)}</h1>" + "\n".join(sections) + "</body></html>\n")


def _read_json(path: Path) -> dict:
    from adaptctl import io

    try:
        d = io.read_json(path)
    except FileNotFoundError:
        raise ParameterError(f"cannot read {path}: it does not exist") from None
    if not isinstance(d, dict):
        raise ParameterError(f"{path} does not hold a JSON object")
    return d


#: Column names of a trajectory: letters, digits, ``_`` and ``.`` (the contract's names).
_COLUMN = re.compile(r"^[A-Za-z_][A-Za-z0-9_.]{0,99}$")


def read_trajectory(path: Path) -> tuple[list[str], np.ndarray]:
    """``trajectory.csv``'s header and data, shape (N, ncols); numbers only.

    Read with :func:`adaptctl.io.read_text` (no link followed, regular files only). A
    message about a malformed file names the file and the line, never what the line holds
    (the file may not be a trajectory at all).
    """
    from adaptctl import io

    hint = f"{path} is not a trajectory adaptctl wrote; delete it to have it simulated again"
    try:
        text = io.read_text(path)
    except FileNotFoundError:
        raise ParameterError(f"cannot read {path}: it does not exist") from None
    except AdaptctlError as exc:
        raise ParameterError(exc.message, hint=hint) from None
    head, _, body = text.partition("\n")
    cols = head.strip().split(",")
    if not all(_COLUMN.match(c) for c in cols):
        raise ParameterError(f"{path}: line 1 is not a header of column names", hint=hint)
    try:
        data = np.loadtxt(_io.StringIO(body), delimiter=",", ndmin=2, dtype=float)
    except ValueError as exc:  # its text quotes the line: only the row number is kept
        m = re.search(r"row (\d+)", str(exc))
        where = f"data row {m.group(1)}" if m else "a line"
        raise ParameterError(f"{path}: {where} is not a row of {len(cols)} numbers",
                             hint=hint) from None
    if data.size == 0:
        data = np.empty((0, len(cols)))
    if data.shape[1] != len(cols):
        raise ParameterError(f"{path}: {len(cols)} column names but {data.shape[1]} columns",
                             hint=hint)
    return cols, data


# ---------------------------------------------------------------------------------------
# a sweep


def _study_page(out: Path, by: str | None, worst: int, _say=_silent) -> str:
    import pyarrow as pa

    from adaptctl.studies.sweep import _worst, read_runs, rerun

    spec = _read_json(out / "study.json")
    _check_spec(spec, out / "study.json")
    title = f"Study of {spec.get('scenario', '?')}: {out.name}"
    parts = out / "runs.parquet"
    _say(f"reading {parts}")
    table = read_runs(out) if any(parts.glob("part-*.parquet")) else None
    sections = ["<h2>Study definition</h2>", _definition(spec)]
    if table is None or table.num_rows == 0:
        sections.append("<p>No runs are written yet.</p>")
        return _page(title, sections)
    names = [str(g[0]) for g in spec.get("grids", [])] + [str(r[0]) for r in
                                                          spec.get("random", [])]
    cols = table.column_names
    metrics = [c for c in cols if c not in ("run", "status", "message", "steps")
               and c not in names and pa.types.is_floating(table.schema.field(c).type)]
    col = {c: np.asarray(table.column(c).to_numpy(zero_copy_only=False)) for c in cols
           if c != "message"}
    status = np.asarray(table.column("status").to_pylist(), dtype=object)
    ok = status == "ok"
    R = table.num_rows
    sections.append(f"<p>{R} runs of {_num(spec.get('runs', R))}; {int(ok.sum())} ok, "
                    f"{R - int(ok.sum())} not ok.</p>")
    values = {m: col[m].astype(float) for m in metrics}
    sections.append("<h2>Distribution of each metric</h2>"
                    "<p class=\"note\">Histograms over the runs with status ok.</p>")
    if metrics:
        _say(f"drawing the histograms of {len(metrics)} metrics over {R} runs")
        sections.append(_img(figures.png_base64(figures.histograms(values, ok)),
                             "histograms of the metrics"))
    sections.append("<h2>Each metric against each swept parameter</h2>")
    # a scatter of millions of points costs minutes of drawing markers (2,000,000 rows:
    # 35 s here, 6 min reported) and shows nothing more: at most MAX_POINTS of them,
    # evenly spaced by run, are drawn, and the page says so (the histograms use every run)
    pick = (np.linspace(0, R - 1, MAX_POINTS).astype(np.int64) if R > MAX_POINTS
            else slice(None))
    if R > MAX_POINTS:
        _say(f"{R} runs: the scatter figures draw {MAX_POINTS} of them")
        sections.append(f'<p class="note">{MAX_POINTS} of the {R} runs are drawn (every '
                        f"{R / MAX_POINTS:.3g}th by run index); runs.parquet holds them "
                        "all.</p>")
    sub_col = {c: v[pick] for c, v in col.items()}
    sub_values = {m: v[pick] for m, v in values.items()}
    for p in names:
        if p in col:
            _say(f"drawing the metrics against {p}")
            sections.append(f"<h3>{_e(p)}</h3>")
            sections.append(_img(figures.png_base64(figures.scatter(
                p, sub_col[p], sub_values, ok[pick])), f"metrics against {p}"))
    if not names:
        sections.append("<p>No parameter is swept.</p>")
    by = by or ("rms_error_last_10s" if "rms_error_last_10s" in metrics
                else (metrics[0] if metrics else None))
    if by is not None and by not in metrics:
        raise ParameterError(f"--by {by!r} is not a metric column of this study",
                             hint="one of: " + ", ".join(metrics))
    sections += _plane(names, sub_col, sub_values, ok[pick], by)
    if by is not None and worst > 0:
        _say(f"the {worst} worst runs by |{by}|")
        sections += _worst_runs(out, table, col, names, by, _worst(table, by, worst), rerun)
    sections += _failures(table, names, ok)
    return _page(title, sections)


def _check_spec(spec: dict, path: Path) -> None:
    """The shape of the fields the page reads from ``study.json`` (the file is input: any
    JSON may be there); a study definition that does not have it is refused, naming the
    field."""
    def pairs(key, second):
        v = spec.get(key, [])
        return isinstance(v, list) and all(
            isinstance(x, list) and len(x) == 2 and isinstance(x[0], str) and second(x[1])
            for x in v)

    def bad(field):
        raise ParameterError(f"{path}: its field {field!r} is not that of a study definition",
                             hint=f"{path} is not a file adaptctl sweep wrote; restore or "
                             "delete it")

    if not pairs("grids", lambda v: isinstance(v, list)):
        bad("grids")
    if not pairs("random", lambda v: isinstance(v, str)):
        bad("random")
    for key in ("parameters", "metrics_tolerances"):
        if not isinstance(spec.get(key, {}), dict):
            bad(key)
    if not isinstance(spec.get("scenario", ""), str):
        bad("scenario")


#: Metrics drawn over the plane of two swept parameters: how long the run takes to settle
#: and its estimates to converge (beside the metric that ranks the worst runs).
_PLANE_METRICS = ("settling_time",)
_PLANE_PREFIXES = ("theta_converge_time.",)


def _plane(names, col, values, ok, by) -> list[str]:
    """The first two numeric swept parameters as a plane, the convergence metrics as the
    colour of each run (for Example 1's Omega: which true (a, c) converge slowly)."""
    numeric = [p for p in names if p in col and np.asarray(col[p]).dtype.kind in "fiu"]
    if len(numeric) < 2:
        return []
    px, py = numeric[:2]
    chosen = [m for m in values if m.startswith(_PLANE_PREFIXES) or m in _PLANE_METRICS]
    if by is not None and by not in chosen:
        chosen.append(by)
    if not chosen:
        return []
    fig = figures.plane(px, col[px], py, col[py], {m: values[m] for m in chosen}, ok)
    return [f"<h2>Over the plane of {_e(px)} and {_e(py)}</h2>",
            f'<p class="note">Each run at its ({_e(px)}, {_e(py)}), coloured by the metric: '
            "where the runs settle and their estimates converge slowly.</p>",
            _img(figures.png_base64(fig), f"metrics over the plane of {px} and {py}")]


def _definition(spec: dict) -> str:
    rows = []
    for k in ("scenario", "feedback", "seed", "n", "runs", "metrics_window_s"):
        if k in spec:
            rows.append((k, spec[k]))
    for k, vals in spec.get("grids", []):
        rows.append((f"grid {k}", ", ".join(_num(v) for v in vals)))
    for k, text in spec.get("random", []):
        rows.append((f"random {k}", text))
    for k, v in (spec.get("metrics_tolerances") or {}).items():
        rows.append((f"tolerance {k}", v))
    params = sorted((spec.get("parameters") or {}).items(), key=lambda kv: str(kv[0]))
    return (_table(("", "value"), rows) + "<details><summary>parameters (not swept) and "
            f"the whole study.json</summary>{_table(('parameter', 'value'), params)}"
            f"<pre>{_e(json.dumps(spec, indent=2, sort_keys=True))}</pre></details>")


def _worst_runs(out, table, col, names, by, runs, rerun) -> list[str]:
    s = [f"<h2>The worst runs by |{_e(by)}|</h2>"]
    if not runs:
        return s + ["<p>No run has a finite value of this metric.</p>"]
    pos = {int(r): i for i, r in enumerate(col["run"].tolist())}
    header = ["run", *names, "status", by]
    s.append(_table(header, [[r, *[_item(col[n][pos[r]]) for n in names],
                              str(table.column("status")[pos[r]].as_py()),
                              float(col[by][pos[r]])] for r in runs]))
    kept = {r: out / "trajectories" / f"run-{r:06d}.csv" for r in runs}
    again = [r for r in runs if not kept[r].is_file()]
    results, why = {}, None
    if again:
        try:
            results = rerun(out, again)
        except AdaptctlError as exc:
            why = str(exc)
    for r in runs:
        point = ", ".join(f"{n} = {_num(_item(col[n][pos[r]]))}" for n in names)
        label = f"run {r} ({point}): {by} = {_num(float(col[by][pos[r]]))}"
        if kept[r].is_file():
            cols, data = read_trajectory(kept[r])
            source = f"kept by the sweep: trajectories/{kept[r].name}"
        elif isinstance(results.get(r), str) or r not in results:
            s.append(f"<h3>{_e(label)}</h3><p>No trajectory: "
                     f"{_e(results.get(r) or why or 'not simulated')}</p>")
            continue
        else:
            from adaptctl.io import trajectory_table

            cols, data = trajectory_table(results[r])
            source = "simulated again from study.json and the run index"
        s.append(f"<h3>{_e(label)}</h3><p class=\"note\">{_e(source)}</p>")
        s.append(_img(figures.png_base64(figures.trajectory(cols, data, label)),
                      f"trajectory of run {r}"))
        s.append(_chattering(cols, data))
    return s


def _chattering(cols, data) -> str:
    """The chattering measures of ``u`` on the recorded trajectory (a post-hoc measure: the
    sweep's columns cannot hold it), on a grid no finer than the save grid."""
    from adaptctl.analysis.chattering import chattering

    if "u" not in cols or "t" not in cols or data.shape[0] < 3:
        return ""
    t, u = data[:, cols.index("t")], data[:, cols.index("u")]
    grid = max(1e-3, float(np.median(np.diff(t))))
    try:
        ch = chattering(t, u, grid=grid)
    except AdaptctlError:
        return ""
    keys = ("sign_changes_per_s", "total_variation_per_s", "high_frequency_power_share")
    return (f'<p class="note">chattering of u (adaptctl.analysis.chattering, '
            f'{_num(grid)} s grid, above {_num(ch["cutoff_hz"])} Hz)</p>'
            + _table(keys, [[float(ch[k]) for k in keys]]))


def _failures(table, names, ok) -> list[str]:
    bad = np.flatnonzero(~ok)
    s = [f"<h2>Failures ({bad.size})</h2>"]
    if not bad.size:
        return s + ["<p>Every run completed (status ok).</p>"]
    cols = ["run", *names, "status", "message"]
    data = {c: table.column(c).to_pylist() for c in cols}
    rows = [[data[c][i] for c in cols] for i in bad[:MAX_FAILURES]]
    s.append(_table(cols, rows))
    if bad.size > MAX_FAILURES:
        s.append(f"<p class=\"note\">The first {MAX_FAILURES} of {bad.size}; all are in "
                 "runs.parquet (status column).</p>")
    return s


# ---------------------------------------------------------------------------------------
# a single run


def _run_page(out: Path) -> str:
    summary = _read_json(out / "summary.json")
    name = summary.get("scenario", "?")
    title = f"Run of {name}: {out.name}"
    sections = []
    if summary.get("citation"):
        sections.append(f"<p>{_e(summary['citation'])}</p>")
    sections.append(f"<p>status {_e(summary.get('status', '?'))}: "
                    f"{_e(summary.get('message', ''))}</p>")
    sections.append("<h2>The scenario's figure</h2>")
    fig_png = out / "figure.png"
    png = None
    if fig_png.is_file():
        from adaptctl import io

        png = io.read_bytes(fig_png, limit=64 << 20)
    if png is not None and png[:8] == _PNG:
        import base64

        sections.append('<p class="note">figure.png (adaptctl run --plot)</p>')
        sections.append(_img(base64.b64encode(png).decode("ascii"), "the scenario's figure"))
    else:
        cols, data = read_trajectory(out / "trajectory.csv")
        fig, note = _scenario_figure(name, summary, cols, data)
        sections.append(f'<p class="note">{_e(note)}</p>')
        sections.append(_img(figures.png_base64(fig), "the scenario's figure"))
    scalars = []
    for k, v in summary.items():  # numbers, and the numbers of a nested dict (chattering)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            scalars.append((k, v))
        elif isinstance(v, dict) and k not in ("design", "parameters", "final_estimates",
                                               "true_parameters", "integrator"):
            scalars += [(f"{k}.{kk}", vv) for kk, vv in v.items()
                        if isinstance(vv, (int, float)) and not isinstance(vv, bool)]
        elif isinstance(v, list) and v and all(isinstance(x, (int, float)) for x in v):
            scalars.append((k, ", ".join(_num(x) for x in v)))
    est = summary.get("final_estimates") or {}
    true = summary.get("true_parameters") or {}
    sections.append("<h2>Results</h2>" + _table(("", "value"), scalars))
    if est:
        sections.append(_table(("parameter", "final estimate", "true"),
                               [(k, v, true.get(k, "")) for k, v in est.items()]))
    sections.append("<h2>Design constants</h2>" + _nested(summary.get("design") or {}))
    sections.append("<h2>Parameters</h2>" + _nested(summary.get("parameters") or {}))
    return _page(title, sections)


def _nested(d: dict) -> str:
    rows = []
    for k, v in d.items():
        text = v if isinstance(v, (int, float, str)) and not isinstance(v, bool) else \
            json.dumps(v, default=str)
        if isinstance(text, str) and len(text) > 300:
            text = text[:300] + " ..."
        rows.append((k, text))
    return _table(("name", "value"), rows)


def _scenario_figure(name, summary, cols, data):
    """The scenario's own figure, from ``trajectory.csv``; a generic one if it cannot be."""
    from adaptctl.sim.result import SimulationResult

    hat = ("theta_hat.", "e_hat.", "z_hat.", "theta_o.")
    xs = [i for i, c in enumerate(cols[1:], 1) if c.startswith(hat) or c == "eta"]
    ss = [i for i in range(1, len(cols)) if i not in xs]
    res = SimulationResult(t=data[:, 0], states=data[:, xs], signals=data[:, ss],
                           state_names=tuple(cols[i] for i in xs),
                           signal_names=tuple(cols[i] for i in ss),
                           status=str(summary.get("status", "ok")))
    try:
        from adaptctl.analysis.design_cache import reporting_to
        from adaptctl.scenarios import get

        sc = get(name)
        if sc.figure is None:
            raise ParameterError(f"scenario {name} has no figure")
        values = sc.resolve(summary.get("parameters") or {})
        feedback = (summary.get("design") or {}).get("feedback", "output")
        with reporting_to(None):
            setup, values = sc.build(values, feedback)
        figures.pyplot()
        return sc.figure(res, setup, values), f"the figure of {name}, from trajectory.csv"
    except (AdaptctlError, KeyError, ValueError, IndexError, TypeError) as exc:
        return (figures.trajectory(cols, data, f"{name}"),
                f"trajectory.csv (the scenario's own figure could not be drawn: {exc})")


# ---------------------------------------------------------------------------------------
# the entry points


def write_report(directory, *, by: str | None = None, worst: int = 3,
                 progress: Callable[[str], None] | None = None) -> Path:
    """Write ``DIR/report.html`` for a sweep or a run directory; returns its path.

    Parameters
    ----------
    directory : path
        A sweep's ``--out`` (``study.json``, ``runs.parquet/``) or a run's ``--out``
        (``trajectory.csv``, ``summary.json``).
    by : str, optional
        The metric that ranks the worst runs (default ``rms_error_last_10s``).
    worst : int
        How many worst runs to show with their trajectories.
    progress : callable, optional
        ``progress(text)`` is told each step of a large study's page (reading the parts,
        drawing the figures); the command line prints it on stderr.

    Raises
    ------
    ParameterError
        A directory that is neither, or whose files cannot be read.
    """
    from adaptctl import io

    if isinstance(directory, str) and not directory.strip():
        raise ParameterError("the report's directory is empty", hint="give the --out DIR of "
                             "adaptctl sweep or of adaptctl run")
    out = Path(directory)
    if isinstance(worst, bool) or not isinstance(worst, (int, np.integer)) or worst < 0:
        raise ParameterError(f"--worst {worst!r}: need a whole number >= 0")
    io.refuse_links(out)  # nothing read or written here follows a link out of DIR
    _remove_stale_reports(out)
    if (out / "study.json").is_file() and (out / "runs.parquet").is_dir():
        page = _study_page(out, by, int(worst), progress or _silent)
    elif (out / "trajectory.csv").is_file() and (out / "summary.json").is_file():
        page = _run_page(out)
    else:
        raise ParameterError(f"{out} is neither a sweep directory (study.json and "
                             "runs.parquet/) nor a run directory (trajectory.csv and "
                             "summary.json)", hint="give the --out DIR of adaptctl sweep "
                             "or of adaptctl run")
    return io.atomic_write_text(out / REPORT, page)


def _remove_stale_reports(out: Path, age_s: float = 300.0) -> None:
    """Delete ``.report.html.*.tmp`` left by a killed report (older than ``age_s``: a
    report running beside this one keeps its own; reports take no lock)."""
    import os
    import stat
    import time

    if not out.is_dir():
        return
    now = time.time()
    for e in os.scandir(out):
        if e.name.startswith(".report.html.") and e.name.endswith(".tmp"):
            try:
                st = e.stat(follow_symlinks=False)
                if stat.S_ISREG(st.st_mode) and now - st.st_mtime > age_s:
                    os.unlink(e.path)
            except OSError:
                pass
