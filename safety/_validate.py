"""Input validation shared by the public constructors (SPEC §11)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import InvalidInputError


def real(field: str, value: Any, *, positive: bool = False, nonnegative: bool = False) -> float:
    """Return ``value`` as a finite float, or raise naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidInputError(field, value, "a finite real number")
    x = float(value)
    if not math.isfinite(x):
        raise InvalidInputError(field, value, "a finite real number")
    if positive and not x > 0.0:
        raise InvalidInputError(field, value, "a finite number > 0")
    if nonnegative and not x >= 0.0:
        raise InvalidInputError(field, value, "a finite number >= 0")
    return x


def integer(field: str, value: Any, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidInputError(field, value, f"an integer >= {minimum}")
    if int(value) < minimum:
        raise InvalidInputError(field, value, f"an integer >= {minimum}")
    return int(value)


def array(field: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """Return a read-only float64 copy of ``value`` with the given shape.

    ``None`` in ``shape`` accepts any length along that axis (at least one).
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == len(shape) and value.size:
        # the hot path (arrays from our own code): one copy, one finiteness test
        if all(s is None or s == n for s, n in zip(shape, value.shape)):
            a = value.copy()
            if not np.isfinite(a).all():
                raise InvalidInputError(field, value, "an array of finite numbers (no NaN or inf)")
            a.setflags(write=False)
            return a
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(field, value, f"an array of real numbers of shape {_shape_text(shape)}") from None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)) or a.size == 0:
        raise InvalidInputError(field, value, f"an array of shape {_shape_text(shape)} (got shape {a.shape})")
    if not np.all(np.isfinite(a)):
        raise InvalidInputError(field, value, "an array of finite numbers (no NaN or inf)")
    a.setflags(write=False)
    return a


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
