"""safety: a verified Inevitable-Collision-State checker and Safe Control Kernel.

Built from explicit braking-maneuver sets (Martinez-Gomez & Fraichard 2009,
§II.C; SPEC.md §3-8), sound over continuous time and to infinity.
"""

from .certify import Certificate, Refusal, certify
from .checker import DEFAULT_MARGIN, DEFAULT_SUBSTEPS, ICSChecker, Verdict
from .errors import InvalidInputError, SafetyError
from .filter import FilterResult, SafetyFilter
from .maneuvers import BrakingManeuvers, ManeuverPlan
from .robot import PointMass
from .world import (LinearPrediction, PeriodicPrediction, Prediction, SampledPrediction, WorldModel, Workspace,
                    prediction_from_dict)

__all__ = [
    "PointMass", "Workspace", "Prediction", "LinearPrediction", "SampledPrediction", "PeriodicPrediction",
    "WorldModel", "prediction_from_dict", "BrakingManeuvers", "ManeuverPlan", "ICSChecker", "Verdict",
    "DEFAULT_MARGIN", "DEFAULT_SUBSTEPS", "certify", "Certificate", "Refusal", "SafetyFilter", "FilterResult", "SafetyError", "InvalidInputError",
]
