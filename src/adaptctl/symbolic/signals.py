"""Names of the signals in Khalil's input-output form (Lecture 4, slide 2; spec A.1).

    y, dy, d2y, ..., d{n-1}y     the output and its derivatives  (X = (y, ..., y^(n-1)))
    u, du, ..., d{m-1}u          the input and its derivatives   (z = (u, ..., u^(m-1)))
    d{m}u                        u^(m), the new input v of the dynamic extension

So Example 2's ``f0 = u + y - y''`` is written ``"u + y - d2y"``.
"""

from __future__ import annotations

import sympy as sp


def derivative_name(base: str, k: int) -> str:
    """``y, dy, d2y, d3y, ...`` for ``k = 0, 1, 2, 3, ...``."""
    return base if k == 0 else (f"d{base}" if k == 1 else f"d{k}{base}")


def output_symbols(n: int, base: str = "y") -> tuple[sp.Symbol, ...]:
    """``(y, dy, ..., d{n-1}y)``, shape (n,)."""
    return tuple(sp.Symbol(derivative_name(base, k), real=True) for k in range(n))


def input_symbols(m: int, base: str = "u") -> tuple[sp.Symbol, ...]:
    """``(u, du, ..., d{m-1}u)``, shape (m,); ``input_symbols(m + 1)[-1]`` is ``v = u^(m)``."""
    return tuple(sp.Symbol(derivative_name(base, k), real=True) for k in range(m))
