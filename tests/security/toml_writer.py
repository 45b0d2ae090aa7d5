"""A minimal TOML writer for the tests (the standard library reads TOML but cannot write it).

It writes exactly the values a scenario document can hold: strings, numbers (with
``inf``/``nan``), booleans, lists and tables (top-level tables as ``[section]``, nested ones
inline), so that a test can mutate a parsed document and write it back.
"""

from __future__ import annotations

import json
import math
import re

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def value(v) -> str:
    """One TOML value."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON's escapes (\n, \", \uXXXX for ASCII controls) are TOML's
    if isinstance(v, list):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML for {type(v).__name__}")


def dumps(doc: dict) -> str:
    """A document: top-level scalars first, then each table as a ``[section]``."""
    lines = [f"{_key(k)} = {value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"\n[{_key(k)}]")
            lines += [f"{_key(kk)} = {value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"
