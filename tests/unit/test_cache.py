"""The kernel cache is private to the user and heals a damaged entry (``adaptctl._cache``).

The directory checks run in-process against the environment variables that choose the
directory; the read-only install and the damaged entries run in subprocesses, because
numba chooses and reads its cache once per process.
"""

from __future__ import annotations

import math
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

import adaptctl
from adaptctl import _cache
from adaptctl.sim import codegen

ROOT = os.geteuid() == 0
SRC = Path(adaptctl.__file__).resolve().parent  # the package under test, wherever it is


def _pythonpath(*first) -> str:
    # subprocesses import this very package (a relative PYTHONPATH would not survive a cwd)
    return os.pathsep.join([*map(str, first), str(SRC.parent)])


@pytest.fixture
def env(monkeypatch, tmp_path):
    """A clean choice of cache directory: nothing remembered, temp dir under tmp_path."""
    monkeypatch.setattr(_cache, "_MEMO", {})
    monkeypatch.setattr(_cache, "_NUMBA_DIRS", {})
    monkeypatch.setattr(_cache, "_NOTED", set())
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.delenv("ADAPTCTL_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    (tmp_path / "afile").write_text("a regular file: nothing can be created below it\n")
    return monkeypatch


def _mode(p) -> int:
    return stat.S_IMODE(os.stat(p).st_mode)


def _fallback(tmp_path) -> Path:
    return tmp_path / "tmp" / f"adaptctl-{os.geteuid()}"


# ------------------------------------------------------------------ where the cache lives


def test_user_owned_0755_directory_is_used(env, tmp_path, capsys):
    d = tmp_path / "cache"
    d.mkdir(mode=0o755)
    os.chmod(d, 0o755)
    env.setenv("ADAPTCTL_CACHE_DIR", str(d))
    assert codegen.cache_dir() == d / "kernels"
    assert (d / "kernels").is_dir()
    assert capsys.readouterr().err == ""


def test_fallback_is_per_user_and_0700_when_explicit_dir_unwritable(env, tmp_path, capsys):
    env.setenv("ADAPTCTL_CACHE_DIR", str(tmp_path / "afile" / "sub"))
    d = codegen.cache_dir()
    root = _fallback(tmp_path)
    assert d == root / "kernels"
    assert _mode(root) == 0o700
    assert os.stat(root).st_uid == os.geteuid()
    assert os.stat(d).st_uid == os.geteuid() and not _mode(d) & 0o077
    err = capsys.readouterr().err
    assert "afile" in err and "cannot be created" in err  # an explicit setting is reported


def test_unwritable_home_falls_back_silently(env, tmp_path, capsys):
    env.setenv("HOME", str(tmp_path / "afile" / "home"))
    assert codegen.cache_dir() == _fallback(tmp_path) / "kernels"
    assert _mode(_fallback(tmp_path)) == 0o700
    assert capsys.readouterr().err == ""


def test_fallback_is_made_0700_whatever_the_umask(env, tmp_path):
    env.setenv("ADAPTCTL_CACHE_DIR", str(tmp_path / "afile" / "sub"))
    old = os.umask(0o277)  # would leave the new directory r-x------ (not even writable)
    try:
        d = codegen.cache_dir()
    finally:
        os.umask(old)
    assert d == _fallback(tmp_path) / "kernels"
    assert _mode(_fallback(tmp_path)) == 0o700


@pytest.mark.parametrize("mode", [0o777, 0o775, 0o757], ids=oct)
def test_group_or_other_writable_directory_is_refused(env, tmp_path, capsys, mode):
    planted = tmp_path / "planted"
    planted.mkdir()
    os.chmod(planted, mode)
    env.setenv("ADAPTCTL_CACHE_DIR", str(planted))
    d = codegen.cache_dir()
    assert planted not in d.parents
    assert d == _fallback(tmp_path) / "kernels"
    assert list(planted.iterdir()) == []  # not used, not even a subdirectory made
    assert "writable by group or others" in capsys.readouterr().err


def test_writable_kernels_subdirectory_is_refused(env, tmp_path, capsys):
    root = tmp_path / "cache"
    (root / "kernels").mkdir(parents=True)
    os.chmod(root / "kernels", 0o777)
    env.setenv("ADAPTCTL_CACHE_DIR", str(root))
    assert codegen.cache_dir() == _fallback(tmp_path) / "kernels"
    assert "kernels" in capsys.readouterr().err


def test_directory_inside_an_others_writable_directory_is_refused(env, tmp_path, capsys):
    # whoever can write the parent can rename our directory and put theirs in its place
    open_dir = tmp_path / "open"
    open_dir.mkdir()
    os.chmod(open_dir, 0o777)
    (open_dir / "cache").mkdir(mode=0o700)
    env.setenv("ADAPTCTL_CACHE_DIR", str(open_dir / "cache"))
    assert codegen.cache_dir() == _fallback(tmp_path) / "kernels"
    assert "which others may write" in capsys.readouterr().err


@pytest.mark.skipif(not ROOT, reason="giving a directory to another uid needs root")
def test_directory_owned_by_another_user_is_refused(env, tmp_path, capsys):
    planted = tmp_path / "planted"
    planted.mkdir(mode=0o700)
    os.chown(planted, 12345, 12345)
    env.setenv("ADAPTCTL_CACHE_DIR", str(planted))
    d = codegen.cache_dir()
    assert d == _fallback(tmp_path) / "kernels"
    assert list(planted.iterdir()) == []
    assert "owned by uid 12345" in capsys.readouterr().err


@pytest.mark.skipif(not ROOT, reason="giving a directory to another uid needs root")
def test_fallback_planted_by_another_user_is_refused(env, tmp_path, capsys):
    fb = _fallback(tmp_path)
    fb.mkdir(mode=0o700)
    os.chown(fb, 12345, 12345)
    env.setenv("ADAPTCTL_CACHE_DIR", str(tmp_path / "afile" / "sub"))
    d = codegen.cache_dir()
    assert fb not in d.parents and list(fb.iterdir()) == []
    assert _cache.unsafe_reason(d) is None and _mode(d.parent) == 0o700
    assert "for this process only" in capsys.readouterr().err


@pytest.mark.parametrize("plant", ["mode 0755", "mode 0777", "symlink"])
def test_fallback_that_is_not_exactly_ours_is_refused(env, tmp_path, capsys, plant):
    fb = _fallback(tmp_path)
    if plant == "symlink":
        target = tmp_path / "elsewhere"
        target.mkdir(mode=0o700)
        fb.symlink_to(target)
    else:
        fb.mkdir()
        os.chmod(fb, int(plant.split()[1], 8))
    env.setenv("ADAPTCTL_CACHE_DIR", str(tmp_path / "afile" / "sub"))
    d = codegen.cache_dir()
    assert fb not in d.parents
    assert not (fb / "kernels").exists()
    assert _cache.unsafe_reason(d.parent, exact_mode=0o700) is None  # a fresh mkdtemp
    assert "for this process only" in capsys.readouterr().err


def test_choice_is_remembered_and_follows_the_environment(env, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    env.setenv("ADAPTCTL_CACHE_DIR", str(a))
    assert codegen.cache_dir() == a / "kernels"
    assert codegen.cache_dir() == a / "kernels"
    env.setenv("ADAPTCTL_CACHE_DIR", str(b))
    assert codegen.cache_dir() == b / "kernels"
    shutil.rmtree(b)  # deleted while the process runs: made again, not a stale answer
    assert codegen.cache_dir() == b / "kernels" and (b / "kernels").is_dir()


# ------------------------------------------------------------------ the package's kernels


def test_package_kernels_stay_in_tree_when_writable(env, tmp_path):
    src = tmp_path / "pkg"
    src.mkdir()
    assert _cache.numba_dir_for(str(src)) is None


def test_package_kernels_move_to_private_dir_when_tree_unwritable(env, tmp_path):
    """The decision alone, with ``os.access`` saying the source tree is read-only.

    As root a chmod-ed tree is still writable, so the end-to-end check is the subprocess
    test below; this one checks the rule (private ``numba/`` beside ``kernels/``, and
    ``NUMBA_CACHE_DIR`` honoured) on any account.
    """
    from numba.core import config

    src = tmp_path / "pkg"
    src.mkdir()
    env.setenv("ADAPTCTL_CACHE_DIR", str(tmp_path / "cache"))
    real_access = os.access
    env.setattr(_cache.os, "access",
                lambda p, m: False if str(p).startswith(str(src)) else real_access(p, m))
    d = _cache.numba_dir_for(str(src))
    assert d == str(tmp_path / "cache" / "numba") and Path(d).is_dir()
    env.setattr(config, "CACHE_DIR", str(tmp_path / "user-choice"))
    assert _cache.numba_dir_for(str(src)) is None


def test_numba_cache_dir_is_set_only_during_the_decoration(env, tmp_path):
    from numba.core import config

    env.setattr(_cache, "numba_dir_for", lambda src_dir: str(tmp_path / "nb"))
    before = config.CACHE_DIR
    with _cache.numba_cache_dir(test_numba_cache_dir_is_set_only_during_the_decoration):
        assert config.CACHE_DIR == str(tmp_path / "nb")
    assert config.CACHE_DIR == before


def _copy_package_read_only(dest: Path) -> Path:
    """A copy of the package where neither Python nor numba can write a ``__pycache__``.

    Every ``__pycache__`` is a regular file, so creating it fails even for root (a chmod
    would not stop root). That is what a read-only install looks like to numba.
    """
    pkg = dest / "pkg"
    shutil.copytree(SRC, pkg / "adaptctl", ignore=shutil.ignore_patterns("__pycache__"))
    for d, _, _ in os.walk(pkg):
        Path(d, "__pycache__").write_text("")
    return pkg


RUN_1S = """
from adaptctl.scenarios import get
setup, _ = get("khalil-ex1-known-c").build({"T": "1"})
# the loop's generated glue, compiled and cached without a simulation: a simulation would
# also compile the integration driver in this fresh install (20-30 s of the suite), a
# package kernel cached by the same mechanism as the one below
setup.loop.compile()
print("status", "ok")
# a package kernel called from Python compiles on its own (in a loop it is inlined into the
# generated glue, adaptctl._jit)
import numpy as np
from adaptctl.components.reference import _sine_value
print("sine", _sine_value(0.5, np.array([2.0, 1.0, 0.0, 0.0])))
"""


def test_read_only_install_and_home_run(tmp_path):
    """A read-only package tree, a home where nothing can be created, no cache variables.

    Before the fix numba failed at import with "cannot cache function ...: no locator
    available". This proves that a loop compiles, that both the generated module and the
    package's kernels are cached in the private per-user fallback, and that nothing is
    written into the package tree. It simulates the read-only install (``__pycache__``
    cannot be created) rather than mounting one.
    """
    pkg = _copy_package_read_only(tmp_path)
    (tmp_path / "afile").write_text("")
    (tmp_path / "tmp").mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("ADAPTCTL_CACHE_DIR", "XDG_CACHE_HOME", "NUMBA_CACHE_DIR")}
    env.update(HOME=str(tmp_path / "afile" / "home"), TMPDIR=str(tmp_path / "tmp"),
               PYTHONPATH=str(pkg))
    r = subprocess.run([sys.executable, "-c", RUN_1S], capture_output=True, text=True,
                       env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "status ok" in r.stdout
    assert f"sine {2.0 * math.sin(0.5)!r}" in r.stdout
    fb = _fallback(tmp_path)
    assert _mode(fb) == 0o700
    assert sorted((fb / "numba").glob("*/*.nbi")), "package kernels not cached privately"
    assert sorted((fb / "kernels" / "__pycache__").glob("*.nbi"))
    assert not any(p.is_dir() for p in pkg.rglob("__pycache__"))


# ------------------------------------------------------------------ damaged entries


KERNEL_MODULE = '''
from adaptctl._jit import kernel


@kernel
def k_index(x):
    return 2.0 * x + 1.0


@kernel
def k_garbage(x):
    return 3.0 * x


@kernel
def k_empty(x):
    return x - 1.0
'''
DAMAGE = {  # kernel -> (file to damage, how)
    "k_index": (".nbi", lambda b: b[:20]),  # truncated index: UnpicklingError
    # garbage starting with pickle's PERSID opcode, whose error message holds a newline:
    # the note must still be one line (random garbage hit this 1 run in 256 and failed CI)
    "k_garbage": (".nbc", lambda b: b"P" + bytes(range(256)) * 2),
    "k_empty": (".nbc", lambda b: b""),  # empty data file: EOFError
}


def test_damaged_package_kernel_entries_are_rebuilt(tmp_path):
    """Kernels decorated with ``adaptctl._jit.kernel`` (as the package's are) heal too."""
    (tmp_path / "kmod.py").write_text(KERNEL_MODULE)
    env = {**os.environ, "PYTHONPATH": _pythonpath(tmp_path)}
    code = ("import kmod\n"
            "for k in ('k_index', 'k_garbage', 'k_empty'):\n"
            "    f = getattr(kmod, k)\n"
            "    print(k, f(3.0), sum(f.stats.cache_hits.values()))\n")

    def run():
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env=env, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        return r.stdout.split(), r.stderr

    values = ["7.0", "9.0", "2.0"]
    out, _ = run()
    assert out[1::3] == values and out[2::3] == ["0"] * 3
    for k, (ext, how) in DAMAGE.items():
        (f,) = (tmp_path / "__pycache__").glob(f"kmod.{k}-*{ext}")
        f.write_bytes(how(f.read_bytes()))
    out, err = run()
    assert out[1::3] == values and out[2::3] == ["0"] * 3  # recompiled, not loaded
    notes = err.splitlines()
    assert len(notes) == 3 and all("was damaged" in n for n in notes)
    assert [k for k in DAMAGE if any(f"kmod.{k}-" in n for n in notes)] == list(DAMAGE)
    out, err = run()
    assert out[2::3] == ["1"] * 3 and err == ""  # the rebuilt entries load


def test_notes_quoting_damaged_bytes_stay_one_printable_line(capsys):
    """pickle quotes a damaged file's bytes raw ("could not convert string to float:
    '\\x1b[2J...'"); a note escapes them, so it is one line and no terminal control."""
    import pickle

    with pytest.raises(ValueError) as exc:
        pickle.loads(b"F\x1b[2J\x07\t.\n")
    assert "\x1b" in str(exc.value)  # the raw bytes reach the message
    _cache.note(f"entry was damaged ({exc.value}); deleted")
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1
    assert err[:-1].isprintable() and "\\x1b[2J\\x07\\t." in err


def _cli_run(cache: Path, out: Path):
    env = {**os.environ, "ADAPTCTL_CACHE_DIR": str(cache), "PYTHONPATH": _pythonpath()}
    return subprocess.run([sys.executable, "-m", "adaptctl", "run", "khalil-ex1-known-c",
                           "--set", "T=1", "--quiet", "--out", str(out)],
                          capture_output=True, text=True, env=env)


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    """A cache filled by one run, and that run's trajectory (the undamaged result)."""
    base = tmp_path_factory.mktemp("warm")
    r = _cli_run(base / "cache", base / "out")
    assert r.returncode == 0, r.stderr
    return base / "cache", (base / "out" / "trajectory.csv").read_bytes()


@pytest.mark.parametrize("damage", ["truncated .nbi", "garbage .nbc"])
def test_damaged_generated_module_entry_is_rebuilt(tmp_path, warm_cache, damage):
    pristine, reference = warm_cache
    cache = tmp_path / "cache"
    shutil.copytree(pristine, cache)
    ext = damage.split()[1]
    # every entry of that kind, so the test does not depend on the driver's function names
    files = sorted((cache / "kernels" / "__pycache__").glob(f"*{ext}"))
    assert files
    for f in files:
        if ext == ".nbi":
            f.write_bytes(f.read_bytes()[: len(f.read_bytes()) // 2])
        else:
            f.write_bytes(b"\x80\x05garbage" + os.urandom(200))
    r = _cli_run(cache, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    notes = [line for line in r.stderr.splitlines() if "was damaged" in line]
    assert notes and all(line.startswith("adaptctl: kernel cache entry ") for line in notes)
    assert (tmp_path / "out" / "trajectory.csv").read_bytes() == reference
    again = _cli_run(cache, tmp_path / "out2")
    assert again.returncode == 0 and "was damaged" not in again.stderr
    assert (tmp_path / "out2" / "trajectory.csv").read_bytes() == reference


LOAD_THEN_COMPILE = '''
import sys
from adaptctl.scenarios import get
s = get("khalil-ex1-unknown")
setup, _ = s.build({"T": "2"})
r = s.simulate(setup)  # glue, LU and driver from the disk cache
registries = "numba.np.arraymath" in sys.modules
setup2, _ = get("khalil-ex2").build({"T": "1"})  # then a compile in the same process
r2 = get("khalil-ex2").simulate(setup2)
print(r.status, r2.status, registries)
'''


def test_loading_cached_code_skips_numbas_registries_and_a_compile_still_works(tmp_path):
    """Rebuilding cached machine code needs none of numba's implementation registries
    (loading them was 0.36 s of every process): a warm run does not load them, and a loop
    compiled afterwards in the same process (numba then refreshes itself) runs as well."""
    env = {**os.environ, "ADAPTCTL_CACHE_DIR": str(tmp_path / "cache")}
    run = lambda: subprocess.run([sys.executable, "-c", LOAD_THEN_COMPILE], env=env,  # noqa: E731
                                 capture_output=True, text=True, check=True).stdout.split()
    assert run()[:2] == ["ok", "ok"]  # the first process compiles both loops' glue
    # Example 2's glue is deleted, so that the second process compiles it after the loads
    from adaptctl.scenarios import get as get_

    ex2 = get_("khalil-ex2").build({"T": "1"})[0].loop.engine.key
    for p in (tmp_path / "cache" / "kernels").rglob(f"*{ex2}*"):
        p.unlink()
    assert run() == ["ok", "ok", "False"]
