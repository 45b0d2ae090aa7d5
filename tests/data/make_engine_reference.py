"""Write ``engine_reference.json``: digests of every scenario's trajectory under every method.

The file is the reference of ``tests/integration/test_engine_reference.py``, which checks
that a change of the engine (the driver, the glue's printer, the wiring pass) leaves every
result bit for bit as it was. Regenerate it only for a change that is *meant* to change the
numbers, and say so in the commit: ``python tests/data/make_engine_reference.py``.

The reference in the repository was written by commit 3758970 (the per-loop driver
template), before the engine became a pipeline with one cached driver. A scenario added
since gets its cases appended by the current engine (``khalil-ex1-no-pe``, with the code
generator's stop): they guard later changes, the old cases stay as 3758970 wrote them.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
from pathlib import Path

# as in the test suite (tests/conftest.py): the approximation designs' least-squares fits
# round differently with other BLAS thread counts, and Seshagiri-Khalil's runs with them
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

METHODS = ("rodas4", "rodas5p", "dopri5", "rk4")
T = "1"


def cases() -> list[tuple[str, str, dict]]:
    from adaptctl.scenarios import names

    out = []
    for sc in names():
        for fb in ("output", "state"):
            for m in METHODS:
                out.append((sc, fb, {"method": m, "T": T}))
    for sc in ("khalil-ex1-unknown", "khalil-ex2"):
        for m in METHODS:
            out.append((sc, "output", {"method": m, "T": T, "Ts": "0.002"}))
        for m in ("dopri5", "rodas5p"):
            out.append((sc, "output", {"T": T, "noise_std": "0.001", "method": m}))
        out.append((sc, "output", {"T": T, "d": "0.5", "method": "rodas5p"}))
    for m in ("rodas5p", "dopri5"):
        out.append(("examples/pendulum.toml", "output", {"T": T, "method": m}))
    return out


def key(sc: str, fb: str, over: dict) -> str:
    return f"{sc}|{fb}|" + ",".join(f"{k}={v}" for k, v in sorted(over.items()))


def run(sc: str, fb: str, over: dict):
    """``(digest, final row as hex floats, steps)`` of one case, recording every column."""
    from adaptctl.scenarios import get

    root = Path(__file__).resolve().parents[2]
    s = get(str(root / sc) if sc.endswith(".toml") else sc)
    setup, _ = s.build(over, feedback=fb)
    r = s.simulate(setup, record="all")
    arr = np.ascontiguousarray(np.concatenate([r.t[:, None], r.states, r.signals], axis=1))
    return (hashlib.sha256(arr.tobytes()).hexdigest(), [float(v).hex() for v in arr[-1]],
            r.stats["steps"], r.status)


def batch():
    """The batch runner over four parameter rows, every method: final states and an rms."""
    from adaptctl.scenarios import get
    from adaptctl.sim import Reduction, simulate_batch

    setup, _ = get("khalil-ex1-unknown").build({"T": T})
    eng = setup.loop.engine
    P = np.stack([eng.params(**{"plant.a": a}) for a in (-1.0, -0.5, 0.0, 0.5)])
    out = {}
    for m in METHODS:
        b = simulate_batch(setup.loop, float(T), params=P, method=m, rtol=1e-6, atol=1e-9,
                           reductions=(Reduction("rms", "rms", "y", "yr"),), workers=1)
        arr = np.ascontiguousarray(np.concatenate([b.final_states, b.reductions["rms"][:, None]],
                                                  axis=1))
        out[f"batch|{m}"] = hashlib.sha256(arr.tobytes()).hexdigest()
    return out


def machine() -> dict:
    """What the digests depend on besides the code: the CPU (libm picks its routines by the
    CPU's features) and the libraries."""
    import numba

    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("model name", "flags")):
                model += line.split(":", 1)[1].strip() + "|"
    except OSError:
        model = platform.processor()
    return {"cpu": hashlib.sha256(model.encode()).hexdigest()[:16],
            "machine": platform.machine(), "libc": "-".join(platform.libc_ver()),
            "numba": numba.__version__, "numpy": np.__version__}


if __name__ == "__main__":
    ref = {"machine": machine(), "cases": {}}
    from adaptctl.errors import AdaptctlError

    for sc, fb, over in cases():
        try:
            digest, last, steps, status = run(sc, fb, over)
        except AdaptctlError as exc:  # a combination the scenario refuses (the sliding
            ref["cases"][key(sc, fb, over)] = {"refused": str(exc)}  # loops: output only)
            continue
        ref["cases"][key(sc, fb, over)] = {"sha256": digest, "last": last, "steps": steps,
                                           "status": status}
        print(key(sc, fb, over), status, steps, flush=True)
    ref["batch"] = batch()
    out = Path(__file__).with_name("engine_reference.json")
    out.write_text(json.dumps(ref, indent=1) + "\n")
    print(f"wrote {out}", file=sys.stderr)
