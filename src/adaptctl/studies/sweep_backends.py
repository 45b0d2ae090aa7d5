"""Where a sweep's runs execute: the batch runner's threads, a process pool, or Dask.

Each backend takes the study's build groups (one built loop and its parameter rows each)
and yields ``(run indices, chunk result)`` as chunks finish; a chunk is
:func:`simulate_chunk`, the batch runner over some rows of one loop, summary only. Loops
pickle (kernels by reference, generated modules with their source), so the same chunk
runs in a spawned process or on a Dask worker and gives the same numbers.
"""

from __future__ import annotations

import contextlib
import re

import numpy as np

from adaptctl.errors import AdaptctlError, ParameterError


def group_kw(kw: dict, g) -> dict:
    """``kw`` with what build group ``g`` runs with: its own reductions (``g.kw``: their
    windows follow its horizon, their labels its loop), its solver options (a sweep over
    ``rtol``, ``method`` or ``locate_switches``, scenario parameters, not loop entries,
    builds one group per value, and each group runs with its value) and save interval.
    Its horizon is ``g.setup.t_final`` (a swept ``T`` builds one group per value)."""
    return {**kw, **getattr(g, "kw", {}), "options": g.setup.options,
            "dt_save": g.setup.dt_save}


def simulate_chunk(loop, t_final: float, P: np.ndarray, kw: dict, workers: int = 1) -> dict:
    """Run the rows of ``P`` on ``loop`` (summary only); plain arrays back (a task of
    :func:`sweep` in a worker process or a Dask worker, or in process)."""
    from adaptctl.sim.batch import simulate_batch

    b = simulate_batch(loop, t_final, params=P, workers=workers, **kw)
    return {"status": [str(s) for s in b.status], "messages": list(b.messages),
            "reductions": {k: np.asarray(v) for k, v in b.reductions.items()},
            "final": b.final_states, "steps": np.asarray(b.stats["steps"]),
            "wall": np.asarray(b.stats["wall"]),
            "interrupted": b.interrupted, "trajectories": b.trajectories, "t": b.t}


def threads(groups, kw, workers, batch, tick):
    for g in groups:
        for s in range(0, len(g.runs), batch):
            runs = g.runs[s:s + batch]
            res = simulate_chunk(g.setup.loop, g.setup.t_final, np.array(g.rows[s:s + batch]),
                                 {**group_kw(kw, g), "progress": lambda k, n: tick()},
                                 workers)
            yield runs, res
            if res["interrupted"]:
                raise KeyboardInterrupt


def _futures(submit, wait_next, cancel, groups, chunk):
    # submit(gi, P) carries the loop, horizon and settings of group gi
    pending = {}
    try:
        for gi, g in enumerate(groups):
            for s in range(0, len(g.runs), chunk):
                f = submit(gi, np.array(g.rows[s:s + chunk]))
                pending[f] = g.runs[s:s + chunk]
        for f in wait_next(list(pending)):
            yield pending.pop(f), f.result()
    finally:
        if pending:
            cancel(list(pending))


def processes(groups, kw, workers, chunk):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
    try:
        loops = [g.setup.loop for g in groups]
        kws = [group_kw(kw, g) for g in groups]
        yield from _futures(
            lambda gi, P: pool.submit(simulate_chunk, loops[gi], groups[gi].setup.t_final, P,
                                      kws[gi], 1),
            as_completed, lambda fs: [f.cancel() for f in fs], groups, chunk)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


#: ``tcp://host:port`` (or ``tls://``): a host name, an IPv4 address or ``[IPv6]``.
_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(\d{1,5})$")
#: Seconds to connect and to hear the scheduler's handshake.
CONNECT_TIMEOUT = 10.0


def check_address(address: str) -> tuple[str, str, int]:
    """``(scheme, host, port)`` of a ``--dask`` address, or a :class:`ParameterError`."""
    m = _ADDRESS.match(address.strip()) if isinstance(address, str) else None
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise ParameterError(f"--dask {address!r} is not a scheduler address",
                             hint="write tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786")
    return m.group(1), m.group(2).strip("[]"), int(m.group(3))


