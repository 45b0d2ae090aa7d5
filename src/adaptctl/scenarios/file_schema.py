"""Reading a scenario file safely, and the types of every key it may contain.

A scenario path comes from the command line, so it may be anything: a FIFO (opening one
blocks until a writer appears), a directory, a symlink loop, a device, a huge file, or a
TOML document nested 50,000 levels deep (``tomllib`` recurses and raises
``RecursionError``). :func:`read_document` refuses each of these with a
:class:`~adaptctl.errors.ParameterError` before or instead of blocking.

:func:`check_document` then checks the type of every key against :data:`SCHEMA`, so that
a wrong type is reported by file, section and key (``pendulum.toml: [observer] eps =
'abc' is not a number``) instead of surfacing later as a bare ``TypeError``. Unknown keys
are refused too: a misspelt ``gama = 10`` would otherwise be silently ignored. The
expressions themselves are checked later by :mod:`adaptctl.symbolic.safe_parse`.
"""

from __future__ import annotations

import errno
import math
import os
import re
import stat
import tomllib
from pathlib import Path

from adaptctl.errors import ParameterError

#: largest scenario file read, in bytes
MAX_FILE_BYTES = 1 << 20
#: largest entry count of any list or table in a scenario file
MAX_ENTRIES = 64
#: largest system order n
MAX_ORDER = 10


def read_document(path: Path) -> dict:
    """The TOML document at ``path``, refusing anything that is not a small regular file.

    The file is checked with ``stat`` before it is opened, and opened non-blocking (a FIFO
    swapped in between the two calls is still refused, not waited on).

    Raises
    ------
    ParameterError
        Missing, unreadable, not a regular file, a symlink loop, over
        :data:`MAX_FILE_BYTES`, not UTF-8, not valid TOML, or nested too deeply.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ParameterError(f"scenario file {path} does not exist",
                             hint="check the path, or run `adaptctl list` for the built-in "
                             "scenarios") from None
    except (OSError, ValueError) as exc:
        raise ParameterError(f"cannot read scenario file {path}: {_why(exc)}") from None
    _check_kind(path, st)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except (OSError, ValueError) as exc:
        raise ParameterError(f"cannot read scenario file {path}: {_why(exc)}") from None
    try:
        with os.fdopen(fd, "rb") as fh:
            _check_kind(path, os.fstat(fh.fileno()))
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ParameterError(f"cannot read scenario file {path}: {_why(exc)}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ParameterError(f"scenario file {path} is larger than {MAX_FILE_BYTES} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{path}: not UTF-8 text (byte {exc.start})",
                             hint="TOML files are UTF-8") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ParameterError(f"{path}: not valid TOML (arrays or tables nested too "
                             "deeply)") from None
    except (ValueError, MemoryError) as exc:  # e.g. an integer of more than 4300 digits
        why = str(exc).split(":")[0][:120] or type(exc).__name__
        raise ParameterError(f"{path}: not valid TOML (a value it cannot represent: "
                             f"{why})") from None


def _check_kind(path: Path, st: os.stat_result) -> None:
    if stat.S_ISDIR(st.st_mode):
        raise ParameterError(f"scenario file {path} is a directory",
                             hint="give the path of a .toml file inside it")
    if not stat.S_ISREG(st.st_mode):
        raise ParameterError(f"scenario file {path} is not a regular file (a FIFO, device "
                             "or socket)", hint="give the path of a .toml file")
    if st.st_size > MAX_FILE_BYTES:
        raise ParameterError(f"scenario file {path} has {st.st_size} bytes; the limit is "
                             f"{MAX_FILE_BYTES}")


def _why(exc: Exception) -> str:
    if isinstance(exc, ValueError):
        return "not a valid path (it contains a NUL byte)"
    if getattr(exc, "errno", None) == errno.ELOOP:
        return "a symbolic link loop"
    if isinstance(exc, PermissionError):
        return "permission denied"
    return exc.strerror or str(exc)


# -- the types of the keys -------------------------------------------------------------------
def _short(value) -> str:
    r = repr(value)
    return r if len(r) <= 80 else r[:77] + "..."


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _Num:
    desc = "a number"

    def check(self, v, where, path):
        if not _is_number(v):
            raise ParameterError(f"{path}: {where} = {_short(v)} is not a number")
        if not math.isfinite(v):
            raise ParameterError(f"{path}: {where} = {v} is not a finite number")


class _Int:
    def __init__(self, lo, hi):
        self.lo, self.hi = lo, hi
        self.desc = f"an integer from {lo} to {hi}"

    def check(self, v, where, path):
        if not (isinstance(v, int) and not isinstance(v, bool) and self.lo <= v <= self.hi):
            raise ParameterError(f"{path}: {where} = {_short(v)} must be {self.desc}")


class _Str:
    desc = "a string"

    def check(self, v, where, path):
        if not isinstance(v, str):
            raise ParameterError(f"{path}: {where} = {_short(v)} must be a string")


class _Text(_Str):
    """A string shown on the terminal: no control characters but tab and newline (no
    terminal escape sequences)."""

    desc = "a string without control characters"

    def check(self, v, where, path):
        super().check(v, where, path)
        if any((ord(c) < 32 and c not in "\t\n") or ord(c) == 127 for c in v):
            raise ParameterError(f"{path}: {where} = {_short(v)} contains control characters")


class _Name(_Str):
    """The scenario's name: it becomes a directory name (``results/NAME``)."""

    desc = "a name of letters, digits, '.', '_' and '-' (at most 64, not starting with '.')"

    def check(self, v, where, path):
        super().check(v, where, path)
        if not re.fullmatch(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,63}", v):
            raise ParameterError(f"{path}: {where} = {_short(v)} must be {self.desc}",
                                 hint="it names the default output directory results/NAME")


