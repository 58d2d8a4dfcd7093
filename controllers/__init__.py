"""Classical controllers of the ball-and-beam as Stable-Baselines3-style policies."""

from .base import Controller
from .dsc import DSC, InfeasibleArcsineError
from .tsfadsc import TSFADSC

__all__ = ["DSC", "TSFADSC", "Controller", "InfeasibleArcsineError"]
