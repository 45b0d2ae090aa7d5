"""CLI hardening (issue 9): exit statuses, output paths checked before work, atomic files,
one writer per directory, parameter limits, interrupts."""

import errno
import json
import os
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest

from adaptctl import __version__, io
from adaptctl.cli import build_parser, main
from adaptctl.scenarios import SCENARIOS
from adaptctl.scenarios.base import COMMON_LIMITS, Param, Scenario

RUN = ["run", "khalil-ex1-unknown", "--set", "T=1"]


def _no_temp_files(directory):
    return [p.name for p in directory.iterdir() if p.name.endswith(".tmp") or ".part" in p.name]


# ---------------------------------------------------------------------------------------
# output paths: refused before any work, exit 2, no traceback


@pytest.mark.parametrize("kind", ["file", "devnull", "under_file"])
def test_bad_out_refused_before_work(kind, tmp_path, capsys):
    regular = tmp_path / "plain.txt"
    regular.write_text("keep me\n")
    out = {"file": regular, "devnull": "/dev/null", "under_file": regular / "sub"}[kind]
    assert main(RUN + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "Traceback" not in err
    assert "compiling" not in err  # refused before the scenario was built or compiled
    assert regular.read_text() == "keep me\n"


def test_read_only_out_refused(tmp_path, capsys, monkeypatch):
    # as root (CI) chmod does not stop writes, so the permission answer is simulated
    ro = tmp_path / "ro"
    ro.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if os.fspath(p) == str(ro)
                        else real(p, mode, **kw))
    assert main(RUN + ["--out", str(ro)]) == 2
    err = capsys.readouterr().err
    assert "read-only" in err and "compiling" not in err
    assert main(RUN + ["--out", str(ro / "new")]) == 2
    assert "cannot be created" in capsys.readouterr().err
    assert list(ro.iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through chmod")
def test_read_only_out_refused_for_real(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(RUN + ["--out", str(ro)]) == 2
        assert "read-only" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)


@pytest.mark.parametrize("extra,rc", [([], 2), (["--set", "method=rk4", "--set", "h=0.05", "--set",
                                               "dt_save=0.05"], 1)])
def test_full_disk_names_the_file_and_leaves_no_temp(extra, rc, tmp_path, capsys, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    out = tmp_path / "r"
    assert main(["run", "khalil-ex1-unknown", "--set", "T=1", "--quiet", "--out", str(out)]
                + extra) == rc  # 1 when the run itself stopped early
    err = capsys.readouterr().err
    assert "No space left on device" in err and "trajectory.csv" in err and "Traceback" not in err
    assert not (out / "trajectory.csv").exists()
    assert _no_temp_files(out) == []


def test_atomic_writer_removes_temp_on_error_and_keeps_old(tmp_path):
    target = tmp_path / "f.txt"
    target.write_text("old\n")
    with pytest.raises(KeyboardInterrupt):
        with io.atomic_writer(target) as fh:
            fh.write("half")
            raise KeyboardInterrupt
    assert target.read_text() == "old\n" and _no_temp_files(tmp_path) == []
    io.atomic_write_text(target, "new\n")
    assert target.read_text() == "new\n" and _no_temp_files(tmp_path) == []
    assert (target.stat().st_mode & 0o777) == 0o666 & ~io._umask()


def test_concurrent_writers_never_tear_a_file(tmp_path):
    # two writers on one target, both inside their write at once (a barrier in the middle),
    # versions of different lengths: with a shared temporary name (the old
    # ``trajectory.csv.part``) the result is b's rows followed by the tail of a's
    target = tmp_path / "trajectory.csv"
    versions = {"a": "".join(f"a,{i}\n" for i in range(3000)),
                "b": "".join(f"b,{i}\n" for i in range(2000))}
    barrier = threading.Barrier(2, timeout=30)

    def writer(c):
        with io.atomic_writer(target) as fh:
            text = versions[c]
            fh.write(text[: len(text) // 2])
            fh.flush()
            barrier.wait()
            fh.write(text[len(text) // 2:])
            fh.flush()
            barrier.wait()

    threads = [threading.Thread(target=writer, args=(c,)) for c in "ab"]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert target.read_text() in versions.values()
    assert _no_temp_files(tmp_path) == []


# ---------------------------------------------------------------------------------------
# one writer per directory


class _Holder:
    """Holds the directory lock in another thread (the lock is re-entrant only per thread)."""

    def __init__(self, directory):
        self.directory = directory
        self.taken, self.release = threading.Event(), threading.Event()
        self.thread = threading.Thread(target=self._hold)

    def _hold(self):
        with io.DirectoryLock(self.directory, "run"):
            self.taken.set()
            self.release.wait(60)

    def __enter__(self):
        self.thread.start()
        assert self.taken.wait(10)
        return self

    def __exit__(self, *exc):
        self.release.set()
        self.thread.join()


def test_second_writer_on_one_directory_is_refused(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(RUN + ["--quiet", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if not p.name.startswith(".")}
    with _Holder(out):
        for argv in (RUN + ["--set", "T=2", "--quiet", "--out", str(out)],
                     ["design", "khalil-ex2", "--quiet", "--out", str(out)],
                     ["study", "khalil-ex2", "--eps", "0.01", "--set", "T=1", "--quiet",
                      "--out", str(out)]):
            capsys.readouterr()
            assert main(argv) == 2
            err = capsys.readouterr().err
            assert f"another adaptctl process (pid {os.getpid()}, started" in err
            assert f"is writing to {out}" in err and "another --out" in err
    after = {p.name: p.read_bytes() for p in out.iterdir() if not p.name.startswith(".")}
    assert after == before  # the first writer's files are intact
    # released: the next command works
    assert main(RUN + ["--quiet", "--out", str(out)]) == 0


def test_lock_is_reentrant_in_one_thread_and_released(tmp_path):
    with io.DirectoryLock(tmp_path, "study"):
        with io.DirectoryLock(tmp_path, "study"):
            pass
        info = json.loads((tmp_path / io.LOCK_NAME).read_text())
        assert info["pid"] == os.getpid() and info["what"] == "study"
    with _Holder(tmp_path):
        pass


# ---------------------------------------------------------------------------------------
# parameter limits


@pytest.mark.parametrize("argv,needle", [
    (["run", "khalil-ex1-unknown", "--set", "eps=1e-300"], "need eps >= 1e-06"),
    (["run", "khalil-ex1-unknown", "--set", "T=1e300"], "need T <= 1e+06"),
    (["run", "khalil-ex1-unknown", "--set", "T=inf"], "not a finite number"),
    (["run", "khalil-ex1-unknown", "--set", "omega=1e308"], "need omega <= 10000"),
    (["run", "khalil-ex1-unknown", "--set", "dt_save=1e-9"], "need dt_save >= 1e-06"),
    (["run", "khalil-ex2", "--set", "gamma=0"], "need gamma > 0"),
    (["run", "khalil-flexjoint", "--set", "r_freq2=-1"], "need r_freq2 > 0"),
    (["design", "khalil-ex1-unknown", "--set", "r_freq=0"], "need r_freq > 0"),
    (["study", "khalil-ex2", "--eps", "1e-300"], "need eps >= 1e-06"),
])
def test_absurd_values_exit_2_before_work(argv, needle, capsys, tmp_path):
    out = tmp_path / "o"
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and "hint: allowed:" in err and "Traceback" not in err
    assert "compiling" not in err and "computing the design" not in err
    assert not (out / "study.csv").exists()


def test_defaults_respect_their_limits_and_shared_limits_agree():
    for sc in SCENARIOS.values():
        sc.resolve()  # raises if a default breaks its own limit
        for p in sc.params:
            if p.name == "Ts" and not getattr(sc, "sampled_data", True):
                assert (p.lo, p.hi) == (0.0, 0.0), sc.name  # no sampled-data mode: Ts = 0 only
                continue
            if p.name in COMMON_LIMITS:
                want = Param(p.name, 1.0, "", **COMMON_LIMITS[p.name])
                assert (p.lo, p.hi, p.positive) == (want.lo, want.hi, want.positive), p.name


def test_param_check():
    p = Param("n", 2, "a count", lo=1, hi=5, integer=True)
    assert p.parse("3") == 3 and isinstance(p.parse("3"), int)
    for bad, needle in [("2.5", "whole number"), ("0", "need n >= 1"), ("6", "need n <= 5"),
                        ("nan", "not a finite number"), ("x", "not a number")]:
        with pytest.raises(Exception, match=needle):
            p.parse(bad)
    q = Param("a", 1.0, "any")
    assert q.check(-1e12) == -1e12
    with pytest.raises(Exception, match=r"\|a\| <= 1e\+12"):
        q.check(2e12)
    with pytest.raises(Exception, match="not a number"):
        q.check(True)
    with pytest.raises(Exception, match="not a number"):
        q.check(None)
    assert q.limits() == "|a| <= 1e+12"
    assert Param("e", 0.1, "", lo=1e-6, hi=1.0).limits() == "1e-06 <= e <= 1"
    assert Param("T", 1.0, "", positive=True).limits() == "0 < T"


def test_arithmetic_failure_from_a_value_exits_2_but_a_bug_keeps_its_traceback(monkeypatch,
                                                                               capsys):
    def divide(self, overrides=None):
        return 1.0 / 0.0

    monkeypatch.setattr(Scenario, "design_report", divide)
    assert main(["design", "khalil-ex2", "--set", "c1=2", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "division by zero" in err and "(from the value of --set c1=2)" in err
    assert "Traceback" not in err

    def bug(self, overrides=None):
        raise KeyError("a bug")

    monkeypatch.setattr(Scenario, "design_report", bug)
    with pytest.raises(KeyError):
        main(["design", "khalil-ex2", "--quiet"])


# ---------------------------------------------------------------------------------------
# --plot, --version, help, progress


def test_plot_needs_out(capsys):
    assert main(["run", "khalil-ex1-unknown", "--plot"]) == 2
    err = capsys.readouterr().err
    assert "--plot needs --out" in err and "hint: e.g. --out results/khalil-ex1-unknown" in err


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"adaptctl {__version__}"


def test_help_texts():
    ap = build_parser()
    top = " ".join(ap.format_help().split())  # argparse wraps lines
    assert "exit status" in top and "130" in top and "--version" in top
    sub = ap._subparsers._group_actions[0].choices
    run = " ".join(sub["run"].format_help().split())
    for needle in ("adaptctl list", "FILE.toml", "no progress output", "allowed ranges",
                   "needs --out", "exit status", "diverged"):
        assert needle in run, needle
    design = " ".join(sub["design"].format_help().split())
    assert "allowed ranges" in design and "no progress output" in design
    assert "FILE.toml" in " ".join(sub["study"].format_help().split())


def test_progress_to_a_file_is_separate_lines(tmp_path, capsys):
    assert main(["run", "khalil-ex1-unknown", "--set", "T=60", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err  # captured: not a terminal
    assert "\r" not in err
    lines = [ln for ln in err.splitlines() if ln.strip().startswith("t =")]
    assert len(lines) >= 2 and lines[-1].endswith("(100 %)")
    assert err.index("compiling") < err.index(lines[0])


# ---------------------------------------------------------------------------------------
# interrupts


def test_interrupted_run_writes_partial_and_exits_130(tmp_path, capsys, monkeypatch):
    orig = Scenario.simulate

    def simulate(setup, progress=None, **kwargs):
        def ctrl_c(t, tf):  # Ctrl-C lands after the first compiled call of the simulation
            raise KeyboardInterrupt

        return orig(setup, progress=ctrl_c, **kwargs)

    monkeypatch.setattr(Scenario, "simulate", staticmethod(simulate))
    out = tmp_path / "r"
    assert main(["run", "khalil-ex1-unknown", "--set", "T=50", "--quiet", "--out", str(out),
                 "--plot"]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert 0 < data[-1, 0] < 50
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert not (out / "figure.png").exists()


def test_sigint_to_a_real_run(tmp_path, capsys):
    # also: a second writer, in another process, is refused while the first runs
    out = tmp_path / "r"
    # RK4 at Example 1's default step: about 5 s of simulation on 2 cores, long after the
    # first progress line (Rodas5P would finish the 20000 s in under a second)
    p = subprocess.Popen([sys.executable, "-m", "adaptctl", "run", "khalil-ex1-unknown",
                          "--set", "T=20000", "--set", "dt_save=0.1", "--set", "method=rk4",
                          "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         # SIGINT's default back (a background CI job inherits it ignored)
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        seen = []
        for line in p.stderr:  # the first progress line: the simulation is running
            seen.append(line)
            if line.strip().startswith("t ="):
                break
        assert seen and seen[-1].strip().startswith("t ="), "".join(seen)
        assert main(RUN + ["--quiet", "--out", str(out)]) == 2
        assert f"another adaptctl process (pid {p.pid}, started" in capsys.readouterr().err
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, "".join(seen) + stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data.ndim == 2 and 0 < data[-1, 0] < 20000
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert _no_temp_files(out) == []
