"""Scenarios: a document's simulation set-up as one named, parameterised definition.

The CLI (``adaptctl run``), the example scripts, the benchmarks and the reproduction
tests all build from the same :class:`Scenario`. Every parameter carries a status tag,
those of the reconstruction of the lecture in ``docs/equations.md`` (C certain, V
verified, R reconstructed, G guess, F inferred from figure axes, X inconsistency resolved,
P printed) or, for a scenario file, U (given in the file) and D (the library's default),
so that users see which values the documents print and which were chosen here.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from adaptctl.errors import ParameterError
from adaptctl.sim import SimulationResult, simulate
from adaptctl.sim.options import SolverOptions

TAGS = {"C": "certain (printed)", "V": "verified", "R": "reconstructed", "G": "guess",
        "F": "inferred from figure axes", "X": "source inconsistent, resolved", "P": "printed",
        "U": "given in the scenario file", "D": "library default"}


#: No numeric parameter may exceed this in magnitude, whatever its own limits: no set-up of
#: these designs needs more, and larger values only overflow far from any message that would
#: explain it (``omega = 1e308`` gives ``omega^2 = inf`` inside the design).
MAX_ABS = 1e12

#: Limits of the parameters every scenario shares, with the physics behind them; the
#: built-in tables use the same numbers, and scenario files get them by name.
#:
#: - ``eps`` in [1e-6, 1]: the observer is high-gain only for eps < 1; below 1e-6 the RK4
#:   step rule (0.1 eps / max|root|) needs more than 1e9 steps over a 100 s horizon.
#: - ``T`` in (0, 1e6] s: the documents' horizons are 10-150 s.
#: - ``dt_save`` in [1e-6, 1e6] s: finer than 1e-6 s the save grid of even a 10 s run does
#:   not fit in memory (``dt_save = 1e-9`` at T = 50 asked for 373 GiB).
#: - ``h`` in [0, 10] s: 0 selects the pole rule; the rule itself gives at most 0.1 s for
#:   eps <= 1, so a step above 10 s is far past any stable RK4 step here.
#: - ``d`` in [0, 1e6]: a bound, so not negative; ``d_freq`` in (0, 1e4] rad/s.
#: - ``gamma`` in (0, 1e8] and the projection margin ``delta`` in (0, 1e6]: the projection
#:   law needs both > 0 (a zero gain or margin is refused by the builders anyway).
#: - ``Ts`` in [0, 10] s: 0 is the continuous-time loop; a positive ``Ts`` must also be at
#:   least :data:`MIN_TS` (below, a 50 s run takes more than 5e7 samples).
COMMON_LIMITS: dict[str, dict] = {
    "eps": {"lo": 1e-6, "hi": 1.0},
    "T": {"positive": True, "hi": 1e6},
    "dt_save": {"lo": 1e-6, "hi": 1e6},
    "h": {"lo": 0.0, "hi": 10.0},
    "rtol": {"positive": True, "lo": 1e-14, "hi": 1.0},
    "atol": {"positive": True, "lo": 1e-16, "hi": 1.0},
    "d": {"lo": 0.0, "hi": 1e6},
    "d_freq": {"positive": True, "hi": 1e4},
    "gamma": {"positive": True, "hi": 1e8},
    "delta": {"positive": True, "hi": 1e6},
    "Ts": {"lo": 0.0, "hi": 10.0},
    "locate_switches": {"lo": 0, "hi": 1, "integer": True},
    "discrete_law": {"lo": 0, "hi": 1, "integer": True},
}

#: Smallest positive sampling period a scenario accepts (s).
MIN_TS = 1e-6

#: Smallest positive step ``h`` a scenario accepts (s): below it an RK4 run of even 1 s
#: takes more than 1e9 steps, and ``h = 1e-300`` was silently replaced by ``dt_save``.
MIN_STEP = 1e-9

#: The most fixed steps (``T / h`` for RK4) one run may take without ``--force``; the
#: simulator's own step budget (``max_steps``) is the same number, reached only after
#: minutes of work.
MAX_STEPS = 10**9

from adaptctl._limits import forced, forcing  # noqa: E402  (--force; re-exported)


def check_cost(values: Mapping, step: float | None = None) -> None:
    """Refuse a run whose fixed-step cost exceeds :data:`MAX_STEPS` (unless forced).

    ``step``: the RK4 step the run takes (``h``, or the pole rule's step once the loop is
    built); adaptive methods choose their own steps and are bounded by the simulator's
    step budget instead.
    """
    if values.get("method") != "rk4" or forced():
        return
    h = step if step is not None else values.get("h") or 0.0
    T = float(values.get("T", 0.0) or 0.0)
    if h > 0 and T / h > MAX_STEPS:
        raise ParameterError(f"an RK4 run of T = {T:g} s at h = {h:g} s takes {T / h:.3g} "
                             f"steps, more than the limit of {MAX_STEPS:.0e}",
                             hint="use a larger h, a shorter T or an adaptive method "
                             "(--set method=rodas5p), or --force to run it anyway")


#: Integration methods a scenario can be run with (``--set method=...``).
METHOD_CHOICES = ("rodas4", "rodas5p", "dopri5", "rk4")


def integrator_params(rtol: float, atol: float, why: str, method: str = "rodas4") -> tuple:
    """The ``method``, ``rtol``, ``atol`` and ``h`` parameters every scenario has.

    The defaults are each scenario's *accurate default*: for Khalil's loops a Rosenbrock
    method (Rodas5P or Rodas4, stiff-aware, cost flat in eps; docs/integration.md says which
    wins where), dopri5 for the sliding and approximation-based ones, at tolerances
    measured to keep theta_hat and u within 1e-3 of a converged reference
    over the whole horizon, peaking included (``why`` says what was measured;
    tests/integration/test_default_accuracy.py checks it for every scenario).
    """
    return (
        Param("method", method, "integrator: rodas5p or rodas4 (stiff-aware, adaptive), "
              "dopri5 (explicit, adaptive) or rk4 (fixed step h)", "G", choices=METHOD_CHOICES),
        Param("rtol", rtol, f"relative tolerance of the adaptive methods ({why})", "G",
              lo=1e-14, hi=1.0, positive=True),
        Param("atol", atol, "absolute tolerance of the adaptive methods", "G", lo=1e-16,
              hi=1.0, positive=True),
        Param("h", 0.0, "RK4 step, or the adaptive methods' first step (0: 0.1 eps / "
              "max|root(alpha)|, from the fastest observer pole)", "G", lo=0.0, hi=10.0),
        Param("locate_switches", 1, "1: adaptive steps stop on the declared switching "
              "functions (saturation levels, projection edges) instead of stepping across "
              "them; 0: the error estimate alone decides (docs/integration.md)", "G",
              lo=0, hi=1, integer=True),
    )


@dataclass(frozen=True)
class Param:
    """One scenario parameter, with the limits its value must respect.

    Attributes
    ----------
    name : str
        Name used by ``--set NAME=VALUE``.
    default : float or str
    doc : str
    tag : str
        Status tag (see :data:`TAGS`).
    choices : tuple of str, optional
        For string parameters.
    lo, hi : float, optional
        Inclusive bounds of a numeric value.
    positive : bool
        The value must be ``> 0`` (a bound that ``lo`` cannot say: 0 itself is excluded).
    integer : bool
        The value must be a whole number (it is returned as ``int``).

    Every numeric value must also be finite and at most :data:`MAX_ABS` in magnitude. The
    limits are checked by :meth:`check` for every value a scenario resolves (defaults
    included, since a scenario file's defaults are input too), before anything is built,
    so that an absurd value is refused with a message naming the limit instead of failing
    deep in the design or the simulator.
    """

    name: str
    default: float | str
    doc: str
    tag: str = "C"
    choices: tuple[str, ...] | None = None
    lo: float | None = None
    hi: float | None = None
    positive: bool = False
    integer: bool = False
    #: for a text parameter (a list such as ``steps = "0:1,10:-1"``): a function that checks
    #: the text and returns it normalised, raising ParameterError; never an evaluation
    text: Callable | None = None

    def limits(self) -> str:
        """The limits in words, e.g. ``"1e-06 <= eps <= 1"`` (``""`` for a string parameter)."""
        if self.choices is not None or self.text is not None:
            return ""
        left = f"{self.lo:g} <= " if self.lo is not None else ""
        if self.positive and (self.lo is None or self.lo <= 0):
            left = "0 < "
        right = f" <= {self.hi:g}" if self.hi is not None else ""
        text = f"{left}{self.name}{right}" if left or right else f"|{self.name}| <= {MAX_ABS:g}"
        return text + (", a whole number" if self.integer else "")

    def parse(self, text: str) -> float | int | str:
        """Parse a ``--set`` value and :meth:`check` it."""
        if self.choices is not None or self.text is not None:
            return self.check(text)
        try:
            v = float(text)
        except ValueError:
            raise ParameterError(f"--set {self.name}={text!r}: not a number",
                                 hint=f"write e.g. --set {self.name}={self.default}") from None
        return self.check(v)

    def check(self, value) -> float | int | str:
        """``value`` if it respects the limits (numbers as ``float``, or ``int`` if ``integer``).

        Raises
        ------
        ParameterError
            Naming the parameter, the value and the limit it breaks.
        """
        if self.choices is not None:
            if not isinstance(value, str) or value not in self.choices:
                raise ParameterError(f"{self.name}={value!r} is not one of: " + ", ".join(self.choices))
            return value
        if self.text is not None:
            if not isinstance(value, str):
                raise ParameterError(f"{self.name} = {value!r}: expected text ({self.doc})")
            return self.text(value)
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ParameterError(f"{self.name} = {value!r}: not a number ({self.doc})",
                                 hint=f"e.g. {self.name} = {self.default}")
        v = float(value)
        if not math.isfinite(v):
            raise ParameterError(f"{self.name} = {v}: not a finite number ({self.doc})",
                                 hint=f"allowed: {self.limits()}")
        broken = None
        if self.positive and not v > 0:
            broken = f"{self.name} > 0"
        elif self.lo is not None and not v >= self.lo:
            broken = f"{self.name} >= {self.lo:g}"
        elif self.hi is not None and not v <= self.hi:
            broken = f"{self.name} <= {self.hi:g}"
        elif not abs(v) <= MAX_ABS:
            broken = f"|{self.name}| <= {MAX_ABS:g}"
        elif self.integer and v != math.floor(v):
            broken = f"{self.name} a whole number"
        if broken is not None:
            raise ParameterError(f"{self.name} = {v:g} is out of range: need {broken} ({self.doc})",
                                 hint=f"allowed: {self.limits()}")
        return int(v) if self.integer else v


#: The sampling period every scenario takes (``--set Ts=...``): 0 builds the continuous-time
#: loop; ``Ts > 0`` the sampled-data one (``docs/sampled_data.md``).
TS_PARAM = Param("Ts", 0.0, "sampling period of the controller and observer [s] (0: continuous "
                 "time; > 0: discrete-time observer, controller held between samples)", "G",
                 **COMMON_LIMITS["Ts"])


#: The fully discrete controller (``--set discrete_law=1``, with ``Ts > 0``): the reference
#: model, the observer, the adaptive law and the input chain all update at the samples, as
#: the generated C code does (``docs/codegen.md``, ``docs/sampled_data.md``).
DISCRETE_LAW_PARAM = Param("discrete_law", 0, "1: the fully discrete controller (needs Ts "
                           "> 0): the adaptive law, the reference model and the input chain "
                           "update at the samples, as the generated C code does; 0: the law "
                           "integrates in continuous time", "G", **COMMON_LIMITS["discrete_law"])


#: The observer in the Khalil loop's slot (``--set observer=low-power``; docs/observers.md):
#: the standard one of slide 21, or one of the family built from it
OBSERVER_PARAM = Param("observer", "standard", "the high-gain observer: standard (slide 21), "
                       "extended, extended-rejection, saturated, switched, low-power, "
                       "low-power-peaking-free or cascade (docs/observers.md)", "G",
                       choices=("standard", "extended", "extended-rejection", "saturated",
                                "switched", "low-power", "low-power-peaking-free", "cascade"))


#: ``Ts`` of a scenario whose loop has no sampled-data variant: only 0
TS_UNSUPPORTED = Param("Ts", 0.0, "not supported: this scenario's loop has no sampled-data "
                       "mode (continuous time only)", "G", lo=0.0, hi=0.0)


def _refuse_sampling(name: str, value) -> None:
    try:
        ts = float(value)
    except (TypeError, ValueError):
        return  # Param.parse says it is not a number
    if ts != 0.0:
        raise ParameterError(f"scenario {name} has no sampled-data mode: its loop runs in "
                             f"continuous time only, so Ts = {value} cannot be used",
                             hint="leave Ts out (docs/sampled_data.md: the Khalil-design "
                                  "scenarios and files have one)")


#: measurement-noise entries that change a run only when the controller reads y_meas
_NOISE = ("noise.std", "noise.bound")


def _refuse_unused_noise(name: str, loop_over: Mapping) -> None:
    on = [k for k in _NOISE if float(loop_over.get(k, 0.0) or 0.0) != 0.0]
    if on:
        raise ParameterError(f"scenario {name}: measurement noise ({', '.join(on)}) in state "
                             "feedback changes nothing: the noise is on the measured y, which "
                             "only the observer reads, and in state feedback the controller "
                             "reads the true error", hint="use --feedback output with noise, "
                             "or leave the noise out")


@dataclass(frozen=True)
class Setup:
    """What a scenario builds: the closed loop and how to run it."""

    loop: object  # a KhalilLoop or any assembly with an engine (adaptctl.sim.ClosedLoop)
    t_final: float
    dt_save: float
    #: how to integrate it (the scenario's method, tolerances, step and switch test)
    options: SolverOptions
    theta_true: dict[str, float]
    design: dict = field(default_factory=dict)
    params: object = None  # the loop's parameter array when --set gave loop names (e.g. observer.eps)
    #: labels to record (``None``: the loop's default); the approximation scenarios leave out
    #: their hundreds of weights (``weight_norm`` summarizes them)
    record: tuple[str, ...] | None = None

    @property
    def method(self) -> str:
        return self.options.method

    @property
    def h(self) -> float | None:
        return self.options.h

    @property
    def rtol(self) -> float:
        return self.options.rtol

    @property
    def atol(self) -> float:
        return self.options.atol

    @property
    def locate_switches(self) -> bool:
        return self.options.locate_switches


def solver_options(v: Mapping, h: float | None = None) -> SolverOptions:
    """The :class:`~adaptctl.sim.SolverOptions` of a scenario's resolved values (``method``,
    ``rtol``, ``atol``, ``locate_switches``; the step ``h``, None for the default)."""
    return SolverOptions(method=v["method"], rtol=v["rtol"], atol=v["atol"], h=h,
                         locate_switches=bool(v.get("locate_switches", 1)))


@dataclass(frozen=True)
class Scenario:
    """A named simulation set-up from the documents.

    Attributes
    ----------
    name : str
    summary : str
        One line, shown by ``adaptctl list``.
    citation : str
        Document, slides and spec section.
    params : tuple of Param
    builder : callable(values: dict, feedback: str) -> Setup
    figure : callable(result, setup, values) -> matplotlib Figure
    report : callable(values: dict) -> DesignReport, optional
        The design computed from the parameters, with the printed constants beside the
        computed ones (``adaptctl design``).
    metrics : callable(result, setup, values) -> dict, optional
        Extra numbers merged into ``summary.json`` (the sliding scenarios' tracking error
        on [5, 10] s, u range and chattering measures).
    loop_names : mapping
        Scenario parameters that are plain entries of the loop's parameter array, by their
        loop names (``eps -> observer.eps``): a study over them changes the array of one
        built loop instead of rebuilding it (``adaptctl study``; a test checks both agree).
    point_check : callable(values: dict), optional
        The builder's checks on the ``loop_names`` parameters (for Example 1, the true
        ``(a, c)`` in Omega, slide 26). A sweep that only changes the parameter array never
        calls the builder, so it calls this on each run's values instead; it raises
        :class:`~adaptctl.errors.AdaptctlError` naming what is wrong.
    sweep_metrics : callable(values: dict) -> TrajectoryMetrics, optional
        Columns a sweep of this scenario adds from each run's recorded trajectory, for
        measures no reduction inside the loop can compute (the sliding scenarios' chattering
        of ``u``, :class:`adaptctl.analysis.metrics.TrajectoryMetrics`).

    Every scenario also takes ``Ts`` (:data:`TS_PARAM`, appended when its parameters do not
    name it): ``Ts = 0`` builds the loop its builder makes, unchanged; ``Ts > 0`` turns it
    into its sampled-data variant (``loop.sampled(Ts)``), whose period is the loop
    parameter ``sampler.Ts`` (``loop_names["Ts"]``). The builder never sees ``Ts``.
    """

    name: str
    summary: str
    citation: str
    params: tuple[Param, ...]
    builder: Callable[[dict, str], Setup]
    figure: Callable | None = None
    report: Callable | None = None
    loop_names: Mapping[str, str] = field(
        default_factory=lambda: {"eps": "observer.eps", "d": "disturbance.gain",
                                 "Ts": "sampler.Ts"})
    metrics: Callable | None = None
    point_check: Callable | None = None
    sweep_metrics: Callable | None = None
    #: whether the loop has a sampled-data variant; without one ``Ts`` is listed as
    #: unsupported and ``--set Ts=...`` (> 0) is refused when the values are resolved,
    #: before any design or compile
    sampled_data: bool = True
    #: whether the loop's observer slot takes the high-gain observer family
    #: (``--set observer=NAME``, docs/observers.md): the Khalil loops
    observer_family: bool = True

    def __post_init__(self):
        if "Ts" not in {p.name for p in self.params}:
            object.__setattr__(self, "params", tuple(self.params)
                               + (TS_PARAM if self.sampled_data else TS_UNSUPPORTED,))
        if self.sampled_data and "discrete_law" not in {p.name for p in self.params}:
            object.__setattr__(self, "params", tuple(self.params) + (DISCRETE_LAW_PARAM,))
        if (self.sampled_data and self.observer_family
                and "observer" not in {p.name for p in self.params}):
            object.__setattr__(self, "params", tuple(self.params) + (OBSERVER_PARAM,))

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def defaults(self) -> dict[str, float | str]:
        return {p.name: p.default for p in self.params}

    def resolve(self, overrides: Mapping[str, str | float] | None = None) -> dict:
        """Defaults updated by ``overrides``; string values are parsed, every value is checked.

        Raises
        ------
        ParameterError
            For an unknown name (the message lists the valid ones), a malformed value or a
            value outside its :class:`Param` limits (defaults included).
        """
        values = self.defaults()
        by_name = {p.name: p for p in self.params}
        given = set()
        for k, v in (overrides or {}).items():
            if k in LOOP_ALIASES and k not in by_name:
                k = LOOP_ALIASES[k]
            if k not in by_name and isinstance(k, str) and "." in k:
                values[k] = check_loop_value(k, v)  # a loop parameter (its name: by build())
                continue
            if k not in by_name:
                raise ParameterError(
                    f"scenario {self.name} has no parameter {k!r}",
                    hint="valid names: " + ", ".join(self.param_names)
                    + "; or a loop parameter such as observer.eps (adaptctl params --loop)",
                )
            if k == "Ts" and not self.sampled_data:
                _refuse_sampling(self.name, v)
            values[k] = by_name[k].parse(v) if isinstance(v, str) else by_name[k].check(v)
            given.add(k)
        for p in self.params:  # the defaults too: a scenario file's defaults are input
            if p.name not in given:
                values[p.name] = p.check(values[p.name])
        h = values.get("h")
        if isinstance(h, (int, float)) and 0 < h < MIN_STEP:
            raise ParameterError(f"h = {h:g} s is below {MIN_STEP:g} s (0 selects the pole "
                                 "rule's step)", hint=f"use h = 0 or h >= {MIN_STEP:g}")
        check_cost(values)
        if values.get("discrete_law") and not values.get("Ts"):
            raise ParameterError("discrete_law = 1 needs a sampled-data loop: Ts > 0",
                                 hint="add e.g. --set Ts=1e-3")
        return values

    def build(self, overrides=None, feedback: str = "output",
              **components) -> tuple[Setup, dict]:
        """Resolve, build the loop, and apply loop-parameter overrides (``observer.eps=...``).

        Dotted names set entries of the loop's flat parameter array directly
        (``loop.params(**names)``), after the scenario's own design: they change no derived
        quantity (an override of ``controller.S`` is the level used, whatever the design).

        ``components`` replace slots of the scenario's loop, by the assembly's slot names
        (``observer=MyObserver(...)``, ``adaptation=...``): any component that fills the
        slot's role (:mod:`adaptctl.loops.roles`). The new components keep their own
        parameter values; a scenario parameter given in ``overrides`` that is an entry of
        the loop (``loop_names``: ``eps -> observer.eps``) is set in the new component where
        it has that parameter, and refused where it has not.

        Examples
        --------
        >>> setup, _ = get("khalil-ex1-unknown").build({"T": "20"},   # doctest: +SKIP
        ...                                            observer=MyObserver(alpha=(3, 3, 1)))
        """
        values = self.resolve(overrides)
        scen = {k: v for k, v in values.items()
                if k in self.param_names and k not in ("Ts", "discrete_law", "observer")}
        loop_over = {k: v for k, v in values.items() if k not in self.param_names}
        if feedback == "state":
            _refuse_unused_noise(self.name, loop_over)
        setup = self.builder(scen, feedback)
        if values.get("observer", "standard") != "standard":
            if "observer" in components:
                raise ParameterError("--set observer=... and --component observer=... both "
                                     "name the observer", hint="give one of them")
            setup = with_observer(setup, values["observer"])
        if components:
            setup, loop_over = _with_components(self, setup, components, values,
                                                set(overrides or {}), loop_over)
        if values.get("Ts", 0.0) > 0:
            setup = sampled_setup(setup, values["Ts"], bool(values.get("discrete_law", 0)))
        if loop_over:
            p = setup.loop.params(**loop_over)  # checks the components' declared ranges
            check_loop_params(setup.loop, p, loop_over)
            setup = replace(setup, params=p)
        if values.get("method") == "rk4" and setup.h is None:  # the pole rule's step
            from adaptctl.sim.simulate import default_step

            check_cost(values, default_step(setup.loop, setup.params))
        return setup, values

    def with_components(self, **components) -> Scenario:
        """This scenario with slots of its loop replaced (see :meth:`build`), for the tools
        that build it themselves (``sweep``, ``study``). Its name says what was replaced."""
        if not components:
            return self
        base = self.builder
        label = ",".join(f"{k}={type(v).__name__}" for k, v in sorted(components.items()))
        scenario = self

        def builder(values, feedback):
            setup = base(values, feedback)
            return _with_components(scenario, setup, components, values, set(), {})[0]

        return replace(self, name=f"{self.name}[{label}]", builder=builder)

    def design_report(self, overrides=None):
        """The :class:`~adaptctl.analysis.DesignReport` for these parameters."""
        if self.report is None:
            raise ParameterError(f"scenario {self.name} has no design report")
        return self.report(self.resolve(overrides))

    def run(self, overrides=None, feedback: str = "output", progress=None):
        """Build and simulate; returns ``(result, setup, values)``."""
        setup, values = self.build(overrides, feedback)
        return self.simulate(setup, progress=progress), setup, values

    @staticmethod
    def simulate(setup: Setup, progress=None, **kwargs) -> SimulationResult:
        """Simulate a built set-up as the scenario prescribes (horizon, grid, solver
        options); ``kwargs`` go to :func:`~adaptctl.sim.simulate` (a solver option given
        there replaces the set-up's)."""
        kw = dict(kwargs)
        if setup.record is not None and "record" not in kw:
            kw["record"] = setup.record
        return simulate(setup.loop, setup.t_final, options=setup.options,
                        dt_save=setup.dt_save, params=setup.params, progress=progress, **kw)


def _with_components(sc: Scenario, setup: Setup, components: Mapping, values: Mapping,
                     given: set, loop_over: dict) -> tuple[Setup, dict]:
    """``setup`` with slots of its loop replaced, and the scenario's loop parameters carried
    over to the new components (see :meth:`Scenario.build`)."""
    import dataclasses

    loop = setup.loop
    slots = ({f.name for f in dataclasses.fields(loop) if not f.name.startswith("_")}
             if dataclasses.is_dataclass(loop) else set())
    unknown = sorted(set(components) - slots)
    if unknown:
        raise ParameterError(f"scenario {sc.name}: its loop ({type(loop).__name__}) has no slot "
                             f"{unknown[0]!r}", hint="slots: " + ", ".join(sorted(slots)))
    new = dataclasses.replace(loop, **components)
    over = dict(loop_over)
    names = new.engine.param_names
    for k, ln in dict(sc.loop_names or {}).items():
        if k not in given or k == "Ts":  # the new components keep their own values
            continue
        if ln in names:
            over.setdefault(ln, values[k])
        elif ln in loop.engine.param_names:
            raise ParameterError(
                f"scenario {sc.name}: {k} sets {ln}, which the replaced "
                f"{ln.split('.')[0]} ({type(components.get(ln.split('.')[0], None)).__name__}) "
                "does not have", hint=f"set the new component's own parameters with "
                f"--set {ln.split('.')[0]}.<name>=... (adaptctl params --loop)")
    design = dict(setup.design)
    design["components"] = {k: type(v).__name__ for k, v in components.items()}
    return replace(setup, loop=new, design=design), over


def with_observer(setup: Setup, name: str) -> Setup:
    """``setup`` with the standard observer replaced by the family's ``name``
    (:func:`adaptctl.components.observer_family.make_observer`)."""
    import dataclasses

    from adaptctl.components.observer_family import OBSERVERS, make_observer

    loop = setup.loop
    base = getattr(loop, "observer", None)
    ctrl = getattr(loop, "controller", None)
    new = make_observer(name, base, {**setup.design, "model": getattr(ctrl, "model", None)})
    design = dict(setup.design)
    what, source = OBSERVERS[name]
    design["observer"] = {"name": name, "what": what, "source": source,
                          "class": type(new).__name__}
    changes = {"observer": new}
    if name == "extended-rejection":  # the controller subtracts sigma_hat
        changes["controller"] = dataclasses.replace(ctrl, reject_sigma=True)
    return replace(setup, loop=dataclasses.replace(loop, **changes), design=design)


def sampled_setup(setup: Setup, Ts: float, discrete_law: bool = False) -> Setup:
    """``setup`` with its loop sampled at period ``Ts`` (``loop.sampled(Ts)``);
    ``discrete_law``: the fully discrete controller."""
    from adaptctl.sim.simulate import default_step

    Ts = float(Ts)
    if not Ts >= MIN_TS:
        raise ParameterError(f"Ts = {Ts:g} s is below {MIN_TS:g} s (a 50 s run would take "
                             f"{50 / Ts:.3g} samples)",
                             hint="use Ts = 0 for the continuous-time loop, or Ts >= 1e-6")
    to_sampled = getattr(setup.loop, "sampled", None)
    if to_sampled is None:
        raise ParameterError(f"this scenario's loop ({type(setup.loop).__name__}) has no "
                             "sampled-data mode", hint="leave Ts = 0")
    loop = to_sampled(Ts, discrete_law=True) if discrete_law else to_sampled(Ts)
    obs = loop.engine.component("observer")
    design = dict(setup.design)
    from adaptctl.sim.euler import EulerSampled

    if isinstance(obs, EulerSampled):  # a controller side without its own form
        design["sampling"] = {
            "Ts": Ts, "controller": "forward Euler of the observer and the controller at "
            "t_k = k Ts, their signals held (adaptctl.sim.euler)", "discrete_law": 1}
        if "step" in design:
            design["step"] = setup.h if setup.h is not None else default_step(loop)
        return replace(setup, loop=loop, design=design)
    design["sampling"] = {
        "Ts": Ts, "observer": "bilinear (Tustin) discretisation of the high-gain observer",
        "controller": "certainty equivalence at t_k = k Ts, zero-order hold",
        "law": "Proj(theta_hat, phi_s) in continuous time with the held phi_s"}
    if discrete_law:
        design["sampling"]["law"] = ("theta_k = clip to Omega_delta of theta_(k-1) + Ts "
                                     "Proj(theta_(k-1), phi_s(k-1)), at the samples")
        design["sampling"]["reference"] = ("bilinear (Tustin) discretisation of the reference "
                                           "model (a reference without states: at t_k)")
        design["sampling"]["discrete_law"] = 1
    if not hasattr(obs, "discrete_poles"):  # an observer without a discrete-time form
        design["sampling"]["observer"] = (f"continuous ({type(obs).__name__} has no "
                                          "discrete-time form)")
    if hasattr(obs, "discrete_poles"):
        design["sampling"]["Ts_over_eps"] = Ts / obs.eps
        design["sampling"]["observer_discrete_poles"] = [
            [z.real, z.imag] for z in obs.discrete_poles(Ts)]
    if "step" in design:
        design["step"] = setup.h if setup.h is not None else default_step(loop)
    return replace(setup, loop=loop, design=design)


#: Short names for loop parameters every Khalil scenario has (measurement noise on y).
LOOP_ALIASES = {"noise_std": "noise.std", "noise_bound": "noise.bound",
                "noise_rate": "noise.rate", "seed": "noise.seed"}


def _loop_value(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"--set {name}={value!r}: not a number",
                             hint=f"e.g. --set {name}=0.001") from None
    if not math.isfinite(v) or abs(v) > MAX_ABS:
        raise ParameterError(f"--set {name}={value!r}: need a finite number with |v| <= "
                             f"{MAX_ABS:g}")
    return v


def check_loop_value(name: str, value, loop=None) -> float:
    """A loop parameter's value (``observer.eps``), finite, and with ``loop`` also in the
    range its component declared (:class:`~adaptctl.sim.contract.ParamRange`).

    Raises
    ------
    ParameterError
        For a value that is not a finite number, or one outside the declared range (the
        message names the parameter, the value and the range).
    """
    v = _loop_value(name, value)
    if loop is not None:
        r = loop.param_range(name)
        if r is not None:
            r.check(name, v, where=f"the loop's {name.split('.')[0]}")
    return v


def check_loop_params(loop, p, names) -> None:
    """Refuse a sampling period below :data:`MIN_TS` among the entries ``names`` of ``p``
    (a cost floor of the scenarios, not a range of the sampler). ``p`` comes from
    ``loop.params``, which has already checked ``names`` against the ranges and ordered
    pairs their components declared (an empty box ``[law.lo.k, law.hi.k]``, Omega)."""
    period = getattr(getattr(loop, "engine", loop), "period", None)
    if period is not None and period in names:
        Ts = float(p[loop.param_index(period)])
        if not Ts >= MIN_TS:
            raise ParameterError(f"{period} = {Ts:g} s is below {MIN_TS:g} s (a 50 s run "
                                 f"would take {50 / Ts:.3g} samples)",
                                 hint=f"use {period} >= {MIN_TS:g}")


def parse_assignments(items: list[str]) -> dict[str, str]:
    """``["eps=0.005", "gamma=20"]`` -> ``{"eps": "0.005", "gamma": "20"}``."""
    out = {}
    for it in items or []:
        if "=" not in it or not it.split("=", 1)[0].strip():
            raise ParameterError(f"--set expects NAME=VALUE, got {it!r}",
                                 hint="e.g. --set eps=0.005")
        k, v = it.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def summarize(result: SimulationResult, setup: Setup, values: dict, last: float = 10.0) -> dict:
    """The numbers of ``summary.json``: final estimates, errors over the last ``last`` s, max |u|."""
    t = result.t
    e = result.tracking_error
    mask = t >= (t[-1] - last)
    u = result.signal("u")
    fin = {k: float(v[-1]) for k, v in result.estimates.items()}
    return {
        "status": result.status,
        "message": result.message,
        "t_end": float(t[-1]),
        "final_estimates": fin,
        "true_parameters": setup.theta_true,
        "rms_error_last_10s": float(np.sqrt(np.mean(e[mask] ** 2))),
        "max_error_last_10s": float(np.max(np.abs(e[mask]))),
        "max_abs_u": float(np.max(np.abs(u))),
        "wall_time_s": result.wall_time,
        "integrator": result.stats,
        "parameters": values,
        "design": setup.design,
    }
