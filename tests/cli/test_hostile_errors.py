"""Every error path is a message, not a traceback (issue 28, items 5 and 6).

Each case below was a traceback (or a hang, or a wrong message) before: a ``runs.parquet``
that is a file (FileExistsError), a ``study.json`` nested 100 000 deep (RecursionError in
``sweep``, ``report`` and ``study``), a FIFO named ``study.json`` (blocked for ever), a
truncated or column-less Parquet part (ArrowInvalid, KeyError), a malformed ``--dask``
address (ValueError), an HTTP server given as ``--dask`` (hung), a Ctrl-C while the parser
is built (outside ``main``'s handling), an RK4 step of ``1e-300`` (silently replaced), a huge
``-n`` (out of memory after minutes, blaming ``--set T=2``), and dotted loop parameters out
of range (``observer.eps=-1``, ``noise_rate=0``, an empty Omega: accepted).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from adaptctl.cli import main

SWEEP = ["sweep", "khalil-ex1-known-c", "--set", "T=1", "--grid", "gamma=1,2", "--quiet"]
STUDY = ["study", "khalil-ex1-known-c", "--eps", "0.01,0.02", "--set", "T=1", "--quiet"]


def _fails_cleanly(argv, capsys, rc=2) -> str:
    assert main(argv) == rc
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    assert [ln for ln in err.splitlines() if ln.startswith("error: ")], err  # one message
    return err


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("hostile") / "s"
    assert main(SWEEP + ["--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("hostile") / "e"
    assert main(STUDY + ["--out", str(out)]) == 0
    return out


def _copy(src: Path, tmp_path) -> Path:
    out = tmp_path / src.name
    shutil.copytree(src, out)
    return out


@pytest.mark.parametrize("argv", [SWEEP, STUDY], ids=["sweep", "study"])
def test_runs_parquet_that_is_a_file(argv, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "runs.parquet").write_text("not a directory\n")
    err = _fails_cleanly(argv + ["--out", str(out)], capsys)
    assert "runs.parquet is a file" in err


def _nest(path: Path, depth: int = 100_000):
    path.write_text("[" * depth + "]" * depth)


@pytest.mark.parametrize("command", ["sweep", "report", "study"])
def test_study_json_nested_100000_deep(command, sweep_dir, study_dir, tmp_path, capsys):
    out = _copy(study_dir if command == "study" else sweep_dir, tmp_path)
    _nest(out / "study.json")
    argv = {"sweep": SWEEP + ["--out", str(out), "--resume"], "report": ["report", str(out)],
            "study": STUDY + ["--out", str(out)]}[command]
    err = _fails_cleanly(argv, capsys)
    assert "nested too deeply" in err and "study.json" in err


@pytest.mark.parametrize("command", ["sweep", "study"])
def test_fifo_named_study_json_is_refused_not_waited_on(command, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    os.mkfifo(out / "study.json")
    argv = (SWEEP + ["--resume"] if command == "sweep" else STUDY) + ["--out", str(out)]
    result = []
    t = threading.Thread(target=lambda: result.append(main(argv)), daemon=True)
    t.start()
    t.join(60)
    if t.is_alive():  # before the fix: blocked in open() for ever; unblock the thread
        with open(out / "study.json", "w"):
            pass
        t.join(60)
        pytest.fail("blocked on a FIFO named study.json")
    assert result == [2]
    err = capsys.readouterr().err
    assert "FIFO" in err and "Traceback" not in err


def _truncate(part: Path):
    part.write_bytes(part.read_bytes()[:100])


def _columnless(part: Path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"x": [1.0]}), part)


@pytest.mark.parametrize("damage", [_truncate, _columnless], ids=["truncated", "column-less"])
@pytest.mark.parametrize("command", ["sweep --resume", "report", "study"])
def test_damaged_parquet_part(command, damage, sweep_dir, study_dir, tmp_path, capsys):
    out = _copy(study_dir if command == "study" else sweep_dir, tmp_path)
    (part,) = sorted((out / "runs.parquet").glob("part-*.parquet"))[:1]
    damage(part)
    argv = {"sweep --resume": SWEEP + ["--out", str(out), "--resume"],
            "report": ["report", str(out)], "study": STUDY + ["--out", str(out)]}[command]
    err = _fails_cleanly(argv, capsys)
    assert part.name in err


@pytest.mark.parametrize("address", ["tcp://", "tcp://127.0.0.1:notaport", "tcp://[::1",
                                     "notascheme://x:1", "tcp://127.0.0.1:99999"])
def test_malformed_dask_address(address, tmp_path, capsys):
    err = _fails_cleanly(SWEEP + ["--out", str(tmp_path / "o"), "--dask", address], capsys)
    assert "is not a scheduler address" in err


def test_dask_pointed_at_an_http_server_is_refused_in_bounded_time(tmp_path, capsys,
                                                                   monkeypatch):
    from adaptctl.studies import sweep_backends

    monkeypatch.setattr(sweep_backends, "CONNECT_TIMEOUT", 1.0)
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)  # accepts, then waits for a request, as an HTTP server does
    port = srv.getsockname()[1]
    try:
        err = _fails_cleanly(SWEEP + ["--out", str(tmp_path / "o"), "--dask",
                                      f"tcp://127.0.0.1:{port}"], capsys)
    finally:
        srv.close()
    assert "is not a Dask scheduler" in err


EARLY_SIGNAL = """
import os, signal, sys, time
from adaptctl import cli
real = cli.build_parser
def build_parser():  # the signal lands while the parser is built (0.3 s of every start)
    os.kill(os.getpid(), getattr(signal, sys.argv[1]))
    time.sleep(2)
    return real()
