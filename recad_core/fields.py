"""Typed reads of parsed JSON that name the field: a malformed file's error says which value
was wrong and where (`entities.F1.transform.z_axis.x: expected a number, got 'abc'`), so an
importer can skip the file with that reason instead of tripping over it later."""

from __future__ import annotations

import math
from collections.abc import Iterator

from .errors import FieldError


def finite_float(value) -> float | None:
    """`value` as a finite float, or None when it is not one (text and true/false are not
    numbers here; an integer too large for a float is not one either)."""
    if isinstance(value, (str, bytes, bool)):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        return None
    return number if math.isfinite(number) else None


def finite_floats(value, count: int) -> tuple[float, ...] | None:
    """`value` as exactly `count` finite floats, or None when it is not that."""
    if type(value) in (list, tuple) and len(value) == count and all(
            type(v) is float and math.isfinite(v) for v in value):
        return tuple(value)  # what parsed JSON mostly holds, checked without the general path
    if isinstance(value, (str, bytes, dict)):
        return None
    try:
        numbers = tuple(map(finite_float, value))
    except TypeError:  # not iterable
        return None
    return numbers if len(numbers) == count and None not in numbers else None


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _kind(value) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "true/false",
            type(None): "null"}.get(type(value), "a number" if isinstance(value, (int, float)) else type(value).__name__)


class Field:
    """One value of a parsed JSON document and its path from the root."""

    def __init__(self, value, path: str = "") -> None:
        self.value = value
        self.path = path

    def _child(self, key) -> str:
        return f"{self.path}[{key}]" if isinstance(key, int) else f"{self.path}.{key}" if self.path else str(key)

    def error(self, message: str) -> FieldError:
        return FieldError(f"{self.path or 'the file'}: {message}")

    def _expect(self, kind: type | tuple[type, ...], name: str):
        if not isinstance(self.value, kind) or isinstance(self.value, bool) and kind is not bool:
            raise self.error(f"expected {name}, got {_kind(self.value)} {_shown(self.value)}")
        return self.value

    def __getitem__(self, key: str) -> "Field":
        """A required member of this object."""
        obj = self._expect(dict, "an object")
        if key not in obj:
            raise self.error(f"missing {key!r}")
        return Field(obj[key], self._child(key))

    def get(self, key: str, default=None) -> "Field":
        """An optional member (the default, at its own path, when absent)."""
        return Field(self._expect(dict, "an object").get(key, default), self._child(key))

    def __iter__(self) -> Iterator["Field"]:
        """The elements of this list."""
        return (Field(v, self._child(i)) for i, v in enumerate(self._expect(list, "a list")))

    def text(self) -> str:
        return self._expect(str, "a string")

    def flag(self) -> bool:
        return self._expect(bool, "true or false")

    def number(self) -> float:
        """A finite number (an integer too large for a float is not one)."""
        number = finite_float(self._expect((int, float), "a number"))
        if number is None:
            raise self.error(f"expected a finite number, got {_shown(self.value)}")
        return number
