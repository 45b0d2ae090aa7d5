"""The on-disk kernel cache: where it lives, who may write it, and how a damaged entry heals.

adaptctl keeps two kinds of compiled code on disk: generated closed-loop modules with
numba's machine code beside them (``sim/codegen.py``), and numba's cache of the package's
own kernels (``_jit.py``). numba stores each compiled function as an index file (``.nbi``)
and a data file (``.nbc``), and reads both with :mod:`pickle`. Unpickling runs code, so
**whoever can write a file in the cache directory can run code in the next adaptctl
process** of every user who reads that directory.

Threat model
------------
Another local account (or a process running as one) may create files and directories
anywhere the file system lets it, in particular in the shared temporary directory, and
may do so before we do. It cannot write into a directory that it neither owns nor has
write permission on. The user's own account, root, and the files of the installed package
are trusted: whoever can change those can change adaptctl's source anyway.

Hence the rules, applied to every cache directory adaptctl uses:

- The directory must be owned by the current (effective) user and writable by no one
  else: neither group- nor other-writable. A directory we create is created with mode
  0700. An existing one in the user's own cache (``~/.cache/adaptctl``, mode 0755 by
  default) is accepted when it is owned by the user and not writable by others.
- Every directory above it must be owned by the user or by root and be writable by no one
  else, unless it has the sticky bit (as ``/tmp`` has: there only the owner of an entry
  may rename or delete it). Otherwise another account could move our directory aside and
  put its own in its place. A symbolic link on the way must be owned by the user or root.
- The fallback in the temporary directory is per user, ``$TMPDIR/adaptctl-<uid>``, and
  must be exactly mode 0700 and not a symbolic link: anyone may have created that name
  before us, so only a directory that is provably ours is used.
- A directory that fails a check is never used, not even read. The next candidate is
  tried, and the last resort is a fresh :func:`tempfile.mkdtemp` directory for this
  process only (kernels are then recompiled in every process); a one-line note on stderr
  says which directory was refused and why.

The candidates, in order: ``$ADAPTCTL_CACHE_DIR``, else ``$XDG_CACHE_HOME/adaptctl``, else
``~/.cache/adaptctl``; then ``$TMPDIR/adaptctl-<uid>``; then a private ``mkdtemp``. An
explicit ``ADAPTCTL_CACHE_DIR`` that cannot be used is reported; a default location that
is merely not writable (a read-only home on a CI runner) falls back silently, as before.
``NUMBA_CACHE_DIR``, when the user sets it, is numba's own setting and is honoured as it is
(numba then keeps all machine code there, the generated modules' included); it is not
checked here.

The package's own kernels
-------------------------
numba picks a cache directory for a function when it is decorated: the in-tree
``__pycache__`` beside the source file when that is writable, else a user-wide directory
under ``~/.cache/numba``, else it fails with "cannot cache function ...: no locator
available" (a read-only install with a read-only home). :func:`numba_cache_dir` decides,
per source directory, whether the in-tree ``__pycache__`` is writable; when it is not, it
points numba (``numba.config.CACHE_DIR``, read by numba's ``UserProvidedCacheLocator`` when
the decorator runs) at ``numba/`` inside the checked cache directory, for the duration of
that one decoration only, so that the user's own ``@njit(cache=True)`` functions in the same
process are not moved. The directories above the in-tree ``__pycache__`` are not checked
(the package's source is trusted by the threat model above), but the ``__pycache__`` itself
and every file numba reads from it are, as below: Python and numba create it with
``0777 & ~umask``, i.e. writable by everyone under ``umask 000``.

What numba reads
----------------
The checks above cover the directories adaptctl chooses; numba then creates and reads
directories and files below them (``kernels/__pycache__``, the subdirectories of
``numba/``). Every one of them is checked before numba reads from it
(:class:`_RepairingCache`, installed on every dispatcher and C callback):

- each directory level from the entry's directory up to the source file's directory, a
  checked :func:`private_dir` or numba's own ``CACHE_DIR`` (:func:`check_cache_dir`): one
  of ours that others may write is made 0700, anything else (another owner, a link) is
  moved aside and deleted before anything in it is read, with a one-line note;
- each index and data file, just before numba opens it (:func:`check_file`): a regular
  file owned by the user (or root) that no one else may write, or it is not read: the
  entry is deleted and compiled again, with a one-line note;
- new directories are created 0700 and new files 0600 (``O_EXCL | O_NOFOLLOW``) whatever
  the umask, and ``kernels/__pycache__`` is created by adaptctl before numba would;
- a generated module (``kernels/adaptctl_*.py``) is compiled from the source adaptctl
  generated, after checking the file's owner and mode: Python's import system, which would
  read a ``.pyc`` from ``__pycache__``, is not used for it; anything else in its place (a
  directory, a link, another user's file) is removed and the module written again.

Damaged entries
---------------
A truncated or garbage ``.nbi`` or ``.nbc`` (a full disk, a killed process on a file system
without atomic rename, a copied cache) makes numba's ``Cache.load_overload`` raise
(``UnpicklingError``, ``EOFError``, ``ValueError``, ... from ``IndexDataCacheFile._load_index``
or ``_load_data``, or an error rebuilding the compiled code) on the first call of the
function, and on every later run until the files are deleted by hand. :func:`repairing`
wraps a dispatcher's cache so that any error while *loading* an entry deletes that
function's index and data files, prints one note (``adaptctl: kernel cache entry ... was
damaged ...; deleted, recompiling``) and reports a miss: numba then compiles the function
once and writes a fresh entry. An error while *writing* an entry (a full disk, a read-only
directory) is reported in one note and the run goes on uncached. Every dispatcher of a
generated module (:func:`repair_module`, called by ``codegen.load``) and every package
kernel (``_jit.kernel``) is wrapped, so the repair does not depend on which call site
compiles first: a callee's cache is read while its caller is being compiled.

Concurrent processes
--------------------
Several processes may fill one cache at the same time (``pytest -n 2``, a batch of runs).
Every file is written to a temporary name in its own directory and renamed into place
(:func:`os.replace`): numba does so for its ``.nbi``/``.nbc`` files, ``codegen`` for the
generated modules, whose name is the hash of their content, so two writers of one name
write the same bytes. What numba does not do is serialise the *update* of an index: its
``IndexDataCacheFile.save`` reads the index, picks the first free data file number, writes
the index, then the data file. Two processes saving different signatures of one function
at once can both pick ``.1.nbc``; the index then names one signature and the data file
holds the other's machine code, which a later process would load and call with the wrong
argument types. A reader can also read a new index before its data file is written and
load a stale data file of the same number left by an older version of the source. Hence
:class:`_RepairingCache` holds an ``fcntl.flock`` on ``<entry>.lock`` beside the index:
exclusive while saving (index and data together), shared while loading. Without ``fcntl``
(Windows) or where the lock file cannot be created, numba's behaviour applies unchanged.

What this does not cover: a data file that unpickles cleanly but holds wrong machine code
(numba does not checksum it) would run as it is; that needs write access to a private
directory, which the rules above deny to others.
"""

