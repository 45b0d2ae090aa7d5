"""Where a sweep's runs execute: the batch runner's threads, a process pool, or Dask.

Each backend takes the study's build groups (one built loop and its parameter rows each)
and yields ``(run indices, chunk result)`` as chunks finish; a chunk is
:func:`simulate_chunk`, the batch runner over some rows of one loop, summary only. Loops
pickle (kernels by reference, generated modules with their source), so the same chunk
runs in a spawned process or on a Dask worker and gives the same numbers.
"""

from __future__ import annotations

import numpy as np

from adaptctl.errors import ParameterError


def group_kw(kw: dict, g) -> dict:
    """``kw`` with the integrator settings of build group ``g``'s set-up: its solver options
    (a sweep over ``rtol``, ``method`` or ``locate_switches``, scenario parameters, not loop
    entries, builds one group per value, and each group runs with its value) and save
    interval."""
    return {**kw, "options": g.setup.options, "dt_save": g.setup.dt_save}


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


def threads(groups, t_final, kw, workers, batch, tick):
    for g in groups:
        for s in range(0, len(g.runs), batch):
            runs = g.runs[s:s + batch]
            res = simulate_chunk(g.setup.loop, t_final, np.array(g.rows[s:s + batch]),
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


def processes(groups, t_final, kw, workers, chunk):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
    try:
        loops = [g.setup.loop for g in groups]
        kws = [group_kw(kw, g) for g in groups]
        yield from _futures(
            lambda gi, P: pool.submit(simulate_chunk, loops[gi], t_final, P, kws[gi], 1),
            as_completed, lambda fs: [f.cancel() for f in fs], groups, chunk)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def dask(groups, t_final, kw, address, chunk):
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - dask is a dependency of the test extra
        raise ParameterError("--dask needs dask.distributed",
                             hint='pip install "adaptctl[dask]"') from None
    client = address if isinstance(address, Client) else None
    own = client is None
    if own:
        try:
            client = Client(address, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ParameterError(f"cannot reach the Dask scheduler at {address}: {exc}",
                                 hint="start one (dask scheduler; dask worker ADDRESS) or "
                                 "check the address, e.g. tcp://127.0.0.1:8786") from None
    try:
        loops = [client.scatter(g.setup.loop, broadcast=True) for g in groups]
        kws = [group_kw(kw, g) for g in groups]
        yield from _futures(
            lambda gi, P: client.submit(simulate_chunk, loops[gi], t_final, P, kws[gi], 1,
                                        pure=False),
            lambda fs: as_completed(fs), lambda fs: client.cancel(fs), groups, chunk)
    finally:
        if own:
            client.close()
