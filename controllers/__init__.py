"""Classical controllers of the ball-and-beam as Stable-Baselines3-style policies."""

from .base import Controller, Policy
from .dsc import DSC, InfeasibleArcsineError
from .lqr import LQR
from .smc import SMC
from .tsfadsc import TSFADSC

__all__ = [
    "CONTROLLERS",
    "DSC",
    "LQR",
    "SMC",
    "TSFADSC",
    "Controller",
    "InfeasibleArcsineError",
    "Policy",
]

#: The classical controllers by their command-line names.
CONTROLLERS: dict[str, type[Controller]] = {"dsc": DSC, "tsfadsc": TSFADSC, "smc": SMC, "lqr": LQR}
