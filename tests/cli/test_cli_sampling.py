"""Sampled-data mode from the command line: --set Ts=... and adaptctl sampling-study."""

import csv
import json

import numpy as np
import pytest

from adaptctl.cli import main
from adaptctl.studies import SAMPLING_COLUMNS, sampling_study


def test_run_with_Ts_writes_a_held_control(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["run", "khalil-ex1-unknown", "--set", "Ts=1e-3", "--set", "T=2", "--set",
               "dt_save=2.5e-4", "--out", str(out), "--quiet"])
    assert rc == 0
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "y", "yr", "u", "theta_hat.a", "theta_hat.c", "e_hat.1", "e_hat.2"]
    data = np.array(rows[1:], dtype=float)
    t, u = data[:, 0], data[:, 3]
    jumps = t[1:][np.diff(u) != 0]
    assert jumps.size > 1000 and np.allclose(jumps / 1e-3, np.round(jumps / 1e-3), atol=1e-6)
    s = json.loads((out / "summary.json").read_text())
    assert s["parameters"]["Ts"] == 1e-3 and s["design"]["sampling"]["Ts_over_eps"] == 0.1
    assert s["design"]["step"] == 1e-3  # RK4 step: no continuous fast dynamics left


@pytest.mark.parametrize("value, needle", [("-1", "Ts = -1 is out of range"),
                                           ("nan", "not a finite number"),
                                           ("1e-9", "below 1e-06 s"), ("abc", "not a number"),
                                           ("20", "Ts <= 10")])
