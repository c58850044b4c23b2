"""The library's exceptions: one base class, :class:`SafetyError` (docs/contract.md §11)."""

from __future__ import annotations

import reprlib

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 8, 8, 8
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = 120, 120, 60

__all__ = ["SafetyError", "InvalidInputError"]


class SafetyError(Exception):
    """Base class of every error this library raises on purpose (docs/contract.md §11): catch it to
    catch them all (:class:`InvalidInputError`, ``proofs.CertificateRejected``)."""


class InvalidInputError(SafetyError, ValueError):
    """A public entry point was given a value it cannot accept.

    The message names the field and the offending value, e.g.
    ``robot.a_max must be a finite number > 0, got -1.0``; the attributes ``field``, ``value`` and
    ``expected`` hold them. Also a :class:`ValueError`.
    """

    def __init__(self, field: str, value: object, expected: str):
        self.field = field
        self.value = value
        self.expected = expected
        if type(value).__module__ == "numpy" and hasattr(value, "item") and getattr(value, "ndim", 1) == 0:
            value = value.item()         # show 1.0, not np.float64(1.0)
        shown = _REPR.repr(value)     # bounded depth and length: a hostile value cannot recurse
        if len(shown) > 200:
            shown = shown[:200] + "..."
        super().__init__(f"{field} must be {expected}, got {shown}")