from __future__ import annotations

import glob
import inspect
import os
import shutil
import stat
import sys
import tempfile
import uuid
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no flock, numba's behaviour applies
    fcntl = None

_MEMO: dict[tuple, Path] = {}
_NUMBA_DIRS: dict[tuple, str | None] = {}
_NOTED: set[str] = set()
#: directories handed out by :func:`private_dir` (and their roots): checked there, so the
#: walk of :func:`_check_cache_dir` stops at them
_ROOTS: set[str] = set()
#: cache directories checked (and tightened) in this process -> why unusable, or None
_CHECKED: dict[str, str | None] = {}


def one_line(text: str) -> str:
    """``text`` with every non-printable character escaped (``\\n``, ``\\x1b``, ...).

    A note quotes exception messages, and those can hold bytes read from a damaged file
    (``invalid load key, '\\n'``): escaped, a note stays one line on the terminal and
    cannot carry a terminal control sequence.
    """
    return "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)


def note(message: str) -> None:
    """Print ``adaptctl: message`` on stderr, one line, once per process and message."""
    message = one_line(message)
    if message not in _NOTED:
        _NOTED.add(message)
        print(f"adaptctl: {message}", file=sys.stderr)


def _uid() -> int | None:
    # POSIX only; on Windows permissions are ACLs and these checks do not apply.
    return os.geteuid() if hasattr(os, "geteuid") else None


