"""Nothing outside ``--out`` is read or written (issue 28, item 2).

Before the fix a symbolic link planted as ``DIR/.adaptctl.lock`` made ``run``, ``sweep``,
``design``, ``study`` and ``sampling-study`` truncate its target to 0 bytes (or create
it), symlinked ``runs.parquet/`` and ``trajectories/`` were followed, ``report`` quoted the
contents of whatever a symlinked ``trajectories/run-*.csv`` pointed to, and SIGTERM or
SIGKILL during ``run --out`` left a hidden ``.trajectory.csv.*.tmp`` behind.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from adaptctl import io
from adaptctl.cli import main

SECRET = "root:x:0:0:SECRET-CONTENT-NEVER-QUOTED\n"
SWEEP = ["sweep", "khalil-ex1-known-c", "--set", "T=1", "--grid", "gamma=1,2", "--quiet"]
COMMANDS = {
    "run": ["run", "khalil-ex1-known-c", "--set", "T=1", "--quiet"],
    "design": ["design", "khalil-ex1-known-c", "--quiet"],
    "study": ["study", "khalil-ex1-known-c", "--eps", "0.01", "--set", "T=1", "--quiet"],
    "sampling-study": ["sampling-study", "khalil-ex1-known-c", "--eps", "0.01", "--Ts",
                       "0.001", "--set", "T=1", "--quiet"],
    "sweep": SWEEP,
}


def _secret(tmp_path) -> Path:
    f = tmp_path / "victim"
    f.write_text(SECRET)
    return f


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("dangling", [False, True], ids=["to a file", "dangling"])
def test_lock_that_is_a_link_is_refused(command, dangling, tmp_path, capsys):
    victim = tmp_path / "victim" if dangling else _secret(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / io.LOCK_NAME).symlink_to(victim)
    assert main(COMMANDS[command] + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and "Traceback" not in err
    if dangling:
        assert not victim.exists()  # was created (empty) before the fix
    else:
        assert victim.read_text() == SECRET  # was truncated to 0 bytes before the fix
    assert sorted(p.name for p in out.iterdir()) == [io.LOCK_NAME]


@pytest.mark.parametrize("name", ["runs.parquet", "trajectories"])
def test_linked_subdirectory_of_a_sweep_is_refused(name, tmp_path, capsys):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    (out / name).symlink_to(elsewhere, target_is_directory=True)
    assert main(SWEEP + ["--out", str(out), "--keep-runs", "0"]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and "Traceback" not in err
    assert list(elsewhere.iterdir()) == []  # parts or trajectories were written there


@pytest.mark.parametrize("name", ["trajectory.csv", "summary.json"])
def test_linked_output_file_is_refused_and_its_target_kept(name, tmp_path, capsys):
    victim = _secret(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / name).symlink_to(victim)
    assert main(COMMANDS["run"] + ["--out", str(out)]) == 2
    assert "symbolic link" in capsys.readouterr().err
    assert victim.read_text() == SECRET and (out / name).is_symlink()


def test_linked_study_json_is_not_read(tmp_path, capsys):
    victim = tmp_path / "victim.json"
    victim.write_text(json.dumps({"secret": SECRET}))
    out = tmp_path / "out"
    out.mkdir()
    (out / "study.json").symlink_to(victim)
    assert main(SWEEP + ["--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and "SECRET" not in err


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A finished two-run sweep directory (copied by each test that damages it)."""
    out = tmp_path_factory.mktemp("study") / "s"
    assert main(SWEEP + ["--out", str(out)]) == 0
    return out


def _copy(study, tmp_path) -> Path:
    import shutil

    out = tmp_path / "s"
    shutil.copytree(study, out, symlinks=True)
    return out


@pytest.mark.parametrize("how", ["a link to another file", "a file holding other text"])
def test_report_never_quotes_a_kept_trajectory_that_is_not_one(study, tmp_path, capsys, how):
    out = _copy(study, tmp_path)
    (out / "trajectories").mkdir()
    kept = out / "trajectories" / "run-000000.csv"
    if how.startswith("a link"):
        kept.symlink_to(_secret(tmp_path))
    else:
        kept.write_text("t,y\n" + SECRET)
    rc = main(["report", str(out), "--worst", "2"])
    captured = capsys.readouterr()
    assert rc == 2
    assert "SECRET" not in captured.err + captured.out  # quoted in the message before
    assert "Traceback" not in captured.err
    assert str(kept) in captured.err


def test_out_that_is_empty_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(COMMANDS["run"] + ["--out", ""]) == 2
    assert "--out is empty" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # trajectory.csv and summary.json landed here


# ---------------------------------------------------------------------------------------
# temporaries: removed on SIGTERM, and after a SIGKILL by the next run

KILL_IN_WRITE = """
import os, signal, sys
from adaptctl import io
from adaptctl.cli import main
real = io.os.fsync
def fsync(fd):  # the signal lands while trajectory.csv's temporary is written
    if any(p.startswith(".trajectory.csv.") for p in os.listdir(sys.argv[2])):
        os.kill(os.getpid(), getattr(signal, sys.argv[1]))
    return real(fd)
io.os.fsync = fsync
sys.exit(main(["run", "khalil-ex1-known-c", "--set", "T=1", "--quiet", "--out", sys.argv[2]]))
"""


def _kill_in_write(sig: str, out: Path):
    out.mkdir(exist_ok=True)
    return subprocess.run([sys.executable, "-c", KILL_IN_WRITE, sig, str(out)],
                          capture_output=True, text=True)


def _temporaries(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.name.endswith(".tmp"))


@pytest.mark.slow
def test_sigterm_while_writing_leaves_no_temporary_and_exits_143(tmp_path):
    out = tmp_path / "out"
    r = _kill_in_write("SIGTERM", out)
    assert r.returncode == 143, r.stderr  # killed by the signal (-15) before
    assert "Traceback" not in r.stderr and "terminated" in r.stderr
    assert _temporaries(out) == []  # .trajectory.csv.XXXXXXXX.tmp was left before
    # the run had finished: its files are written whole before the exit (issue 27, a late
    # signal loses nothing), never half a file
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data[-1, 0] == pytest.approx(1.0)
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"


@pytest.mark.slow
def test_temporary_left_by_sigkill_is_removed_by_the_next_run(tmp_path, capsys):
    out = tmp_path / "out"
    r = _kill_in_write("SIGKILL", out)
    assert r.returncode == -signal.SIGKILL
    assert len(_temporaries(out)) == 1  # what a SIGKILL leaves: nothing can remove it then
    (out / "notes.tmp").write_text("the user's own file, not one of our temporaries\n")
    assert main(COMMANDS["run"] + ["--out", str(out)]) == 0
    assert _temporaries(out) == ["notes.tmp"]
    assert (out / "trajectory.csv").is_file()


@pytest.mark.slow
def test_sigterm_to_a_real_run_writes_the_partial_trajectory(tmp_path):
    """SIGTERM during the simulation is handled as Ctrl-C: the partial trajectory and the
    summary are written, exit 143 (killed by the signal with nothing written before)."""
    out = tmp_path / "r"
    p = subprocess.Popen([sys.executable, "-m", "adaptctl", "run", "khalil-ex1-unknown",
                          "--set", "T=20000", "--set", "dt_save=0.1", "--set", "method=rk4",
                          "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        for line in p.stderr:  # the first progress line: the simulation is running
            if line.strip().startswith("t ="):
                break
        p.send_signal(signal.SIGTERM)
        _, stderr = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 143, stderr
    assert "Traceback" not in stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert _temporaries(out) == []