def probe_scheduler(address: str, timeout: float | None = None) -> None:
    """Connect to ``address`` within ``timeout`` and check that the peer speaks first with
    a Dask handshake (a scheduler sends its ``compression`` / ``python`` /
    ``pickle-protocol`` frame at once); anything else (an HTTP server, which waits for a
    request, made the sweep hang) is a :class:`ParameterError`. ``tls://`` is only
    connected to (its handshake is encrypted)."""
    import socket
    import time

    timeout = CONNECT_TIMEOUT if timeout is None else timeout
    scheme, host, port = check_address(address)
    hint = ("start one (dask scheduler; dask worker ADDRESS) or check the address, e.g. "
            "tcp://127.0.0.1:8786")
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        raise ParameterError(f"cannot reach the Dask scheduler at {address}: "
                             f"{exc.strerror or type(exc).__name__}", hint=hint) from None
    try:
        if scheme == "tls":
            return
        data, deadline = b"", time.monotonic() + timeout
        while b"pickle-protocol" not in data and len(data) < 4096:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            sock.settimeout(left)
            try:
                chunk = sock.recv(4096)
            except OSError:
                break
            if not chunk:
                break
            data += chunk
        if b"pickle-protocol" not in data or b"python" not in data:
            raise ParameterError(f"{address} is not a Dask scheduler (it did not answer with "
                                 f"a Dask handshake within {timeout:g} s)", hint=hint)
    finally:
        sock.close()


def dask(groups, kw, address, chunk):
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - dask is a dependency of the test extra
        raise ParameterError("--dask needs dask.distributed",
                             hint='pip install "adaptctl[dask]"') from None
    client = address if isinstance(address, Client) else None
    own = client is None
    if own:
        probe_scheduler(address)
        try:
            client = Client(address, timeout=f"{CONNECT_TIMEOUT:g}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(f"cannot reach the Dask scheduler at {address}: {exc}",
                                 hint="start one (dask scheduler; dask worker ADDRESS) or "
                                 "check the address, e.g. tcp://127.0.0.1:8786") from None
    try:
        try:
            loops = [client.scatter(g.setup.loop, broadcast=True) for g in groups]
            kws = [group_kw(kw, g) for g in groups]
            yield from _futures(
                lambda gi, P: client.submit(simulate_chunk, loops[gi], groups[gi].setup.t_final,
                                            P, kws[gi], 1, pure=False),
                lambda fs: _watched(client, fs), lambda fs: client.cancel(fs), groups, chunk)
        except (KeyboardInterrupt, GeneratorExit, AdaptctlError):
            raise
        except Exception as exc:  # noqa: BLE001 - the cluster failed, not the study
            raise DaskFailed(address, exc) from None
    finally:
        if own:
            with contextlib.suppress(Exception):
                client.close(timeout=CONNECT_TIMEOUT)


#: Seconds a study waits with no worker in the cluster before it gives up (the runs
#: finished so far are written; ``--resume`` finishes them, locally or on another cluster).
NO_WORKER_S = 60.0


def _watched(client, futures, poll: float = 5.0, patience: float | None = None):
    """The futures as they finish, like ``distributed.as_completed``, but giving up (an
    exception) when the cluster has had no worker for ``patience`` seconds: the last
    worker's death left the tasks waiting for ever."""
    import time

    from distributed import wait

    patience = NO_WORKER_S if patience is None else patience
    pending = set(futures)
    alone_since = None
    while pending:
        try:
            done, pending = wait(pending, timeout=poll, return_when="FIRST_COMPLETED")
        except TimeoutError:  # nothing finished within poll seconds
            done = set()
        if done:
            alone_since = None
            yield from done
            continue
        if client.scheduler_info().get("workers"):
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since > patience:
            raise RuntimeError(f"no worker in the cluster for {patience:g} s")


class DaskFailed(ParameterError):
    """The Dask cluster went away or failed the study's tasks (a dead scheduler, no worker
    left, a worker killed again and again); the finished runs are written."""

    def __init__(self, address, exc: BaseException):
        where = address if isinstance(address, str) else "the Dask cluster"
        super().__init__(f"the Dask cluster at {where} failed ({type(exc).__name__}: "
                         f"{str(exc)[:200] or 'no message'}); the finished runs are written",
                         hint="run the same command with --resume to finish, locally "
                         "(without --dask) or on a working cluster")
