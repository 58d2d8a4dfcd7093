"""Physical parameters of the ball-and-beam rig: Table I of the paper and its derived constants.

The paper's conventions are kept: subscript ``B`` is the **ball**, subscript ``b`` the **beam**.
Every quantity is in SI units.

| Symbol | Field  | Table I value | Unit     | Meaning                                   |
|--------|--------|---------------|----------|-------------------------------------------|
| m_B    | ``m_B`` | 0.0282       | kg       | mass of the ball                          |
| R      | ``R``   | 0.0095       | m        | radius of the ball                        |
| J_B    | ``J_B`` | 1.0469e-6    | kg m^2   | inertia of the ball                       |
| m_b    | ``m_b`` | 0.334        | kg       | mass of the beam                          |
| l      | ``l``   | 0.4          | m        | beam length                               |
| d      | ``d``   | 0.04         | m        | radius of the large gear                  |
| J_b    | ``J_b`` | 0.017813     | kg m^2   | inertia of the beam (= m_b l^2 / 3)       |
| K_b    | ``K_b`` | 0.1491       | V s/rad  | back-EMF constant                         |
| K_t    | ``K_t`` | 0.1491       | N m/A    | torque constant                           |
| R_a    | ``R_a`` | 18.91        | ohm      | armature resistance                       |
| g      | ``g``   | 9.8          | m/s^2    | acceleration of gravity                   |
| n      | ``n``   | 4.2          | -        | gear ratio                                |

Two limits of the rig are not in Table I and are this project's choice (see the README):

| Field     | Default | Unit | Meaning                                                        |
|-----------|---------|------|----------------------------------------------------------------|
| ``x3_stop`` | 0.095  | rad  | beam stops at ``|x3| = x3_stop`` (inelastic)                   |
| ``u_max``   | 12.0   | V    | motor supply: the voltage is saturated at ``+-u_max``          |

Model (7) exists only for ``|(l/d) sin x3| < 1``, i.e. ``|x3| < asin(d/l) = 0.10017`` rad, where the
lever is vertical. The motor's torque on the beam carries ``cos(theta) = sqrt(1 - ((l/d) sin x3)^2)``,
which vanishes at that limit, so the stops must sit short of it: at ``x3_stop = 0.095`` rad
``cos(theta) = 0.316`` and the supply of 12 V gives ``C cos(theta) u_max = 1.26`` N m against at most
``E + F l = 0.77`` N m of weight (nominal ball at the far end), so the beam can always be driven
off either stop with a margin of 1.6x.

One constant of the motor is not in Table I either. Only the power-consistent plant
(``model="consistent"``, this project's model, not the paper's; see :mod:`ballbeam_gym.dynamics`)
uses it; models (7), (8) and the fuzzy model ignore it:

| Field   | Default | Unit   | Meaning                                                            |
|---------|---------|--------|--------------------------------------------------------------------|
| ``J_m`` | 1.1e-5  | kg m^2 | rotor inertia of the dc motor (>= 0; 0 neglects it)                |

The paper does not name its motor. Its K_t = 0.1491 N m/A and R_a = 18.91 ohm give a motor constant
``K_t / sqrt(R_a) = 0.0343`` N m/sqrt(W), which does not depend on the winding and so measures the
motor's size. Ametek Pittman's 14201 frame (datasheet of the 14201S003: K_M = 0.0314 N m/sqrt(W),
rotor inertia J_M = 1.1e-5 kg m^2) is the nearest catalogue frame; the 9233 frame is smaller
(K_M = 0.0188, J_M = 3.2e-6) and the 14203 larger (K_M = 0.0556, J_M = 2.1e-5). The rotor inertia is
not small here: seen from the beam it is ``J_m n^2 r^2`` with the lever ratio ``r = d theta / d alpha``
(10 at x3 = 0, 31.4 at the stop), 0.019 kg m^2 at x3 = 0 (as much as the beam's J_b) and 0.19 kg m^2
at the stop. The default is this typical value rather than 0 because the consistent plant exists
to model the rig faithfully and the rotor is its largest neglected inertia; (7), the default model,
does not change with it. ``dataclasses.replace(p, J_m=0.0)`` isolates the transmission alone.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

from .validation import describe, real

__all__ = [
    "BALL_MASS_RANGE",
    "BALL_RADIUS_RANGE",
    "COEFFICIENT_FIELDS",
    "NOMINAL_BALL",
    "NOMINAL_INERTIA_FACTOR",
    "SMALL_BALL",
    "Ball",
    "BallBeamParams",
    "Coefficients",
    "ball_coefficients",
    "derive_coefficients",
    "resolve_ball",
]


#: Units of the fields, for messages.
_UNITS = {
    "m_B": "kg", "R": "m", "J_B": "kg m^2", "m_b": "kg", "l": "m", "d": "m", "J_b": "kg m^2",
    "K_b": "V s/rad", "K_t": "N m/A", "R_a": "ohm", "g": "m/s^2", "n": "", "x3_stop": "rad",
    "u_max": "V", "J_m": "kg m^2",
}  # fmt: skip


#: The masses a ball may have (kg): from a grain of sand to a shot put, 1e-6 to 10 kg (Table I's
#: is 0.0282 kg). Bounded so that no ball makes the equations overflow (docs/limits.md).
BALL_MASS_RANGE = (1e-6, 10.0)
#: The radii a ball may have (m): 0.01 mm to 0.5 m (Table I's is 9.5 mm).
BALL_RADIUS_RANGE = (1e-5, 0.5)


def _positive(name: str, value: Any, unit: str) -> float:
    return real(value, name, low=0.0, low_open=True, unit=unit)


def _ball_mass(value: Any) -> float:
    lo, hi = BALL_MASS_RANGE
    return real(value, "Ball.mass", low=lo, high=hi, unit="kg", why="BALL_MASS_RANGE")


def _ball_radius(value: Any) -> float:
    lo, hi = BALL_RADIUS_RANGE
    return real(value, "Ball.radius", low=lo, high=hi, unit="m", why="BALL_RADIUS_RANGE")


@dataclass(frozen=True)
class Ball:
    """A solid ball rolling on the beam.

    Attributes:
        mass: m_B, mass of the ball (kg), in :data:`BALL_MASS_RANGE` (1e-6 to 10 kg).
        radius: R, radius of the ball (m), in :data:`BALL_RADIUS_RANGE` (1e-5 to 0.5 m).
        inertia: J_B, moment of inertia of the ball about its centre (kg m^2), in
            ``(0, m_B R^2]``.

    Each is a real number (:mod:`ballbeam_gym.validation`), stored as a float.
    """

    mass: float
    radius: float
    inertia: float

    def __post_init__(self) -> None:
        mass, radius = _ball_mass(self.mass), _ball_radius(self.radius)
        # No rigid body of radius R has more inertia about its centre than m R^2 (all of its mass
        # at the radius); the bound also refuses an m R^2 that overflows or underflows.
        inertia = real(
            self.inertia, "Ball.inertia", low=0.0, low_open=True, high=mass * radius**2,
            unit="kg m^2", why="at most Ball.mass * Ball.radius^2, all the mass at the radius",
        )  # fmt: skip
        for name, value in (("mass", mass), ("radius", radius), ("inertia", inertia)):
            object.__setattr__(self, name, value)

    @classmethod
    def from_mass_radius(
        cls, mass: float, radius: float, inertia_factor: float | None = None
    ) -> Ball:
        """A ball of the given mass and radius with ``J_B = inertia_factor * m_B * R^2``.

        Args:
            mass: m_B (kg), in :data:`BALL_MASS_RANGE`.
            radius: R (m), in :data:`BALL_RADIUS_RANGE`.
            inertia_factor: J_B / (m_B R^2), in (0, 1]; default :data:`NOMINAL_INERTIA_FACTOR`,
                the factor of Table I's ball (0.4113, a solid sphere would give 0.4), so that every
                ball built this way rolls like the rig's own ball: A of eq. (6) is the same for all
                of them.

        Returns:
            The ball.
        """
        m, r = _ball_mass(mass), _ball_radius(radius)
        factor = NOMINAL_INERTIA_FACTOR if inertia_factor is None else inertia_factor
        k = real(
            factor, "Ball inertia_factor", low=0.0, low_open=True, high=1.0,
            why="J_B / (m_B R^2) of a rigid ball is at most 1",
        )  # fmt: skip
        return cls(mass=m, radius=r, inertia=k * m * r**2)

    def as_dict(self) -> dict[str, float]:
        """The ball as ``{"mass": kg, "radius": m, "inertia": kg m^2}``."""
        return {"mass": self.mass, "radius": self.radius, "inertia": self.inertia}


#: Table I's ball.
NOMINAL_BALL = Ball(mass=0.0282, radius=0.0095, inertia=1.0469e-6)
#: J_B / (m_B R^2) of Table I's ball (0.41134).
NOMINAL_INERTIA_FACTOR = NOMINAL_BALL.inertia / (NOMINAL_BALL.mass * NOMINAL_BALL.radius**2)
#: The paper's small ball of cases 3 and 4 (m_B = 0.0217 kg, R = 0.00873 m). The paper gives no
#: inertia for it; it gets the nominal ball's inertia factor (J_B = 6.803e-7 kg m^2).
SMALL_BALL = Ball.from_mass_radius(0.0217, 0.00873)

_NAMED_BALLS = {"nominal": NOMINAL_BALL, "small": SMALL_BALL}


def resolve_ball(ball: Any) -> Ball:
    """Turn a ball specification into a :class:`Ball`.

    Args:
        ball: ``"nominal"``, ``"small"``, a :class:`Ball`, or a mapping with ``"mass"`` (kg) and
            ``"radius"`` (m) and optionally ``"inertia"`` (kg m^2; default: the nominal inertia
            factor times m R^2).

    Returns:
        The ball.

    Raises:
        ValueError: for an unknown name, a mapping with other keys, or values that are not real
            numbers in their ranges (see :class:`Ball`).
    """
    if isinstance(ball, Ball):
        return ball
    if isinstance(ball, str):
        if ball not in _NAMED_BALLS:
            raise ValueError(
                f"unknown ball {describe(ball)}; valid names are {sorted(_NAMED_BALLS)}"
            )
        return _NAMED_BALLS[ball]
    if isinstance(ball, Mapping):
        keys = set(ball)
        if not {"mass", "radius"} <= keys <= {"mass", "radius", "inertia"}:
            raise ValueError(
                f"a ball mapping needs the keys 'mass' and 'radius' (and optionally 'inertia'), "
                f"got {describe(sorted(map(str, keys)))}"
            )
        if "inertia" in ball:
            return Ball(ball["mass"], ball["radius"], ball["inertia"])
        return Ball.from_mass_radius(ball["mass"], ball["radius"])
    raise ValueError(
        f"a ball is 'nominal', 'small', a Ball or {{'mass': kg, 'radius': m}}, got {describe(ball)}"
    )


#: The fields of :class:`BallBeamParams` the equations depend on (all but the stops and the
#: supply): the arguments of :func:`derive_coefficients`.
COEFFICIENT_FIELDS = (
    "m_B", "R", "J_B", "m_b", "l", "d", "J_b", "K_b", "K_t", "R_a", "g", "n", "J_m",
)  # fmt: skip


def _effective_mass(m_B: Any, R: Any, J_B: Any) -> Any:
    """m_B + J_B / R^2 (kg), of floats, arrays or symbols."""
    return m_B + J_B / R**2


class Coefficients(NamedTuple):
    """The constants of eqs. (6)-(8) in the form the equations use.

    Each field is a float, or for a batch of plants with different balls a NumPy array of one value
    per plant, or a CasADi expression for symbolic parameters. Built by
    :meth:`BallBeamParams.coefficients` (floats) and :func:`derive_coefficients` (anything).
    """

    A: Any  #: A = (1 + J_B / (m_B R^2))^-1 (-)
    J0: Any  #: J_B + J_b, so that B(x1) = 1 / (J0 + m_B x1^2) (kg m^2)
    m_B: Any  #: ball mass (kg)
    C: Any  #: C = n K_t l / (R_a d) (N m / V)
    D: Any  #: D = n^2 K_t K_b l^2 / (R_a d^2) (N m s / rad)
    E: Any  #: E = l m_b g / 2 (N m)
    F: Any  #: F = m_B g (N)
    G: Any  #: G = 2 m_B (kg)
    g: Any  #: acceleration of gravity (m/s^2)
    l: Any  # noqa: E741  #: beam length (m): the ball is on the beam for 0 <= x1 <= l
    l_over_d: Any  #: l / d (-)
    inv_m_eff: Any  #: 1 / (m_B + J_B / R^2): the ball's acceleration per newton of tau_B (1/kg)
    J_m_n2: Any  #: J_m n^2: the rotor's inertia seen at the large gear (kg m^2), consistent model


@dataclass(frozen=True)
class BallBeamParams:
    """Table I of the paper plus the rig's stops, supply and rotor inertia; see the module docstring.

    Frozen: build variants with :func:`dataclasses.replace` (``replace(p, m_b=0.4)``) or
    :meth:`with_ball`. The derived constants A-G of eq. (6) are properties.

    Every field is a real number (:mod:`ballbeam_gym.validation`; Python or NumPy, never a bool or
    a string), finite and > 0 (``J_m >= 0``), stored as a float; ``x3_stop < asin(d/l)``;
    ``J_B <= m_B R^2``; and every derived constant of eqs. (6)-(8) must come out finite and > 0.
    """

    m_B: float = NOMINAL_BALL.mass
    R: float = NOMINAL_BALL.radius
    J_B: float = NOMINAL_BALL.inertia
    m_b: float = 0.334
    l: float = 0.4  # noqa: E741  (the paper's symbol)
    d: float = 0.04
    J_b: float = 0.017813
    K_b: float = 0.1491
    K_t: float = 0.1491
    R_a: float = 18.91
    g: float = 9.8
    n: float = 4.2
    x3_stop: float = 0.095
    u_max: float = 12.0
    J_m: float = 1.1e-5

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value, unit = getattr(self, f.name), _UNITS[f.name]
            if f.name == "J_m":
                value = real(value, "BallBeamParams.J_m", low=0.0, unit=unit)
            else:
                value = _positive(f"BallBeamParams.{f.name}", value, unit)
            object.__setattr__(self, f.name, value)
        if self.x3_stop >= self.x3_singular:
            raise ValueError(
                f"BallBeamParams.x3_stop must lie in (0, asin(d/l)) = (0, {self.x3_singular:.5f}) "
                f"rad, where model (7) exists; got {self.x3_stop!r}"
            )
        Ball(mass=self.m_B, radius=self.R, inertia=self.J_B)  # refuses a J_B beyond m_B R^2
        # Finite fields can still give constants that overflow or underflow (R_a = 1e-320 makes
        # C infinite); the equations need every one finite and, but J_m n^2, > 0.
        for name, value in self.coefficients()._asdict().items():
            if not (math.isfinite(value) and (value > 0.0 or name == "J_m_n2")):
                raise ValueError(
                    f"BallBeamParams: the derived constant {name} = {value!r} of eqs. (6)-(8) is "
                    f"not a finite number > 0; the fields are out of any physical range: {self!r}"
                )

    # --- the ball -------------------------------------------------------------------------------
    @property
    def ball(self) -> Ball:
        """The ball of these parameters."""
        return Ball(mass=self.m_B, radius=self.R, inertia=self.J_B)

    def with_ball(self, ball: Ball | str | dict[str, float]) -> BallBeamParams:
        """The same rig with another ball (see :func:`resolve_ball` for the accepted forms)."""
        b = resolve_ball(ball)
        return dataclasses.replace(self, m_B=b.mass, R=b.radius, J_B=b.inertia)

    # --- derived constants of eq. (6) -------------------------------------------------------------
    @property
    def A(self) -> float:
        """A = (1 + J_B / (m_B R^2))^-1, eq. (6) (-); 0.70854 for Table I (erratum: J_B, not J_b)."""
        return self.coefficients().A

    def B(self, x1: Any) -> Any:
        """The inverse inertia ``B(x1) = (J_B + J_b + m_B x1^2)^-1`` of eq. (6) (1 / (kg m^2)).

        Args:
            x1: ball position (m), float or array.
        """
        return 1.0 / (self.J_B + self.J_b + self.m_B * x1 * x1)

    @property
    def C(self) -> float:
        """C = n K_t l / (R_a d), eq. (6) (N m / V); 0.33116 for Table I.

        The paper writes K_b for the torque constant; Table I has K_t = K_b, so the value is the same.
        """
        return self.coefficients().C

    @property
    def D(self) -> float:
        """D = n^2 K_t K_b l^2 / (R_a d^2), eq. (6) (N m s / rad); 2.07378 for Table I."""
        return self.coefficients().D

    @property
    def E(self) -> float:
        """E = l m_b g / 2, eq. (6): weight torque of the beam (N m); 0.65464 for Table I."""
        return self.coefficients().E

    @property
    def F(self) -> float:
        """F = m_B g, eq. (6): weight of the ball (N); 0.27636 for Table I."""
        return self.coefficients().F

    @property
    def G(self) -> float:
        """G = 2 m_B, eq. (6) (kg); 0.0564 for Table I."""
        return self.coefficients().G

    @property
    def x3_singular(self) -> float:
        """asin(d/l) (rad): the beam angle where the lever is vertical and model (7) ends (0.10017)."""
        return math.asin(min(self.d / self.l, 1.0))

    @property
    def effective_ball_mass(self) -> float:
        """m_B + J_B / R^2 (kg): the ball's inertia along the beam; tau_B divides by it (eq. (3))."""
        return _effective_mass(self.m_B, self.R, self.J_B)

    def coefficients(self) -> Coefficients:
        """The constants the equations of :mod:`ballbeam_gym.dynamics` use, as floats."""
        return derive_coefficients(**{name: getattr(self, name) for name in COEFFICIENT_FIELDS})


