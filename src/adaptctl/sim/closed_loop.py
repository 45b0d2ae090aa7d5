"""The closed loop: plant | reference | observer | estimates, one compiled vector field.

References
----------
[K] Khalil, Lecture 4: state feedback (slides 9-16), output feedback (slide 21: replace
    ``e`` by the high-gain observer's ``e_hat`` in ``psi^s`` and ``phi^s``).

State layout (fixed once per structure)::

    x = [ plant (nx) | reference (nr) | observer e_hat (n) | integrators z (m) | theta_hat (p) ]

For ``m > 0`` the controller's integrators of the dynamic extension (slide 5; spec A.2)
hold ``z = (u, ..., u^(m-1))``: the plant gets ``u = z_1`` and ``v = psi^s`` drives
``z_m' = v``. For ``m = 0``, ``u = v = psi^s``. An optional bounded disturbance
``d(t)`` enters the plant as ``x' = f(t, x, u) + b_d d(t)`` (slides 46-47).

Parameters travel as one flat array ``p`` made of the components' blocks, so a new value
of eps, gamma or a plant parameter reuses the compiled module.

Output feedback is enforced by construction: in ``feedback="output"`` the generated glue
passes the controller only ``e_hat``, ``Y_R`` and ``theta_hat``; the plant state reaches
nothing but the plant's own kernels and, for recording only, the true-error signals
``e.i``. ``feedback="state"`` is the explicit comparison mode of slides 9-20.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from adaptctl.components._base import kernel_ref
from adaptctl.components.adaptation import ProjectionLaw
from adaptctl.components.controller import CertaintyEquivalenceController
from adaptctl.components.disturbance import Disturbance
from adaptctl.components.observer import HighGainObserver
from adaptctl.components.plant import Plant
from adaptctl.errors import ParameterError
from adaptctl.sim import codegen

Feedback = Literal["output", "state"]


@dataclass(frozen=True)
class ClosedLoop:
    """An adaptive closed loop assembled from components.

    Parameters
    ----------
    plant : Plant
    reference : LinearReferenceModel or SinusoidReference
    observer : HighGainObserver
        Used in output feedback; in state feedback it still runs (so that its estimate
        can be compared) but the controller does not see it.
    controller : CertaintyEquivalenceController
    adaptation : ProjectionLaw
    feedback : {"output", "state"}
    disturbance : Disturbance, optional
        Bounded disturbance added to the plant's vector field.
    """

    plant: Plant
    reference: object
    observer: HighGainObserver
    controller: CertaintyEquivalenceController
    adaptation: ProjectionLaw
    feedback: Feedback = "output"
    disturbance: Disturbance | None = None
    _blocks: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        model = self.controller.model
        n, q = model.n, model.p
        if self.feedback not in ("output", "state"):
            raise ParameterError(f"feedback must be 'output' or 'state', got {self.feedback!r}")
        if self.observer.n != n:
            raise ParameterError(f"observer has order {self.observer.n}, the model needs {n}")
        if self.adaptation.p != q:
            raise ParameterError(f"adaptive law has {self.adaptation.p} parameters, the model "
                                 f"has {q}")
        if tuple(self.adaptation.names) != tuple(model.theta_names):
            raise ParameterError(f"adaptive-law names {self.adaptation.names} differ from the "
                                 f"model's {model.theta_names}")
        if self.reference.max_derivative < n:
            raise ParameterError(f"the reference provides derivatives up to "
                                 f"{self.reference.max_derivative}, the controller needs y_r^({n})",
                                 hint="use a reference model of order >= n")
        if self.feedback == "state" and self.plant.output_derivatives is None:
            raise ParameterError("state feedback needs a plant with output_derivatives",
                                 hint="use --feedback output, or give the plant that kernel")
        if self.disturbance is not None and len(self.disturbance.direction) != len(self.plant.states):
            raise ParameterError(f"disturbance direction has {len(self.disturbance.direction)} "
                                 f"entries, the plant has {len(self.plant.states)} states")
        model.check_gain(self.adaptation.omega_delta)
        object.__setattr__(self, "_blocks", self._layout())

    # -- layout -------------------------------------------------------------------------
    def _layout(self) -> dict:
        nxp = len(self.plant.states)
        nr = len(self.reference.states)
        n = self.controller.model.n
        m = self.controller.model.m
        q = self.controller.model.p
        xs = {}
        off = 0
        for key, size in (("plant", nxp), ("ref", nr), ("obs", n), ("ext", m), ("theta", q)):
            xs[key] = (off, off + size)
            off += size
        cmd = self.reference.command
        pblocks = [("plant", self.plant.param_vector()),
                   ("cmd", cmd.param_vector() if cmd is not None else np.zeros(1)),
                   ("ref", self.reference.param_vector()),
                   ("obs", self.observer.param_vector()),
                   ("model", self.controller.model.param_vector()),
                   ("ctrl", self.controller.param_vector()),
                   ("adapt", self.adaptation.param_vector())]
        if self.disturbance is not None:
            pblocks += [("dist", self.disturbance.param_vector()),
                        ("dist_dir", np.asarray(self.disturbance.direction, dtype=float))]
        ps = {}
        poff = 0
        for key, v in pblocks:
            ps[key] = (poff, poff + v.size)
            poff += v.size
        names = ["u", "v", "y", "yr", "r", "d", "f0", "psi", "psi_s"]
        th = self.controller.model.theta_names
        names += [f"phi.{t}" for t in th] + [f"phi_s.{t}" for t in th]
        names += [f"yr.d{i}" for i in range(n + 1)]
        names += [f"X.d{i}" for i in range(n)]
        names += [f"f.{t}" for t in th]
        names += [f"Y.d{i}" for i in range(n)] + [f"e.{i + 1}" for i in range(n)]
        sig = {nm: i for i, nm in enumerate(names)}
        return {"x": xs, "nx": off, "p": ps, "np": poff,
                "pvec": np.concatenate([v for _, v in pblocks]), "sig": sig}

    @property
    def state_names(self) -> tuple[str, ...]:
        return (tuple(f"plant.{s}" for s in self.plant.states)
                + tuple(f"reference.{s}" for s in self.reference.states)
                + self.observer.states + self.controller.states + self.adaptation.states)

    @property
    def signal_names(self) -> tuple[str, ...]:
        return tuple(self._blocks["sig"])

    @property
    def nx(self) -> int:
        return self._blocks["nx"]

    def state_slice(self, block: str) -> slice:
        a, b = self._blocks["x"][block]
        return slice(a, b)

    def param_vector(self) -> np.ndarray:
        """The flat parameter array ``p`` (a fresh copy)."""
        return self._blocks["pvec"].copy()

    def initial_state(self) -> np.ndarray:
        return np.concatenate([self.plant.x0, self.reference.x0, self.observer.x0,
                               self.controller.z0, self.adaptation.x0]).astype(float)

    # -- code generation ----------------------------------------------------------------
    def _imports(self) -> dict[str, tuple[str, str]]:
        imp = {
            "plant_rhs": kernel_ref(self.plant.rhs),
            "plant_out": kernel_ref(self.plant.output),
            "ref_rhs": kernel_ref(self.reference.rhs),
            "ref_sig": kernel_ref(self.reference.signals),
            "obs_rhs": kernel_ref(self.observer.rhs),
            "mdl_f0": kernel_ref(self.controller.model.f0),
            "mdl_f": kernel_ref(self.controller.model.f),
            "ctl": kernel_ref(self.controller.control),
            "adp": kernel_ref(self.adaptation.rhs),
        }
        if self.plant.output_derivatives is not None:
            imp["plant_der"] = kernel_ref(self.plant.output_derivatives)
        if self.reference.command is not None:
            imp["cmd_val"] = kernel_ref(self.reference.command.value)
        if self.disturbance is not None:
            imp["dist_val"] = kernel_ref(self.disturbance.signal.value)
        return imp

    def _glue(self) -> str:
        B = self._blocks
        x, p, s = B["x"], B["p"], B["sig"]
        n = self.controller.model.n
        m = self.controller.model.m
        q = self.controller.model.p

        def sl(rng):
            return f"{rng[0]}:{rng[1]}"

        def ss(prefix, count):
            a = s[f"{prefix}0"] if f"{prefix}0" in s else s[f"{prefix}1"]
            return f"{a}:{a + count}"

        has_der = self.plant.output_derivatives is not None
        L = [f"NSIG = {len(s)}", "", "",
             "# _nrt=False: the glue only takes views of x, p, dx and sig; without the runtime's",
             "# reference counting those views are free (with it, ~4 ns each, ~20 per call).",
             "@njit(cache=True, _nrt=False, error_model='numpy')",
             "def _eval(t, x, p, dx, sig):",
             f"    xp = x[{sl(x['plant'])}]",
             f"    xr = x[{sl(x['ref'])}]",
             f"    xo = x[{sl(x['obs'])}]",
             f"    th = x[{sl(x['theta'])}]",
             f"    zc = x[{sl(x['ext'])}]",
             f"    pp = p[{sl(p['plant'])}]",
             f"    pr = p[{sl(p['ref'])}]",
             f"    po = p[{sl(p['obs'])}]",
             f"    pm = p[{sl(p['model'])}]",
             f"    pk = p[{sl(p['ctrl'])}]",
             f"    pa = p[{sl(p['adapt'])}]",
             "    yv = plant_out(t, xp, pp)"]
        if self.reference.command is not None:
            L.append(f"    r = cmd_val(t, p[{sl(p['cmd'])}])")
        else:
            L.append("    r = 0.0")
        L += [f"    YR = sig[{ss('yr.d', n + 1)}]",
              "    ref_sig(t, xr, r, pr, YR)",
              "    e1 = yv - YR[0]",
              f"    Y = sig[{ss('Y.d', n)}]",
              f"    Et = sig[{ss('e.', n)}]"]
        if has_der:
            L += ["    plant_der(t, xp, zc, pp, Y)",
                  f"    for i in range({n}):",
                  "        Et[i] = Y[i] - YR[i]"]
        else:
            L += [f"    for i in range({n}):",
                  "        Y[i] = np.nan",
                  "        Et[i] = np.nan"]
        if self.feedback == "output":
            L.append("    E = xo  # output feedback: the controller sees e_hat only")
        else:
            L.append("    E = Et  # explicit state-feedback comparison mode")
        L += [f"    X = sig[{ss('X.d', n)}]",
              f"    for i in range({n}):",
              "        X[i] = E[i] + YR[i]",
              f"    fv = sig[{s['f.' + self.controller.model.theta_names[0]]}:"
              f"{s['f.' + self.controller.model.theta_names[0]] + q}]",
              "    f0v = mdl_f0(X, zc, pm)",
              "    mdl_f(X, zc, pm, fv)",
              f"    co = sig[{s['psi']}:{s['psi'] + 2 + 2 * q}]",
              "    ctl(E, YR, th, f0v, fv, pk, co)",
              "    v = co[1]",
              "    u = zc[0]  # dynamic extension: the plant input is the first integrator"
              if m > 0 else "    u = v",
              f"    adp(th, co[{2 + q}:{2 + 2 * q}], pa, dx[{sl(x['theta'])}])",
              f"    plant_rhs(t, xp, u, pp, dx[{sl(x['plant'])}])"]
        if m > 0:
            a = x["ext"][0]
            if m > 1:
                L += [f"    for i in range({m - 1}):",
                      f"        dx[{a} + i] = zc[i + 1]"]
            L += [f"    dx[{a + m - 1}] = v"]
        if self.disturbance is not None:
            a0, a1 = p["dist"]
            L += ["    dv = 0.0",
                  f"    if p[{a0}] != 0.0:  # gain 0: no disturbance, and no cost",
                  f"        dv = p[{a0}] * dist_val(t, p[{a0 + 1}:{a1}])",
                  f"        dd = p[{sl(p['dist_dir'])}]",
                  f"        for i in range({len(self.plant.states)}):",
                  f"            dx[{x['plant'][0]} + i] += dd[i] * dv",
                  f"    sig[{s['d']}] = dv"]
        else:
            L += [f"    sig[{s['d']}] = 0.0"]
        L += [f"    ref_rhs(t, xr, r, pr, dx[{sl(x['ref'])}])",
              f"    obs_rhs(xo, e1, po, dx[{sl(x['obs'])}])",
              f"    sig[{s['u']}] = u",
              f"    sig[{s['v']}] = v",
              f"    sig[{s['y']}] = yv",
              f"    sig[{s['yr']}] = YR[0]",
              f"    sig[{s['r']}] = r",
              f"    sig[{s['f0']}] = f0v"]
        return "\n".join(L)

    def compile(self):
        """The generated, compiled module for this structure (cached on disk and in-process)."""
        key, src = codegen.build_source(self._imports(), self._glue())
        return codegen.load(key, src)

    @property
    def source(self) -> str:
        return codegen.build_source(self._imports(), self._glue())[1]

    # -- checked public path ------------------------------------------------------------
    def dynamics(self, t: float, x, params=None) -> tuple[np.ndarray, dict[str, float]]:
        """Checked closed-loop vector field and the signals at ``(t, x)``.

        Returns
        -------
        dx : ndarray, shape (nx,)
        signals : dict name -> float
        """
        x = np.asarray(x, dtype=float)
        if x.shape != (self.nx,):
            raise ParameterError(f"state must have shape ({self.nx},), got {x.shape}")
        p = self.param_vector() if params is None else np.asarray(params, dtype=float)
        mod = self.compile()
        sig = np.empty(len(self.signal_names))
        dx = np.empty(self.nx)
        mod._eval(float(t), x, p, dx, sig)
        return dx, dict(zip(self.signal_names, sig))
