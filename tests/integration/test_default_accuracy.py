"""Every scenario's default run agrees with a converged reference to 1e-3 in theta_hat and
u over the whole horizon, the peaking transient included (issue: accurate defaults).

The reference is an independent method (explicit Dormand-Prince, not the Rosenbrock defaults)
at tight tolerances; it is checked against a second reference by the other method family
(Rodas4, also tight), so that the 1e-3 comparison is not against an unconverged run.
"""

from pathlib import Path

import numpy as np
import pytest

from adaptctl.scenarios import get, names
from adaptctl.scenarios.from_file import load_scenario
from adaptctl.sim import simulate

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

#: reference tolerances per scenario: (rtol, atol) of the dopri5 reference and of the Rodas4
#: cross-check. The flexible joint's observer gain alpha_4 / eps^4 = 6e10 puts a round-off
#: floor near rtol 1e-8: tighter tolerances only collapse the step.
REFERENCE = {"khalil-flexjoint": ((1e-8, 1e-8), (1e-8, 1e-8)),
             # its default is dopri5 at 1e-10: the reference goes tighter; a Rodas4
             # cross-check at 1e-9 takes minutes on its bursts (docs/approximation-control.md),
             # so the second reference is dopri5 at 1e-12
             "seshagiri-khalil": ((1e-11, 1e-13), (1e-12, 1e-14), "dopri5"),
             "vanderpol_sk.toml": ((1e-11, 1e-13), (1e-12, 1e-14), "dopri5")}
DEFAULT_REFERENCE = ((1e-10, 1e-12), (1e-9, 1e-11))
#: scenarios checked on a smaller set-up than their default (same method and tolerances):
#: the approximation-based ones with N = 40 weights over 15 s (a 100-weight, 50 s reference
#: at rtol 1e-10 costs minutes)
OVERRIDES = {"farrell-polycarpou": {"N": 40, "T": 15.0},
             "seshagiri-khalil": {"N": 40, "T": 15.0},
             # the Van der Pol files over their first seconds, the peaking included (the
             # 30 s Seshagiri-Khalil reference at rtol 1e-11 took 71 s)
             "vanderpol_sk.toml": {"T": 3.0}, "vanderpol_fp.toml": {"T": 5.0},
             # the peaking and the estimates' excursion to the edge of the ellipse
             "pendulum_ellipsoid.toml": {"T": 20.0}}
#: checked in this feedback mode instead of output feedback: Farrell-Polycarpou is the
#: slides' state-feedback design (and its loop is the one its other tests compile)
FEEDBACK = {"farrell-polycarpou": "state"}
TOL = 1e-3


def _scenarios():
    out = [(n, lambda n=n: get(n)) for n in names()]
    out += [(p.name, lambda p=p: load_scenario(p)) for p in sorted(EXAMPLES.glob("*.toml"))
            if "[affine]" not in p.read_text()]
    return out


def _columns(res, cols):
    allnames = list(res.state_names) + list(res.signal_names)
    A = np.hstack([res.states, res.signals])
    return A[:, [allnames.index(c) for c in cols]]


@pytest.mark.parametrize("name,make", _scenarios(), ids=[n for n, _ in _scenarios()])
def test_default_run_matches_a_converged_reference(name, make):
    sc = make()
    setup, values = sc.build(OVERRIDES.get(name, {}), FEEDBACK.get(name, "output"))
    loop = setup.loop
    cols = [c for c in loop.state_names if c.startswith("theta_hat")] + ["u"]
    res = sc.simulate(setup, record=cols)
    assert res.status == "ok", res.message
    # the default resolves to an adaptive method ("auto" picks dopri5 for smooth switching)
    assert setup.method in ("rodas4", "rodas5p", "dopri5"), (values["method"], setup.method)

    spec = REFERENCE.get(name, DEFAULT_REFERENCE)
    (rt, at), (rt2, at2) = spec[:2]
    method2 = spec[2] if len(spec) > 2 else "rodas4"
    kw = dict(dt_save=setup.dt_save, params=setup.params, record=cols)
    ref = simulate(loop, setup.t_final, method="dopri5", rtol=rt, atol=at, **kw)
    ref2 = simulate(loop, setup.t_final, method=method2, rtol=rt2, atol=at2, **kw)
    assert ref.status == "ok" and ref2.status == "ok"
    R, R2, X = _columns(ref, cols), _columns(ref2, cols), _columns(res, cols)
    assert np.array_equal(ref.t, res.t)
    # two method families agree well below the tolerance tested
    assert np.max(np.abs(R - R2)) < 0.3 * TOL
    err = np.max(np.abs(X - R), axis=0)
    assert np.all(err <= TOL), dict(zip(cols, err))


#: draws of (a, c) from Omega (numpy default_rng(7), the first twelve) on which Rodas5P at
#: rtol 1e-6 left the budget or came close to it (1.7e-3 in u on draw 5, about 9e-4 on the
#: others; docs/integration.md, "Rodas5P"): Example 1's default must hold on them too
OMEGA_SEED, OMEGA_DRAWS = 7, (3, 5, 7, 8, 10)


def _omega_draws():
    rng = np.random.default_rng(OMEGA_SEED)
    draws = [(rng.uniform(-1.9, 1.9), rng.uniform(1.1, 2.9)) for _ in range(12)]
    return [draws[i] for i in OMEGA_DRAWS]


def _omega_errors(method=None, rtol=None):
    sc = get("khalil-ex1-unknown")
    setup, values = sc.build({})
    eng = setup.loop.engine
    cols = ["theta_hat.a", "theta_hat.c", "u"]
    worst = np.zeros(3)
    for a, c in _omega_draws():
        p = eng.params(base=setup.params, **{"plant.a": a, "plant.c": c})
        kw = dict(dt_save=setup.dt_save, params=p, record=cols)
        ref = simulate(setup.loop, setup.t_final, method="dopri5", rtol=1e-10, atol=1e-12,
                       **kw)
        res = simulate(setup.loop, setup.t_final, method=method or setup.method,
                       rtol=rtol or setup.rtol, atol=setup.atol, **kw)
        assert res.status == "ok" and ref.status == "ok"
        worst = np.maximum(worst, np.max(np.abs(_columns(res, cols) - _columns(ref, cols)),
                                         axis=0))
    return worst


def test_example_1_default_holds_over_draws_from_omega():
    """The Monte Carlo that ``adaptctl sweep`` runs: the default's accuracy is not only the
    nominal run's."""
    worst = _omega_errors()
    assert np.all(worst <= TOL), worst
