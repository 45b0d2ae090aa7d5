"""Every scenario, under every method, gives the results it gave before the engine became a
pipeline, bit for bit (the reference: ``tests/data/engine_reference.json``, written by the
per-loop driver of commit 3758970 with ``tests/data/make_engine_reference.py``).

The cases: every scenario in both feedback modes with Rodas4, Rodas5P, dopri5 and RK4;
Examples 1 and 2 sampled (Ts = 2 ms) with each method, with measurement noise (its time
events) and with a disturbance (a guarded call); the pendulum scenario file; the batch
runner over four parameter rows with each method. Every column of every save point of a
1 s run is hashed.

Bit-identity holds on the machine the reference was written on. libm picks its routines
by the CPU's features, so elsewhere the last row is compared to 1e-9 (relative) instead,
and the digest comparison is skipped with a note.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from tests.data import make_engine_reference as ref

pytestmark = pytest.mark.slow

REF = json.loads((Path(ref.__file__).with_name("engine_reference.json")).read_text())
SAME_MACHINE = REF["machine"] == ref.machine()


@pytest.mark.parametrize("sc,fb,over", ref.cases(), ids=[ref.key(*c) for c in ref.cases()])
def test_every_scenario_and_method_is_as_before(sc, fb, over):
    want = REF["cases"][ref.key(sc, fb, over)]
    if "refused" in want:
        from adaptctl.errors import AdaptctlError

        with pytest.raises(AdaptctlError):
            ref.run(sc, fb, over)
        return
    digest, last, steps, status = ref.run(sc, fb, over)
    assert status == want["status"] and steps == want["steps"]
    if SAME_MACHINE:
        assert digest == want["sha256"]
    else:
        got = np.array([float.fromhex(v) for v in last])
        exp = np.array([float.fromhex(v) for v in want["last"]])
        assert np.allclose(got, exp, rtol=1e-9, atol=1e-12, equal_nan=True)


def test_the_batch_runner_is_as_before():
    got = ref.batch()
    if not SAME_MACHINE:
        pytest.skip("another machine than the reference's: the digests are compared there")
    assert got == REF["batch"]
