"""Progress the same way for every command: a tqdm bar on a terminal, lines in a file or a pipe
(issue 27, item 6: `sweep` wrote carriage-return frames into a log file).
"""

from __future__ import annotations

import io

from adaptctl._progress import Lines, bar
from adaptctl.cli import main
from adaptctl.cli._common import Progress, RowProgress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_file_gets_lines_a_terminal_gets_tqdm():
    f = io.StringIO()
    assert isinstance(bar(10, desc="sweep", unit="run", stream=f), Lines)
    t = bar(10, desc="sweep", unit="run", stream=Terminal())
    assert type(t).__name__ == "tqdm"
    t.close()


def test_lines_say_each_tenth_once_and_never_write_a_carriage_return(monkeypatch):
    clock = (0.5 * i for i in range(10_000))  # 5 s a tenth: neither the 1 s nor the 10 s rule
    monkeypatch.setattr("adaptctl._progress.time.monotonic", lambda: next(clock))
    f = io.StringIO()
    b = Lines(100, desc="sweep", unit="runs", stream=f)
    b.set_postfix(failures=0)
    for _ in range(100):
        b.update(1)
    b.close()
    text = f.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    # one line per tenth (at 10, 20, ... 100 runs), the last one once
    assert [ln.split()[1] for ln in lines] == [f"{k}/100" for k in range(10, 101, 10)]
    assert "(100 %)" in lines[-1] and "failures=0" in lines[-1]
    assert "left" in lines[0] and "left" not in lines[-1]


def test_lines_speak_every_10_s_when_work_is_slow(monkeypatch):
    clock = iter([0, 11, 22, 23, 24])
    monkeypatch.setattr("adaptctl._progress.time.monotonic", lambda: next(clock))
    f = io.StringIO()
    b = Lines(1000, desc="sweep", unit="runs", stream=f)
    b.update(1)  # 11 s: said, though far from a tenth
    b.update(1)  # 22 s: said again
    b.update(1)  # 23 s: 1 s after the last one, no new tenth: silent
    assert len(f.getvalue().splitlines()) == 2


def test_a_resumed_study_counts_from_what_was_done():
    f = io.StringIO()
    b = Lines(10, desc="sweep", unit="runs", initial=7, stream=f)
    b.update(3)
    assert f.getvalue().split()[1] == "10/10"


def test_the_run_progress_is_a_bar_on_a_terminal_and_lines_elsewhere():
    term = Terminal()
    p = Progress(quiet=False, stream=term)
    for t in (1.0, 2.5, 5.0):
        p(t, 5.0)
    p.end()
    assert "5.000 / 5 s" in term.getvalue() and "\r" in term.getvalue()
    f = io.StringIO()
    p = Progress(quiet=False, stream=f)
    p(5.0, 5.0)
    assert f.getvalue() == "  t = 5 / 5 s (100 %)\n"


def test_study_rows_go_above_a_bar_on_a_terminal_and_as_lines_elsewhere():
    term, f = Terminal(), io.StringIO()
    for stream in (term, f):
        rows = RowProgress("study", quiet=False, stream=stream)
        rows(1, 2, "eps = 0.01: ok")
        rows(2, 2, "eps = 0.005: ok")
        rows.close()
    assert f.getvalue() == "  [1/2] eps = 0.01: ok\n  [2/2] eps = 0.005: ok\n"
    assert "[2/2] eps = 0.005: ok" in term.getvalue() and "study" in term.getvalue()
    quiet = io.StringIO()
    RowProgress("study", quiet=True, stream=quiet)(1, 1, "x")
    assert quiet.getvalue() == ""


def test_a_sweep_into_a_file_writes_lines_not_frames(tmp_path, capsys):
    rc = main(["sweep", "khalil-ex1-known-c", "--set", "T=0.5", "--grid", "eps=0.01,0.02",
               "--random", "a=uniform(0.5,1.5)", "-n", "3", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "\r" not in err
    assert "  sweep: 6/6 runs (100 %)" in err
