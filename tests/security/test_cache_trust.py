"""The kernel cache reads nothing it did not make (issue 28, item 1).

numba reads its cache entries (``.nbi`` index, ``.nbc`` data) with :mod:`pickle`, and a
pickle runs code when it is loaded. Before the fix only the cache directory and
``kernels/`` were checked: after one run under ``umask 000`` numba had created
``kernels/__pycache__`` as 0777 (and its files 0666), and a pickle planted there by another
user ran in the next ``adaptctl run``. Each test plants a pickle that creates a marker file
when it is unpickled, in the place and with the owner or mode another account could give
it, and shows that the marker never appears while the run still gives the right result.

Runs go through the command line in subprocesses (numba reads its cache once per process).
"""

from __future__ import annotations

import importlib.util
import marshal
import os
import pickle
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import adaptctl

#: every test runs adaptctl in subprocesses (numba reads its cache once per process): 1-5 s
pytestmark = pytest.mark.slow

SRC = Path(adaptctl.__file__).resolve().parent
ROOT = os.geteuid() == 0
OTHER = 12345  # a uid that is not ours


class _Plant:
    """Unpickling this creates ``marker`` (what an attacker's pickle would do)."""

    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _evil_pickle(marker: Path) -> bytes:
    return pickle.dumps(_Plant(str(marker)))


def _env(cache: Path) -> dict:
    return {**os.environ, "ADAPTCTL_CACHE_DIR": str(cache),
            "PYTHONPATH": os.pathsep.join([str(SRC.parent), os.environ.get("PYTHONPATH", "")])}


def _run(cache: Path, out: Path, umask: int | None = None):
    pre = (lambda: os.umask(umask)) if umask is not None else None
    return subprocess.run([sys.executable, "-m", "adaptctl", "run", "khalil-ex1-known-c",
                           "--set", "T=1", "--quiet", "--out", str(out)],
                          capture_output=True, text=True, env=_env(cache), preexec_fn=pre)


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """A cache filled by one run under umask 000, and that run's trajectory."""
    base = tmp_path_factory.mktemp("trust")
    r = _run(base / "cache", base / "out", umask=0)
    assert r.returncode == 0, r.stderr
    return base / "cache", (base / "out" / "trajectory.csv").read_bytes()


def _mode(p) -> int:
    return stat.S_IMODE(os.lstat(p).st_mode)


def test_cache_made_under_umask_000_is_private(warm):
    cache, _ = warm
    pyc = cache / "kernels" / "__pycache__"
    assert _mode(pyc) == 0o700  # was 0777: anyone could plant an entry
    files = list(pyc.iterdir())
    assert files and all(_mode(f) == 0o600 for f in files), \
        sorted((f.name, oct(_mode(f))) for f in files if _mode(f) != 0o600)
    assert all(_mode(f) & 0o022 == 0 for f in (cache / "kernels").iterdir())


def _copy(warm, tmp_path) -> tuple[Path, bytes]:
    pristine, reference = warm
    cache = tmp_path / "cache"
    shutil.copytree(pristine, cache, symlinks=True)
    return cache, reference


@pytest.mark.parametrize("plant", [
    "index 0666", "data 0666", "index owned by another uid", "pycache 0777 (an old run)",
    "pycache owned by another uid"])
def test_planted_pickle_is_never_loaded(warm, tmp_path, plant):
    if "another uid" in plant and not ROOT:
        pytest.skip("giving a file to another uid needs root")
    cache, reference = _copy(warm, tmp_path)
    pyc = cache / "kernels" / "__pycache__"
    marker = tmp_path / "pwned"
    ext = ".nbc" if plant.startswith("data") else ".nbi"
    targets = sorted(pyc.glob(f"*{ext}"))
    assert targets
    for f in targets:
        f.write_bytes(_evil_pickle(marker))
        if plant.endswith("0666"):
            os.chmod(f, 0o666)
        if plant == "index owned by another uid":
            os.chown(f, OTHER, OTHER)
    if plant.startswith("pycache 0777"):
        os.chmod(pyc, 0o777)
        for f in targets:
            os.chmod(f, 0o666)  # what the old code wrote under umask 000
    if plant == "pycache owned by another uid":
        os.chown(pyc, OTHER, OTHER)
    r = _run(cache, tmp_path / "out")
    assert not marker.exists(), "a planted pickle was loaded"
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert (tmp_path / "out" / "trajectory.csv").read_bytes() == reference
    assert "kernel cache" in r.stderr  # one note says what was refused
    # the cache is private again and the next run loads it without a note
    assert _mode(pyc) == 0o700 and os.stat(pyc).st_uid == os.geteuid()
    again = _run(cache, tmp_path / "out2")
    assert again.returncode == 0 and "kernel cache" not in again.stderr, again.stderr
    assert not marker.exists()