def unsafe_reason(path: str | os.PathLike, exact_mode: int | None = None) -> str | None:
    """Why the directory ``path`` must not hold cached code, or None when it may.

    Parameters
    ----------
    path : path-like
        An existing directory.
    exact_mode : int, optional
        Permission bits the directory must have exactly (0o700 for the shared-temp
        fallback). Without it, any mode that is not group- or other-writable is accepted.

    Returns
    -------
    str or None
        A short reason ("owned by uid 12345, not you", "writable by group or others", ...).
    """
    uid = _uid()
    if uid is None:
        return None
    p = os.path.abspath(os.fspath(path))
    try:
        st = os.stat(p)
    except OSError as e:
        return f"cannot be inspected ({e.strerror})"
    if not stat.S_ISDIR(st.st_mode):
        return "not a directory"
    if st.st_uid != uid:
        return f"owned by uid {st.st_uid}, not by you (uid {uid})"
    mode = stat.S_IMODE(st.st_mode)
    if exact_mode is not None and mode != exact_mode:
        return f"has mode {mode:04o}, expected {exact_mode:04o}"
    if mode & 0o022:
        return f"writable by group or others (mode {mode:04o})"
    if not os.access(p, os.W_OK | os.X_OK):
        return "not writable by you"
    return _ancestors_reason(p, uid)


def _ancestors_reason(p: str, uid: int) -> str | None:
    """Check every directory above ``p``, as written and as resolved, and every link on the way."""
    for chain in (p, os.path.realpath(p)):
        cur = chain
        while True:
            parent = os.path.dirname(cur)
            try:
                lst = os.lstat(cur)
                if stat.S_ISLNK(lst.st_mode) and lst.st_uid not in (0, uid):
                    return f"reached through {cur}, a link owned by uid {lst.st_uid}"
            except OSError as e:
                return f"cannot inspect {cur} ({e.strerror})"
            if parent == cur:
                break
            try:
                st = os.stat(parent)
            except OSError as e:
                return f"cannot inspect {parent} ({e.strerror})"
            if st.st_uid not in (0, uid):
                return f"inside {parent}, owned by uid {st.st_uid}"
            if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
                mode = stat.S_IMODE(st.st_mode)
                return f"inside {parent}, which others may write (mode {mode:04o})"
            cur = parent
    return None


# reasons that only mean "cannot be used here", not "someone may have tampered with it"
_BENIGN = ("cannot be created", "not writable by you")


def _make(path: Path, strict: bool) -> str | None:
    """Create ``path`` with mode 0700 if absent; return why it is unusable, or None.

    ``strict``: the directory is in a place where others can create it before us (the
    shared temporary directory), so an existing one is accepted only if it is a real
    directory (not a link) of mode exactly 0700; nothing existing is ever chmod-ed.
    """
    if not strict:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            return f"cannot be created ({e.strerror or e})"
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        if strict and os.path.islink(path):
            return "is a symbolic link"
    except OSError as e:
        return f"cannot be created ({e.strerror or e})"
    else:
        os.chmod(path, 0o700)  # just made by us: undo whatever the umask removed
    return unsafe_reason(path, exact_mode=0o700 if strict else None)


def _candidates() -> list[tuple[Path, bool, bool]]:
    """``(root, strict, explicit)`` in the order of preference."""
    env = os.environ.get("ADAPTCTL_CACHE_DIR")
    if env:
        first = (Path(env), False, True)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        first = (Path(base) / "adaptctl", False, False)
    uid = _uid()
    tag = f"-{uid}" if uid is not None else ""
    return [first, (Path(tempfile.gettempdir()) / f"adaptctl{tag}", True, False)]


def private_dir(name: str) -> Path:
    """The checked cache subdirectory ``name`` (``kernels``, ``numba``, ...), created on first use.

    The first candidate root (see the module docstring) whose ``root`` and ``root/name``
    both pass :func:`unsafe_reason` is used; the answer is remembered per process and per
    value of the environment variables that choose it.

    Returns
    -------
    pathlib.Path
        A directory owned by the current user and writable by no one else.
    """
    key = (name, os.environ.get("ADAPTCTL_CACHE_DIR"), os.environ.get("XDG_CACHE_HOME"),
           os.environ.get("HOME"), os.environ.get("TMPDIR"))
    hit = _MEMO.get(key)
    if hit is not None and hit.is_dir():
        return hit
    _MEMO[key] = d = _choose(name)
    return d


