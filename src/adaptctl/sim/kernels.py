"""Kernels by reference: how a component's compiled functions are named, checked and pickled.

The generated closed-loop module imports every kernel by ``(module, name)``, so a kernel
must be a module-level ``@njit`` function of an importable module, or of a module that
adaptctl generated (SymPy-printed models; :mod:`adaptctl.sim.codegen`).

Pickling. numba pickles a dispatcher by value (its code object), and the copy it rebuilds
in another process is a new function that no module exports, so a closed loop pickled that
way could not be compiled there. Components therefore pickle their kernels as a
:class:`KernelRef`: the module and the function's name and, for a generated module, the
module's source, which the receiving process writes to its own (private) cache and
imports under the same content-keyed name. The generated closed-loop module then has the
same source and the same key in both processes, so both run the same machine code and
give bit-identical results.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from adaptctl.errors import ParameterError


def _is_dispatcher(obj) -> bool:
    return hasattr(obj, "py_func") and hasattr(obj, "overloads")


def importable_name(fn, py) -> tuple[str, str] | None:
    """``(module, name)`` of ``py`` (``fn``'s Python function) if importing ``module`` and
    reading ``name`` gives ``fn`` back, else ``None`` (a closure, a lambda, a method): what
    another process, or a generated module, needs to reach ``fn`` by name."""
    mod, name = py.__module__, py.__name__
    try:
        found = getattr(importlib.import_module(mod), name)
    except (ImportError, AttributeError):
        found = None
    return (mod, name) if found is fn else None


def kernel_ref(fn, what: str = "kernel") -> tuple[str, str]:
    """``(module, name)`` of a module-level numba kernel, checked to be importable.

    Raises
    ------
    ParameterError
        If ``fn`` is not a numba dispatcher, or not reachable as ``module.name`` (a closure,
        a lambda, a method, a function defined inside another function).
    """
    py = getattr(fn, "py_func", None)
    if py is None:
        raise ParameterError(f"{what} {fn!r} is not a numba-compiled function",
                             hint="decorate the kernel with @numba.njit(cache=True)")
    ref = importable_name(fn, py)
    if ref is None:
        raise ParameterError(f"{what} {py.__module__}.{py.__name__} is not importable by "
                             "that name",
                             hint="define kernels at module level in an importable module")
    return ref


@dataclass(frozen=True)
class KernelRef:
    """A picklable stand-in for a kernel: ``module.name``, plus the source of a generated module."""

    module: str
    name: str
    source: str | None = None

    @classmethod
    def of(cls, fn) -> KernelRef:
        from adaptctl.sim import codegen

        mod, name = kernel_ref(fn)
        return cls(mod, name, codegen.generated_source(mod))

    def resolve(self):
        if self.source is not None:
            from adaptctl.sim import codegen

            codegen.ensure_module(self.module, self.source)
        try:
            return getattr(importlib.import_module(self.module), self.name)
        except (ImportError, AttributeError) as exc:
            raise ParameterError(f"cannot load kernel {self.module}.{self.name} in this "
                                 f"process ({exc})",
                                 hint="the module must be importable here (same sys.path)"
                                 ) from None


def pickle_state(d: dict) -> dict:
    """A copy of an object's ``__dict__`` with every kernel replaced by its :class:`KernelRef`.

    Cached, derived entries (names starting with ``_cache``) are dropped.
    """
    out = {}
    for k, v in d.items():
        if k.startswith("_cache"):
            continue
        out[k] = KernelRef.of(v) if _is_dispatcher(v) else v
    return out


def unpickle_state(d: dict) -> dict:
    return {k: (v.resolve() if isinstance(v, KernelRef) else v) for k, v in d.items()}


class KernelPickle:
    """Mixin for frozen dataclasses: pickle kernel fields by reference (see above)."""

    def __getstate__(self):
        return pickle_state(self.__dict__)

    def __setstate__(self, state):
        for k, v in unpickle_state(state).items():
            object.__setattr__(self, k, v)
