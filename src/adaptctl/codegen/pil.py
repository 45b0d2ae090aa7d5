"""Processor-in-the-loop verification: the compiled C controller in adaptctl's closed loop.

The generated files are compiled with the system's C compiler (``cc -std=c99 -O2 -Wall
-Wextra -Wpedantic -Werror``) into a shared library together with a small shim (flat
double arrays to and from the structs, printed by :func:`adaptctl.codegen.c_printer.print_c`)
and loaded with :mod:`ctypes`. :class:`BoardController` is then an ordinary component: its
states are the C controller's state, flattened in the plan's order, and its one sample call
calls the compiled ``PREFIX_step`` through its address (an entry of its parameter array,
so that the kernel stays cacheable). The plant side of the scenario's loop (plant,
disturbance, measurement noise) is kept; the controller side is replaced by the board. The
two loops have the same state size and the same plant, so the integrator takes the same
steps whenever the two controllers give the same u.

:func:`verify` runs both over the scenario's horizon on the sampling grid and compares the
u the actuator holds at every sample, the measurement and the estimates.

Why a cached kernel calling an address (an intrinsic, as the driver calls the glue) and not
``numba``'s ctypes support: a ctypes function is a compile-time constant, so every library
would be a new compile of the loop's glue, and the glue could not be cached.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from adaptctl._jit import kernel
from adaptctl.codegen.c_printer import CONTROLLER_KINDS, CodegenError, CSource
from adaptctl.sim.contract import Call, Component, Declaration, ParamGroup, Signal

#: The flags every build of the generated code uses (the issue's warning-free contract).
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror")


@intrinsic
def _call_step(typingctx, addr, x, p, t, y):
    """``double step(double *x, const double *p, double t, double y)`` through its address."""
    if not (isinstance(x, types.Array) and isinstance(p, types.Array)):
        return None

    def codegen(context, builder, sig_, args):
        xp = context.make_array(sig_.args[1])(context, builder, args[1]).data
        pp = context.make_array(sig_.args[2])(context, builder, args[2]).data
        dbl = ir.DoubleType()
        fnty = ir.FunctionType(dbl, [dbl.as_pointer(), dbl.as_pointer(), dbl, dbl])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [xp, pp, args[3], args[4]])

    return types.float64(types.int64, x, p, types.float64, types.float64), codegen


@kernel
def _board_sample(t, y, x, p):
    # p = [the C parameters, flattened, then the step's address]
    n = p.size - 1
    _call_step(np.int64(p[n]), x, p[:n], t, y)


@dataclass(frozen=True)
class BoardController(Component):
    """The compiled C controller as a component (module docstring).

    Parameters
    ----------
    labels : tuple of str
        The controller side's state labels, in the plan's order.
    x0 : tuple of float
    param_names : tuple of str
        The C parameter members, in the plan's order.
    param_values : tuple of float
    address : int
        The address of ``adaptctl_pil_step`` in the loaded library.
    measurement : str
        The signal it samples (``y`` or ``y_meas``).
    outputs : tuple of (name, start, stop, scalar)
        The signals the plant side reads, as indices into ``labels``.
    """

    labels: tuple[str, ...]
    x0: tuple[float, ...]
    param_names: tuple[str, ...]
    param_values: tuple[float, ...]
    address: int
    measurement: str
    outputs: tuple
    name: str = "board"

    kind = "controller"

    def declare(self, context):
        sigs = []
        for name, a, b, scalar in self.outputs:
            sigs.append(Signal(name, source=f"x[{a}]", labels=(name,)) if scalar else
                        Signal(name, shape=b - a, source=f"x[{a}:{b}]",
                               labels=tuple(f"{name}.{i + 1}" for i in range(b - a))))
        return Declaration(
            states=self.labels, x0=self.x0,
            params=(ParamGroup("", self.param_names + ("address",),
                               self.param_values + (float(self.address),)),),
            signals=tuple(sigs),
            calls=(Call(_board_sample, ("t", self.measurement, "x", "p"), at="sample"),))


def compiler() -> str:
    """The C compiler: ``$CC``, else ``cc``; an error saying how to install one if neither."""
    cc = os.environ.get("CC", "cc")
    path = shutil.which(cc)
    if path is None:
        raise CodegenError(f"no C compiler {cc!r} on PATH: the verification compiles the code",
                           hint="install one (Debian: apt-get install gcc) or set CC")
    return path


def compile_files(cfiles, out: Path, extra=(), shared=False, cc: str | None = None) -> Path:
    """Compile ``cfiles`` with :data:`CFLAGS` (``-lm``); an error with the compiler's words."""
    cmd = [cc or compiler(), *CFLAGS, *extra]
    if shared:
        cmd += ["-shared", "-fPIC"]
    cmd += ["-o", str(out), *map(str, cfiles), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise CodegenError("the generated C code does not compile:\n" + r.stderr.strip()[-3000:],
                           hint="this is a bug of the C printer; please report it with the "
                           "scenario")
    return out


@dataclass
class Library:
    """A loaded build of the generated controller and its shim."""

    path: Path
    handle: object
    step_address: int
    nx: int
    np: int

    def initial(self) -> tuple[np.ndarray, np.ndarray]:
        """What ``PREFIX_init`` and ``PREFIX_default_params`` hold, flattened."""
        x = np.zeros(self.nx)
        p = np.zeros(self.np)
        self.handle.adaptctl_pil_init(x.ctypes.data_as(ctypes.c_void_p),
                                      p.ctypes.data_as(ctypes.c_void_p))
        return x, p


def load(src: CSource, prefix: str, workdir: Path) -> Library:
    """Write, compile and load ``src`` (the code and the shim) in ``workdir``."""
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / f"{prefix}.h").write_text(src.header)
    (workdir / f"{prefix}.c").write_text(src.source)
    (workdir / "adaptctl_pil.c").write_text(src.shim)
    so = compile_files([workdir / f"{prefix}.c", workdir / "adaptctl_pil.c"],
                       workdir / f"lib{prefix}_pil.so", shared=True)
    lib = ctypes.CDLL(str(so))
    lib.adaptctl_pil_init.restype = None
    lib.adaptctl_pil_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    addr = ctypes.cast(lib.adaptctl_pil_step, ctypes.c_void_p).value
    part = src.partition
    return Library(so, lib, int(addr), len(part.states), len(part.params))


