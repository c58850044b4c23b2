"""Input validation shared by the public constructors (docs/contract.md §11).

Numbers are taken strictly: a ``bool``, a numeric string or an object that merely
converts to a float is refused, so ``["0", "0", "3", "0"]`` is not a state and
``True`` is not a radius. Magnitudes are bounded by :mod:`safety.limits`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import InvalidInputError

_NUMBER_KINDS = "iuf"   # numpy dtype kinds accepted as real numbers (no bool 'b', no strings, no objects)


def real(field: str, value: Any, *, positive: bool = False, nonnegative: bool = False,
         maximum: float | None = None, minimum: float | None = None) -> float:
    """Return ``value`` as a finite float, or raise naming ``field``; ``maximum`` bounds ``|value|``
    (and ``minimum`` bounds it below)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidInputError(field, value, "a finite real number")
    try:
        x = float(value)
    except OverflowError:
        raise InvalidInputError(field, _short(value), "a finite real number") from None
    if not math.isfinite(x):
        raise InvalidInputError(field, value, "a finite real number")
    if positive and not x > 0.0:
        raise InvalidInputError(field, x, "a finite number > 0")
    if nonnegative and not x >= 0.0:
        raise InvalidInputError(field, x, "a finite number >= 0")
    if minimum is not None and not x >= minimum:
        raise InvalidInputError(field, x, f"a number >= {minimum:g} (the valid range, docs/choices.md \"Limits\")")
    if maximum is not None and not abs(x) <= maximum:
        raise InvalidInputError(field, x, f"a number of magnitude <= {maximum:g} (the valid range, "
                                "docs/choices.md \"Limits\")")
    return x


def integer(field: str, value: Any, *, minimum: int, maximum: int | None = None) -> int:
    """Return ``value`` as an int (a Python or numpy integer, never a bool or a float), in range."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InvalidInputError(field, value, f"an integer >= {minimum}")
    if int(value) < minimum:
        raise InvalidInputError(field, int(value), f"an integer >= {minimum}")
    if maximum is not None and int(value) > maximum:
        raise InvalidInputError(field, _short(int(value)), f"an integer <= {maximum} (the valid range, "
                                "docs/choices.md \"Limits\")")
    return int(value)


def boolean(field: str, value: Any) -> bool:
    """``value`` if it is a bool (``"false"`` is not ``False``)."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidInputError(field, value, "True or False")
    return bool(value)


def _short(value: Any) -> Any:
    text = repr(value)
    return value if len(text) <= 40 else text[:20] + "..." + text[-10:]


def _numeric_leaves(value: Any, depth: int) -> bool:
    """Every leaf of a nested list/tuple of the expected depth is a real number (not a bool)."""
    if depth == 0:
        return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, float, np.integer, np.floating))
    if not isinstance(value, (list, tuple)):
        return False
    return all(_numeric_leaves(v, depth - 1) for v in value)


def array(field: str, value: Any, shape: tuple[int | None, ...], *,
          maximum: float | None = None) -> NDArray[np.float64]:
    """Return a read-only float64 copy of ``value`` with the given shape.

    ``None`` in ``shape`` accepts any length along that axis (at least one). Only real numbers
    are accepted (numpy arrays of an integer or float dtype, or nested lists of ints and floats);
    ``maximum`` bounds every entry's magnitude.
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == len(shape) and value.size:
        # the hot path (arrays from our own code): one copy, one finiteness test
        if all(s is None or s == n for s, n in zip(shape, value.shape)):
            a = value.copy()
            if not np.isfinite(a).all():
                raise InvalidInputError(field, value, "an array of finite numbers (no NaN or inf)")
            if maximum is not None and not np.abs(a).max() <= maximum:
                raise InvalidInputError(field, value, f"an array of numbers of magnitude <= {maximum:g} "
                                        "(the valid range, docs/choices.md \"Limits\")")
            a.setflags(write=False)
            return a
    if isinstance(value, np.ndarray):
        ok = value.dtype.kind in _NUMBER_KINDS
    else:
        ok = _numeric_leaves(value, len(shape))
    if not ok:
        raise InvalidInputError(field, value, f"an array of real numbers of shape {_shape_text(shape)} "
                                "(no strings, booleans or other objects)")
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(field, value, f"an array of real numbers of shape {_shape_text(shape)}") from None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)) or a.size == 0:
        raise InvalidInputError(field, value, f"an array of shape {_shape_text(shape)} (got shape {a.shape})")
    if not np.all(np.isfinite(a)):
        raise InvalidInputError(field, value, "an array of finite numbers (no NaN or inf)")
    if maximum is not None and not np.abs(a).max() <= maximum:
        raise InvalidInputError(field, value, f"an array of numbers of magnitude <= {maximum:g} "
                                "(the valid range, docs/choices.md \"Limits\")")
    a.setflags(write=False)
    return a


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
