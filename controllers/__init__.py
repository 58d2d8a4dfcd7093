"""Classical controllers of the ball-and-beam as Stable-Baselines3-style policies."""

from .base import Controller
from .dsc import DSC, InfeasibleArcsineError
from .lqr import LQR
from .nmpc import NMPC
from .smc import SMC
from .tsfadsc import TSFADSC

__all__ = [
    "CONTROLLERS",
    "DSC",
    "LQR",
    "NMPC",
    "SMC",
    "TSFADSC",
    "Controller",
    "InfeasibleArcsineError",
]

#: The classical controllers by their command-line names (``nmpc`` needs the ``mpc`` extra).
CONTROLLERS: dict[str, type[Controller]] = {
    "dsc": DSC, "tsfadsc": TSFADSC, "smc": SMC, "lqr": LQR, "nmpc": NMPC,
}  # fmt: skip