cli.build_parser = build_parser
sys.exit(cli.main(["list"]))
"""


@pytest.mark.parametrize("sig,rc", [("SIGINT", 130), ("SIGTERM", 143)])
def test_signal_while_the_parser_is_built(sig, rc):
    r = subprocess.run([sys.executable, "-c", EARLY_SIGNAL, sig], capture_output=True,
                       text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert r.returncode == rc, r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("argv,needle", [
    (["--set", "method=rk4", "--set", "h=1e-300"], "below 1e-09 s"),
    (["--set", "method=rk4", "--set", "h=1e-8", "--set", "T=100"], "takes 1e+10 steps"),
    (["--set", "observer.eps=-1"], "observer.eps >= 1e-12"),
    (["--set", "noise_rate=0"], "noise.rate > 0"),
    (["--set", "noise.std=-1"], "noise.std >= 0"),
])
def test_values_that_ran_silently_are_refused(argv, needle, capsys):
    err = _fails_cleanly(["run", "khalil-ex1-known-c", "--quiet"] + argv, capsys)
    assert needle in err


def test_an_empty_omega_is_refused(capsys):
    err = _fails_cleanly(["run", "khalil-ex1-unknown", "--quiet", "--set", "law.lo.a=3"],
                         capsys)
    assert "empty set" in err and "law.lo.a" in err and "law.hi.a" in err


def test_force_lifts_the_step_limit_but_not_the_floor(capsys, monkeypatch):
    from adaptctl.scenarios import base

    monkeypatch.setattr(base, "MAX_STEPS", 100)  # 1 s at 1 ms: 1000 steps
    argv = ["run", "khalil-ex1-known-c", "--quiet", "--set", "T=1", "--set", "method=rk4",
            "--set", "h=1e-3"]
    assert "more than the limit of 1e+02" in _fails_cleanly(argv, capsys)
    assert main(argv + ["--force"]) == 0
    capsys.readouterr()


def test_a_huge_n_is_refused_at_once_with_the_estimate(tmp_path, capsys):
    argv = SWEEP[:4] + ["--random", "a=uniform(0.5,1.5)", "--quiet", "--out",
                        str(tmp_path / "o")]
    err = _fails_cleanly(argv + ["-n", "10000000"], capsys)
    assert "10,000,000 runs, more than the limit of 1,000,000" in err and "GiB" in err
    err = _fails_cleanly(argv + ["-n", str(10**12), "--force"], capsys)
    assert "GiB of memory" in err and "available" in err and "--set" not in err
    assert not (tmp_path / "o" / "runs.parquet").exists()


def test_out_of_memory_is_not_blamed_on_a_set_value(capsys, monkeypatch):
    from adaptctl.scenarios.base import Scenario

    def simulate(setup, progress=None, **kwargs):
        raise MemoryError

    monkeypatch.setattr(Scenario, "simulate", staticmethod(simulate))
    err = _fails_cleanly(["run", "khalil-ex1-known-c", "--quiet", "--set", "T=2"], capsys)
    assert "out of memory" in err and "--set T=2" not in err


@pytest.mark.slow
def test_report_of_a_scenario_file_sweep_shows_trajectories(tmp_path, capsys):
    """study.json stored the file's name, so ``report`` found no scenario to simulate the
    worst runs again: no trajectories. It stores the file's path now."""
    example = Path(__file__).resolve().parents[2] / "examples" / "pendulum.toml"
    toml = tmp_path / "pendulum.toml"
    shutil.copy(example, toml)
    out = tmp_path / "s"
    assert main(["sweep", str(toml), "--set", "T=1", "--grid", "eps=0.01,0.02", "--quiet",
                 "--out", str(out)]) == 0
    assert json.loads((out / "study.json").read_text())["scenario_file"] == str(toml)
    assert main(["report", str(out), "--worst", "1"]) == 0
    page = (out / "report.html").read_text()
    assert "simulated again from study.json" in page and "No trajectory" not in page


