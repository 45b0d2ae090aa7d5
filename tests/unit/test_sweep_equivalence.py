"""Every swept scenario parameter means what it says (issue 28, item 3).

For every parameter of every scenario, a sweep over two of its values is compared, row by
row, with single runs at those values: the same status, the same final estimates and the
same number of integrator steps (the batch runner and ``simulate`` run the same compiled
code, so the numbers agree to rounding). Before the fix ``--grid T=2,10`` ran every row
with the default 50 s horizon, and ``--grid N=...`` read ``theta_hat.g`` from another
layout's state.

A value that the scenario refuses (a single run raises :class:`ParameterError`) must be a
refused row (status ``invalid``) of the sweep, or refuse the whole sweep.

The Khalil scenarios' cases run in the fast tier (a horizon of 0.3 s); the flexible-joint,
sliding and approximation scenarios' cases, whose designs and compiled loops are
expensive, are marked slow.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from adaptctl.errors import AdaptctlError
from adaptctl.scenarios import SCENARIOS, get
from adaptctl.studies.sweep import sweep

T_SHORT = 0.3
FAST = {"khalil-ex1-known-c", "khalil-ex1-unknown", "khalil-ex2"}
#: parameters whose second value is chosen by hand (the rule below would be refused or
#: meaningless): T itself, and steps that must stay affordable
CHOSEN = {"T": (0.3, 0.5), "h": (0.0, 2e-4), "Ts": (0.0, 2e-3), "dt_save": (0.01, 0.02)}


def _two_values(p):
    if p.name in CHOSEN:
        return CHOSEN[p.name]
    if p.choices is not None:
        others = [c for c in p.choices if c != p.default]
        return (p.default, others[0]) if others else (p.default,)
    if p.text is not None:  # a text parameter (the steps of a command): another valid text
        return (p.default, "0:0.5,0.1:-0.5")
    d = float(p.default)
    lo = p.lo if p.lo is not None else -math.inf
    hi = p.hi if p.hi is not None else math.inf
    if p.integer:
        v = d + 1 if d + 1 <= hi else d - 1
        return (int(d), int(v))
    v = d * 1.1 if d != 0 else 0.05
    if not lo <= v <= hi or (p.positive and v <= 0):
        v = d * 0.9 if d != 0 else lo + 0.5 * (min(hi, lo + 1) - lo)
    return (d, v)


def _cases():
    for name in SCENARIOS:
        sc = get(name)
        for p in sc.params:
            # the computed saturation levels take seconds (maxima over the stated sets)
            marks = (() if name in FAST and p.name != "saturation" else (pytest.mark.slow,))
            yield pytest.param(name, p.name, marks=marks, id=f"{name}-{p.name}")


def _single(sc, over):
    """The single run's (status, estimates, steps), or the reason it is refused."""
    try:
        setup, _ = sc.build(over)
        res = sc.simulate(setup)
    except AdaptctlError as exc:
        return exc.message
    return res.status, {k: float(v[-1]) for k, v in res.estimates.items()}, \
        int(res.stats["steps"])


@pytest.mark.parametrize("scenario,param", list(_cases()))
def test_sweep_row_equals_the_single_run(scenario, param):
    sc = get(scenario)
    p = next(q for q in sc.params if q.name == param)
    values = _two_values(p)
    base = {} if param == "T" else {"T": T_SHORT}
    if param == "steps":  # a command's steps: runs.parquet's "steps" column is taken
        with pytest.raises(AdaptctlError, match="has its own column 'steps'"):
            sweep(sc, grid={param: list(values)}, overrides=base, progress=False)
        return
    singles = [_single(sc, {**base, param: v}) for v in values]
    try:
        res = sweep(sc, grid={param: list(values)}, overrides=base, progress=False)
    except AdaptctlError as exc:
        # refused as a whole: only right if a single run refuses one of the values too
        assert any(isinstance(s, str) for s in singles), (param, values, exc.message)
        return
    rows = res.table.to_pylist()
    assert [r[param] for r in rows] == [pytest.approx(v) if not isinstance(v, str) else v
                                        for v in values]
    for v, row, single in zip(values, rows, singles):
        if isinstance(single, str):
            assert row["status"] != "ok", (param, v, single)
            continue
        status, est, steps = single
        assert row["status"] == status, (param, v, row["message"])
        assert row["steps"] == steps, (param, v)
        for k, e in est.items():
            got = row[f"theta_hat.{k}"]
            assert np.isclose(got, e, rtol=1e-9, atol=1e-12, equal_nan=True), (param, v, k)