def test_planted_bytecode_for_a_generated_module_is_never_run(warm, tmp_path):
    """Python's own ``.pyc`` beside the generated modules is code too: a generated module is
    compiled from its checked source, the ``__pycache__`` bytecode is never read."""
    cache, reference = _copy(warm, tmp_path)
    marker = tmp_path / "pwned"
    kernels = cache / "kernels"
    for src in kernels.glob("adaptctl_*.py"):
        code = compile(f"open({str(marker)!r}, 'w')\n", str(src), "exec")
        st = src.stat()
        # a valid timestamp-based .pyc for this very source file (mtime and size match)
        data = bytearray(importlib.util.MAGIC_NUMBER)
        data += (0).to_bytes(4, "little") + (int(st.st_mtime) & 0xFFFFFFFF).to_bytes(
            4, "little") + (st.st_size & 0xFFFFFFFF).to_bytes(4, "little")
        data += marshal.dumps(code)
        Path(importlib.util.cache_from_source(str(src))).write_bytes(bytes(data))
    r = _run(cache, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    assert not marker.exists(), "planted bytecode was run"
    assert (tmp_path / "out" / "trajectory.csv").read_bytes() == reference


@pytest.mark.parametrize("plant", ["a directory", "another uid's file", "a 0666 file"])
def test_generated_module_replaced_is_written_again_not_imported(warm, tmp_path, plant):
    """A generated module replaced by a directory raised IsADirectoryError (a traceback);
    one planted by someone else would have been imported. Both are replaced."""
    if plant == "another uid's file" and not ROOT:
        pytest.skip("giving a file to another uid needs root")
    cache, reference = _copy(warm, tmp_path)
    marker = tmp_path / "pwned"
    mods = sorted((cache / "kernels").glob("adaptctl_cl_*.py"))
    assert mods
    for m in mods:
        m.unlink()
        if plant == "a directory":
            m.mkdir()
            (m / "inside").write_text("x")
        else:
            m.write_text(f"open({str(marker)!r}, 'w')\n")
            if plant == "a 0666 file":
                os.chmod(m, 0o666)
            else:
                os.chown(m, OTHER, OTHER)
    r = _run(cache, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert not marker.exists()
    assert all(m.is_file() and _mode(m) & 0o022 == 0 and os.stat(m).st_uid == os.geteuid()
               for m in mods)
    assert (tmp_path / "out" / "trajectory.csv").read_bytes() == reference


KMOD = '''
from adaptctl._jit import kernel


@kernel
def k_twice(x):
    return 2.0 * x
'''


def test_package_kernel_entry_planted_in_tree_is_not_loaded(tmp_path):
    """The package's own kernels (``adaptctl._jit.kernel``, in-tree ``__pycache__``)."""
    (tmp_path / "kmod.py").write_text(KMOD)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(SRC.parent)])}
    code = "import kmod\nprint(kmod.k_twice(3.0), sum(kmod.k_twice.stats.cache_hits.values()))"

    def run(umask=None):
        pre = (lambda: os.umask(umask)) if umask is not None else None
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env=env, cwd=tmp_path, preexec_fn=pre)
        assert r.returncode == 0, r.stderr
        return r.stdout.split(), r.stderr

    out, _ = run(umask=0)
    assert out == ["6.0", "0"]
    pyc = tmp_path / "__pycache__"
    (nbi,) = pyc.glob("kmod.k_twice-*.nbi")
    assert _mode(nbi) == 0o600
    marker = tmp_path / "pwned"
    os.chmod(pyc, 0o777)  # as Python leaves it under umask 000
    nbi.write_bytes(_evil_pickle(marker))
    os.chmod(nbi, 0o666)
    out, err = run()
    assert not marker.exists()
    assert out == ["6.0", "0"]  # recompiled, not loaded
    assert "not loaded" in err and _mode(pyc) == 0o700
    out, err = run()
    assert out == ["6.0", "1"] and err == ""  # the fresh entry loads
