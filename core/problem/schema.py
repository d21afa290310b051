"""Declarative config schemas: one :class:`Param` per key, validated with messages that name the key.

Written by hand because the card's dependency list has no schema library, and what is needed is
small: types, ranges, choices, defaults and "did you mean" for misspelt keys.
"""

from __future__ import annotations

import difflib
import math
import unicodedata
from collections.abc import Callable, Mapping
from typing import Any

import attrs

from ..errors import ConfigError

_REQUIRED = object()


def _type_name(kind: Any) -> str:
    if isinstance(kind, tuple):
        return " or ".join(dict.fromkeys(_type_name(k) for k in kind))
    return {float: "a number", int: "an integer", str: "a string", bool: "true/false",
            list: "an array", tuple: "an array", dict: "a table", type(None): "left out"
            }.get(kind, getattr(kind, "__name__", str(kind)))


def shown(value: Any, width: int = 120) -> str:
    """``repr(value)``, cut to about ``width`` characters (a message quotes a long array by its
    head and length).

    >>> shown(list(range(100)), width=20)
    '[0, 1, 2, 3, 4, 5, ... (100 items)'
    >>> shown("a" * 300, width=5)
    "'aaaaa' ... (300 characters)"
    """
    text = repr(value)
    if len(text) <= width:
        return text
    if isinstance(value, str):
        return repr(value[:width]) + f" ... ({len(value)} characters)"
    count = f" ({len(value)} items)" if isinstance(value, (list, tuple, Mapping)) else ""
    return text[:width].rsplit(" ", 1)[0] + " ..." + count


def first_non_finite(value: Any) -> float | None:
    """The first infinite or NaN number in a value (searched through arrays and a table), or
    ``None`` when every number is finite.  The tables of an array of tables are not searched:
    their own schema checks them, and names their keys.

    >>> first_non_finite([[0.0, 1.0], [2.0, float("inf")]])
    inf
    >>> first_non_finite({"box": [[0.0, 0.0], [1.0, float("nan")]]})
    nan
    >>> first_non_finite([{"at": [float("nan"), 2.0]}]) is None
    True
    """
    pending = list(value.values()) if isinstance(value, Mapping) else [value]
    while pending:
        item = pending.pop()
        if isinstance(item, float) and not math.isfinite(item):
            return item
        if isinstance(item, (list, tuple)):
            pending.extend(v for v in item if not isinstance(v, Mapping))
        elif isinstance(item, Mapping) and item is not value:
            pending.extend(item.values())
    return None


def first_control_character(value: Any) -> str | None:
    r"""The first control character (NUL, escape, ... : Unicode category Cc) in a string or in
    the strings of an array, or ``None``.  Names are printed and stored as given: a NUL would
    be cut by netCDF and an escape sequence would drive the terminal.

    >>> first_control_character("tip\x1b[31m")
    '\x1b'
    >>> first_control_character(["x", "y"]) is None
    True
    """
    pending = [value]
    while pending:
        item = pending.pop()
        if isinstance(item, str):
            for char in item:
                if unicodedata.category(char) == "Cc":
                    return char
        elif isinstance(item, (list, tuple)):
            pending.extend(item)
    return None


def _bound(limit: float) -> str:
    """A range's limit in a message: as written for ordinary sizes, ``1e+14`` for large ones."""
    return f"{limit:g}" if abs(limit) >= 1e5 else str(limit)


@attrs.frozen
class Param:
    """One config key.

    ``kind`` is the Python type (``float`` accepts integers); ``check`` returns an error message or
    ``None``.  ``allow_callable`` lets the Python API pass a function where a config file holds data.
    """

    name: str
    kind: Any
    default: Any = _REQUIRED
    doc: str = ""
    choices: tuple | None = None
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    check: Callable[[Any], str | None] | None = None
    allow_callable: bool = False

    @property
    def required(self) -> bool:
        return self.default is _REQUIRED

    def validate(self, value: Any, where: str) -> Any:
        key = f"{where}.{self.name}" if where else self.name
        if self.allow_callable and callable(value):
            return value
        kinds = self.kind if isinstance(self.kind, tuple) else (self.kind,)
        ok = False
        for kind in kinds:
            if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
                value, ok = float(value), True
                break
            if kind is int and isinstance(value, int) and not isinstance(value, bool):
                ok = True
                break
            if kind not in (float, int) and isinstance(value, kind):
                ok = True
                break
        if not ok:
            raise ConfigError(f"{key} must be {_type_name(self.kind)}, got {shown(value)}")
        bad = first_non_finite(value)
        if bad is not None:
            raise ConfigError(f"{key} must be a finite number, got {shown(value)}; give a "
                              f"finite value" if isinstance(value, float) else
                              f"{key} must hold finite numbers only, got {shown(value)} (holding "
                              f"{bad}); give finite values")
        char = first_control_character(value)
        if char is not None:
            raise ConfigError(f"{key} must not hold control characters, got {shown(value)} "
                              f"(holding {char!r}); use printable characters only")
        if self.choices is not None and value not in self.choices:
            near = difflib.get_close_matches(str(value), [str(c) for c in self.choices], n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise ConfigError(f"{key} must be one of {', '.join(map(repr, self.choices))}, "
                              f"got {shown(value)}{hint}")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if self.minimum is not None:
                if self.exclusive_minimum and not value > self.minimum:
                    raise ConfigError(f"{key} must be > {_bound(self.minimum)}, got {value}")
                if not self.exclusive_minimum and not value >= self.minimum:
                    raise ConfigError(f"{key} must be >= {_bound(self.minimum)}, got {value}")
            if self.maximum is not None and not value <= self.maximum:
                raise ConfigError(f"{key} must be <= {_bound(self.maximum)}, got {value}")
        if self.check is not None:
            message = self.check(value)
            if message:
                raise ConfigError(f"{key} {message}, got {shown(value)}")
        return value


@attrs.frozen
class Schema:
    """An ordered set of :class:`Param` describing one config table."""

    params: tuple[Param, ...] = ()

    def names(self) -> list[str]:
        return [p.name for p in self.params]

    def validate(self, table: Mapping[str, Any], where: str = "",
                 ignore: tuple[str, ...] = ()) -> dict[str, Any]:
        """Return the table with defaults filled in; raise :class:`ConfigError` on any fault."""
        if not isinstance(table, Mapping):
            raise ConfigError(f"[{where}] must be a table, got {shown(table)}")
        known = {p.name: p for p in self.params}
        for key in table:
            if key not in known and key not in ignore:
                raise ConfigError(unknown_key_message(str(key), list(known) + list(ignore),
                                                      where))
        resolved: dict[str, Any] = {}
        for param in self.params:
            if param.name in table:
                resolved[param.name] = param.validate(table[param.name], where)
            elif param.required:
                key = f"{where}.{param.name}" if where else param.name
                raise ConfigError(f"{key} is required ({param.doc})" if param.doc
                                  else f"{key} is required")
            else:
                resolved[param.name] = param.default
        for key in ignore:
            if key in table:
                resolved[key] = table[key]
        return resolved

    def describe(self) -> list[tuple[str, str, Any, str]]:
        return [(p.name, _type_name(p.kind), None if p.required else p.default, p.doc)
                for p in self.params]


def unknown_key_message(key: str, known: list[str], where: str) -> str:
    near = difflib.get_close_matches(key, known, n=1, cutoff=0.5)
    place = f"[{where}]" if where else "the config"
    hint = f"; did you mean {near[0]!r}?" if near else ""
    return (f"unknown key {shown(key, 60)} in {place}{hint} "
            f"(valid keys: {', '.join(sorted(known)) or 'none'})")
