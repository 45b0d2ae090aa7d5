"""adaptctl sliding-study: the sliding paper's comparisons, a CSV row per run and a figure."""

import csv

import pytest

from adaptctl.cli import main
from adaptctl.studies.sliding import COLUMNS, ROWS


def test_sliding_study_writes_rows_and_the_relay_chatters_more(tmp_path, capsys):
    out = tmp_path / "s"
    rc = main(["sliding-study", "--scenario", "sliding-flexjoint-nominal", "--out", str(out),
               "--plot", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    rows = list(csv.DictReader((out / "sliding_study.csv").open()))
    assert len(rows) == len(ROWS) and tuple(rows[0]) == COLUMNS
    assert all(r["status"] == "ok" for r in rows)
    by = {r["change"]: r for r in rows}
    smooth = float(by["defaults, RK4 (the relay rows' integrator)"]["sign_changes_per_s"])
    relay = float(by["controller relay (sign), RK4"]["sign_changes_per_s"])
    assert relay > 10 * smooth  # sign switching chatters, k tanh does not (docs/sliding.md)
    # at lambda = 0.01 the adaptive gains barely move in 10 s; at lambda = 1 they fall
    assert float(by["defaults"]["theta_o4_ratio"]) > float(by["lambda = 1"]["theta_o4_ratio"])
    assert (out / "sliding_study.png").stat().st_size > 10_000


def test_sliding_study_refuses_an_unknown_scenario(capsys):
    with pytest.raises(SystemExit) as e:  # argparse's usage error: exit status 2
        main(["sliding-study", "--scenario", "khalil-ex1-unknown"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice" in err and "Traceback" not in err


# --- on the sweep engine: the numbers, Ctrl-C and resume, a changed definition -----------

import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from adaptctl.errors import ParameterError  # noqa: E402
from adaptctl.scenarios import get  # noqa: E402
from adaptctl.studies import sliding as sl  # noqa: E402

NOMINAL = "sliding-flexjoint-nominal"
#: a short horizon (6 s: the [5, 10] s window still holds points) and four structural kinds
SHORT = (({"T": "6"}, "defaults"), ({"T": "6", "k_o": "100"}, "k_o = 100"),
         ({"T": "6", "controller_relay": "1", "method": "rk4"}, "controller relay, RK4"),
         ({"T": "6", "lam_o": "1", "lam_c": "1"}, "lambda = 1"))
NUM = [c for c in COLUMNS if c not in ("scenario", "change", "overrides", "status", "wall_s")]


def _csv_rows(out):
    return [({k: r[k] for k in ("scenario", "change", "overrides", "status")},
             [float(r[c]) for c in NUM]) for r in csv.DictReader((out / "sliding_study.csv")
                                                                 .open())]


@pytest.fixture(scope="module")
def short_reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("lref") / "s"
    rows = sl.sliding_study([NOMINAL], SHORT, out_dir=out)
    return rows, _csv_rows(out)


def test_sliding_rows_equal_runs_done_one_by_one(short_reference):
    # each row run on its own (Scenario.run) and measured by the scenario's own metrics
    rows, _ = short_reference
    sc = get(NOMINAL)
    assert [r["change"] for r in rows] == [c for _, c in SHORT]
    for (over, change), row in zip(SHORT, rows):
        res, setup, values = sc.run(dict(over))
        assert res.status == row["status"] == "ok"
        m = sc.metrics(res, setup, values)
        ch = m["chattering_after_1s"]
        th4 = res.signal("theta_o.4")
        want = [m["max_error_5_10s"], *m["u_range_after_1s"], ch["sign_changes_per_s"],
                ch["total_variation_per_s"], ch["high_frequency_power_share"],
                th4[-1] / th4[0], res.signal("eta")[-1]]
        assert [row[c] for c in NUM] == want, change  # bit for bit


def _interrupt_metrics_at(monkeypatch, k):
    """Make the k-th run's metrics call raise KeyboardInterrupt (as Ctrl-C would)."""
    calls = []
    orig = sl._metrics

    def interrupted(*a):
        calls.append(1)
        if len(calls) == k:
            raise KeyboardInterrupt
        return orig(*a)

    monkeypatch.setattr(sl, "_metrics", interrupted)


def test_sliding_ctrl_c_then_resume_loses_and_duplicates_nothing(short_reference, tmp_path,
                                                                 monkeypatch):
    _, want = short_reference
    out = tmp_path / "s"
    _interrupt_metrics_at(monkeypatch, 3)
    with pytest.raises(KeyboardInterrupt):
        sl.sliding_study([NOMINAL], SHORT, out_dir=out)
    kept = _csv_rows(out)
    assert 0 < len(kept) < len(SHORT) and all(r in want for r in kept)
    monkeypatch.undo()
    sl.sliding_study([NOMINAL], SHORT, out_dir=out)
    assert _csv_rows(out) == want
    runs = pq.read_table(out / NOMINAL / "runs.parquet").column("run").to_pylist()
    assert sorted(runs) == [0, 1, 2, 3]


def test_sliding_second_call_runs_nothing_and_other_rows_are_refused(short_reference,
                                                                     tmp_path, monkeypatch):
    _, want = short_reference
    out = tmp_path / "s"
    sl.sliding_study([NOMINAL], SHORT, out_dir=out)
    calls = []
    orig = sl._metrics
    monkeypatch.setattr(sl, "_metrics", lambda *a: calls.append(1) or orig(*a))
    (out / "sliding_study.csv").unlink()  # only a view of the runs: written again
    sl.sliding_study([NOMINAL], SHORT, out_dir=out)
    assert calls == [] and _csv_rows(out) == want
    with pytest.raises(ParameterError, match="another definition"):
        sl.sliding_study([NOMINAL], SHORT[:3], out_dir=out)
    with pytest.raises(ParameterError, match="another definition"):
        sl.sliding_study([NOMINAL], SHORT[:3] + (({"T": "6", "lam_o": "2"}, "x"),),
                         out_dir=out)
    assert _csv_rows(out) == want


def test_sliding_cli_ctrl_c_exits_130_and_the_same_command_resumes(tmp_path, monkeypatch,
                                                                   capsys):
    out = tmp_path / "s"
    argv = ["sliding-study", "--scenario", NOMINAL, "--out", str(out), "--quiet"]
    _interrupt_metrics_at(monkeypatch, 5)
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "resume" in err and "Traceback" not in err
    assert len(list(csv.DictReader((out / "sliding_study.csv").open()))) == 4
    monkeypatch.undo()
    calls = []
    orig = sl._metrics
    monkeypatch.setattr(sl, "_metrics", lambda *a: calls.append(1) or orig(*a))
    assert main(argv) == 0
    assert len(calls) == len(ROWS) - 4  # only the missing rows
    rows = list(csv.DictReader((out / "sliding_study.csv").open()))
    assert [r["change"] for r in rows] == [c for _, c in ROWS]
    assert np.all([r["status"] == "ok" for r in rows])


def test_sliding_refuses_a_directory_of_an_earlier_version(tmp_path, capsys):
    out = tmp_path / "s"
    out.mkdir()
    (out / "sliding_study.csv").write_text(",".join(COLUMNS) + "\n")
    assert main(["sliding-study", "--scenario", NOMINAL, "--out", str(out), "--quiet"]) == 2
    assert "earlier adaptctl" in capsys.readouterr().err