def test_bad_Ts_exit_2_with_a_message(value, needle, capsys):
    assert main(["run", "khalil-ex1-unknown", "--set", f"Ts={value}", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_sampling_study_writes_rows_and_a_figure(tmp_path, capsys):
    out = tmp_path / "s"
    rc = main(["sampling-study", "khalil-ex1-unknown", "--eps", "0.02,0.01", "--Ts",
               "1e-3,3e-2", "--set", "T=12", "--out", str(out), "--plot"])
    assert rc == 0
    with open(out / "sampling.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == SAMPLING_COLUMNS and len(rows) == 4
    assert {(float(r["eps"]), float(r["Ts"])) for r in rows} == {
        (0.02, 1e-3), (0.02, 3e-2), (0.01, 1e-3), (0.01, 3e-2)}
    assert all(r["status"] == "ok" for r in rows)
    # a coarser period strays further from the continuous loop
    dev = {(float(r["eps"]), float(r["Ts"])): float(r["sup_dev_y"]) for r in rows}
    assert dev[(0.01, 3e-2)] > 10 * dev[(0.01, 1e-3)]
    assert (out / "sampling.png").stat().st_size > 10000
    assert json.loads((out / "sampling.json").read_text())["Ts"] == [1e-3, 3e-2]
    cap = capsys.readouterr()
    assert "[4/4]" in cap.err and "eps = 0.01: rms e over the last 10 s" in cap.out


@pytest.mark.parametrize("argv, needle", [
    (["--eps", "0.01", "--Ts", "0"], "Ts = 0 is not allowed"),
    (["--eps", "0.01", "--Ts", "1e-3,x"], "comma-separated numbers"),
    (["--eps", "0.01", "--Ts", "1e-3", "--set", "Ts=1e-3"], "conflicts with the swept"),
    (["--eps", "0.01", "--Ts", "1e-3", "--set", "T=5"], "error window"),
    (["--eps", "0.01", "--Ts", "1e-3,1e-3"], "repeats"),
])
def test_sampling_study_bad_input(argv, needle, tmp_path, capsys):
    rc = main(["sampling-study", "khalil-ex1-unknown", "--out", str(tmp_path / "b")] + argv)
    assert rc == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_sampling_study_exit_1_when_a_run_diverges(tmp_path, capsys):
    # held for 1 s, the unstable plant (a = -1) escapes its bound before t = 25
    rc = main(["sampling-study", "khalil-ex1-unknown", "--eps", "0.01", "--Ts", "1",
               "--set", "T=25", "--out", str(tmp_path / "d"), "--quiet"])
    assert rc == 1
    assert "stopped early" in capsys.readouterr().err
    assert "bound" in (tmp_path / "d" / "sampling.csv").read_text()


def test_study_api_onset():
    from adaptctl.scenarios import get

    st = sampling_study(get("khalil-ex1-unknown"), [0.01], [1e-3, 0.1], overrides={"T": 12})
    Ts, ratio = st.table("rms_ratio", 0.01)
    assert list(Ts) == [1e-3, 0.1]
    assert ratio[0] < 2 < ratio[1]  # measured 1.0 and 3.4 over [2, 12] s
    assert st.onset(0.01) == 0.1 and np.isnan(st.onset(0.01, factor=1e3))


def test_sampled_data_example_runs(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "examples" / "sampled_data.py"
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=600, env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    assert "held between samples: e_hat.1" in r.stdout and "Ts = 0.02 (Ts/eps = 2)" in r.stdout
    assert (tmp_path / "results" / "sampled_data.png").exists()


# --- on the sweep engine: resume, a changed definition refused, the numbers --------------

from adaptctl.studies import sampling as smp  # noqa: E402

S_ARGS = ["sampling-study", "khalil-ex1-unknown", "--eps", "0.01,0.005", "--Ts",
          "0.001,0.005", "--set", "T=3", "--last", "2", "--quiet"]
S_NUMERIC = [c for c in SAMPLING_COLUMNS if c not in ("status", "wall_s")]


def _s_table(out):
    with open(out / "sampling.csv", newline="") as fh:
        return [([float(r[c]) for c in S_NUMERIC], r["status"]) for r in csv.DictReader(fh)]


@pytest.fixture(scope="module")
def s_reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("sref") / "s"
    assert main(S_ARGS + ["--out", str(out)]) == 0
    return _s_table(out)


def test_sampling_rows_equal_runs_done_one_by_one(s_reference):
    # each point rebuilt and simulated on its own (sc.run, fully recorded), the continuous
    # reference by simulate with REFERENCE; the numbers recomputed here with numpy
    from adaptctl.sim import simulate
    from adaptctl.sim.options import SolverOptions

    from adaptctl.scenarios import get

    sc = get("khalil-ex1-unknown")
    want = []
    for eps in (0.01, 0.005):
        setup, _ = sc.build(sc.resolve({"T": "3", "eps": str(eps)}))
        rc = simulate(setup.loop, setup.t_final, options=SolverOptions(**smp.REFERENCE),
                      dt_save=setup.dt_save, params=setup.params)
        for Ts in (0.001, 0.005):
            rs, _, _ = sc.run({"T": "3", "eps": str(eps), "Ts": str(Ts)})
            assert rs.status == rc.status == "ok" and np.array_equal(rs.t, rc.t)

            def stats(res):
                e = (res.signal("y") - res.signal("yr"))[res.t >= 1.0]
                return np.sqrt(np.mean(e ** 2)), np.max(np.abs(e))

            (rms, mx), (rms_c, mx_c) = stats(rs), stats(rc)
            dev = np.max(np.abs(rs.signal("y") - rc.signal("y")))
            want.append([eps, Ts, Ts / eps, rms, mx, rms_c, mx_c, rms / rms_c, dev])
    got = [g for g, st in s_reference]
    assert all(st == "ok" for _, st in s_reference)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=0)


def test_sampling_ctrl_c_then_resume_loses_and_duplicates_nothing(s_reference, tmp_path,
                                                                  monkeypatch, capsys):
    import pyarrow.parquet as pq

    out = tmp_path / "s"
    calls = []
    orig = smp._post

    def interrupted(*a):
        calls.append(1)
        if len(calls) == 3:  # while the third row's numbers are computed
            raise KeyboardInterrupt
        return orig(*a)

    monkeypatch.setattr(smp, "_post", interrupted)
    assert main(S_ARGS + ["--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "resume" in err and "Traceback" not in err
    kept = _s_table(out)
    assert len(kept) == 2 and all(r in s_reference for r in kept)  # every row written true
    monkeypatch.undo()
    assert main(S_ARGS + ["--out", str(out)]) == 0
    assert _s_table(out) == s_reference
    runs = pq.read_table(out / "runs.parquet").column("run").to_pylist()
    assert sorted(runs) == [0, 1, 2, 3]
    assert json.loads((out / "sampling.json").read_text())["last"] == 2.0


def test_sampling_second_call_runs_nothing_and_a_changed_setting_is_refused(
        s_reference, tmp_path, monkeypatch, capsys):
    out = tmp_path / "s"
    assert main(S_ARGS + ["--out", str(out)]) == 0
    stored = (out / "sampling.csv").read_bytes()
    (out / "sampling.csv").unlink()  # only a view of runs.parquet: rewritten
    runs, refs = [], []
    orig, orig_ref = smp._post, smp._reference
    monkeypatch.setattr(smp, "_post", lambda *a: runs.append(1) or orig(*a))
    monkeypatch.setattr(smp, "_reference", lambda *a: refs.append(1) or orig_ref(*a))
    assert main(S_ARGS + ["--out", str(out)]) == 0
    assert runs == [] and refs == [] and (out / "sampling.csv").read_bytes() == stored
    settings = (out / "sampling.json").read_bytes()
    for change, needle in [(["--last", "1"], "metrics_window_s: stored 2.0, now 1.0"),
                           (["--set", "gamma=20"], "gamma: stored 10.0, now 20.0"),
                           (["--Ts", "0.001"], "grids: stored")]:
        argv = list(S_ARGS)
        if change[0] in argv:
            i = argv.index(change[0])
            argv[i + 1] = change[1]
        else:
            argv += change
        capsys.readouterr()
        assert main(argv + ["--out", str(out)]) == 2, change
        err = capsys.readouterr().err
        assert "another definition" in err and needle in err and "Traceback" not in err, err
    assert (out / "sampling.csv").read_bytes() == stored
    assert (out / "sampling.json").read_bytes() == settings


def test_sampling_refuses_a_directory_of_an_earlier_version(tmp_path, capsys):
    out = tmp_path / "s"
    out.mkdir()
    (out / "sampling.csv").write_text(",".join(SAMPLING_COLUMNS) + "\n")
    assert main(S_ARGS + ["--out", str(out)]) == 2
    assert "earlier adaptctl" in capsys.readouterr().err