def _choose(name: str) -> Path:
    refused: list[str] = []
    for root, strict, explicit in _candidates():
        for d, s in ((root, strict), (root / name, False)):
            why = _make(d, s)
            if why is not None:
                # an unwritable default location (read-only home) falls back silently, as
                # before; a directory refused for safety, or an explicit one, is reported
                if explicit or not why.startswith(_BENIGN):
                    refused.append(f"{d} ({why})")
                break
        else:
            if refused:
                note(f"not using cache directory {refused[0]}; using {root / name}")
            _ROOTS.update((os.path.abspath(root), os.path.abspath(root / name)))
            return root / name
    d = Path(tempfile.mkdtemp(prefix="adaptctl-")) / name  # mkdtemp: mode 0700, ours
    d.mkdir(mode=0o700)
    _ROOTS.update((os.path.abspath(d.parent), os.path.abspath(d)))
    why = refused[0] if refused else "no usable cache directory"
    note(f"not using cache directory {why}; kernels are cached in {d} for this process only")
    return d


# ------------------------------------------------------------------ package kernels


def _in_tree_writable(src_dir: str) -> bool:
    """Whether numba can keep the cache of a module in ``src_dir`` in its ``__pycache__``."""
    pyc = os.path.join(src_dir, "__pycache__")
    if os.path.lexists(pyc):
        return os.path.isdir(pyc) and os.access(pyc, os.W_OK | os.X_OK)
    return os.access(src_dir, os.W_OK | os.X_OK)


def numba_dir_for(src_dir: str) -> str | None:
    """Where numba should cache the kernels of the package directory ``src_dir``.

    Returns None to leave numba's choice alone: the user set ``NUMBA_CACHE_DIR``, or the
    in-tree ``__pycache__`` is writable (the common case; no change, no recompilation for
    existing caches). Otherwise the checked ``numba`` subdirectory of the cache.
    """
    from numba.core import config

    key = (src_dir, config.CACHE_DIR, os.environ.get("ADAPTCTL_CACHE_DIR"),
           os.environ.get("XDG_CACHE_HOME"), os.environ.get("HOME"), os.environ.get("TMPDIR"))
    if key not in _NUMBA_DIRS:
        if config.CACHE_DIR or _in_tree_writable(src_dir):
            _NUMBA_DIRS[key] = None
        else:
            _NUMBA_DIRS[key] = str(private_dir("numba"))
    return _NUMBA_DIRS[key]


@contextmanager
def numba_cache_dir(fn):
    """Within the block, numba caches ``fn`` in :func:`numba_dir_for` its source directory.

    Wrap the ``njit(cache=True)(fn)`` call: numba's locator reads ``config.CACHE_DIR`` when
    the dispatcher enables caching, i.e. during decoration, and keeps the path. The setting
    is restored afterwards so that no other function in the process is affected.
    """
    from numba.core import config

    target = numba_dir_for(os.path.dirname(os.path.abspath(inspect.getfile(fn))))
    if target is None:
        yield
        return
    old = config.CACHE_DIR
    config.CACHE_DIR = target
    try:
        yield
    finally:
        config.CACHE_DIR = old


# ------------------------------------------------------------------ what numba reads


class Untrusted(Exception):
    """A cache file that adaptctl did not make, or that others could have changed: not read.

    Not an :class:`OSError`, so that numba's ``IndexDataCacheFile.load`` (which treats an
    ``OSError`` as a missing data file) lets it through to :class:`_RepairingCache`.
    """

    def __init__(self, path: str, reason: str):
        super().__init__(f"{path} {reason}")
        self.path, self.reason = path, reason


def file_reason(path: str | os.PathLike) -> str | None:
    """Why the cache file ``path`` must not be read, or None (also None when it is absent).

    A file is read only if it is a regular file (not a link, not a directory), owned by the
    current user (or root) and writable by no one else.
    """
    uid = _uid()
    if uid is None:
        return None
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as e:
        return f"cannot be inspected ({e.strerror})"
    if stat.S_ISLNK(st.st_mode):
        return "is a symbolic link"
    if not stat.S_ISREG(st.st_mode):
        return "is a directory" if stat.S_ISDIR(st.st_mode) else "is not a regular file"
    if st.st_uid not in (uid, 0):
        return f"is owned by uid {st.st_uid}, not by you (uid {uid})"
    if st.st_mode & 0o022:
        return f"is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def check_file(path: str | os.PathLike) -> None:
    """Raise :class:`Untrusted` unless ``path`` passes :func:`file_reason`."""
    why = file_reason(path)
    if why is not None:
        raise Untrusted(os.fspath(path), why)