class _Choice:
    def __init__(self, *choices):
        self.choices = choices
        self.desc = "one of " + ", ".join(map(repr, choices))

    def check(self, v, where, path):
        if v not in self.choices or not isinstance(v, str):
            raise ParameterError(f"{path}: {where} = {_short(v)} must be {self.desc}")


class _Expr:
    desc = "an expression (a string such as \"-a0*sin(q)\") or a number"

    def check(self, v, where, path):
        if isinstance(v, str):
            return
        if _is_number(v) and math.isfinite(v):
            return
        raise ParameterError(f"{path}: malformed entry {where} = {_short(v)}: expected {self.desc}")


class _List:
    def __init__(self, item, lo=0, hi=MAX_ENTRIES):
        self.item, self.lo, self.hi = item, lo, hi
        self.desc = f"a list of {hi if lo == hi else f'{lo} to {hi}'} entries, each {item.desc}"

    def check(self, v, where, path):
        if not isinstance(v, list) or not self.lo <= len(v) <= self.hi:
            raise ParameterError(f"{path}: malformed entry {where} = {_short(v)}: "
                                 f"expected {self.desc}")
        for i, x in enumerate(v):
            try:
                self.item.check(x, f"{where}[{i}]", path)
            except _BadName:
                raise
            except ParameterError:
                raise ParameterError(f"{path}: malformed entry {where} = {_short(v)}: expected "
                                     f"{self.desc} (entry {i + 1} is {_short(x)})") from None


class _Ident(_Str):
    """A name a scenario file declares (a state, an input): an ASCII identifier."""

    desc = "a name of ASCII letters, digits and _"

    def check(self, v, where, path):
        super().check(v, where, path)
        _check_identifier(v, where, path)


class _BadName(ParameterError):
    """A declared name that is not an ASCII identifier: reported as it is, not folded into
    a "malformed entry" of the list or table holding it (the message names both
    spellings)."""


def _check_identifier(name, where, path):
    from adaptctl.symbolic.safe_parse import identifier_problem

    why = identifier_problem(name)
    if why is not None:
        raise _BadName(f"{path}: {where}: the name {why}",
                             hint="names are ASCII letters, digits and _, e.g. theta_1")


