"""Studies that cannot be corrupted (issue 9): Ctrl-C and resume, damaged rows, the manifest,
one writer per directory."""

import csv
import errno
import json
import os
import threading

import pytest

from adaptctl import io
from adaptctl.cli import main
from adaptctl.errors import ParameterError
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


def _interrupt_call(monkeypatch, n):
    """Ctrl-C during the n-th simulation of the study (1-based; the order is: for each d,
    the state-feedback reference, then the output-feedback runs). The study simulates each
    point on one built loop per feedback mode, through ``epsilon.simulate``."""
    from adaptctl.studies import epsilon

    orig = epsilon.simulate
    calls = []

    def simulate(loop, *args, **kwargs):
        calls.append(loop.feedback)
        if len(calls) == n:
            def ctrl_c(t, tf):
                raise KeyboardInterrupt

            kwargs["progress"] = ctrl_c
        return orig(loop, *args, **kwargs)

    monkeypatch.setattr(epsilon, "simulate", simulate)
    return calls


@pytest.mark.parametrize("n,rows_kept", [(4, 2), (3, 1)])
def test_ctrl_c_stops_the_study_and_resume_completes_it(n, rows_kept, reference, tmp_path,
                                                        monkeypatch, capsys):
    # n = 4: in the state-feedback reference run of d = 0.1; n = 3: in an output-feedback run
    out = tmp_path / "s"
    calls = _interrupt_call(monkeypatch, n)
    assert _study(out) == 130
    assert len(calls) == n  # stopped: no further runs after the interrupt
    err = capsys.readouterr().err
    assert "interrupted" in err and "resume" in err and "Traceback" not in err
    rows = _rows(out)
    assert len(rows) == rows_kept
    assert all(r["status"] == "ok" for r in rows)
    # every row written is true: equal to the uninterrupted study's
    for point, value in _table(out).items():
        assert value == reference[point]
    monkeypatch.undo()
    assert _study(out) == 0
    assert _table(out) == reference


