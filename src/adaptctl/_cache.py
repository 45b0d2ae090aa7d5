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
process are not moved. The in-tree ``__pycache__`` is not put through the owner checks: it
sits beside the package's source, which is trusted by the threat model above.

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
import stat
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no flock, numba's behaviour applies
    fcntl = None

_MEMO: dict[tuple, Path] = {}
_NUMBA_DIRS: dict[tuple, str | None] = {}
_NOTED: set[str] = set()


def note(message: str) -> None:
    """Print ``adaptctl: message`` on stderr, once per process and message."""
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
            return root / name
    d = Path(tempfile.mkdtemp(prefix="adaptctl-")) / name  # mkdtemp: mode 0700, ours
    d.mkdir(mode=0o700)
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


# ------------------------------------------------------------------ damaged entries


class _RepairingCache:
    """A numba ``FunctionCache`` that treats an entry it cannot load as damaged: delete, miss.

    Delegates everything else to the wrapped cache (``cache_path``, ``flush``, ...).
    """

    def __init__(self, inner):
        self._inner = inner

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
                fd = os.open(self.lock_path(), os.O_RDWR | os.O_CREAT, 0o600)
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

    def load_overload(self, sig, target_context):
        try:
            with self._locked(exclusive=False):
                return self._load(sig, target_context)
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
            # the cache directory first (numba would create it inside save_overload), so
            # that the lock file beside the index can be created on a first save
            if getattr(self._inner, "_enabled", True):
                self._inner._impl.locator.ensure_cache_path()
            with self._locked(exclusive=True):
                self._inner.save_overload(sig, data)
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