def derive_coefficients(
    m_B: Any, R: Any, J_B: Any, m_b: Any, l: Any, d: Any, J_b: Any,  # noqa: E741
    K_b: Any, K_t: Any, R_a: Any, g: Any, n: Any, J_m: Any,
) -> Coefficients:  # fmt: skip
    """The constants of eqs. (6)-(8) from the fields of Table I, on any numbers or symbols.

    The one place the derived constants are computed: :meth:`BallBeamParams.coefficients` calls it
    with the (validated) floats of a parameter set, :class:`ballbeam_gym.model.BallBeamModel` with
    CasADi symbols for the parameters a user identifies or designs against. Nothing is validated
    here: symbols cannot be, and floats were by :class:`BallBeamParams`.

    Args:
        m_B: ball mass (kg).
        R: ball radius (m).
        J_B: ball inertia (kg m^2).
        m_b: beam mass (kg).
        l: beam length (m).
        d: radius of the large gear (m).
        J_b: beam inertia (kg m^2).
        K_b: back-EMF constant (V s/rad).
        K_t: torque constant (N m/A).
        R_a: armature resistance (ohm).
        g: acceleration of gravity (m/s^2).
        n: gear ratio (-).
        J_m: rotor inertia (kg m^2), consistent model only.

    Returns:
        The coefficients, each of the type the operations on the arguments give.
    """
    return Coefficients(
        A=1.0 / (1.0 + J_B / (m_B * R**2)),
        J0=J_B + J_b,
        m_B=m_B,
        C=n * K_t * l / (R_a * d),
        D=(n * l) ** 2 * K_t * K_b / (R_a * d**2),
        E=0.5 * l * m_b * g,
        F=m_B * g,
        G=2.0 * m_B,
        g=g,
        l=l,
        l_over_d=l / d,
        inv_m_eff=1.0 / _effective_mass(m_B, R, J_B),
        J_m_n2=J_m * n**2,
    )


@functools.lru_cache(maxsize=4096)
def ball_coefficients(params: BallBeamParams, ball: Ball) -> Coefficients:
    """The coefficients of ``params`` with ``ball`` on the beam (cached: envs call it per reset).

    Args:
        params: the rig.
        ball: the ball.

    Returns:
        ``params.with_ball(ball).coefficients()``.
    """
    return params.with_ball(ball).coefficients()
