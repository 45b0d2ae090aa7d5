"""``adaptctl study`` on the sweep engine (issues 9 and 12): Ctrl-C and resume, the files, a
changed definition refused, one writer per directory, and the numbers against runs done
one by one."""

import csv
import json
import threading

import numpy as np
import pyarrow.parquet as pq
import pytest

from adaptctl import io
from adaptctl.cli import main
from adaptctl.scenarios import get
from adaptctl.studies import STUDY_COLUMNS
from adaptctl.studies import epsilon as ep

ARGS = ["study", "khalil-ex2", "--eps", "0.02,0.01", "--d", "0,0.1", "--set", "T=1", "--quiet"]
NUMERIC = [c for c in STUDY_COLUMNS if c not in ("status", "wall_s")]


def _study(out, *extra):
    return main(ARGS + ["--out", str(out)] + list(extra))


def _rows(out):
    with open(out / "study.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _table(out):
    """The study's numbers by point, without the wall-clock times."""
    return {(float(r["eps"]), float(r["d"])): ([float(r[c]) for c in NUMERIC], r["status"])
            for r in _rows(out)}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted study: what every interrupted-and-resumed one must end with."""
    out = tmp_path_factory.mktemp("ref") / "s"
    assert _study(out) == 0
    table = _table(out)
    assert len(table) == 4
    return table


EX2_RECORD = ["y", "yr", "psi", "psi_s", "phi.theta", "phi_s.theta", "theta_hat.theta",
              "e.1", "e.2", "e.3", "e_hat.1", "e_hat.2", "e_hat.3"]


def test_rows_equal_runs_done_one_by_one(reference):
    # each point rebuilt and simulated on its own, the numbers recomputed here by hand
    from adaptctl.analysis.orders import decay_rate

    sc = get("khalil-ex2")
    for d in (0.0, 0.1):
        sf, _, _ = sc.run({"T": "1", "d": str(d)}, feedback="state")
        for eps in (0.02, 0.01):
            setup, _ = sc.build({"T": "1", "d": str(d), "eps": str(eps)})
            of = sc.simulate(setup, record=EX2_RECORD)
            assert np.array_equal(of.t, sf.t)
            t = of.t
            late = t >= 0.2  # t_skip: 20 % of T
            last = t >= 1 - 0.8 / 4  # the last quarter of the window
            e = of.signal("y") - of.signal("yr")
            dev = np.abs(of.signal("y") - sf.signal("y"))
            sat = ((of.signal("psi") != of.signal("psi_s"))
                   | (of.signal("phi.theta") != of.signal("phi_s.theta")))
            e_vec = np.array([of.signal(f"e.{i}") for i in (1, 2, 3)])
            eta = np.max([np.abs(of.signal(f"e.{i}") - of.signal(f"e_hat.{i}")) / eps ** (3 - i)
                          for i in (1, 2, 3)], axis=0)
            e_inf = np.abs(e_vec).max(axis=0)
            th = np.abs(of.signal("theta_hat.theta") - 1.0)  # the truth, theta = 1
            re, rt = decay_rate(t, e_inf, 0.2), decay_rate(t, th, 0.2)
            want = [eps, d, np.mean(e[late] ** 2), np.sqrt(np.mean(e[late] ** 2)),
                    np.max(np.abs(e[late])), np.mean(dev[late] ** 2), dev.max(),
                    dev[late].max(), np.mean(e**2), t[sat].max(), eta[late].max(),
                    re.rate, re.ci, rt.rate, rt.ci, e_inf[last].max(), th[last].max()]
            got, status = reference[(eps, d)]
            assert status == "ok"
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
            assert 0 < t[sat].max() < 0.5  # saturated during the peaking only (slide 29)


def test_files_and_the_definition(tmp_path):
    out = tmp_path / "s"
    assert _study(out, "--set", "gamma=12") == 0
    assert tuple(_rows(out)[0]) == STUDY_COLUMNS
    m = json.loads((out / "study.json").read_text())
    assert m["scenario"] == "khalil-ex2" and m["feedback"] == "output"
    assert m["grids"] == [["d", [0.0, 0.1]], ["eps", [0.02, 0.01]]]
    assert m["post"]["t_skip"] == 0.2 and m["post"]["study"] == "epsilon"
    assert m["parameters"]["gamma"] == 12.0 and m["parameters"]["T"] == 1.0
    assert "eps" not in m["parameters"] and "adaptctl" in m
    t = pq.read_table(out / "runs.parquet").sort_by("run")
    assert t.column("run").to_pylist() == [0, 1, 2, 3]
    # the study's numbers are columns of runs.parquet too, beside the sweep's metrics
    assert {"mse", "sup_dev_y", "max_error_last_10s", "peak_error"} <= set(t.schema.names)
    rows = _rows(out)
    np.testing.assert_array_equal(t.column("mse").to_numpy(), [float(r["mse"]) for r in rows])


@pytest.mark.parametrize("where,rows_kept", [("row", 2), ("reference", 2)])
def test_ctrl_c_stops_the_study_and_resume_completes_it(where, rows_kept, reference, tmp_path,
                                                        monkeypatch, capsys):
    # "row": Ctrl-C while the third row's numbers are computed; "reference": in the
    # state-feedback reference run of d = 0.1 (the first two rows are those of d = 0)
    out = tmp_path / "s"
    calls = []
    name = "_metrics" if where == "row" else "_run_point"
    orig = getattr(ep, name)

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == (3 if where == "row" else 2):
            raise KeyboardInterrupt
        return orig(*args, **kwargs)

    monkeypatch.setattr(ep, name, interrupted)
    assert _study(out) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "resume" in err and "Traceback" not in err
    rows = _rows(out)
    assert len(rows) == rows_kept and all(r["status"] == "ok" for r in rows)
    for point, value in _table(out).items():  # every row written is true
        assert value == reference[point]
    monkeypatch.undo()
    assert _study(out) == 0
    assert _table(out) == reference
    assert sorted(pq.read_table(out / "runs.parquet").column("run").to_pylist()) == [0, 1, 2, 3]


def test_resume_runs_nothing_twice_and_rewrites_a_lost_csv(reference, tmp_path, monkeypatch):
    out = tmp_path / "s"
    assert _study(out) == 0
    stored = (out / "study.csv").read_bytes()
    (out / "study.csv").write_text("eps,d,ms")  # damaged or lost: it is only a view
    runs, refs = [], []
    orig, orig_ref = ep._metrics, ep._run_point
    monkeypatch.setattr(ep, "_metrics", lambda *a: runs.append(1) or orig(*a))
    monkeypatch.setattr(ep, "_run_point", lambda *a: refs.append(1) or orig_ref(*a))
    assert _study(out) == 0
    # nothing left to run: no output-feedback run and no state-feedback reference either
    assert runs == [] and refs == [] and (out / "study.csv").read_bytes() == stored
    (out / "study.csv").unlink()
    assert _study(out) == 0 and (out / "study.csv").read_bytes() == stored


def test_resume_with_other_settings_is_refused_with_the_differences(tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    stored = (out / "study.csv").read_bytes()
    for argv, needle in [
        (["study", "khalil-ex2", "--eps", "0.02,0.01,0.005", "--d", "0,0.1"],
         "grids: stored [['d', [0.0, 0.1]], ['eps', [0.02, 0.01]]]"),
        (["study", "khalil-ex2", "--eps", "0.02,0.01", "--d", "0"], "grids: stored"),
        (ARGS[:-1] + ["--t-skip", "0.5"], "'t_skip': 0.2"),
        (ARGS[:-1] + ["--set", "gamma=20"], "gamma: stored 10.0, now 20.0"),
    ]:
        if "T=1" not in argv:
            argv = argv + ["--set", "T=1"]
        capsys.readouterr()
        assert main(argv + ["--quiet", "--out", str(out)]) == 2, argv
        err = capsys.readouterr().err
        assert "another definition" in err and needle in err and "another --out" in err, err
    assert (out / "study.csv").read_bytes() == stored
    # the order of the lists is free: the same points resume (nothing to run)
    assert main(["study", "khalil-ex2", "--eps", "0.01,0.02", "--d", "0.1,0", "--set", "T=1",
                 "--quiet", "--out", str(out)]) == 0
    assert (out / "study.csv").read_bytes() == stored


@pytest.mark.parametrize("content,needle", [
    ('{"scenario": "khalil-ex2", ', "cannot read"),
    (b"\xff\xfe", "cannot read"),
])
def test_corrupted_definition_is_refused(content, needle, tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    meta = out / "study.json"
    meta.write_bytes(content if isinstance(content, bytes) else content.encode())
    capsys.readouterr()
    assert _study(out) == 2
    err = capsys.readouterr().err
    assert needle in err and str(meta) in err and "Traceback" not in err


def test_missing_definition_with_rows_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    (out / "study.json").unlink()
    capsys.readouterr()
    assert _study(out) == 2
    assert "study.json is missing" in capsys.readouterr().err


def test_a_study_of_an_earlier_version_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    out.mkdir()
    (out / "study.json").write_text(json.dumps({"scenario": "khalil-ex2", "eps": [0.02]}))
    (out / "study.csv").write_text(",".join(STUDY_COLUMNS) + "\n")
    assert _study(out) == 2
    err = capsys.readouterr().err
    assert "earlier adaptctl" in err and "delete" in err and "Traceback" not in err


def test_two_studies_on_one_directory(tmp_path, capsys):
    out = tmp_path / "s"
    taken, release = threading.Event(), threading.Event()

    def hold():
        with io.DirectoryLock(out, "study"):
            taken.set()
            release.wait(60)

    out.mkdir()
    t = threading.Thread(target=hold)
    t.start()
    try:
        assert taken.wait(10)
        assert _study(out) == 2
        assert "another adaptctl process" in capsys.readouterr().err
        assert not (out / "study.csv").exists()
    finally:
        release.set()
        t.join()


def test_duplicate_values_are_refused(capsys, tmp_path):
    assert main(["study", "khalil-ex2", "--eps", "0.01,0.01", "--out", str(tmp_path)]) == 2
    assert "repeats 0.01" in capsys.readouterr().err


def test_on_a_dask_cluster_the_rows_are_the_same(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "s"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        assert _study(out, "--dask", cluster.scheduler_address) == 0
    assert _table(out) == reference


def test_a_diverging_point_is_a_row_and_the_exit_status_is_1(tmp_path, capsys):
    out = tmp_path / "s"
    argv = ["study", "khalil-ex2", "--eps", "0.02", "--d", "0,1e6", "--set", "T=1", "--quiet",
            "--out", str(out)]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "1 of 2 runs stopped early" in err and "bound/sf:bound" in err
    rows = _rows(out)
    assert [r["status"] for r in rows] == ["ok", "bound/sf:bound"]
    assert float(rows[1]["sup_dev_y"]) > 0  # over the save points both runs reached


def test_progress_counts_the_rows_of_earlier_calls(tmp_path, monkeypatch):
    sc = get("khalil-ex2")
    out = tmp_path / "s"
    orig, calls = ep._metrics, []

    def stop_third(*args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return orig(*args)

    monkeypatch.setattr(ep, "_metrics", stop_third)
    with pytest.raises(KeyboardInterrupt):
        ep.epsilon_study(sc, [0.02, 0.01], [0.0, 0.1], overrides={"T": "1"}, out_dir=out)
    monkeypatch.undo()
    seen = []
    st = ep.epsilon_study(sc, [0.02, 0.01], [0.0, 0.1], overrides={"T": "1"}, out_dir=out,
                          progress=lambda k, n, row: seen.append((k, n)))
    assert seen == [(3, 4), (4, 4)] and len(st.rows) == 4


def test_a_first_call_stopped_before_its_first_rows_does_not_fix_the_definition(tmp_path):
    out = tmp_path / "s"
    assert _study(out) == 0
    for part in (out / "runs.parquet").glob("part-*.parquet"):  # as if no batch was written
        part.unlink()
    (out / "study.csv").unlink()
    assert main(["study", "khalil-ex2", "--eps", "0.005", "--set", "T=1", "--quiet",
                 "--out", str(out)]) == 0
    assert [float(r["eps"]) for r in _rows(out)] == [0.005]


def test_an_unknown_definition_without_rows_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    out.mkdir()
    (out / "study.json").write_text(json.dumps({"scenario": "khalil-ex2", "eps": [0.02]}))
    assert _study(out) == 2
    err = capsys.readouterr().err
    assert "not the definition of a study of this version" in err and "Traceback" not in err


def test_the_report_of_a_study_simulates_its_worst_runs_again(reference, tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    capsys.readouterr()
    assert main(["report", str(out), "--by", "sup_dev_y", "--worst", "2"]) == 0
    text = (out / "report.html").read_text(encoding="utf-8")
    assert text.count("simulated again from study.json") == 2 and "No trajectory" not in text
    # the worst by sup |y_of - y_sf|: the larger eps of each d
    assert "<h3>run 0 (d = 0, eps = 0.02)" in text and "<h3>run 2 (d = 0.1, eps = 0.02)" in text
