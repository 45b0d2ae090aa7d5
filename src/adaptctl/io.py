"""Writing results: ``trajectory.csv``, ``summary.json`` and figures, atomically and one writer at a time.

Column contract of ``trajectory.csv`` (stable; users' scripts rely on it)::

    t, y, yr, u, [v,] theta_hat.<name> (one per estimated parameter), e_hat.1 ... e_hat.n

The sliding observer-controller loop (docs/sliding.md) has no ``theta_hat`` or ``e_hat``;
its files carry ``z_hat.1 .. z_hat.n`` (the observer's estimates of ``z = T(x)``),
``theta_o.1 .. theta_o.n`` (the observer's adaptive gains) and ``eta`` after ``u``.

The approximation-based loops (docs/approximation-control.md) add, after ``e_hat.n``,
``approx_error`` (``F(x) - F_hat`` along the trajectory), ``weight_norm`` (``||theta_f||``),
``F_hat``, ``G_hat`` and ``v1`` (the robust term); their estimate column is
``theta_hat.g`` (the weights ``w.1 .. w.N`` are summarized by ``weight_norm``).

``v = u^(m)`` (the controller's output, slide 5) is written only for models with ``m > 0``;
for ``m = 0`` it equals ``u`` and the columns are those of the first release.

Why the machinery below:

- **Atomic files.** Every output file is written to a fresh temporary name in its own
  directory (``.NAME.XXXXXX.tmp``), flushed to disk, then renamed over the target with
  :func:`os.replace`. A reader sees either the old file or the whole new one, never half of
  it; a crash, a full disk or Ctrl-C leaves the old file and no temporary behind. The
  temporary name is unique (:func:`tempfile.mkstemp`), so two writers cannot tear each
  other's file: with a fixed ``trajectory.csv.part`` two processes interleaved their rows.
- **One writer per directory.** :class:`DirectoryLock` takes an exclusive ``flock`` on
  ``DIR/.adaptctl.lock`` for a whole command (``run --out``, ``design --out``, ``study``),
  so a second command on the same directory is refused at once with the first one's pid,
  instead of both computing and then overwriting (or, for a study, appending every row
  twice). The kernel drops the lock when the process ends, however it ends; the lock file
  is removed when the command ends normally (one left by a crash is reused).
- **Paths checked before work.** :func:`prepare_output_dir` refuses an ``--out`` that is a
  file, a device, read-only or empty (``--out ''`` would be the current directory) before
  anything is compiled or simulated.
- **Nothing outside the directory.** A symbolic link is never followed inside an output
  directory: the lock is opened with ``O_NOFOLLOW`` (created with ``O_EXCL`` when new), a
  link among the directory's entries (or in ``runs.parquet/`` and ``trajectories/``) is
  refused when the lock is taken (:func:`refuse_links`), subdirectories are made by
  :func:`ensure_subdir` (a link or a file in their place refused), every temporary is new
  (``O_EXCL``, ``O_NOFOLLOW``) and a target that is a link is refused before it is
  replaced. Files are read by :func:`read_bytes`: not through a link, non-blocking, regular
  files only (a FIFO named ``study.json`` would block for ever), of a bounded size; the
  messages of a failed read name the file and what is wrong with it, never its contents.
- **No temporary left behind.** A temporary is removed on every exit path (an exception,
  Ctrl-C, SIGTERM, which the command line turns into an exception); one left by a SIGKILL
  is removed by the next command that takes the directory's lock
  (:func:`remove_stale_temporaries`).

Every failure here is an :class:`OutputError` (a :class:`~adaptctl.errors.ParameterError`:
the output path is part of the user's input) that names the file.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from adaptctl.errors import ParameterError

try:  # POSIX; elsewhere the lock is a no-op (documented in DirectoryLock)
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

if TYPE_CHECKING:
    import numpy as np

    from adaptctl.sim import SimulationResult

LOCK_NAME = ".adaptctl.lock"


class OutputError(ParameterError):
    """An output file or directory cannot be written (bad path, full disk, another writer)."""


# ---------------------------------------------------------------------------------------
# atomic files


_UMASK: int | None = None


def _umask() -> int:
    """The process umask (read once: ``os.umask`` can only be read by setting it)."""
    global _UMASK
    if _UMASK is None:
        _UMASK = os.umask(0o022)
        os.umask(_UMASK)
    return _UMASK


def _fsync_dir(directory: Path) -> None:
    # the rename is durable only once the directory entry is on disk; best effort (some
    # file systems refuse to open or fsync a directory)
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write_failed(path: Path, exc: OSError) -> OutputError:
    reason = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        hint = "free some disk space (or raise the quota), or choose another --out directory"
    elif exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        hint = "choose a directory you can write to with --out"
    else:
        hint = "check the path, or choose another --out directory"
    return OutputError(f"cannot write {path}: {reason}; nothing was written to it", hint=hint)


@contextlib.contextmanager
def atomic_writer(path: str | os.PathLike, mode: str = "w", *, encoding: str | None = "utf-8",
                  newline: str | None = None) -> Iterator:
    """A file object whose contents replace ``path`` atomically when the block ends.

    Parameters
    ----------
    path : path
        The target; its directory must exist.
    mode : {"w", "wb"}
    encoding, newline : str, optional
        As for :func:`open` (text mode only).

    Yields
    ------
    file object
        Writing to a unique temporary file ``.NAME.XXXXXX.tmp`` beside ``path``. When the
        block ends normally it is flushed, fsynced, given the usual permissions
        (``0o666 & ~umask``) and renamed over ``path``; when the block raises (Ctrl-C
        included) the temporary is removed and ``path`` is untouched.

    Raises
    ------
    OutputError
        For any :class:`OSError` while creating, writing or renaming (full disk, read-only
        directory, ...); the message names ``path``.
    """
    if mode not in ("w", "wb"):
        raise ParameterError(f"atomic_writer mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    _refuse_link(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise _write_failed(path, exc) from exc
    kw = {} if "b" in mode else {"encoding": encoding, "newline": newline}
    try:
        with os.fdopen(fd, mode, **kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise _write_failed(path, exc) from exc
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_writer`."""
    path = Path(path)
    with atomic_writer(path, "w") as fh:
        fh.write(text)
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; see :func:`atomic_writer`."""
    path = Path(path)
    with atomic_writer(path, "wb") as fh:
        fh.write(data)
    return path


# ---------------------------------------------------------------------------------------
# output directories and the lock


def prepare_output_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """Check that ``path`` is, or can become, a writable directory, and create it.

    Called before any work starts, so that a bad ``--out`` costs nothing.

    Raises
    ------
    OutputError
        If ``path`` exists and is not a directory (a file, ``/dev/null``), if it or the
        directory it would be created in is not writable, or if it cannot be created (a
        parent is a file, ...).
    """
    if isinstance(path, str) and not path.strip():
        raise OutputError(f"{option} is empty; it must name a directory (an empty path would "
                          "be the current directory)", hint=f"e.g. {option} results/run1")
    out = Path(path)
    try:
        return _prepare_output_dir(out, option)
    except OSError as exc:  # e.g. a parent that cannot be searched
        raise OutputError(f"{option} {out} cannot be used: {exc.strerror or exc}",
                          hint=f"choose another location for {option}") from exc


def _prepare_output_dir(out: Path, option: str) -> Path:
    if out.exists() and not out.is_dir():
        kind = "an existing file" if out.is_file() else "not a directory"
        raise OutputError(f"{option} {out} is {kind}; it must name a directory",
                          hint=f"give a directory for {option} (it is created if missing)")
    if out.is_dir():
        if not os.access(out, os.W_OK | os.X_OK):
            raise OutputError(f"{option} {out}: the directory is read-only for you",
                              hint=f"choose a writable directory for {option}")
        return out
    # walk up to the first existing ancestor: it must be a writable directory
    anc = out.absolute().parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise OutputError(f"{option} {out} cannot be created: {anc} is not a directory",
                          hint=f"give a directory path for {option}")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {out} cannot be created: {anc} is read-only for you",
                          hint=f"choose a writable location for {option}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{option} {out} cannot be created: {exc.strerror or exc}",
                          hint=f"choose another location for {option}") from exc
    return out


_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


def _link_error(path: Path) -> OutputError:
    return OutputError(f"{path} is a symbolic link; adaptctl does not follow links inside "
                       "its directories (it could read or write a file elsewhere)",
                       hint="remove the link, or choose another directory")


def _refuse_link(path: Path) -> None:
    if os.path.islink(path):
        raise _link_error(path)


#: Attempts at taking a directory's lock while its holders keep releasing it (each release
#: removes the file that a waiting process may have opened; see :func:`_take_lock`).
LOCK_TRIES = 100


def _open_lock(path: Path) -> int:
    """The lock file's descriptor: created new (``O_EXCL``), or the existing regular file,
    never through a link (``O_NOFOLLOW``) and without blocking (a FIFO in its place).
    A file that its releasing holder removes between the two attempts is created anew."""
    flags = os.O_RDWR | _CLOEXEC | _NOFOLLOW | _NONBLOCK
    try:
        for _ in range(LOCK_TRIES):
            try:
                fd = os.open(path, flags | os.O_CREAT | os.O_EXCL, 0o666)
                break
            except FileExistsError:
                pass
            try:
                fd = os.open(path, flags)
                break
            except FileNotFoundError:
                continue  # removed by its releasing holder in between: create it
        else:
            raise OSError(errno.EAGAIN, "it keeps being removed and created")
    except OSError as exc:
        if exc.errno == errno.ELOOP or os.path.islink(path):
            raise _link_error(path) from None
        raise _write_failed(path, exc) from exc
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise OutputError(f"{path} is not a regular file", hint="remove it, or choose "
                          "another directory")
    return fd


#: Subdirectories whose entries are checked for links too (a sweep's and a study's).
CHECKED_SUBDIRS = ("runs.parquet", "trajectories")


def refuse_links(directory: str | os.PathLike) -> None:
    """Refuse a symbolic link among ``directory``'s entries or those of its
    :data:`CHECKED_SUBDIRS` (:class:`OutputError`, naming it).

    The directory itself may be a link (the user's ``--out``); nothing inside is followed.
    """
    d = Path(directory)
    for sub in (d, *(d / s for s in CHECKED_SUBDIRS)):
        try:
            entries = list(os.scandir(sub))
        except (FileNotFoundError, NotADirectoryError):
            continue
        except OSError as exc:
            raise OutputError(f"cannot list {sub}: {exc.strerror or exc}",
                              hint="check its permissions, or choose another directory"
                              ) from None
        for e in entries:
            if e.is_symlink():
                raise _link_error(Path(e.path))


#: The temporaries of :func:`atomic_writer` (``.NAME.XXXXXXXX.tmp``, mkstemp's 8 characters).
_TEMPORARY = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")


def remove_stale_temporaries(directory: str | os.PathLike) -> list[str]:
    """Delete the temporaries a killed writer left in ``directory`` and its
    :data:`CHECKED_SUBDIRS`; call it holding the directory's lock. Returns their names.

    Only regular files named like :func:`atomic_writer`'s temporaries are removed, never
    through a link; ``report.html``'s are left to ``adaptctl report`` (which writes without
    the lock, beside a running sweep).
    """
    d = Path(directory)
    gone = []
    for sub in (d, *(d / s for s in CHECKED_SUBDIRS)):
        try:
            entries = list(os.scandir(sub))
        except OSError:
            continue
        for e in entries:
            if (_TEMPORARY.match(e.name) and not e.name.startswith(".report.html.")
                    and e.is_file(follow_symlinks=False)):
                with contextlib.suppress(OSError):
                    os.unlink(e.path)
                    gone.append(e.name)
    return gone


def ensure_subdir(directory: str | os.PathLike, name: str) -> Path:
    """``directory/name`` as a real directory (created if missing); a link, a file or
    anything else in its place is refused (:class:`OutputError`)."""
    p = Path(directory) / name
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        try:
            os.mkdir(p)
        except FileExistsError:
            return ensure_subdir(directory, name)
        except OSError as exc:
            raise _write_failed(p, exc) from exc
        return p
    if stat.S_ISLNK(st.st_mode):
        raise _link_error(p)
    if not stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{p} is {'a file' if stat.S_ISREG(st.st_mode) else 'not a directory'}"
                          "; adaptctl keeps a directory of that name here",
                          hint=f"remove or rename {p}, or choose another directory")
    return p


#: The largest file adaptctl reads whole (study.json, summary.json, a trajectory).
MAX_READ = 1 << 30


def read_bytes(path: str | os.PathLike, *, limit: int = MAX_READ) -> bytes:
    """The contents of the regular file ``path``, opened without following a link and
    without blocking; anything else is refused with a message that names the file and
    what is wrong, never what it holds.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist (the caller says what was expected there).
    OutputError
        A link, a FIFO, a device or a directory, a file larger than ``limit`` bytes, or a
        read error.
    """
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | _NOFOLLOW | _NONBLOCK | _CLOEXEC)
    except FileNotFoundError:
        raise
    except OSError as exc:
        if exc.errno == errno.ELOOP or os.path.islink(p):
            raise _link_error(p) from None
        raise OutputError(f"cannot read {p}: {exc.strerror or exc}",
                          hint="check the path and its permissions") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO"
                    if stat.S_ISFIFO(st.st_mode) else "not a regular file")
            raise OutputError(f"cannot read {p}: it is {kind}; adaptctl reads only regular files",
                              hint=f"remove or replace {p}")
        if st.st_size > limit:
            raise OutputError(f"cannot read {p}: it holds {st.st_size} bytes, more than the "
                              f"{limit} that adaptctl reads",
                              hint=f"{p} is not a file adaptctl wrote")
        chunks, total = [], 0
        while True:
            b = os.read(fd, 1 << 20)
            if not b:
                break
            total += len(b)
            if total > limit:
                raise OutputError(f"cannot read {p}: it holds more than the {limit} bytes that "
                                  "adaptctl reads")
            chunks.append(b)
        return b"".join(chunks)
    except OSError as exc:
        raise OutputError(f"cannot read {p}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def read_text(path: str | os.PathLike, *, limit: int = MAX_READ) -> str:
    """:func:`read_bytes` decoded as UTF-8 (a file that is not is refused, unquoted)."""
    data = read_bytes(path, limit=limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise OutputError(f"cannot read {path}: it is not UTF-8 text (byte {exc.start})",
                          hint=f"{path} is not a file adaptctl wrote") from None


def read_json(path: str | os.PathLike, *, limit: int = 64 << 20):
    """The JSON value in ``path`` (:func:`read_text`); malformed or absurdly nested JSON is
    an :class:`OutputError` naming the file, the line and the column."""
    text = read_text(path, limit=limit)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise OutputError(f"cannot read {path}: it is not valid JSON ({exc.msg} at line "
                          f"{exc.lineno}, column {exc.colno})",
                          hint=f"{path} is not a file adaptctl "
                          "wrote; restore or delete it") from None
    except RecursionError:
        raise OutputError(f"cannot read {path}: it is nested too deeply to be a file "
                          "adaptctl wrote",
                          hint=f"restore or delete {path}") from None


# (directory, thread) -> [fd, depth, path]: the lock is re-entrant within one thread, so
# the CLI and the library function it calls (epsilon_study) can both take it
_HELD: dict[tuple[str, int], list] = {}
_HELD_GUARD = threading.Lock()


class DirectoryLock:
    """Exclusive right to write in a directory, for one command (a context manager).

    ``with DirectoryLock(out, "run"):`` takes a non-blocking ``fcntl.flock`` on
    ``out/.adaptctl.lock`` and writes the holder's pid, start time and command line into
    it. If another process (or another thread) holds it, :class:`OutputError` is raised at
    once with the holder's pid and command. The lock is re-entrant within one thread. The
    holder removes the lock file when it releases the lock, while it still holds it; a
    process that opened the file just before, and so locks a removed file, sees that the
    file at the path is no longer its own and starts again (:func:`_take_lock`), so that
    no two processes ever hold the directory at once. The kernel releases the lock when
    the holder exits, even on a crash (the file then stays, and the next holder reuses and
    removes it). On platforms without ``fcntl`` the lock does nothing.

    Parameters
    ----------
    directory : path
        An existing directory (see :func:`prepare_output_dir`).
    what : str
        What the holder does, for the message (``"run"``, ``"study"``, ...).
    """

    def __init__(self, directory: str | os.PathLike, what: str = "run"):
        self.directory = Path(directory)
        self.what = what
        self._key: tuple[str, int] | None = None

    def __enter__(self) -> DirectoryLock:
        if fcntl is None:  # pragma: no cover
            return self
        key = (os.path.realpath(self.directory), threading.get_ident())
        with _HELD_GUARD:
            if key in _HELD:
                _HELD[key][1] += 1
                self._key = key
                return self
        path = self.directory / LOCK_NAME
        fd = _take_lock(path, self.directory)
        try:
            info = {"pid": os.getpid(), "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                    "what": self.what, "command": " ".join(["adaptctl"] + sys.argv[1:])}
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        except OSError as exc:
            os.close(fd)
            raise _write_failed(path, exc) from exc
        with _HELD_GUARD:
            _HELD[key] = [fd, 1, path]
        self._key = key
        try:  # ours alone now: nothing below follows a link, no temporary of a killed run
            refuse_links(self.directory)
            remove_stale_temporaries(self.directory)
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self._key is None:
            return
        with _HELD_GUARD:
            entry = _HELD[self._key]
            entry[1] -= 1
            if entry[1] > 0:
                self._key = None
                return
            del _HELD[self._key]
        self._key = None
        fd, path = entry[0], entry[2]
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)  # still locked: nobody reads a stale holder
        with contextlib.suppress(OSError):
            if _is_file_at(fd, path):  # removed while still locked: see _take_lock
                os.unlink(path)
        os.close(fd)  # releases the flock


def _is_file_at(fd: int, path: Path) -> bool:
    """Whether ``path`` (not followed if a link) is the file open as ``fd``."""
    try:
        at = os.lstat(path)
    except FileNotFoundError:
        return False
    mine = os.fstat(fd)
    return (at.st_dev, at.st_ino) == (mine.st_dev, mine.st_ino)


def _take_lock(path: Path, directory: Path) -> int:
    """The descriptor of the lock file ``path``, locked (``flock``, exclusive, without
    waiting), that is still the file at ``path``.

    A holder removes the file when it releases the lock, before it closes it. A process
    that opened the file just before the removal gets its lock once the holder closes it,
    but on a file no longer in the directory, while a third process may have created and
    locked a new one: so after locking, the file at ``path`` is compared with the locked
    one (device and inode) and, if it is gone or another, the descriptor is closed and the
    lock taken again, on the file now there or a new one (``O_EXCL``). A holder is refused
    at once with :class:`OutputError` naming its pid and command.
    """
    for _ in range(LOCK_TRIES):
        fd = _open_lock(path)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = _read_holder(fd)
            os.close(fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise _write_failed(path, exc) from exc
            raise OutputError(f"another adaptctl process ({holder}) is writing to {directory}",
                              hint="wait for it or use another --out") from None
        try:
            if _is_file_at(fd, path):
                return fd
        except OSError as exc:
            os.close(fd)
            raise _write_failed(path, exc) from exc
        os.close(fd)  # a released holder's removed file: start again
    raise OutputError(f"cannot take the lock {path}: other adaptctl processes keep taking "
                      f"and releasing it", hint="wait for them or use another --out")


def _read_holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
        return (f"pid {int(info['pid'])}, started {info['started']}, "
                f"`{info.get('command', '?')}`")
    except (OSError, ValueError, KeyError, TypeError):
        return "pid unknown"


# ---------------------------------------------------------------------------------------
# the result files


def trajectory_columns(result: SimulationResult) -> list[str]:
    n = result.e_hat.shape[1]
    has_v = any(s.startswith("z.") for s in result.state_names)
    sliding = [s for s in result.state_names  # the sliding loop's estimates and gains
               if s.startswith(("z_hat.", "theta_o.")) or s == "eta"]
    approx = [s for s in APPROXIMATION_COLUMNS if s in result.signal_names]
    return (["t", "y", "yr", "u"] + (["v"] if has_v else [])
            + [f"theta_hat.{k}" for k in result.theta_names]
            + [f"e_hat.{i + 1}" for i in range(n)] + sliding + approx)


#: the approximation-based loops' extra columns (when recorded): F - F_hat along the
#: trajectory, the norm of the F weights, and the estimates the controller used
APPROXIMATION_COLUMNS = ("approx_error", "weight_norm", "F_hat", "G_hat", "v1")


def trajectory_table(result: SimulationResult) -> tuple[list[str], np.ndarray]:
    """The contract columns and their data, shape (N, ncols).

    ``theta_hat.<name>`` and ``e_hat.<i>`` are the columns' contract names; their data are
    the result's views (the law's estimates, the observer's estimate of the tracking
    error), whatever the components name their own states.
    """
    import numpy as np

    cols = trajectory_columns(result)
    est = result.estimates
    e_hat = result.e_hat

    def column(c):
        if c.startswith("theta_hat.") and c[len("theta_hat."):] in est:
            return est[c[len("theta_hat."):]]
        if c.startswith("e_hat.") and c[len("e_hat."):].isdigit():
            return e_hat[:, int(c[len("e_hat."):]) - 1]
        if c == "y":
            return result.signal(result.views.get("output", "y"))
        if c == "yr":
            return result.signal(result.views.get("reference", "yr"))
        return result.signal(c)

    data = np.column_stack([result.t] + [column(c) for c in cols[1:]])
    return cols, data


def write_trajectory(result: SimulationResult, path: str | os.PathLike) -> Path:
    """Write ``trajectory.csv`` (the column contract above) atomically."""
    import numpy as np

    path = Path(path)
    cols, data = trajectory_table(result)
    # the same bytes as np.savetxt(fmt="%.10g", delimiter=","), formatted 10 000 rows per
    # `%` call instead of one call per row (0.08 s instead of 0.13 s for 50 001 rows)
    row = ",".join(["%.10g"] * data.shape[1]) + "\n"
    with atomic_writer(path, "w") as fh:
        fh.write(",".join(cols) + "\n")
        for a in range(0, data.shape[0], 10_000):
            block = np.ascontiguousarray(data[a:a + 10_000], dtype=float)
            fh.write((row * block.shape[0]) % tuple(block.ravel().tolist()))
    return path


def write_summary(summary: dict, path: str | os.PathLike) -> Path:
    """Write ``summary.json`` atomically."""
    return atomic_write_text(path, json.dumps(summary, indent=2, default=_jsonable) + "\n")


def write_figure(fig, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG atomically (the format is given, not guessed from the
    temporary name)."""
    path = Path(path)
    with atomic_writer(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=dpi)
    return path


def _jsonable(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")