def board_loop(engine, src: CSource, lib: Library, params):
    """The scenario's plant side with the compiled controller (module docstring).

    Returns ``(loop, p)``: the new :class:`~adaptctl.sim.ClosedLoop` and its parameters
    (the plant side's from ``params``, the controller's flattened).
    """
    from adaptctl.sim.closed_loop import ClosedLoop

    plan = engine.plan
    part = src.partition
    side = set(part.components)
    kinds = {r.name: r.kind for r in plan.roles}
    period_owner = [c for c in part.components if kinds[c] not in CONTROLLER_KINDS]
    keep = [c for c in engine.components
            if (c.name not in side and kinds[c.name] != "monitor") or c.name in period_owner]
    pos = {i: k for k, i in enumerate(part.states)}
    outputs = [(part.output, pos[part.output_index], pos[part.output_index] + 1, True)]
    for name, a, b, scalar in part.views:
        if not all(i in pos for i in range(a, b)):
            raise CodegenError(f"the plant reads {name!r}, which is not the controller's")
        outputs.append((name, pos[a], pos[a] + (b - a), scalar))
    x0, _ = lib.initial()
    p = np.asarray(engine.param_vector() if params is None else params, dtype=float)
    board = BoardController(
        labels=tuple(plan.state_names[i] for i in part.states), x0=tuple(x0),
        param_names=tuple(src.param_names[i] for i in part.params),
        param_values=tuple(float(p[i]) for i in part.params), address=lib.step_address,
        measurement=part.measurement, outputs=tuple(outputs))
    loop = ClosedLoop(tuple(keep) + (board,), feedback="output", context=engine.context,
                      period=engine.period)
    names = engine.param_names
    pv = loop.param_vector().copy()
    for k, n in enumerate(loop.param_names):
        if n in names:
            pv[k] = p[names.index(n)]
    return loop, pv


@dataclass(frozen=True)
class Verification:
    """The processor-in-the-loop comparison (:func:`verify`)."""

    real: str
    samples: int
    max_abs_du: float
    max_abs_u: float
    max_abs_dy: float
    max_abs_dtheta: float
    init_matches: bool
    status: str
    t_final: float

    @property
    def rel_du(self) -> float:
        return self.max_abs_du / self.max_abs_u if self.max_abs_u > 0 else self.max_abs_du


    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["rel_du"] = self.rel_du
        return d


def verify(setup, src: CSource, prefix: str, workdir: Path | None = None,
           t_final: float | None = None) -> Verification:
    """Compile ``src``, close the loop around it and compare with adaptctl's own run.

    Parameters
    ----------
    setup : adaptctl.scenarios.base.Setup
        The fully discrete set-up (``discrete_law=1``) the code was printed from.
    src : CSource
    prefix : str
    workdir : Path, optional
        Where the build goes (default: a temporary folder, removed afterwards).
    t_final : float, optional
        The horizon (default: the set-up's).
    """
    from adaptctl.sim import simulate

    engine = setup.loop.engine
    plan = engine.plan
    p = setup.params if setup.params is not None else engine.param_vector()
    Ts = float(np.asarray(p)[plan.ts_index])
    T = float(setup.t_final if t_final is None else t_final)
    tmp = None
    if workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="adaptctl-pil-")
        workdir = Path(tmp.name)
    try:
        lib = load(src, prefix, Path(workdir))
        x0c, pdef = lib.initial()
        part = src.partition
        want_x0 = np.asarray(plan.x0)[list(part.states)]
        want_p = np.asarray(p, dtype=float)[list(part.params)]
        if src.real == "double":  # PREFIX_init and PREFIX_default_params, as designed
            init_ok = np.array_equal(x0c, want_x0) and np.array_equal(pdef, want_p)
        else:
            init_ok = (np.allclose(x0c, want_x0, rtol=1e-6)
                       and np.allclose(pdef, want_p, rtol=1e-6, equal_nan=True))
        loop, pv = board_loop(engine, src, lib, p)
        est = [plan.state_names[i] for i in part.states if plan.state_names[i].startswith(
            "theta_hat.")]
        rec = tuple(dict.fromkeys(["u", "y"] + est))
        ref = simulate(engine, T, options=setup.options, dt_save=Ts, params=p, record=rec)
        pil = simulate(loop, T, options=setup.options, dt_save=Ts, params=pv, record=rec)
        n = min(ref.t.size, pil.t.size)
        du = np.abs(ref.signal("u")[:n] - pil.signal("u")[:n])
        dy = np.abs(ref.signal("y")[:n] - pil.signal("y")[:n])
        dth = max((np.abs(ref.state(k)[:n] - pil.state(k)[:n]).max() for k in est),
                  default=0.0)
        status = ref.status if ref.status != "ok" else pil.status
        return Verification(src.real, int(n), float(du.max()),
                            float(np.abs(ref.signal("u")[:n]).max()), float(dy.max()),
                            float(dth), bool(init_ok), status, T)
    finally:
        if tmp is not None:
            tmp.cleanup()