class _Map:
    """A table of names to values of one kind. The names are ASCII identifiers (a name in
    another spelling would be read by Python as its NFKC form, another name); what they
    must match is checked where they are used."""

    def __init__(self, item, lo=0, hi=MAX_ENTRIES):
        self.item, self.lo, self.hi = item, lo, hi
        self.desc = f"a table of names to {item.desc}"

    def check(self, v, where, path):
        if not isinstance(v, dict) or not self.lo <= len(v) <= self.hi:
            size = f"at least {self.lo} and " if self.lo else ""
            raise ParameterError(f"{path}: malformed entry {where} = {_short(v)}: expected "
                                 f"{self.desc} ({size}at most {self.hi} entries)")
        for k, x in v.items():
            _check_identifier(k, f"{where} key", path)
            self.item.check(x, f"{where}.{k}", path)


class _Table:
    """A table with fixed keys, each of its own kind; other keys are refused."""

    def __init__(self, keys: dict):
        self.keys = keys
        self.desc = "a table"

    def check(self, v, where, path):
        if not isinstance(v, dict):
            raise ParameterError(f"{path}: {where or 'the document'} = {_short(v)} must be a "
                                 "table (a [section] or { key = value, ... })")
        unknown = sorted(set(v) - set(self.keys))
        if unknown:
            raise ParameterError(f"{path}: {where or 'the document'}: unknown key(s) "
                                 f"{', '.join(map(repr, unknown))}",
                                 hint="valid keys: " + ", ".join(self.keys))
        for k, x in v.items():
            self.keys[k].check(x, f"{where}.{k}", path)


class _AnyOf:
    def __init__(self, *kinds):
        self.kinds = kinds
        self.desc = " or ".join(k.desc for k in kinds)

    def check(self, v, where, path):
        for kind in self.kinds:
            try:
                kind.check(v, where, path)
                return
            except _BadName:
                raise
            except ParameterError:
                continue
        if not isinstance(v, (list, dict)):
            for kind in self.kinds:
                if isinstance(kind, _Num):
                    kind.check(v, where, path)  # "is not a number" / "is not finite"
        raise ParameterError(f"{path}: malformed entry {where} = {_short(v)}: expected {self.desc}")


class _Section(_Table):
    """A top-level ``[section]``: its keys are reported as ``[section] key``."""

    def __init__(self, name, keys):
        super().__init__(keys)
        self.name = name

    def check(self, v, where, path):
        if not isinstance(v, dict):
            raise ParameterError(f"{path}: {self.name} = {_short(v)} must be a table "
                                 f"([{self.name}])")
        unknown = sorted(set(v) - set(self.keys))
        if unknown:
            raise ParameterError(f"{path}: [{self.name}] unknown key(s) "
                                 f"{', '.join(map(repr, unknown))}",
                                 hint="valid keys: " + ", ".join(self.keys))
        for k, x in v.items():
            self.keys[k].check(x, f"[{self.name}] {k}", path)


_NUM = _Num()
_NUMS = _List(_NUM)
_NUM_OR_NUMS = _AnyOf(_NUM, _List(_NUM, 1))
_EXPR = _Expr()
_PAIR = _List(_NUM, 2, 2)

class _Omega:
    """``[design] Omega``: a box (a table of unknowns to ``[lo, hi]``) or an ellipsoid
    (``{type = "ellipsoid", center = {..}, E = [[..], ..]}`` or ``semi_axes = {..}``); the
    sizes, symmetry and definiteness are checked where the unknowns are known
    (:mod:`adaptctl.scenarios.from_file`)."""

    _box = _Map(_PAIR, 1)
    _ellipsoid = _Table({"type": _Choice("ellipsoid"), "center": _Map(_NUM, 1),
                         "E": _List(_List(_NUM, 1), 1), "semi_axes": _Map(_NUM, 1)})
    desc = ("a table of unknowns to [lo, hi], or {type = \"ellipsoid\", center = {...}, "
            "E = [[...], ...]} (or semi_axes = {...})")

    def check(self, v, where, path):
        if isinstance(v, dict) and "type" in v:
            self._ellipsoid.check(v, where, path)
        else:
            self._box.check(v, where, path)


