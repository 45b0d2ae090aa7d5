"""The directory lock (adaptctl.io.DirectoryLock) leaves no file behind and keeps one
writer a directory, also while holders release it (and remove its file) under contention."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import threading
import time

import pytest

from adaptctl import io
from adaptctl.cli import main

fcntl = pytest.importorskip("fcntl")

COMMANDS = {
    "run": ["run", "khalil-ex1-known-c", "--set", "T=1", "--quiet"],
    "design": ["design", "khalil-ex1-known-c", "--quiet"],
    "study": ["study", "khalil-ex1-known-c", "--eps", "0.01", "--set", "T=1", "--quiet"],
    "sweep": ["sweep", "khalil-ex1-known-c", "--set", "T=1", "--grid", "gamma=1,2", "--quiet"],
}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_no_lock_file_remains_after_a_command(command, tmp_path):
    out = tmp_path / "out"
    assert main(COMMANDS[command] + ["--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names and io.LOCK_NAME not in names, names


def test_a_lock_file_left_by_a_crash_is_reused_and_removed(tmp_path):
    (tmp_path / io.LOCK_NAME).write_text('{"pid": 1}\n')  # as a SIGKILLed holder leaves it
    with io.DirectoryLock(tmp_path, "run"):
        assert (tmp_path / io.LOCK_NAME).exists()
    assert not (tmp_path / io.LOCK_NAME).exists()


HOLDER = """
import sys
from adaptctl import io
with io.DirectoryLock(sys.argv[1], "study"):
    print("held", flush=True)
    sys.stdin.readline()
"""


def test_a_holder_in_another_process_refuses_a_run_then_leaves_no_file(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(COMMANDS["run"] + ["--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"another adaptctl process (pid {holder.pid}, started" in err
        assert (out / io.LOCK_NAME).exists()
    finally:
        holder.communicate("\n", timeout=60)
    assert holder.returncode == 0
    assert not (out / io.LOCK_NAME).exists()  # removed by the holder on release
    assert main(COMMANDS["run"] + ["--out", str(out)]) == 0
    assert not (out / io.LOCK_NAME).exists()


def _contend(directory, rounds: int, workers: int):
    """``workers`` threads (each its own open file, as processes have) take and release the
    lock of ``directory`` ``rounds`` times each. Inside, each creates ``owner`` exclusively:
    a second holder at the same time finds it there. Returns (taken, refused, overlaps)."""
    counts = {"taken": 0, "refused": 0, "overlaps": 0}
    errors = []
    guard = threading.Lock()
    start = threading.Barrier(workers)
    owner = os.path.join(directory, "owner")

    def work():
        start.wait()
        for _ in range(rounds):
            try:
                with io.DirectoryLock(directory, "run"):
                    try:
                        fd = os.open(owner, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
                    except FileExistsError:
                        with guard:
                            counts["overlaps"] += 1
                        continue
                    time.sleep(0.0005)
                    os.close(fd)
                    os.unlink(owner)
                with guard:
                    counts["taken"] += 1
            except io.OutputError as exc:
                with guard:
                    if "another adaptctl process" in str(exc):
                        counts["refused"] += 1
                    else:  # e.g. the file removed between two opens: not a holder
                        errors.append(str(exc))

    threads = [threading.Thread(target=work) for _ in range(workers)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    return counts["taken"], counts["refused"], counts["overlaps"]


def test_contending_writers_never_hold_one_directory_together(tmp_path):
    taken, refused, overlaps = _contend(str(tmp_path), rounds=300, workers=4)
    assert overlaps == 0
    assert taken > 0 and refused > 0 and taken + refused == 1200
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no lock, no owner file


CONTENDER = """
import os, sys, time
from adaptctl import io
directory, rounds = sys.argv[1], int(sys.argv[2])
owner = os.path.join(directory, "owner")
taken = refused = overlaps = 0
sys.stdin.readline()  # both start together
for _ in range(rounds):
    try:
        with io.DirectoryLock(directory, "run"):
            try:
                fd = os.open(owner, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                overlaps += 1
                continue
            time.sleep(0.0005)
            os.close(fd)
            os.unlink(owner)
        taken += 1
    except io.OutputError as exc:
        assert "another adaptctl process" in str(exc), exc
        refused += 1
print(taken, refused, overlaps)
"""


def test_two_processes_contending_for_one_directory_never_both_hold_it(tmp_path):
    procs = [subprocess.Popen([sys.executable, "-c", CONTENDER, str(tmp_path), "400"],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
             for _ in range(2)]
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    results = []
    for p in procs:
        out, _ = p.communicate(timeout=120)
        assert p.returncode == 0
        results.append(tuple(int(v) for v in out.split()))
    assert sum(r[2] for r in results) == 0
    # both contended (one may win every round it tries: flock is not fair)
    assert sum(r[0] for r in results) > 0 and sum(r[1] for r in results) > 0
    assert sum(r[0] + r[1] for r in results) == 800
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_the_inode_check_is_what_keeps_them_apart(tmp_path, monkeypatch):
    # the same contention with the check after locking disabled: a process that locked the
    # file a releasing holder had just removed holds the directory beside the one that
    # created the new file (if this ever stops overlapping, the test above proves nothing)
    real = io._is_file_at
    calls = threading.local()

    def no_check_when_taking(fd, path):
        calls.n = getattr(calls, "n", 0) + 1
        return True if calls.n % 2 == 1 else real(fd, path)  # taking: odd, releasing: even

    monkeypatch.setattr(io, "_is_file_at", no_check_when_taking)
    overlaps = 0
    for _ in range(10):  # one round overlapped in 9 of 10 tries on 2 cores
        overlaps += _contend(str(tmp_path), rounds=300, workers=4)[2]
        if overlaps:
            break
    assert overlaps > 0


def test_a_lock_that_keeps_vanishing_is_refused_after_bounded_tries(tmp_path, monkeypatch):
    monkeypatch.setattr(io, "_is_file_at", lambda fd, path: False)
    with pytest.raises(io.OutputError, match="keep taking and releasing it"):
        with io.DirectoryLock(tmp_path, "run"):
            pass


def test_an_unlockable_file_is_a_write_error_not_a_holder(tmp_path, monkeypatch):
    def refuse(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(io.fcntl, "flock", refuse)
    with pytest.raises(io.OutputError) as info:
        with io.DirectoryLock(tmp_path, "run"):
            pass
    assert "another adaptctl process" not in str(info.value)
