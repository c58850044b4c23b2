"""Proof objects and their independent checker (SPEC §8).

* :class:`ReferenceChecker`: the slow, obviously correct meaning of an ICS verdict.
* :func:`check_certificate`: re-derives every claim of a :class:`safety.Certificate`
  from the robot, state, control and world model alone.
* ``THEOREMS.md``: the statements, their proofs and the test exercising each.
"""

from .certificates import CertificateRejected, check_certificate
from .reference import ReferenceChecker

__all__ = ["ReferenceChecker", "check_certificate", "CertificateRejected"]