_COMMAND = _Table({"type": _Choice("sine", "multisine", "steps"), "amplitude": _NUM,
                   "frequency": _NUM, "amplitudes": _List(_NUM, 1),
                   "frequencies": _List(_NUM, 1), "steps": _Text()})

#: the sections and the kind of each key
SCHEMA: dict[str, object] = {
    "name": _Name(), "summary": _Text(), "citation": _Text(),
    "model": _Section("model", {
        "n": _Int(1, MAX_ORDER), "m": _Int(0, MAX_ORDER - 1), "f0": _EXPR,
        "f": _Map(_EXPR, 1), "g0": _EXPR, "g": _Map(_EXPR), "params": _Map(_NUM),
        "description": _Text()}),
    "plant": _Section("plant", {
        "states": _List(_Ident(), 1), "rhs": _AnyOf(_Map(_EXPR, 1), _List(_EXPR, 1)),
        "output": _EXPR, "params": _Map(_NUM), "theta": _Map(_EXPR, 1), "x0": _NUMS,
        "input": _Ident()}),
    "design": _Section("design", {
        "K": _List(_NUM, 1), "K_poly": _List(_NUM, 1), "Q": _List(_List(_NUM, 1), 1),
        "Omega": _Omega(), "delta": _NUM_OR_NUMS, "gamma": _NUM_OR_NUMS,
        "E0": _NUMS, "c1": _NUM, "c4": _NUM, "Z0": _NUMS, "z0": _NUMS, "yr_bounds": _NUMS,
        "saturation": _AnyOf(_Choice("computed"), _Map(_NUM, 1))}),
    "observer": _Section("observer", {"alpha": _NUM_OR_NUMS, "eps": _NUM,
                                      "type": _Choice("standard", "extended",
                                                      "extended-rejection", "saturated",
                                                      "switched", "low-power",
                                                      "low-power-peaking-free", "cascade")}),
    "reference": _Section("reference", {
        "type": _Choice("sinusoid", "multisine", "model"), "amplitude": _NUM,
        "frequency": _NUM, "phase": _NUM, "offset": _NUM, "amplitudes": _List(_NUM, 1),
        "frequencies": _List(_NUM, 1), "phases": _NUMS, "den": _List(_NUM, 1), "gain": _NUM,
        "command": _COMMAND}),
    "simulation": _Section("simulation", {
        "T": _NUM, "dt_save": _NUM, "h": _NUM, "rtol": _NUM, "atol": _NUM, "Ts": _NUM,
        "locate_switches": _NUM, "discrete_law": _NUM,
        "method": _Choice("rodas4", "rodas5p", "dopri5", "rk4"),
        "theta_hat0": _NUMS}),
    "disturbance": _Section("disturbance", {"bound": _NUM, "frequency": _NUM,
                                            "direction": _NUMS}),
    # the sliding observer-controller on an affine model (docs/sliding.md)
    "affine": _Section("affine", {
        "states": _List(_Ident(), 1, MAX_ORDER), "f": _AnyOf(_Map(_EXPR, 1), _List(_EXPR, 1)),
        "g": _AnyOf(_Map(_EXPR, 1), _List(_EXPR, 1)), "h": _EXPR, "params": _Map(_NUM),
        "nominal": _Map(_NUM), "x0": _NUMS, "z0": _NUMS, "region": _Map(_PAIR, 1),
        "newton_start": _NUMS, "description": _Text()}),
    "sliding": _Section("sliding", {
        "b": _List(_NUM, 1), "sigma": _NUM, "theta": _NUM, "theta_1": _NUM, "k_o": _NUM,
        "lam_o": _NUM, "vartheta_o": _NUM,
        "observer_mode": _Choice("adaptive", "constant", "relay", "adaptive-relay"),
        "xi": _NUMS, "phi": _NUM, "k_c": _NUM, "eta0": _NUM, "lam_c": _NUM,
        "vartheta_c": _NUM, "u_max": _NUM, "noise_std": _NUM, "noise_rate": _NUM,
        "seed": _Int(0, 2**31 - 1)}),
    # an actuator fault and the observer's fault estimate, in an [affine] file only
    # (the sliding observer with the fault parameter, docs/sliding.md)
    "fault": _Section("fault", {
        "schedule": _Str(), "gamma_pi": _NUM, "box": _PAIR, "delta_pi": _NUM,
        "detect_threshold": _NUM, "detect_arm": _NUM}),
    # approximation-based control of a plant in normal form (docs/scenario-files.md)
    "approximation": _Section("approximation", {
        "design": _Choice("farrell-polycarpou", "seshagiri-khalil"),
        "states": _List(_Ident(), 1, MAX_ORDER), "n": _Int(1, MAX_ORDER), "F": _EXPR,
        "G": _EXPR, "params": _Map(_NUM), "nominal": _Map(_NUM), "F0": _EXPR, "G0": _EXPR,
        "description": _Text(), "approximator": _Str(), "N": _Int(2, 5000), "pole": _NUM,
        "x0": _List(_NUM, 1, MAX_ORDER), "E0": _List(_NUM, 1, MAX_ORDER), "c_factor": _NUM,
        "g_range": _PAIR, "eps": _NUM, "gamma": _NUM, "gamma_g": _NUM, "b": _NUM,
        "auto_eps": _Int(0, 1), "g_share": _NUM, "split": _NUM}),
}