def test_damaged_last_row_is_dropped_and_redone(reference, tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    data = (out / "study.csv").read_bytes()
    (out / "study.csv").write_bytes(data[: len(data) - 25])  # a crash in the middle of a row
    capsys.readouterr()
    assert _study(out) == 0
    err = capsys.readouterr().err
    assert "note:" in err and "line 5, the last, is damaged (it has no newline)" in err
    assert _table(out) == reference
    lines = (out / "study.csv").read_text().splitlines()
    assert len(lines) == 5 and lines[0] == ",".join(STUDY_COLUMNS)


def test_garbage_last_line_with_newline_is_dropped(reference, tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    lines = (out / "study.csv").read_text().splitlines(keepends=True)
    (out / "study.csv").write_text("".join(lines[:-1]) + "0.01,0.1,garbage\n")
    assert _study(out) == 0
    assert "line 5, the last, is damaged (it has 3 fields, not 10)" in capsys.readouterr().err
    assert _table(out) == reference


@pytest.mark.parametrize("line,needle", [
    ("0.02,0.0,1,2,3\n", "has 5 fields, not 10"),
    ("0.02,0.0,abc,1,1,1,1,1,ok,0.1\n", "its mse 'abc' is not a number"),
    ("0.02,0.0,1,1,1,1,1,1,interrupted,0.1\n", "not that of a finished run"),
    ("0.5,0.0,1,1,1,1,1,1,ok,0.1\n", "not a point of this study"),
])
def test_damage_before_the_last_line_is_refused(line, needle, tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    lines = (out / "study.csv").read_text().splitlines(keepends=True)
    before = lines[:2] + [line] + lines[2:]
    (out / "study.csv").write_text("".join(before))
    capsys.readouterr()
    assert _study(out) == 2
    err = capsys.readouterr().err
    assert "line 3 is damaged" in err and needle in err and "Traceback" not in err
    assert (out / "study.csv").read_text() == "".join(before)  # left as it was


def test_repeated_row_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    lines = (out / "study.csv").read_text().splitlines(keepends=True)
    (out / "study.csv").write_text("".join(lines[:3] + [lines[1]] + lines[3:]))
    assert _study(out) == 2
    assert "repeats an earlier row" in capsys.readouterr().err


@pytest.mark.parametrize("content,needle", [
    ('{"scenario": "khalil-ex2", ', "cannot read the study manifest"),
    ("[1, 2]", "is not a JSON object"),
    (b"\xff\xfe", "cannot read the study manifest"),
])
def test_corrupted_manifest_is_refused(content, needle, tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    meta = out / "study.json"
    meta.write_bytes(content if isinstance(content, bytes) else content.encode())
    capsys.readouterr()
    assert _study(out) == 2
    err = capsys.readouterr().err
    assert needle in err and str(meta) in err and "Traceback" not in err


def test_bad_header_is_refused_and_a_cut_header_rewritten(tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    text = (out / "study.csv").read_text()
    (out / "study.csv").write_text(text.replace("eps,d,mse", "eps,d,MSE", 1))
    capsys.readouterr()
    assert _study(out) == 2
    assert "line 1 is not the study header" in capsys.readouterr().err
    (out / "study.csv").write_text("eps,d,ms")  # a crash while the header was written
    assert _study(out) == 0
    assert "header was cut short" in capsys.readouterr().err
    assert len(_rows(out)) == 4


def test_missing_manifest_with_rows_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    (out / "study.json").unlink()
    capsys.readouterr()
    assert _study(out) == 2
    assert "manifest study.json is missing" in capsys.readouterr().err


def test_resume_with_other_settings_is_refused_with_the_differences(tmp_path, capsys):
    out = tmp_path / "s"
    assert _study(out) == 0
    stored = (out / "study.csv").read_bytes()
    for argv, needle in [
        (["study", "khalil-ex2", "--eps", "0.02,0.01,0.005", "--d", "0,0.1"], "eps: stored"),
        (["study", "khalil-ex2", "--eps", "0.02,0.01", "--d", "0"], "d: stored [0.0, 0.1]"),
        (ARGS[:-1] + ["--t-skip", "0.5"], "t_skip: stored 0.2, now 0.5"),
        (ARGS[:-1] + ["--set", "gamma=20"], "gamma: stored 10.0, now 20.0"),
    ]:
        if "T=1" not in argv:
            argv = argv + ["--set", "T=1"]
        capsys.readouterr()
        assert main(argv + ["--quiet", "--out", str(out)]) == 2, argv
        err = capsys.readouterr().err
        assert "other settings" in err and needle in err and "another --out" in err, err
    assert (out / "study.csv").read_bytes() == stored
    # the order of the lists is free: the same points resume (nothing to run)
    assert main(["study", "khalil-ex2", "--eps", "0.01,0.02", "--d", "0.1,0", "--set", "T=1",
                 "--quiet", "--out", str(out)]) == 0
    assert (out / "study.csv").read_bytes() == stored


def test_manifest_holds_every_setting(tmp_path):
    out = tmp_path / "s"
    assert _study(out, "--set", "gamma=12") == 0
    m = json.loads((out / "study.json").read_text())
    assert m["eps"] == [0.02, 0.01] and m["d"] == [0.0, 0.1] and m["T"] == 1.0
    assert m["scenario"] == "khalil-ex2" and m["feedback"] == ["output", "state"]
    assert m["parameters"]["gamma"] == 12.0 and m["parameters"]["theta"] == 1.0
    assert "eps" not in m["parameters"] and "adaptctl" in m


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


def test_row_is_one_write_and_a_failed_append_leaves_no_half_row(tmp_path, monkeypatch):
    path = tmp_path / "study.csv"
    path.write_text(",".join(STUDY_COLUMNS) + "\n")
    row = dict.fromkeys(STUDY_COLUMNS, 0.5) | {"status": "ok"}
    writes = []
    real = os.write

    def spy(fd, data):
        writes.append(data)
        return real(fd, data)

    monkeypatch.setattr(os, "write", spy)
    ep._append_row(path, row)
    assert len(writes) == 1 and writes[0].endswith(b"\n")
    good = path.read_bytes()

    def short(fd, data):  # a full disk mid-row: half the line lands
        return real(fd, data[: len(data) // 2])

    monkeypatch.setattr(os, "write", short)
    with pytest.raises(ParameterError, match="cannot append a row"):
        ep._append_row(path, row)
    assert path.read_bytes() == good

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "write", full)
    with pytest.raises(ParameterError, match="No space left"):
        ep._append_row(path, row)
    assert path.read_bytes() == good
