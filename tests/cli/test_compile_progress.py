"""Progress through a compile on the command line (adaptctl.sim.ticker, cli._common).

A new loop's first run says what it compiles and the time it has taken, on stderr: one
line rewritten in place on a terminal, separate lines (never a ``\\r``) in a file or a
pipe, nothing under ``--quiet``.
"""

import os
import re
import subprocess
import sys
import time
from pathlib import Path

from adaptctl.cli import main
from adaptctl.cli._common import CompileProgress, compile_progress
from adaptctl.sim import closed_loop, codegen
from adaptctl.sim.ticker import ticking

ROOT = Path(__file__).resolve().parents[2]
QUICK_TICKER = """
import runpy, sys
import adaptctl.sim.ticker as t
t.ticking.__wrapped__.__defaults__ = (0.0, 2.0)
sys.argv[0] = "adaptctl"
runpy.run_module("adaptctl", run_name="__main__")
"""
RUN = ["run", "khalil-ex1-unknown", "--set", "T=0.2", "--set", "method=dopri5"]


class _Stream:
    """A stream that says it is (or is not) a terminal and keeps what is written."""

    def __init__(self, tty: bool):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def _feed(progress):
    progress("compiling the loop's glue (8 states, 16 kernel calls) ...", False)
    progress("compiling the loop's glue (8 states, 16 kernel calls) ... 3 s", False)
    progress("compiled it in 3.4 s", True)
    progress("compiling the driver ...", False)
    progress("compiled the driver in 1.2 s", True)


def test_on_a_terminal_one_line_is_rewritten_in_place_and_finished_with_a_newline():
    out = _Stream(tty=True)
    _feed(CompileProgress(out))
    first = "  compiling the loop's glue (8 states, 16 kernel calls) ..."
    second = first + " 3 s"
    # a shorter line blanks the rest of the longer one it replaces
    assert out.text == ("\r" + first + "\r" + second + "\r  compiled it in 3.4 s"
                        + " " * (len(second) - len("  compiled it in 3.4 s")) + "\n"
                        + "\r  compiling the driver ..." + "\r  compiled the driver in 1.2 s\n")


def test_to_a_file_or_a_pipe_each_update_is_a_line_without_carriage_return():
    out = _Stream(tty=False)
    _feed(CompileProgress(out))
    assert "\r" not in out.text
    assert out.text.splitlines() == [
        "  compiling the loop's glue (8 states, 16 kernel calls) ...",
        "  compiling the loop's glue (8 states, 16 kernel calls) ... 3 s",
        "  compiled it in 3.4 s", "  compiling the driver ...", "  compiled the driver in 1.2 s"]


def test_beside_an_open_progress_bar_each_line_is_written_above_it():
    from tqdm import tqdm

    for tty in (True, False):
        out = _Stream(tty=tty)
        with tqdm(total=3, file=out, desc="sweep") as bar:
            start = len(out.text)
            _feed(CompileProgress(out))
            bar.update(1)
        written = out.text[start:]
        # whole lines (tqdm clears its bar, writes the line, redraws the bar below it)
        for line in ("  compiling the loop's glue (8 states, 16 kernel calls) ... 3 s\n",
                     "  compiled it in 3.4 s\n", "  compiled the driver in 1.2 s\n"):
            assert line in written, (tty, written)
        assert "sweep:" in written.rsplit("  compiled the driver", 1)[1]  # bar redrawn


def test_quiet_installs_no_callback_and_a_long_step_says_nothing():
    out = _Stream(tty=False)
    with compile_progress(True, out):
        with ticking("x", delay=0.0, every=0.01):
            time.sleep(0.05)
    assert out.text == ""


def _slow_glue(monkeypatch, seconds):
    """The next compile of a loop in this process takes ``seconds`` (a fake long step)."""
    real = codegen.load_glue

    def slow(key, src):
        time.sleep(seconds)
        return real(key, src)

    monkeypatch.setattr(codegen, "load_glue", slow)
    monkeypatch.setattr(closed_loop, "_COMPILED", {})


def test_a_long_compile_in_a_run_reports_its_elapsed_time_every_2_s(monkeypatch, capsys):
    _slow_glue(monkeypatch, 5.5)
    assert main(RUN) == 0
    err = capsys.readouterr().err  # captured: not a terminal
    assert "\r" not in err
    lines = [ln for ln in err.splitlines() if "the loop's glue" in ln]
    assert lines[0] == "  compiling the loop's glue (8 states, 16 kernel calls) ..."
    # after the first line (at 1 s), one every 2 s while it runs: at 3 and 5 s
    ticks = [int(m.group(1)) for ln in lines[1:-1]
             for m in [re.fullmatch(r"  compiling the loop's glue \(.*\) \.\.\. (\d+) s", ln)]
             if m]
    assert len(ticks) == len(lines) - 2 >= 2 and ticks == sorted(ticks)
    assert re.fullmatch(r"  compiled the loop's glue \(.*\) in \d+\.\d s \(cached for the "
                        r"next run\)", lines[-1])
    assert float(lines[-1].split(" in ")[1].split()[0]) >= 5.5
    # then the simulation's progress
    assert err.index(lines[-1]) < err.index("  t = 0.2 / 0.2 s (100 %)")


def test_quiet_run_says_nothing_about_a_long_compile(monkeypatch, capsys):
    _slow_glue(monkeypatch, 1.5)  # past the ticker's 1 s: it would speak
    assert main(RUN + ["--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_a_new_loop_in_a_fresh_cache_reports_its_compile_as_separate_lines(tmp_path):
    cache = tmp_path / "cache"
    env = dict(os.environ, ADAPTCTL_CACHE_DIR=str(cache))
    # `python -m adaptctl`, with the ticker's 1 s delay before its first line set to 0:
    # on a fast machine the compile may take less than a second
    r = subprocess.run([sys.executable, "-c", QUICK_TICKER, *RUN], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)  # stderr: a pipe
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr
    lines = r.stderr.splitlines()
    first = lines.index("  compiling the loop's glue (8 states, 16 kernel calls) ...")
    last = next(i for i, ln in enumerate(lines) if ln.startswith(
        "  compiled the loop's glue (8 states, 16 kernel calls) in "))
    assert first < last < lines.index("  t = 0.2 / 0.2 s (100 %)")
    assert all(re.fullmatch(r"  compiling the loop's glue \(.*\) \.\.\. \d+ s", ln)
               for ln in lines[first + 1:last])
    assert list((cache / "kernels").glob("adaptctl_cl_*.py"))  # compiled into the fresh cache