#: sections of a Khalil-design file and of a sliding (affine) file
KHALIL_SECTIONS = ("model", "plant", "design", "observer")
AFFINE_SECTIONS = ("affine", "sliding", "fault")
#: the sections an [approximation] file may have
APPROXIMATION_SECTIONS = ("approximation", "reference", "simulation")


def check_document(doc: dict, path: Path) -> None:
    """Check the sections, the keys and the type of every value of a scenario document.

    Raises
    ------
    ParameterError
        Naming the file, the section and the key, and what was expected.
    """
    unknown = sorted(set(doc) - set(SCHEMA))
    if unknown:
        raise ParameterError(f"{path}: unknown section(s) {unknown}",
                             hint="valid: " + ", ".join(sorted(SCHEMA)))
    for key, value in doc.items():
        kind = SCHEMA[key]
        kind.check(value, f"[{key}]" if isinstance(kind, _Section) else key, path)
    if "approximation" in doc:
        mixed = [sec for sec in doc if isinstance(SCHEMA[sec], _Section)
                 and sec not in APPROXIMATION_SECTIONS]
        if mixed:
            raise ParameterError(f"{path}: an [approximation] file cannot also have "
                                 f"{['[' + m + ']' for m in mixed]}",
                                 hint="write one scenario file per design")
        return
    if "affine" in doc or "sliding" in doc:
        mixed = [sec for sec in KHALIL_SECTIONS + ("disturbance",) if sec in doc]
        if mixed:
            raise ParameterError(f"{path}: an [affine] (sliding observer-controller) file "
                                 f"cannot also have {['[' + m + ']' for m in mixed]}",
                                 hint="write one scenario file per design")
        if "affine" not in doc:
            raise ParameterError(f"{path}: missing section [affine]",
                                 hint="compare with examples/flexjoint_sliding.toml")
        return
    if "fault" in doc:
        raise ParameterError(f"{path}: [fault] belongs to an [affine] (sliding "
                             "observer-controller) file",
                             hint="compare with examples/pendulum_fault.toml")
    for sec in KHALIL_SECTIONS:
        if sec not in doc:
            raise ParameterError(f"{path}: missing section [{sec}]",
                                 hint="compare with examples/pendulum.toml")
