"""A late Ctrl-C loses nothing (issue 27, item 1).

A run that has finished writes its full result even when the interrupt lands while its
files are being written: the interrupt is held back until ``trajectory.csv`` and
``summary.json`` are complete, then the command exits 130. Before, a Ctrl-C during the
writing printed ``interrupted``, exited 130 and left no file at all.

The in-process tests deliver a real SIGINT at chosen points of the writing; the slow test
sends SIGINT to a real ``adaptctl run`` at many moments from start-up to the end and
checks the one invariant: exit 0 or 130, and whatever is in ``--out`` is either nothing or
a whole, consistent result (a partial trajectory only with ``status = interrupted``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from adaptctl import io
from adaptctl.cli import main

RUN = ["run", "khalil-ex1-known-c", "--set", "T=2", "--set", "dt_save=0.01"]


def _files(out):
    return sorted(p.name for p in out.iterdir() if p.name != ".adaptctl.lock")


def _complete(out, T):
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    summary = json.loads((out / "summary.json").read_text())
    return data, summary


@pytest.mark.parametrize("where", ["write_trajectory", "write_summary"])
def test_ctrl_c_while_the_files_are_written_keeps_the_whole_result(where, tmp_path,
                                                                   monkeypatch, capsys):
    real = getattr(io, where)
    sent = []

    def interrupted_write(*a, **kw):  # the signal lands inside the write, as a user's would
        os.kill(os.getpid(), signal.SIGINT)
        sent.append(where)
        return real(*a, **kw)

    monkeypatch.setattr(io, where, interrupted_write)
    out = tmp_path / "r"
    rc = main(RUN + ["--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert sent == [where]
    assert rc == 130, err
    assert "complete result" in err and "Traceback" not in err
    assert _files(out) == ["summary.json", "trajectory.csv"]
    data, summary = _complete(out, 2.0)
    assert summary["status"] == "ok"
    assert data[-1, 0] == pytest.approx(2.0) and data.shape[0] == 201


def test_ctrl_c_while_writing_gives_up_only_the_figure(tmp_path, monkeypatch, capsys):
    real = io.write_summary

    def interrupted_write(*a, **kw):
        os.kill(os.getpid(), signal.SIGINT)
        return real(*a, **kw)

    monkeypatch.setattr(io, "write_summary", interrupted_write)
    out = tmp_path / "r"
    assert main(RUN + ["--quiet", "--out", str(out), "--plot"]) == 130
    assert "(no figure)" in capsys.readouterr().err
    assert _files(out) == ["summary.json", "trajectory.csv"]


def test_without_an_interrupt_the_same_command_exits_0_with_the_figure(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(RUN + ["--quiet", "--out", str(out), "--plot"]) == 0
    assert _files(out) == ["figure.png", "summary.json", "trajectory.csv"]
    capsys.readouterr()


@pytest.mark.slow
def test_sigint_at_many_moments_of_a_real_run_never_loses_a_finished_result(tmp_path):
    # 2e5 rows: writing takes a sizeable share of the command, so some signals land there
    argv = [sys.executable, "-m", "adaptctl", "run", "khalil-ex1-known-c", "--set", "T=100",
            "--set", "dt_save=0.0005"]
    rows = 200_001

    def once(out, delay):
        p = subprocess.Popen(argv + ["--out", str(out)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        t0 = time.monotonic()
        if delay is not None:
            time.sleep(delay)
            p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=300)
        return p.returncode, stdout, stderr, time.monotonic() - t0

    rc, _, err, total = once(tmp_path / "full", None)
    assert rc == 0, err
    outcomes = set()
    for k, frac in enumerate(np.linspace(0.15, 0.95, 6)):
        out = tmp_path / f"r{k}"
        rc, stdout, err, _ = once(out, frac * total)
        if rc == -signal.SIGINT and not err:  # before the interpreter ran any of our code
            assert not out.exists()
            outcomes.add("nothing")
            continue
        # after the command has returned, in the interpreter's own teardown, the signal's
        # default action ends the process (as for any Python program): the result is whole
        teardown = rc == -signal.SIGINT and "wrote" in stdout
        assert rc in (0, 130) or teardown, err
        assert "Traceback" not in err
        files = _files(out) if out.exists() else []
        assert not [f for f in files if f.endswith(".tmp")]
        if not files:  # interrupted before anything was computed (start-up, compile)
            assert rc == 130 and "wrote" not in err
            outcomes.add("nothing")
            continue
        assert files == ["summary.json", "trajectory.csv"], files
        data, summary = _complete(out, 100.0)
        if teardown:
            assert summary["status"] == "ok"
        if summary["status"] == "ok":  # finished: the whole trajectory, whatever rc says
            assert data.shape[0] == rows and data[-1, 0] == pytest.approx(100.0)
            outcomes.add("whole" if rc == 0 else "whole, late interrupt")
        else:
            assert summary["status"] == "interrupted" and rc == 130, err
            assert 0 < data[-1, 0] < 100.0
            outcomes.add("partial")
    print(sorted(outcomes))
    assert "whole" in outcomes or "whole, late interrupt" in outcomes


def _swallowing_callback():
    """Call a Python function from C (libc's qsort, as llvmlite calls its object cache)
    that receives a Ctrl-C: ctypes prints "Exception ignored" and drops the interrupt."""
    import ctypes
    import ctypes.util

    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    CMP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_int),
                           ctypes.POINTER(ctypes.c_int))

    def cmp(a, b):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):  # the handler runs here, inside the callback
            pass
        return a[0] - b[0]

    arr = (ctypes.c_int * 2)(2, 1)
    libc.qsort(arr, 2, ctypes.sizeof(ctypes.c_int), CMP(cmp))
    return list(arr)


def test_an_interrupt_swallowed_by_a_c_callback_is_raised_again(monkeypatch):
    from adaptctl import _signals

    dropped = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: dropped.append(u.exc_type))
    with _signals.handling_sigterm():
        assert _swallowing_callback() == [1, 2]  # the interrupt was dropped: it went on
        assert dropped == [KeyboardInterrupt]
        with pytest.raises(KeyboardInterrupt):
            with _signals.unswallowed():
                _swallowing_callback()
        with _signals.unswallowed():  # nothing came: nothing raised
            pass


def test_a_command_whose_interrupt_was_swallowed_exits_130(monkeypatch, tmp_path, capsys):
    from adaptctl.cli import run as run_cmd

    monkeypatch.setattr(sys, "unraisablehook", lambda u: None)
    real = run_cmd.print_line

    def print_line(res, summary):  # after the files: nothing re-raises here
        _swallowing_callback()
        real(res, summary)

    monkeypatch.setattr(run_cmd, "print_line", print_line)
    assert main(RUN + ["--quiet", "--out", str(tmp_path / "r")]) == 130
    err = capsys.readouterr().err
    assert "landed inside compiled code" in err
    assert _files(tmp_path / "r") == ["summary.json", "trajectory.csv"]


def test_ctrl_c_between_the_design_files_writes_both(tmp_path, monkeypatch, capsys):
    real = io.atomic_write_text

    def write(path, text, *a, **kw):  # the signal lands as design.json is written
        if str(path).endswith("design.json"):
            os.kill(os.getpid(), signal.SIGINT)
        return real(path, text, *a, **kw)

    monkeypatch.setattr(io, "atomic_write_text", write)
    out = tmp_path / "d"
    assert main(["design", "khalil-ex1-known-c", "--quiet", "--out", str(out)]) == 130
    assert "both files are complete" in capsys.readouterr().err
    assert _files(out) == ["design.json", "design.txt"]
    assert json.loads((out / "design.json").read_text())


def test_a_ctrl_c_inside_a_c_extensions_import_is_an_interrupt(monkeypatch, capsys):
    """A SIGINT during numba's import surfaced as "ImportError: numba._devicearray failed
    to import" (the interrupt only in its chain) and exited 1 with a traceback (seen once
    in the test above, CI run of 2026-12-22)."""
    from adaptctl.cli import main
    from adaptctl.cli import run as run_cmd

    def broken_import(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ImportError("numba._devicearray failed to import")  # noqa: B904

    monkeypatch.setattr(run_cmd, "run", broken_import)
    assert main(["run", "khalil-ex1-known-c", "--quiet"]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err

    def plain(args):
        raise ImportError("no module named nope")

    monkeypatch.setattr(run_cmd, "run", plain)
    with pytest.raises(ImportError):  # a broken install is not an interrupt
        main(["run", "khalil-ex1-known-c", "--quiet"])