def discard(path: str | os.PathLike) -> bool:
    """Remove ``path`` (a file, a link or a whole directory tree) without following links.

    A directory is first renamed aside (``.NAME.untrusted-<pid>-<hex>``), so that its name
    is free at once even when its contents cannot all be deleted (files of another user).
    Returns whether the name is free now.
    """
    p = os.fspath(path)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        return True
    except OSError:
        return False
    try:
        if not stat.S_ISDIR(st.st_mode):
            os.unlink(p)
            return True
        aside = os.path.join(os.path.dirname(p), f".{os.path.basename(p)}.untrusted-"
                                                 f"{os.getpid()}-{uuid.uuid4().hex[:8]}")
        os.rename(p, aside)
    except FileNotFoundError:
        return True
    except OSError:
        return False
    shutil.rmtree(aside, ignore_errors=True)
    return True


def _level_reason(st: os.stat_result, uid: int) -> str | None:
    if stat.S_ISLNK(st.st_mode):
        return "is a symbolic link"
    if not stat.S_ISDIR(st.st_mode):
        return "is not a directory"
    if st.st_uid not in (uid, 0):
        return f"is owned by uid {st.st_uid}, not by you (uid {uid})"
    if st.st_mode & 0o022:
        return f"is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def _stops(locator) -> set[str]:
    """Directories where the walk up from a cache directory ends: trusted or checked there.

    The directory of the function's source file (numba's in-tree ``__pycache__`` sits in
    it; the source is trusted, see the threat model), numba's ``CACHE_DIR`` when the user
    set it, and the directories :func:`private_dir` handed out (checked when chosen).
    """
    from numba.core import config

    out = set(_ROOTS)
    py = getattr(locator, "_py_file", None)
    if py:
        out.add(os.path.dirname(os.path.abspath(py)))
    if config.CACHE_DIR:
        out.add(os.path.abspath(config.CACHE_DIR))
    return out


def check_cache_dir(path: str | os.PathLike, stops=()) -> str | None:
    """Make the cache directory ``path`` safe to read, or say why it cannot be used.

    Every level from ``path`` up to (not including) the first directory in ``stops`` (or
    ``/``) is checked: a directory owned by the user (or root) and writable by no one else
    passes; one owned by the user but writable by group or others (numba and Python create
    their directories with ``0777 & ~umask``: under ``umask 000``, ``0777``) is tightened
    to 0700 (a note says so when it holds anything, whose files are then each checked by
    :func:`check_file` before they are read); anything else (another owner, a link, a
    file) is moved aside and deleted (:func:`discard`), with a note, and is re-created
    0700 when an entry is saved. A level that can be neither tightened nor moved makes the
    directory unusable: the reason is returned (the caller compiles without the cache).
    A missing level is fine: :func:`make_private_dirs` creates it. Remembered per process.
    """
    uid = _uid()
    p = os.path.abspath(os.fspath(path))
    if uid is None:
        return None
    if p in _CHECKED:
        return _CHECKED[p]
    stops = {os.path.abspath(os.fspath(s)) for s in stops}
    levels = []
    cur = p
    while cur not in stops:
        levels.append(cur)
        parent = os.path.dirname(cur)
        if parent == cur:
            break
        cur = parent
    verdict = None
    for i, level in enumerate(reversed(levels)):  # from the top: a parent fixed first
        leaf = i == len(levels) - 1
        try:
            st = os.lstat(level)
        except FileNotFoundError:
            break  # nothing below exists either
        except OSError as e:
            verdict = f"{level} cannot be inspected ({e.strerror})"
            break
        why = _level_reason(st, uid)
        if (why is not None and not leaf and stat.S_ISDIR(st.st_mode)
                and st.st_mode & stat.S_ISVTX and st.st_uid in (uid, 0)):
            why = None  # a sticky directory above (like /tmp): others cannot move ours
        if why is None:
            continue
        if stat.S_ISDIR(st.st_mode) and st.st_uid == uid:
            try:
                os.chmod(level, 0o700)
            except OSError as e:
                verdict = f"{level} {why} and cannot be made private ({e.strerror})"
                break
            try:
                held = bool(os.listdir(level))
            except OSError:
                held = True
            if held:
                note(f"kernel cache directory {level} {why}; made private (0700); only its "
                     f"files owned by you and writable by no one else are read")
            continue
        if discard(level):
            note(f"kernel cache directory {level} {why}; nothing in it was read; moved "
                 f"aside and deleted, recompiling")
            break  # it and everything below it are gone: re-created 0700 on save
        verdict = f"{level} {why} and cannot be moved aside"
        break
    _CHECKED[p] = verdict
    return verdict


