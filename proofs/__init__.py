"""Proof objects and their independent checker (docs/contract.md §8).

* :class:`ReferenceChecker`: the slow, obviously correct meaning of an ICS verdict.
* :func:`check_certificate`: re-derives every claim of a :class:`safety.Certificate`
  from the robot, state, control and world model alone.
* ``THEOREMS.md``: the statements, their proofs and the test exercising each.
"""

try:
    from safety.checker import ICSChecker as _ICSChecker  # noqa: F401  (ics-safety's own core)
except ImportError as _e:  # pragma: no cover - depends on the environment
    import safety as _s
    raise ImportError(f"the package 'safety' found at {getattr(_s, '__file__', '?')} is not ics-safety's core "
                      "(the unrelated PyPI package 'safety' uses the same name): install ics-safety in its own "
                      "virtual environment (README, 'a note on package names')") from _e


from .certificates import CertificateRejected, check_certificate
from .reference import ReferenceChecker

__all__ = ["ReferenceChecker", "check_certificate", "CertificateRejected"]
