"""Kernel arguments typed as numba types them, cheaply: which built entry a call takes.

`describe` gives a value's numba type as plain data (`numba.typeof`'s rules, checked against
it in a test); `as_json` / `from_json` carry it through the manifest; `fast_check` makes, for
one description, a predicate a call's arguments are tested with before describing them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

_SCALARS: dict[type, tuple] = {
    float: ("float64",),
    np.float64: ("float64",),
    bool: ("bool",),
    np.bool_: ("bool",),
    int: ("int64",),
    np.int64: ("int64",),
    type(None): ("none",),
}
_named: dict[int, tuple[object, tuple]] = {}  # id -> (named tuple, its description)


def describe(value: object) -> tuple:
    """A value's type as numba types it (`numba.typeof`), as plain data: arrays by dtype,
    dimensions, layout and writability; scalars; tuples element by element; named tuples
    also by their class. Called on every argument of every call: kept cheap."""
    t = type(value)
    if t is np.ndarray:
        flags = value.flags  # type: ignore[attr-defined]
        layout = "C" if flags.c_contiguous else "F" if flags.f_contiguous else "A"
        # the dtype object, not its name: dtype.name costs microseconds
        return ("array", value.dtype, value.ndim, layout, flags.writeable)  # type: ignore[attr-defined]
    scalar = _SCALARS.get(t)
    if scalar is not None:
        return scalar
    if t is tuple:
        return ("tuple", *map(describe, value))  # type: ignore[call-overload]
    if isinstance(value, tuple) and hasattr(t, "_fields"):
        # the parameter tuples are built once and passed every tick: described once (the
        # entry holds the tuple, so its id is not reused meanwhile)
        cached = _named.get(id(value))
        if cached is None or cached[0] is not value:
            if len(_named) > 512:
                _named.clear()
            name = f"{t.__module__}:{t.__qualname__}"
            cached = _named[id(value)] = (value, ("namedtuple", name, *map(describe, value)))
        return cached[1]
    if isinstance(value, np.generic):
        return (value.dtype.name,)
    return ("python", t.__qualname__)  # never built ahead of time


def from_json(value: object) -> object:
    """JSON's form (`as_json`) back to the tuples `describe` gives."""
    if isinstance(value, list):
        if value and value[0] == "array":
            return ("array", np.dtype(value[1]), *value[2:])
        return tuple(from_json(v) for v in value)
    return value


def as_json(desc: tuple) -> list:
    """A `describe` tuple as JSON-ready lists (dtypes by name)."""
    if desc[0] == "array":
        return ["array", np.dtype(desc[1]).name, *desc[2:]]
    return [as_json(d) if isinstance(d, tuple) else d for d in desc]


# numpy's flags bits (ndarray.flags.num): C-contiguous, Fortran-contiguous, writeable
_C, _F, _W = 0x1, 0x2, 0x400
_LAYOUT_BITS = {"C": (_C, _C), "F": (_C | _F, _F), "A": (_C | _F, 0)}  # (mask, value)


def fast_check(key: tuple) -> Callable[[tuple], bool]:
    """A predicate true exactly of the argument tuples `describe` gives `key` for."""
    names: dict[str, object] = {"_nd": np.ndarray, "_matches": _matches}
    code = "def check(a):\n    return " + _terms("a", ("tuple", *key), names) + "\n"
    exec(code, names)  # one predicate per entry, made once: the per-call test is inline
    return names["check"]  # type: ignore[return-value]


def _terms(expr: str, d: tuple, names: dict) -> str:
    """The inline test that the value of `expr` is described as `d`; plain tuples element by
    element (a tuple made anew each call is checked without being described)."""
    n = len(names)  # a fresh name for each bound value
    if d[0] == "array":
        mask, value = _LAYOUT_BITS[d[3]]
        names[f"d{n}"] = d[1]
        flags = value | (_W if d[4] else 0)
        # a kernel's output array may carry an equal dtype that is not numpy's own
        return (
            f"type(x{n} := {expr}) is _nd and (x{n}.dtype is d{n} or x{n}.dtype == d{n}) "
            f"and x{n}.ndim == {d[2]} and x{n}.flags.num & {mask | _W} == {flags}"
        )
    if d in _SCALARS.values():
        names[f"t{n}"] = frozenset(t for t, s in _SCALARS.items() if s == d)
        return f"type({expr}) in t{n}"
    if d[0] == "tuple":
        names[f"_y{n}"] = None  # reserves the name: its items take the next ones
        items = [_terms(f"y{n}[{i}]", sub, names) for i, sub in enumerate(d[1:])]
        return " and ".join(
            [f"type(y{n} := {expr}) is tuple", f"len(y{n}) == {len(d) - 1}", *items]
        )
    # a named tuple: the parameter tuples recur tick after tick, the same object
    names[f"k{n}"], names[f"s{n}"] = d, [None]
    return f"({expr} is s{n}[0] or _matches(s{n}, {expr}, k{n}))"


def _matches(seen: list, value: object, desc: tuple) -> bool:
    """`value` described as `desc`; if so it is kept in `seen` (the next call passing the very
    same tuple is not described again)."""
    if describe(value) == desc:
        seen[0] = value
        return True
    return False