def make_private_dirs(path: str | os.PathLike) -> None:
    """Create ``path`` and its missing parents, each mode 0700 whatever the umask."""
    p = os.path.abspath(os.fspath(path))
    missing = []
    while not os.path.lexists(p):
        missing.append(p)
        parent = os.path.dirname(p)
        if parent == p:
            break
        p = parent
    for d in reversed(missing):
        try:
            os.mkdir(d, 0o700)
        except FileExistsError:
            continue  # another process made it (with this same rule)
        os.chmod(d, 0o700)  # just made by us: undo whatever the umask removed


@contextmanager
def _open_private(filepath: str):
    """numba's ``_open_for_write``, with the temporary created new (``O_EXCL``), not
    through a link (``O_NOFOLLOW``) and mode 0600, and removed on any exit."""
    tmp = f"{filepath}.tmp.{uuid.uuid4().hex[:16]}"
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) \
        | getattr(os, "O_CLOEXEC", 0)
    fd = os.open(tmp, flags, 0o600)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
        os.replace(tmp, filepath)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _guard_files(cache_file) -> None:
    """Check every file numba's ``IndexDataCacheFile`` opens, and write new ones 0600."""
    if getattr(cache_file, "_adaptctl_guarded", False):
        return
    load_index, load_data = cache_file._load_index, cache_file._load_data

    def _load_index():
        check_file(cache_file._index_path)
        return load_index()

    def _load_data(name):
        check_file(cache_file._data_path(name))
        return load_data(name)

    cache_file._load_index = _load_index
    cache_file._load_data = _load_data
    cache_file._open_for_write = _open_private
    cache_file._adaptctl_guarded = True


# ------------------------------------------------------------------ damaged entries