@pytest.mark.slow
def test_a_cluster_without_workers_is_a_message_and_a_local_resume_finishes(tmp_path,
                                                                            capsys,
                                                                            monkeypatch):
    """No worker (the last one died): a message, exit 2, not a traceback or a wait for
    ever; the directory stays a valid study that a local --resume completes."""
    import distributed

    from adaptctl.studies import sweep_backends

    # the scheduler waits the client's timeout for a worker before "No valid workers
    # found": 2 s instead of the 10 s default shows the same refusal (11 s -> 3 s)
    monkeypatch.setattr(sweep_backends, "CONNECT_TIMEOUT", 2.0)
    out = tmp_path / "s"
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp",
                                  dashboard_address=None) \
            as cluster:
        err = _fails_cleanly(SWEEP + ["--out", str(out), "--dask",
                                      cluster.scheduler_address], capsys)
        assert "the Dask cluster at" in err and "--resume" in err
        # tasks submitted and then left without a worker: given up after the patience
        with distributed.Client(cluster) as client:
            fut = client.submit(sum, [1, 2])
            with pytest.raises(RuntimeError, match="no worker"):
                list(sweep_backends._watched(client, [fut], poll=0.2, patience=0.5))
    assert main(SWEEP + ["--out", str(out), "--resume"]) == 0
    capsys.readouterr()


def test_a_large_study_report_says_what_it_does_and_draws_a_bounded_sample(
        sweep_dir, tmp_path, capsys, monkeypatch):
    """A report over 2,000,000 rows took minutes without a word (drawing every run as a
    marker): it says what it is doing on stderr and draws at most MAX_POINTS runs in each
    scatter figure, saying so on the page (here the limit is lowered to 1 for 2 runs)."""
    from adaptctl.report import html

    monkeypatch.setattr(html, "MAX_POINTS", 1)
    out = _copy(sweep_dir, tmp_path)
    assert main(["report", str(out), "--worst", "0"]) == 0
    err = capsys.readouterr().err
    assert "reading" in err and "the scatter figures draw 1 of them" in err
    assert "1 of the 2 runs are drawn" in (out / "report.html").read_text()
    assert main(["report", str(out), "--worst", "0", "--quiet"]) == 0
    assert "reading" not in capsys.readouterr().err
