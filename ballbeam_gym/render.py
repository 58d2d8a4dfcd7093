"""Drawing of the ball-and-beam with pygame (optional: ``pip install pygame``, extra ``render``).

The beam is drawn about its pivot at the left, the ball on top of it (its radius drawn at least
6 px so that it stays visible), the setpoint as a red triangle under the beam, the stops as grey
bars at the far end's two extreme heights, and the large gear with the lever at the far end.
In ``"human"`` mode a window shows one frame per 1/render_fps s of simulated time, in real time.

Only what drawing needs is started: ``"rgb_array"`` draws on an off-screen ``pygame.Surface`` and
initialises no SDL subsystem at all (no display, no audio), so it runs on headless machines
without a word on stderr; ``"human"`` initialises only the display module. ``pygame.init()``
would also open the audio device and the joysticks, which print ALSA and XDG errors where there
are none. pygame is imported here, on the first render, with its import banner hidden.
"""

from __future__ import annotations

import math
import os
import sys
from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

from .params import Ball, BallBeamParams
from .validation import integer

__all__ = ["BallBeamRenderer"]

_WIDTH, _HEIGHT = 600, 400
_BACKGROUND = (255, 255, 255)
_BEAM = (90, 90, 90)
_BALL = (40, 90, 200)
_TARGET = (220, 40, 40)
_STOP = (160, 160, 160)
_GEAR = (200, 160, 90)


def _init_display(pygame: Any) -> None:
    """Initialise pygame's display module, and nothing else.

    Where no display server can be reached (Linux and the BSDs without ``DISPLAY`` or
    ``WAYLAND_DISPLAY``) and the user has not chosen an SDL video driver, SDL would probe X11 and
    Wayland, print ``XDG_RUNTIME_DIR is invalid`` on the way, and settle on the console (KMS/DRM)
    or off-screen; it is asked for those two directly, which is the same outcome without the
    noise. The choice applies to this initialisation only.
    """
    env = os.environ
    headless = sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")) and not any(
        env.get(key) for key in ("SDL_VIDEODRIVER", "DISPLAY", "WAYLAND_DISPLAY")
    )
    if headless:
        env["SDL_VIDEODRIVER"] = "kmsdrm,offscreen"
    try:
        pygame.display.init()
    finally:
        if headless:
            del env["SDL_VIDEODRIVER"]


class BallBeamRenderer:
    """Renders states of one plant.

    Args:
        params: the plant (beam length, gear radius, stops).
        mode: ``"rgb_array"`` or ``"human"``.
        fps: frames per second of simulated time in ``"human"`` mode.
    """

    def __init__(self, params: BallBeamParams, mode: str, fps: int) -> None:
        # pygame prints a banner on import unless this variable is set (to anything).
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError as err:  # pragma: no cover - depends on the install
            raise DependencyNotInstalled(
                'rendering needs pygame: pip install pygame (or the "render" extra)'
            ) from err
        self._pg = pygame
        self.params = params
        self.mode = mode
        self.fps = integer(fps, "fps", low=1)
        self._scale = 480.0 / params.l  # px per m
        self._pivot = (60.0, 230.0)
        self._last_frame_t = -math.inf
        self._window: Any = None
        self._clock: Any = None
        if mode == "human":
            try:
                _init_display(pygame)
                self._window = pygame.display.set_mode((_WIDTH, _HEIGHT))
            except pygame.error as err:
                raise RuntimeError(
                    f'render_mode="human" needs a display, and SDL found none ({err}); use '
                    'render_mode="rgb_array", or SDL_VIDEODRIVER=dummy for a window nobody sees'
                ) from err
            pygame.display.set_caption("BallBeam-v0")
            self._clock = pygame.time.Clock()
        self._surface = pygame.Surface((_WIDTH, _HEIGHT))

    def _to_px(self, x: float, y: float) -> tuple[int, int]:
        """Metres in the beam's frame (origin at the pivot, y up) to pixels (y down)."""
        return (
            round(self._pivot[0] + x * self._scale),
            round(self._pivot[1] - y * self._scale),
        )

    def render(
        self, state: tuple[float, float, float, float], target: float, ball: Ball, t: float
    ) -> np.ndarray | None:
        """Draw one frame.

        Args:
            state: ``(x1, x2, x3, x4)``.
            target: setpoint y_d (m).
            ball: the ball (for its radius).
            t: simulated time (s), which paces ``"human"`` mode.

        Returns:
            The frame ``(400, 600, 3)`` uint8 in ``"rgb_array"`` mode, else ``None``.
        """
        pygame = self._pg
        if self.mode == "human" and t - self._last_frame_t < 1.0 / self.fps and t > 0.0:
            return None
        self._last_frame_t = t
        p = self.params
        x1, _, x3, _ = state
        surf = self._surface
        surf.fill(_BACKGROUND)
        ca, sa = math.cos(x3), math.sin(x3)

        # Stops: the far end's extreme heights.
        for sign in (-1.0, 1.0):
            end = self._to_px(p.l * math.cos(p.x3_stop), sign * p.l * math.sin(p.x3_stop))
            pygame.draw.line(
                surf, _STOP, (end[0] - 4, end[1] + 6 * sign), (end[0] + 16, end[1] + 6 * sign), 4
            )

        # Gear and lever at the far end: d sin(theta) = l sin(alpha).
        gear_centre = (p.l - p.d, -0.09)
        s_theta = min(max(p.l / p.d * sa, -1.0), 1.0)
        rim = (
            gear_centre[0] + p.d * math.sqrt(1.0 - s_theta * s_theta),
            gear_centre[1] + p.d * s_theta,
        )
        pygame.draw.circle(surf, _GEAR, self._to_px(*gear_centre), round(p.d * self._scale), 3)
        beam_end = (p.l * ca, p.l * sa)
        pygame.draw.line(surf, _GEAR, self._to_px(*rim), self._to_px(*beam_end), 3)

        # Beam and pivot.
        pygame.draw.line(surf, _BEAM, self._to_px(0.0, 0.0), self._to_px(*beam_end), 6)
        pygame.draw.circle(surf, (0, 0, 0), self._to_px(0.0, 0.0), 6)

        # Setpoint under the beam.
        tx, ty = target * ca, target * sa
        tip = self._to_px(tx, ty)
        pygame.draw.polygon(
            surf,
            _TARGET,
            [(tip[0], tip[1] + 6), (tip[0] - 7, tip[1] + 18), (tip[0] + 7, tip[1] + 18)],
        )

        # Ball on top of the beam.
        radius_px = max(ball.radius * self._scale, 6.0)
        offset = radius_px / self._scale + 3.0 / self._scale
        bx, by = x1 * ca - offset * sa, x1 * sa + offset * ca
        pygame.draw.circle(surf, _BALL, self._to_px(bx, by), round(radius_px))

        if self.mode == "human":
            self._window.blit(surf, (0, 0))
            pygame.event.pump()
            pygame.display.flip()
            self._clock.tick(self.fps)
            return None
        return np.transpose(np.array(pygame.surfarray.pixels3d(surf)), axes=(1, 0, 2)).copy()

    def close(self) -> None:
        """Close the window, if any."""
        if self._window is not None:
            self._pg.display.quit()
            self._window = None
