"""Collision-avoidance schemes behind one interface (SPEC §7, paper §II):
``scheme.decide(state, goal, world) -> Decision``."""

from .base import Decision, Scheme, candidate_controls, objective, preferred_velocity
from .ics_avoid import ICSAvoid
from .nlvo import NLVO
from .tvdw import TVDW

__all__ = ["Scheme", "Decision", "TVDW", "NLVO", "ICSAvoid", "candidate_controls", "objective",
           "preferred_velocity", "SCHEMES"]

#: name -> class, for the benchmark's --schemes option
SCHEMES = {"TVDW": TVDW, "NLVO": NLVO, "ICS-AVOID": ICSAvoid}
