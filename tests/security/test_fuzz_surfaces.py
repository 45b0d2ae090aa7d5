"""Fuzz the sweep, report, scenario-file, cache and Python API surfaces (issue 28, item 7).

The rule for every case, as for ``test_fuzz.py``'s:

- the exit status is one of 0, 1, 2, 130 (a Python call returns or raises an
  :class:`~adaptctl.errors.AdaptctlError`, nothing else);
- no output contains ``Traceback``;
- no file outside ``--out`` is touched: a victim file beside the output directory keeps
  its contents, the working directory stays empty, and links planted inside ``--out``
  (to the victim) are never followed;
- each case ends within :data:`BOUND` seconds.

The examples are derandomised and few (CI runs the same cases); ``ADAPTCTL_FUZZ_EXAMPLES=N``
runs N fresh random ones per test.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from adaptctl.cli import main
from adaptctl.errors import AdaptctlError

_N = os.environ.get("ADAPTCTL_FUZZ_EXAMPLES")


def _fuzz(examples: int):
    return settings(max_examples=int(_N) if _N else examples, deadline=None,
                    derandomize=not _N, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])


#: Seconds one case may take (a sweep of at most a few 0.05-s runs, a report, a run).
BOUND = 60.0
SECRET = "SECRET-VICTIM-CONTENT\n"
SCENARIO = "khalil-ex1-known-c"
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "pendulum.toml"


class Sandbox:
    """``root/out`` (the command's --out), ``root/victim`` (must never change) and
    ``root/cwd`` (the working directory, must stay empty)."""

    def __init__(self, root: Path):
        self.root, self.out, self.cwd = root, root / "out", root / "cwd"
        self.victim = root / "victim"

    def reset(self, keep_out: Path | None = None):
        for p in (self.out, self.cwd):
            shutil.rmtree(p, ignore_errors=True)
            if p.is_symlink() or p.exists():
                p.unlink()
        self.victim.write_text(SECRET)
        self.cwd.mkdir()
        if keep_out is not None:
            shutil.copytree(keep_out, self.out, symlinks=True)

    def check(self, out_text: str):
        assert self.victim.read_text() == SECRET, "a file outside --out was changed"
        assert list(self.cwd.iterdir()) == [], "the working directory was written"
        assert {p.name for p in self.root.iterdir()} <= {"out", "cwd", "victim", "study"}, \
            "a file was created beside --out"
        assert "SECRET-VICTIM" not in out_text, "the contents of a file outside were shown"


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory):
    return Sandbox(tmp_path_factory.mktemp("fuzz-surfaces"))


def _run(argv, cwd: Path):
    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    os.chdir(cwd)
    t0 = time.monotonic()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(argv)
            except SystemExit as exc:  # argparse's usage errors (2) and --help (0)
                rc = exc.code
    finally:
        os.chdir(here)
    took = time.monotonic() - t0
    text = out.getvalue() + err.getvalue()
    assert rc in (0, 1, 2, 130), (argv, rc, text)
    assert "Traceback" not in text, (argv, text)
    assert took < BOUND, (argv, took)
    return rc, text


# -- adaptctl sweep ----------------------------------------------------------------------
_names = st.sampled_from(["gamma", "eps", "a", "T", "dt_save", "method", "h", "rtol", "Ts",
                          "observer.eps", "noise_rate", "noise.std", "law.gamma.a", "zz",
                          "plant.a", "seed", "S", "saturation", "1x", "", "eps.", "a..b"])
_values = st.sampled_from(["0.05", "0.1", "1", "2", "0", "-1", "1e-300", "1e9", "nan", "inf",
                           "rk4", "dopri5", "printed", "computed", "abc", "", "1,", "0x1"])
_dists = st.sampled_from(["uniform(0.5,1.5)", "uniform(1,1)", "normal(0,0.1)", "normal(0,0)",
                          "uniform(a,b)", "__import__('os')", "uniform(1e308,1e309)",
                          "normal(1,-1)", "poisson(1)", ""])


@st.composite
def sweep_argv(draw):
    plant = draw(st.sampled_from(["none", "lock link", "parts link", "trajectories link",
                                  "study.json link", "parts file", "study.json garbage",
                                  "part link"]))
    if draw(st.integers(0, 2)) == 0:  # a valid study: the planted directory is what is tested
        return (["sweep", SCENARIO, "--set", "T=0.05", "--quiet", "--grid", "gamma=1,2",
                 *draw(st.sampled_from([[], ["--resume"], ["--keep-runs", "1"]]))], plant)
    argv = ["sweep", draw(st.sampled_from([SCENARIO, SCENARIO, str(EXAMPLE), "missing.toml",
                                           "", "khalil-ex2"])),
            "--set", "T=0.05", "--quiet"]
    for _ in range(draw(st.integers(0, 2))):
        vals = ",".join(draw(st.lists(_values, min_size=1, max_size=2)))
        argv += ["--grid", f"{draw(_names)}={vals}"]
    if draw(st.booleans()):
        argv += ["--random", f"{draw(_names)}={draw(_dists)}"]
    if draw(st.booleans()):
        argv += ["-n", draw(st.sampled_from(["1", "2", "0", "-3", "x", str(10**7),
                                             str(10**12)]))]
    extra = draw(st.lists(st.sampled_from([
        ["--seed", "3"], ["--seed", "-1"], ["--keep-runs", "0"], ["--keep-runs", "x,1"],
        ["--keep-worst", "1"], ["--by", "max_abs_u"], ["--by", "zz"], ["--resume"],
        ["--dask", "tcp://"], ["--dask", "http://x:1"], ["--workers", "0"],
        ["--set", "T=1e9"], ["--set", "method=rk4"], ["--set", "h=1e-300"],
        ["--feedback", "state"]]), max_size=2))
    for e in extra:
        argv += e
    return argv, plant


def _plant(sb: Sandbox, how: str):
    sb.out.mkdir(exist_ok=True)
    if how == "lock link":
        (sb.out / ".adaptctl.lock").symlink_to(sb.victim)
    elif how == "parts link":
        (sb.out / "runs.parquet").symlink_to(sb.root, target_is_directory=True)
    elif how == "trajectories link":
        (sb.out / "trajectories").symlink_to(sb.root, target_is_directory=True)
    elif how == "study.json link":
        (sb.out / "study.json").symlink_to(sb.victim)
    elif how == "parts file":
        (sb.out / "runs.parquet").write_text("x")
    elif how == "part link":
        (sb.out / "runs.parquet").mkdir()
        (sb.out / "runs.parquet" / "part-00000.parquet").symlink_to(sb.victim)
    elif how == "study.json garbage":
        (sb.out / "study.json").write_bytes(b"\xff[[[" * 10)


@pytest.mark.slow
@_fuzz(30)
@given(sweep_argv())
def test_sweep_arguments_and_planted_directories(sandbox, case):
    argv, plant = case
    sandbox.reset()
    _plant(sandbox, plant)
    _, text = _run(argv + ["--out", str(sandbox.out)], sandbox.cwd)
    sandbox.check(text)


# -- adaptctl report ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def study(sandbox):
    """A finished sweep (3 runs, one trajectory kept) that each case damages a copy of."""
    d = sandbox.root / "study"
    if not d.exists():
        assert main(["sweep", SCENARIO, "--set", "T=0.05", "--grid", "gamma=1,2,3", "--quiet",
                     "--keep-runs", "0", "--out", str(d)]) == 0
    return d


_junk = st.one_of(st.binary(max_size=64), st.just(b"[" * 5000),
                  st.just(b'{"grids": [["gamma", [1, 2, 3]]], "random": 0}'),
                  st.just(SECRET.encode()), st.just(b"t,y\n1,SECRET-VICTIM\n"))
_targets = st.sampled_from(["study.json", "runs.parquet/part-00000.parquet",
                            "trajectories/run-000000.csv", "trajectories/run-000001.csv",
                            "report.html", "summary.json", "trajectory.csv"])


@pytest.mark.slow
@_fuzz(12)  # about 1.1 s a case (a report draws its figures); ADAPTCTL_FUZZ_EXAMPLES for more
@given(st.lists(st.tuples(_targets, st.sampled_from(["write", "link", "dir", "truncate",
                                                     "fifo"]), _junk), min_size=1,
                max_size=3),
       st.sampled_from([[], ["--worst", "0"], ["--worst", "5"], ["--by", "zz"],
                        ["--by", "max_abs_u"]]))
def test_report_of_a_damaged_study(sandbox, study, damage, flags):
    sandbox.reset(keep_out=study)
    for rel, how, data in damage:
        p = sandbox.out / rel
        if not p.parent.is_dir() or p.parent.is_symlink():
            continue  # an earlier damage of this case replaced the directory
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        elif os.path.lexists(p):
            p.unlink()  # a file, a link or a FIFO of an earlier damage
        if how == "link":
            p.symlink_to(sandbox.victim)
        elif how == "dir":
            p.mkdir()
        elif how == "fifo":
            os.mkfifo(p)
        elif how == "truncate":
            src = study / rel
            p.write_bytes(src.read_bytes()[: len(data)] if src.is_file() else data)
        else:
            p.write_bytes(data)
    rc, text = _run(["report", str(sandbox.out), *flags], sandbox.cwd)
    assert rc in (0, 2)
    sandbox.check(text)


# -- scenario files: names in other spellings --------------------------------------------
_confusables = st.sampled_from(["ｑ", "ｄq", "q\u200b", "ﬁ", "Ａ", "ⅰ", "𝐪", "q̇", "θ", "_",
                                "q", "dq", "1q", ""])


@pytest.mark.slow
@_fuzz(20)
@given(st.sampled_from(["state", "param", "expr", "theta"]), _confusables)
def test_scenario_file_names_in_other_spellings(sandbox, where, name):
    text = EXAMPLE.read_text()
    rep = {"state": ('states = ["q", "dq"]', f'states = ["{name}", "dq"]'),
           "param": ("params = { a0 = 9.81", f'params = {{ "{name}" = 1.0, a0 = 9.81'),
           "expr": ("-a0*sin(q)", f"-a0*sin({name})"),
           "theta": ('theta = { a = "a0"', f'theta = {{ "{name}" = "a0", a = "a0"')}[where]
    sandbox.reset()
    f = sandbox.root / "study" / "case.toml" if (sandbox.root / "study").is_dir() else \
        sandbox.out / "case.toml"
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_text(text.replace(*rep, 1), encoding="utf-8")
    rc, out = _run(["params", str(f)], sandbox.cwd)
    assert rc in (0, 2)
    if rc == 0:  # accepted only as the plain ASCII name it is
        assert name.isascii()
    f.unlink()
    sandbox.check(out)


# -- the Python API ----------------------------------------------------------------------
_anything = st.one_of(st.none(), st.booleans(), st.integers(-3, 10**13),
                      st.floats(allow_nan=True), st.text(max_size=12),
                      st.lists(st.text(max_size=4), max_size=3),
                      st.dictionaries(st.text(max_size=6), st.text(max_size=6), max_size=2))


@_fuzz(60)
@given(st.sampled_from(["sweep", "get", "resolve", "read_json", "parse_distribution"]),
       _anything, _anything, _anything)
def test_python_api_raises_only_adaptctl_errors(sandbox, fn, a, b, c):
    """Nothing but an :class:`AdaptctlError` escapes the public functions whatever they
    are given (no sweep here runs: every call below is refused or costs one 0.01-s run)."""
    from adaptctl import io as aio
    from adaptctl.scenarios import get
    from adaptctl.studies.sweep import parse_distribution, sweep

    sandbox.reset()
    t0 = time.monotonic()
    try:
        if fn == "sweep":
            sweep(SCENARIO, grid=a if not isinstance(a, (int, float)) else None, random=b,
                  n=c if not isinstance(c, int) or abs(c) < 4 else c, seed=0,
                  overrides={"T": "0.01"}, progress=False)
        elif fn == "get":
            get(a)
        elif fn == "resolve":
            get(SCENARIO).resolve(a if isinstance(a, dict) else {"eps": a})
        elif fn == "read_json":
            p = sandbox.out / "x.json"
            sandbox.out.mkdir(exist_ok=True)
            p.write_text(json.dumps(a) if not isinstance(a, str) else a)
            aio.read_json(p)
        else:
            parse_distribution(a)
    except AdaptctlError:
        pass
    except FileNotFoundError:
        assert fn == "read_json"
    assert time.monotonic() - t0 < BOUND
    sandbox.check("")


# -- the kernel cache --------------------------------------------------------------------
@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    base = tmp_path_factory.mktemp("fuzz-cache")
    env = {**os.environ, "ADAPTCTL_CACHE_DIR": str(base / "cache")}
    r = subprocess.run([sys.executable, "-m", "adaptctl", "run", SCENARIO, "--set", "T=0.1",
                        "--quiet"], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    return base / "cache"


@pytest.mark.slow
@_fuzz(3)  # about 2.4 s a case (a process that repairs and recompiles); ADAPTCTL_FUZZ_EXAMPLES for more
@given(st.lists(st.tuples(st.sampled_from([".nbi", ".nbc", ".py", "__pycache__", ".lock"]),
                          st.sampled_from(["garbage", "empty", "0666", "dir", "link",
                                           "pickle"])), min_size=1, max_size=3))
def test_damaged_or_planted_cache(tmp_path_factory, warm_cache, damage):
    """A pickle the user's own account wrote is trusted (the threat model of
    ``adaptctl._cache``); one another account could have written is never loaded, and
    damage of any kind is repaired: the run succeeds."""
    import pickle

    base = tmp_path_factory.mktemp("case")
    cache = base / "cache"
    shutil.copytree(warm_cache, cache, symlinks=True)
    marker = base / "pwned"

    class Plant:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    kernels = cache / "kernels"
    for what, how in damage:
        targets = ([kernels / "__pycache__"] if what == "__pycache__" else
                   sorted(kernels.glob(f"adaptctl_*{what}")) if what == ".py" else
                   sorted((kernels / "__pycache__").glob(f"*{what}")))
        for t in targets[:2]:
            if not (t.exists() or t.is_symlink()):
                continue
            if how == "0666":
                os.chmod(t, 0o666 if t.is_file() else 0o777)
                continue
            if t.is_dir() and not t.is_symlink():
                shutil.rmtree(t)
            else:
                t.unlink()
            if how == "dir":
                t.mkdir()
            elif how == "link":
                t.symlink_to(base / "elsewhere")
            elif how == "pickle":  # planted by another account: its owner, or a mode
                t.write_bytes(pickle.dumps(Plant()))  # that let another account write it
                if os.geteuid() == 0:
                    os.chown(t, 12345, 12345)
                else:
                    os.chmod(t, 0o666)
            else:
                t.write_bytes(b"" if how == "empty" else os.urandom(64))
    env = {**os.environ, "ADAPTCTL_CACHE_DIR": str(cache)}
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "adaptctl", "run", SCENARIO, "--set", "T=0.1",
                        "--quiet"], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert not marker.exists(), "a planted pickle was loaded"
    assert not (base / "elsewhere").exists()
    assert time.monotonic() - t0 < 300
