"""The computed design on disk, keyed by its inputs, so that a second run does not redo it.

The saturation design (:func:`adaptctl.analysis.khalil_design`: the sets, the zero-dynamics
bound, the maxima of ``|psi|`` and ``|phi_i|``) takes seconds, and ``adaptctl run`` of a
scenario with computed levels needs it every time. It depends only on its inputs, so its
result is stored under a key that hashes every one of them:

- the values the caller names as design inputs (the scenario's parameters, the scenario
  file's sections), canonical JSON;
- the source of every module of the adaptctl package (which holds the built-in models, the
  kernels and the design code, so an edited model or algorithm never reuses an old result),
  and the adaptctl, Python, numpy, scipy, numba and sympy versions.

Entries are JSON (never pickle: loading one runs no code), one file per key in
``<cache>/designs`` beside the kernel cache (``adaptctl.sim.codegen.cache_dir()``, private
to the user), written to a temporary file and renamed (``os.replace``), so a reader sees a
whole entry or none. An entry is used only if it parses, carries the expected key and
inputs, and every value is a finite number; anything else (a truncated file, a foreign or
edited entry) is ignored and rewritten. A directory that another user owns or may write
into is not used at all: the design is then computed and not stored.

Progress: the design functions take ``progress: Callable[[str], None] | None`` and call it
with one line per step. Code that cannot pass it down (a scenario's builder) reads the
callback installed by :func:`reporting_to` (a context variable), which the CLI sets.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import json
import math
import os
import stat
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping
from functools import lru_cache
from pathlib import Path

from adaptctl import __version__
from adaptctl.errors import AdaptctlError, DesignError

Progress = Callable[[str], None]

#: bumped when the layout of an entry changes
FORMAT = 1

_SINK: contextvars.ContextVar[Progress | None] = contextvars.ContextVar("adaptctl_design_progress",
                                                                         default=None)
_MEMO: dict[str, dict[str, float]] = {}


@contextlib.contextmanager
def reporting_to(progress: Progress | None) -> Iterator[None]:
    """Within the block, design steps report to ``progress`` unless given their own."""
    token = _SINK.set(progress)
    try:
        yield
    finally:
        _SINK.reset(token)


def reporter(progress: Progress | None = None) -> Progress:
    """``progress``, else the callback of :func:`reporting_to`, else one that does nothing."""
    fn = progress if progress is not None else _SINK.get()
    return fn if fn is not None else (lambda message: None)


def design_dir() -> Path:
    """``<cache>/designs``, beside the kernel cache (created on first use, mode 0700)."""
    from adaptctl.sim.codegen import cache_dir

    d = cache_dir().parent / "designs"
    d.mkdir(mode=0o700, parents=True, exist_ok=True)
    return d


def _private(d: Path) -> bool:
    """Owned by this user and writable by nobody else (entries decide saturation levels)."""
    try:
        st = d.stat()
    except OSError:
        return False
    if not stat.S_ISDIR(st.st_mode) or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return False
    return not hasattr(os, "getuid") or st.st_uid == os.getuid()


def _canonical(obj) -> str:
    def plain(o):
        if hasattr(o, "tolist"):      # numpy scalars and arrays
            return o.tolist()
        if isinstance(o, (set, frozenset)):
            return sorted(o)
        return str(o)                 # e.g. TOML dates: their text is their identity
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=plain)


def _version(dist: str) -> str:
    mod = sys.modules.get(dist)
    v = getattr(mod, "__version__", None)
    if v is None:
        try:
            from importlib.metadata import version

            v = version(dist)
        except Exception:  # not installed: that is part of the identity too
            v = "absent"
    return str(v)


@lru_cache(maxsize=1)
def code_digest() -> str:
    """sha256 over the adaptctl package's sources and the versions the results depend on."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    versions = [__version__, ".".join(map(str, sys.version_info[:3]))]
    versions += [_version(d) for d in ("numpy", "scipy", "numba", "sympy")]
    h.update("|".join(versions).encode())
    return h.hexdigest()


def design_key(kind: str, inputs: Mapping) -> str:
    """The key of a design: sha256 of ``kind``, the canonical ``inputs`` and :func:`code_digest`."""
    return hashlib.sha256(f"{FORMAT}|{kind}|{code_digest()}|{_canonical(inputs)}".encode()).hexdigest()


def _valid(result) -> bool:
    return (isinstance(result, dict) and len(result) > 0
            and all(isinstance(k, str) for k in result)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                    for v in result.values()))


def _read(path: Path, key: str, inputs_text: str) -> dict[str, float] | None:
    try:
        entry = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not (isinstance(entry, dict) and entry.get("format") == FORMAT and entry.get("key") == key
            and _canonical(entry.get("inputs")) == inputs_text and _valid(entry.get("result"))):
        return None
    return {k: float(v) for k, v in entry["result"].items()}


def _write(d: Path, path: Path, entry: dict) -> bool:
    fd, tmp = tempfile.mkstemp(dir=d, prefix=path.stem + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(entry, indent=1, sort_keys=True) + "\n")
        os.replace(tmp, path)
        return True
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        return False


def cached_design(kind: str, inputs: Mapping, compute: Callable[[], Mapping[str, float]], *,
                  progress: Progress | None = None) -> dict[str, float]:
    """``compute()``'s result for these inputs: from memory, from disk, or computed and stored.

    Parameters
    ----------
    kind : str
        What is computed, e.g. ``"khalil-flexjoint/levels"``: part of the key.
    inputs : mapping
        Every input the result depends on beyond the package's code (JSON-able: numbers,
        strings, lists, mappings; numpy values are converted).
    compute : callable() -> mapping str -> float
        The computation; its values must be finite numbers.
    progress : callable(str), optional
        Receives "design: ..." lines (default: the callback of :func:`reporting_to`).

    Returns
    -------
    dict str -> float
        A new dict each call (the caller may change it).
    """
    say = reporter(progress)
    inputs_text = _canonical(inputs)
    key = design_key(kind, inputs)
    if key in _MEMO:
        return dict(_MEMO[key])
    try:
        d = design_dir()
        usable = _private(d)
    except (OSError, AdaptctlError):
        d, usable = None, False
    path = d / f"{key[:32]}.json" if d is not None else None
    if usable:
        hit = _read(path, key, inputs_text)
        if hit is not None:
            say(f"design: loaded from the cache ({path})")
            _MEMO[key] = hit
            return dict(hit)
    else:
        say(f"design: the design cache {d if d is not None else ''} is not private to this user "
            "or not writable; computing without it")
    say(f"design: computing {kind} (stored for the next run) ...")
    result = dict(compute())
    if not _valid(result):
        bad = {k: v for k, v in result.items()
               if not (isinstance(v, (int, float)) and math.isfinite(v))}
        raise DesignError(f"the design {kind} gave values that are not finite numbers: {bad}",
                          hint="check the sets and bounds of the design (adaptctl design)")
    result = {k: float(v) for k, v in result.items()}
    if usable:
        entry = {"format": FORMAT, "key": key, "kind": kind, "adaptctl": __version__,
                 "inputs": json.loads(inputs_text), "result": result}
        if _write(d, path, entry):
            say(f"design: stored in {path}")
    _MEMO[key] = result
    return dict(result)


def clear_memory() -> None:
    """Forget the in-process copies (tests; the files stay)."""
    _MEMO.clear()
