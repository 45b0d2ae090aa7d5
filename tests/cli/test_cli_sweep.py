"""``adaptctl sweep`` (issue 12): exit statuses, the files, resume after Ctrl-C and SIGKILL
(nothing lost, nothing duplicated), a changed definition refused, bad distributions."""

import json
import os
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest

from adaptctl.cli import main
from adaptctl.studies.sweep import sweep

BASE = ["sweep", "khalil-ex1-unknown", "--set", "T=5", "--set", "dt_save=0.01"]
OMEGA = ["--random", "a=uniform(-1.9,1.9)", "--random", "c=uniform(1.1,2.9)"]


def _runs(out):
    return pq.read_table(out / "runs.parquet").column("run").to_pylist()


def test_sweep_writes_definition_and_rows(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(BASE + OMEGA + ["-n", "6", "--seed", "3", "--grid", "gamma=5,10",
                                "--out", str(out), "--quiet", "--keep-worst", "1",
                                "--keep-runs", "0,11"]) == 0
    spec = json.loads((out / "study.json").read_text())
    assert spec["scenario"] == "khalil-ex1-unknown" and spec["seed"] == 3 and spec["n"] == 6
    assert spec["grids"] == [["gamma", [5.0, 10.0]]] and spec["runs"] == 12
    assert spec["random"] == [["a", "uniform(-1.9,1.9)"], ["c", "uniform(1.1,2.9)"]]
    assert spec["parameters"]["T"] == 5.0 and "a" not in spec["parameters"]
    t = pq.read_table(out / "runs.parquet").sort_by("run")
    assert t.column_names[:6] == ["run", "gamma", "a", "c", "status", "message"]
    for col in ("rms_error_last_10s", "max_error_last_10s", "max_abs_u", "theta_hat.a",
                "theta_hat.c", "theta_err.a", "theta_err.c"):
        assert col in t.column_names
    assert t.column("run").to_pylist() == list(range(12))
    rms = t.column("rms_error_last_10s").to_pylist()
    worst = max(range(12), key=lambda i: rms[i])
    kept = sorted(p.name for p in (out / "trajectories").iterdir())
    assert kept == sorted({f"run-{r:06d}.csv" for r in (0, 11, worst)})
    assert (out / "trajectories" / "run-000000.csv").read_text().startswith("t,y,yr,u,")
    assert "wrote" in capsys.readouterr().out
    # an existing study is not overwritten without --resume
    assert main(BASE + OMEGA + ["-n", "6", "--seed", "3", "--grid", "gamma=5,10",
                                "--out", str(out), "--quiet"]) == 2
    assert main(BASE + OMEGA + ["-n", "2", "--out", str(tmp_path / "k"), "--quiet",
                                "--keep-runs", "5"]) == 2
    assert "--resume" in capsys.readouterr().err


def test_resume_refuses_a_changed_definition(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(BASE + OMEGA + ["-n", "4", "--out", str(out), "--quiet"]) == 0
    before = (out / "study.json").read_text()
    for change in (["--seed", "1"], ["-n", "5"], ["--set", "gamma=20"]):
        assert main(BASE + OMEGA + ["-n", "4", "--out", str(out), "--quiet", "--resume"]
                    + change) == 2
        err = capsys.readouterr().err
        assert "another definition" in err and "Traceback" not in err
    changed_dist = BASE + ["--random", "a=uniform(-1,1)", "--random", "c=uniform(1.1,2.9)"]
    assert main(changed_dist + ["-n", "4", "--out", str(out), "--quiet", "--resume"]) == 2
    assert "random" in capsys.readouterr().err
    assert (out / "study.json").read_text() == before and sorted(_runs(out)) == [0, 1, 2, 3]
    # the same definition resumes: nothing to do, nothing duplicated
    assert main(BASE + OMEGA + ["-n", "4", "--out", str(out), "--quiet", "--resume"]) == 0
    assert sorted(_runs(out)) == [0, 1, 2, 3]
    assert main(BASE + OMEGA + ["-n", "4", "--out", str(out), "--quiet", "--seed", "1"]) == 2
    assert "another definition" in capsys.readouterr().err
    # a study.json without any run (a start that failed) is simply replaced
    for part in (out / "runs.parquet").iterdir():
        part.unlink()
    assert main(BASE + OMEGA + ["-n", "3", "--out", str(out), "--quiet", "--seed", "1"]) == 0
    assert json.loads((out / "study.json").read_text())["seed"] == 1
    assert sorted(_runs(out)) == [0, 1, 2]


@pytest.mark.parametrize("spec", ["a=uniform(1,)", "a=uniform(2,1)", "a=normal(0,-1)",
                                  "a=__import__('os').getcwd()", "a=uniform(1,2)*2",
                                  "a", "=uniform(0,1)", "a=lognormal(0,1)"])
def test_bad_distribution_text_is_bad_input(spec, tmp_path, capsys):
    assert main(BASE + ["--random", spec, "--out", str(tmp_path / "s"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "Traceback" not in err
    assert not (tmp_path / "s" / "study.json").exists()


def test_diverging_runs_give_exit_1_and_are_in_the_table(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(BASE + ["--grid", "plant.a=-1,-60", "--out", str(out), "--quiet"]) == 1
    t = pq.read_table(out / "runs.parquet").sort_by("run")
    assert t.column("status").to_pylist()[0] == "ok"
    assert t.column("status").to_pylist()[1] not in ("ok", "invalid")
    assert "stopped early" in capsys.readouterr().err


def _interruptible():
    # a job started in the background by a shell (CI harnesses do) runs with SIGINT ignored,
    # and its children inherit that; a user's Ctrl-C reaches a foreground process, so the
    # child under test gets SIGINT's default back before Python starts
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(args, env):
    return subprocess.Popen([sys.executable, "-m", "adaptctl", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_interruptible)


def _wait_for_parts(out, k, proc, timeout=60.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if len(list((out / "runs.parquet").glob("part-*.parquet"))) >= k:
            return
        if proc.poll() is not None:
            pytest.fail("the sweep ended before it could be interrupted: "
                        + proc.stderr.read()[-2000:])
        time.sleep(0.02)
    pytest.fail("no part file appeared")


def test_ctrl_c_then_sigkill_then_resume_loses_and_duplicates_nothing(tmp_path):
    # N runs last a few seconds after the first part is written (1400 runs/s on 2 cores),
    # long enough for the signals to land mid-study
    N = 5000
    out = tmp_path / "s"
    args = BASE + OMEGA + ["-n", str(N), "--seed", "11", "--out", str(out), "--quiet"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    # 1. Ctrl-C: exit 130, the finished runs are written
    p = _start(args, env)
    _wait_for_parts(out, 1, p)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "--resume" in err
    first = _runs(out)
    assert len(first) == len(set(first)) and 0 < len(first) < N
    # 2. SIGKILL during the resumed study: the written parts are whole
    p = _start(args + ["--resume"], env)
    _wait_for_parts(out, len(list((out / "runs.parquet").glob("part-*.parquet"))) + 1, p)
    p.kill()
    p.wait(timeout=30)
    second = _runs(out)
    assert len(second) == len(set(second)) and len(first) < len(second) < N
    assert set(first) <= set(second)
    # 3. resume to the end: every run once, the same numbers as an uninterrupted study
    p = _start(args + ["--resume"], env)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    t = pq.read_table(out / "runs.parquet").sort_by("run")
    assert t.column("run").to_pylist() == list(range(N))
    ref = sweep("khalil-ex1-unknown", random={"a": "uniform(-1.9,1.9)",
                                              "c": "uniform(1.1,2.9)"},
                n=N, seed=11, overrides={"T": "5", "dt_save": "0.01"}, progress=False)
    assert t.equals(ref.table)
    assert not [x for x in (out / "runs.parquet").iterdir() if x.name.startswith(".")]


def test_resume_refuses_foreign_or_duplicate_rows_and_drops_leftover_temporaries(tmp_path,
                                                                                 capsys):
    import pyarrow as pa

    out = tmp_path / "s"
    args = BASE + OMEGA + ["-n", "3", "--out", str(out), "--quiet", "--resume"]
    assert main(args) == 0
    parts = out / "runs.parquet"
    leftover = parts / ".part-00007.parquet.abc123.tmp"  # what a SIGKILL mid-write leaves
    leftover.write_bytes(b"PAR1 half a file")
    assert main(args) == 0 and not leftover.exists()
    t = pq.read_table(parts / "part-00000.parquet")
    pq.write_table(t.slice(0, 1), parts / "part-00001.parquet")  # run 0 a second time
    assert main(args) == 2
    assert "already in another part" in capsys.readouterr().err
    pq.write_table(t.slice(1), parts / "part-00000.parquet")  # runs 1, 2
    wrong = t.slice(0, 1).set_column(1, "a", pa.array([0.123]))  # not run 0's draw
    pq.write_table(wrong, parts / "part-00001.parquet")
    assert main(args) == 2
    assert "run 0 has a = 0.123" in capsys.readouterr().err


def test_the_monte_carlo_example_runs(tmp_path):
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "examples" / "monte_carlo_omega.py"
    r = subprocess.run([sys.executable, str(script), "30"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=600, env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    assert "30 runs, 0 not ok" in r.stdout and "slowest draws" in r.stdout
    assert (tmp_path / "results" / "omega" / "report.html").stat().st_size > 10_000