class _RepairingCache:
    """A numba ``FunctionCache`` that treats an entry it cannot load as damaged: delete, miss.

    Delegates everything else to the wrapped cache (``cache_path``, ``flush``, ...).
    """

    def __init__(self, inner):
        self._inner = inner
        _guard_files(inner._cache_file)

    def __getattr__(self, name):
        if name == "_inner":  # not yet set (copy, unpickling): no endless recursion
            raise AttributeError(name)
        return getattr(self._inner, name)

    def lock_path(self) -> str:
        """``<entry>.lock`` beside the index: held while the entry is read or written."""
        return self._inner._cache_file._index_path[: -len(".nbi")] + ".lock"

    @contextmanager
    def _locked(self, exclusive: bool):
        """Hold the entry's flock (exclusive to save, shared to load) for the block.

        Only what others cannot see yet is skipped: no ``fcntl``, or a cache directory
        that does not exist (nothing to load; numba creates it before saving) or in which
        the lock file cannot be created (then numba cannot write there either).
        """
        fd = None
        if fcntl is not None:
            try:
                fd = os.open(self.lock_path(), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC
                             | getattr(os, "O_NOFOLLOW", 0), 0o600)
            except OSError:
                fd = None
        try:
            if fd is not None:
                fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
            yield
        finally:
            if fd is not None:
                os.close(fd)  # releases the flock

    def _files(self) -> list[str]:
        index = self._inner._cache_file._index_path
        base = index[: -len(".nbi")]
        return [index, *glob.glob(glob.escape(base) + ".*.nbc")]

    def _usable(self) -> bool:
        """Check (once per process) the directory the entry lives in; without a safe one
        the function is compiled without the disk cache (a note says why)."""
        if not getattr(self._inner, "_enabled", True):
            return False
        path = self._inner._cache_file._cache_path
        why = check_cache_dir(path, _stops(getattr(self._inner._impl, "locator", None)))
        if why is not None:
            self._inner.disable()
            note(f"not using the kernel cache in {path}: {why}; compiling without it")
            return False
        return True

    def load_overload(self, sig, target_context):
        if not self._usable():
            return None
        try:
            with self._locked(exclusive=False):
                return self._load(sig, target_context)
        except Untrusted as exc:
            return self._refuse(exc)
        except Exception as exc:  # noqa: BLE001 - any failure to load is a damaged entry
            entry = self._inner._cache_file._index_path[: -len(".nbi")]
            try:
                for f in self._files():
                    try:
                        os.unlink(f)
                    except FileNotFoundError:
                        pass
            except OSError as e:
                # cannot delete: compile without the disk cache rather than fail on save
                self._inner.disable()
                note(f"kernel cache entry {entry} is damaged ({type(exc).__name__}: {exc}) "
                     f"and cannot be deleted ({e.strerror}); compiling without the cache")
                return None
            note(f"kernel cache entry {entry} was damaged ({type(exc).__name__}: {exc}); "
                 f"deleted, recompiling")
            return None

    def _refuse(self, exc: Untrusted):
        """A file of the entry failed :func:`check_file`: it was not read. The entry's
        files are deleted (it is compiled again and saved afresh), or, where they cannot
        be, the function is compiled without the disk cache."""
        freed = all(discard(f) for f in {exc.path, *self._files()})
        if freed:
            note(f"kernel cache file {exc.path} {exc.reason}: not loaded; deleted, recompiling")
        else:
            self._inner.disable()
            note(f"kernel cache file {exc.path} {exc.reason}: not loaded, and it cannot be "
                 f"deleted; compiling without the cache")
        return None

    def _load(self, sig, target_context):
        # numba's Cache.load_overload first refreshes the target context: it imports and
        # installs every registry of implementations, 0.36 s of every process (most of a
        # warm `adaptctl run`, whose kernels all come from the cache). Rebuilding a cached
        # result needs none of it (it unpickles types and object code and links them), and
        # numba refreshes before every compile itself (compiler.compile_extra) and on a
        # lookup that misses (BaseContext.get_function), so the refresh is skipped here but
        # for its first step, which cached code does need: the runtime (NRT), whose symbols
        # the object code links against. Where numba's private step is not there, its
        # public path is taken.
        inner = self._inner
        load = getattr(inner, "_load_overload", None)
        if load is None or getattr(target_context, "target_name", "cpu") != "cpu":
            return inner.load_overload(sig, target_context)
        from numba.core.runtime import rtsys

        rtsys.initialize(target_context)  # once per process (numba's own guard)
        return load(sig, target_context)

    def save_overload(self, sig, data):
        try:
            if not self._usable():
                return
            # the cache directory first, 0700 (numba would create it inside save_overload
            # with the umask's mode), so that the lock file beside the index can be created
            make_private_dirs(self._inner._cache_file._cache_path)
            for attempt in (0, 1):
                try:
                    with self._locked(exclusive=True):
                        self._inner.save_overload(sig, data)
                    break
                except Untrusted as exc:  # the index numba reads to update it
                    self._refuse(exc)
                    if attempt or not getattr(self._inner, "_enabled", True):
                        raise
        except Exception as exc:  # noqa: BLE001 - a cache that cannot be written is not fatal
            note(f"could not write the kernel cache in {self._inner.cache_path} "
                 f"({type(exc).__name__}: {exc}); continuing without it")


def repairing(dispatcher, epoch: str | None = None):
    """Install the repairing cache on a numba dispatcher (in place); return the dispatcher.

    ``epoch``: a string added to every index key of the dispatcher's entries, for options
    numba's key does not record (``_jit.CACHE_EPOCH``): an entry saved under another epoch
    is a miss (numba's index keeps both; the old one is never read again).

    A dispatcher without a disk cache, or from a numba whose cache object looks different,
    is returned unchanged (numba's own behaviour then applies).
    """
    inner = getattr(dispatcher, "_cache", None)
    if (inner is not None and not isinstance(inner, _RepairingCache)
            and hasattr(inner, "_cache_file") and hasattr(inner._cache_file, "_index_path")):
        if epoch is not None and hasattr(inner, "_index_key"):
            base_key = inner._index_key

            def _index_key(sig, codegen):
                return (*base_key(sig, codegen), epoch)

            inner._index_key = _index_key  # numba's load and save both key through it
        dispatcher._cache = _RepairingCache(inner)
    return dispatcher


def repair_module(mod) -> None:
    """Install the repairing cache on every dispatcher defined in the module ``mod``."""
    from numba.core.registry import CPUDispatcher

    for obj in vars(mod).values():
        if isinstance(obj, CPUDispatcher) and getattr(obj, "__module__", None) == mod.__name__:
            repairing(obj)
