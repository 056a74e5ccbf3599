"""The field checks of problem files: :class:`ProblemError` (one line: file, field, what, value),
the primitive readers of one field (:class:`FieldReader`: tables with their allowed keys, finite
numbers, integers, strings, vectors, points) and the read-only arrays the problem's dataclasses
hold (:func:`frozen_array`, :class:`ArrayEq`). Used by every section's reader
(:mod:`growpath.problem.robot`, :mod:`~growpath.problem.obstacles`, :mod:`~growpath.problem.format`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["ProblemError", "FieldReader", "ArrayEq", "frozen_array", "is_number", "is_integer", "is_list", "as_list"]


# --------------------------------------------------------------------------------------------
# Errors


class ProblemError(ValueError):
    """An invalid problem: ``"{file}: {field}: {what} (got {value!r})"``, always one line."""

    def __init__(self, file: str, field: str, what: str, value: Any = None):
        self.file = str(file)
        self.field = str(field)
        self.what = one_line(str(what))
        self.value = value
        super().__init__(f"{self.file}: {self.field}: {self.what} (got {one_line(repr(value))})")


def one_line(text: str) -> str:
    return " ".join(text.split())


# --------------------------------------------------------------------------------------------
# Read-only arrays, compared by value


def frozen_array(values: Any, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    arr = np.array(values, dtype=np.float64)
    if shape is not None:
        assert arr.ndim == len(shape) and all(
            s is None or s == n for s, n in zip(shape, arr.shape)
        ), (arr.shape, shape)
    arr.setflags(write=False)
    return arr


def same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.shape == b.shape
            and bool(np.array_equal(a, b))
        )
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return dataclass_eq(a, b)
    return type(a) is type(b) and a == b


def dataclass_eq(a: Any, b: Any) -> bool:
    if type(a) is not type(b):
        return False
    return all(
        same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
    )


class ArrayEq:
    """Field-wise equality that compares numpy arrays by value (dataclass eq cannot)."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return dataclass_eq(self, other)

    __hash__ = None  # type: ignore[assignment]


# --------------------------------------------------------------------------------------------
# Field checks


def is_number(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(
        x, (bool, np.bool_)
    )


def is_integer(x: Any) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


def is_list(x: Any) -> bool:
    return isinstance(x, (list, tuple, np.ndarray))


def as_list(x: Any) -> list:
    return x.tolist() if isinstance(x, np.ndarray) else list(x)


class FieldReader:
    """The checks of single fields of one problem file: each returns the value or raises a
    :class:`ProblemError` naming ``file``, the field and the value. The sections' readers use it."""

    def __init__(self, file: str):
        self.file = file

    # ---- primitives ----------------------------------------------------------------------

    def fail(self, field: str, what: str, value: Any = None) -> ProblemError:
        return ProblemError(self.file, field, what, value)

    def table(self, value: Any, field: str, allowed: Sequence[str], required: Sequence[str] = ()):
        where = f"in [{field}]" if field else "at the top level"
        if not isinstance(value, Mapping):
            raise self.fail(field or "<document>", "must be a table", value)
        for key in value:
            if key not in allowed:
                name = f"{field}.{key}" if field else str(key)
                raise self.fail(
                    name,
                    f"unknown key {key!r} {where} (allowed: {', '.join(allowed)})",
                    value[key],
                )
        for key in required:
            if key not in value:
                name = f"{field}.{key}" if field else key
                raise self.fail(name, f"required key {key!r} is missing {where}", None)
        return value

    def number(self, value: Any, field: str) -> float:
        if not is_number(value):
            raise self.fail(field, "must be a number", value)
        try:
            x = float(value)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            raise self.fail(field, "must be a finite number (nan and inf are not allowed)", value)
        return x

    def positive(self, value: Any, field: str) -> float:
        x = self.number(value, field)
        if x <= 0.0:
            raise self.fail(field, "must be a positive number", value)
        return x

    def nonnegative(self, value: Any, field: str) -> float:
        x = self.number(value, field)
        if x < 0.0:
            raise self.fail(field, "must be a non-negative number", value)
        return x

    def integer(self, value: Any, field: str, minimum: int, why: str = "") -> int:
        why = f" ({why})" if why else ""
        if not is_integer(value):
            raise self.fail(field, f"must be an integer >= {minimum}{why}", value)
        if value < minimum:
            raise self.fail(field, f"must be an integer >= {minimum}{why}", value)
        return int(value)

    def string(self, value: Any, field: str) -> str:
        if not isinstance(value, str):
            raise self.fail(field, "must be a string", value)
        if not value.strip():
            raise self.fail(field, "must be a non-empty string", value)
        return value

    def array(self, value: Any, field: str, what: str = "a list") -> list:
        if not is_list(value):
            raise self.fail(field, f"must be {what}", value)
        return as_list(value)

    def vector(self, value: Any, field: str, n: int, what: str, check=None) -> np.ndarray:
        """A list of n finite numbers; ``what`` says what the entries are (for the length error)."""
        items = self.array(value, field, f"a list of {n} numbers ({what})")
        if len(items) != n:
            raise self.fail(field, f"must have {n} entries ({what}), not {len(items)}", value)
        check = check or self.number
        return frozen_array([check(x, f"{field}[{i}]") for i, x in enumerate(items)])

    def point(self, value: Any, field: str) -> np.ndarray:
        return self.vector(value, field, 3, "x, y, z")

    def points(self, value: Any, field: str, minimum: int, what: str) -> np.ndarray:
        items = self.array(value, field, f"a list of [x, y, z] points ({what})")
        if len(items) < minimum:
            noun = "point" if minimum == 1 else "points"
            raise self.fail(field, f"must have at least {minimum} {noun} ({what}), not {len(items)}", value)
        return frozen_array([self.point(p, f"{field}[{i}]") for i, p in enumerate(items)])

    def boolean(self, value: Any, field: str) -> bool:
        if not isinstance(value, (bool, np.bool_)):
            raise self.fail(field, "must be a boolean (true or false)", value)
        return bool(value)
