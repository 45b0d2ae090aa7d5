"""Processes that fill one kernel cache at the same time (``pytest -n 2``, batches of runs).

Two spawned processes compile the same closed loop into one fresh cache at once; both
must get the serial run's numbers, the cache must hold one complete generated module and
no temporary file, and a third process must load everything from it without compiling.
The entry lock of ``adaptctl._cache`` (numba's index update is not serialised) is checked
directly: it is held whenever numba reads or writes an entry's index and data files.
"""

from __future__ import annotations

import importlib.util
import multiprocessing as mp
import os
import sys

import numpy as np
import pytest

from adaptctl.scenarios import get
from adaptctl.sim import codegen, simulate

fcntl = pytest.importorskip("fcntl")

SCENARIO = "khalil-ex1-known-c"  # the loop other tests compile too: cheap in the parent


def _run_in_cache(cache, barrier, queue):
    """In a spawned child: build and simulate SCENARIO with ``cache`` as the kernel cache."""
    os.environ["ADAPTCTL_CACHE_DIR"] = cache
    from numba.core.registry import CPUDispatcher

    from adaptctl.scenarios import get as get_
    from adaptctl.sim import simulate as simulate_

    if barrier is not None:
        barrier.wait(timeout=600)  # both children write and compile the module together
    setup, _ = get_(SCENARIO).build({"T": "1"})
    res = simulate_(setup.loop, 1.0, dt_save=0.01)
    comp = setup.loop.compile()
    disp = [d for d in vars(comp.module).values()
            if isinstance(d, CPUDispatcher) and d.__module__ == comp.module.__name__]
    hits = (sum(sum(d.stats.cache_hits.values()) for d in disp)
            + sum(cb._cache_hits for cb in comp.callbacks))
    misses = sum(sum(d.stats.cache_misses.values()) for d in disp)
    queue.put((res.status, res.states, res.signals, setup.loop.key, hits, misses))


def _children(cache, n, barrier):
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_run_in_cache, args=(cache, barrier, queue)) for _ in range(n)]
    for p in procs:
        p.start()
    try:
        out = [queue.get(timeout=600) for _ in procs]
    finally:
        for p in procs:
            p.join(timeout=60)
    assert [p.exitcode for p in procs] == [0] * n
    return out


def test_two_processes_compiling_one_loop_into_a_fresh_cache_agree_with_a_serial_run(tmp_path):
    setup, _ = get(SCENARIO).build({"T": "1"})
    serial = simulate(setup.loop, 1.0, dt_save=0.01)
    assert serial.status == "ok"
    cache = tmp_path / "cache"
    ctx = mp.get_context("spawn")
    raced = _children(str(cache), 2, ctx.Barrier(2))
    for status, X, S, key, _, _ in raced:
        assert status == "ok" and key == setup.loop.key
        assert np.array_equal(X, serial.states) and np.array_equal(S, serial.signals)
    kernels = cache / "kernels"
    assert [p.name for p in kernels.glob("adaptctl_cl_*.py")] == [
        f"adaptctl_cl_{setup.loop.key}.py"]
    assert len(list(kernels.glob("adaptctl_lu_*.py"))) == 1  # the LU of the state's size
    name = setup.loop.compile().__name__
    assert (kernels / f"{name}.py").read_text() == codegen.generated_source(name)
    assert not [p.name for p in kernels.rglob("*") if ".tmp" in p.name]  # no temp file left
    # what the race left behind is complete and correct: a third process only loads it
    ((status, X, S, _, hits, misses),) = _children(str(cache), 1, None)
    assert status == "ok" and np.array_equal(X, serial.states)
    assert np.array_equal(S, serial.signals)
    assert misses == 0 and hits >= 1


KMOD = '''
from adaptctl._jit import kernel


@kernel
def twice(x):
    return 2.0 * x
'''


def _import_fresh(path, name, monkeypatch):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, name, mod)
    spec.loader.exec_module(mod)
    return mod


def _probe(cache, op, seen, orig):
    """Wrap numba's index/data access: record whether the entry lock is held meanwhile."""
    def wrapped(*args):
        fd = os.open(cache.lock_path(), os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            seen.append(op)  # held by the cache (shared to load, exclusive to save)
        else:
            seen.append(f"{op} without the lock")
        finally:
            os.close(fd)
        return orig(*args)
    return wrapped


def test_entry_lock_is_held_while_numba_reads_or_writes_an_entry(tmp_path, monkeypatch):
    path = tmp_path / "kmod_lock.py"
    path.write_text(KMOD)
    seen: list[str] = []
    first = _import_fresh(path, "kmod_lock", monkeypatch).twice
    files = first._cache._inner._cache_file
    monkeypatch.setattr(files, "load", _probe(first._cache, "load", seen, files.load))
    monkeypatch.setattr(files, "save", _probe(first._cache, "save", seen, files.save))
    assert first(3.0) == 6.0
    assert seen == ["load", "save"]  # a miss, then the fresh entry written under the lock
    # a second dispatcher of the same source file reads that entry, again under the lock
    seen.clear()
    second = _import_fresh(path, "kmod_lock", monkeypatch).twice
    files = second._cache._inner._cache_file
    monkeypatch.setattr(files, "load", _probe(second._cache, "load", seen, files.load))
    assert second(3.0) == 6.0 and sum(second.stats.cache_hits.values()) == 1
    assert seen == ["load"]
    # and the lock is free again
    fd = os.open(second._cache.lock_path(), os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)


def test_a_failed_module_write_leaves_neither_a_module_nor_a_temporary_file(tmp_path,
                                                                           monkeypatch):
    from adaptctl import _cache

    monkeypatch.setattr(_cache, "_MEMO", {})
    monkeypatch.setenv("ADAPTCTL_CACHE_DIR", str(tmp_path / "cache"))

    def full_disk(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(codegen.os, "replace", full_disk)
    with pytest.raises(OSError, match="No space left"):
        codegen.ensure_module("adaptctl_k_failed_write_test", "X = 1\n")
    # (the 0700 __pycache__ that cache_dir() creates for numba is all there is)
    assert [p.name for p in (tmp_path / "cache" / "kernels").iterdir()] == ["__pycache__"]
    assert "adaptctl_k_failed_write_test" not in sys.modules
