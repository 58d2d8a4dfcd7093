import dataclasses
import math

import pytest

from ballbeam_gym.params import (
    NOMINAL_BALL,
    NOMINAL_INERTIA_FACTOR,
    SMALL_BALL,
    Ball,
    BallBeamParams,
    resolve_ball,
)


def test_derived_constants_match_the_paper():
    p = BallBeamParams()
    # The notes' reference values (erratum of eq. (3): J_B / R^2 in A).
    assert p.A == pytest.approx(0.70854, abs=2e-5)
    assert p.C == pytest.approx(0.33116, abs=2e-5)
    assert p.D == pytest.approx(2.07378, abs=2e-5)
    assert p.E == pytest.approx(0.65464, abs=2e-5)
    assert p.F == pytest.approx(0.27636, abs=2e-5)
    assert p.G == pytest.approx(0.0564, abs=1e-9)
    assert p.l / p.d == pytest.approx(10.0)
    assert p.x3_singular == pytest.approx(0.10017, abs=1e-5)
    # J_b is the rod about its end, m_b l^2 / 3.
    assert p.J_b == pytest.approx(p.m_b * p.l**2 / 3.0, rel=1e-4)
    assert p.B(0.2) == pytest.approx(1.0 / (p.J_B + p.J_b + p.m_B * 0.04))


def test_equilibrium_voltage_value():
    p = BallBeamParams()
    assert (p.E + p.F * 0.2) / p.C == pytest.approx(2.1437, abs=1e-4)


def test_small_ball_has_the_nominal_inertia_factor():
    assert SMALL_BALL.mass == 0.0217 and SMALL_BALL.radius == 0.00873
    assert SMALL_BALL.inertia / (SMALL_BALL.mass * SMALL_BALL.radius**2) == pytest.approx(
        NOMINAL_INERTIA_FACTOR
    )
    # Same factor, same A: the small ball differs in mass, not in how it rolls.
    assert BallBeamParams().with_ball(SMALL_BALL).A == pytest.approx(BallBeamParams().A)


def test_frozen_and_overridable_per_field():
    p = BallBeamParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.m_b = 1.0  # type: ignore[misc]
    q = dataclasses.replace(p, m_b=0.4)
    assert q.E == pytest.approx(0.5 * 0.4 * 0.4 * 9.8)
    assert p.m_b == 0.334
    r = p.with_ball({"mass": 0.05, "radius": 0.01})
    assert r.m_B == 0.05 and r.R == 0.01 and r.ball == Ball.from_mass_radius(0.05, 0.01)
    assert p.with_ball("small").ball == SMALL_BALL
    assert p.ball == NOMINAL_BALL


@pytest.mark.parametrize(
    "field,value", [("m_B", 0.0), ("m_B", -0.01), ("R", math.nan), ("l", math.inf), ("u_max", 0.0)]
)
def test_non_positive_parameters_raise(field, value):
    with pytest.raises(
        ValueError, match=rf"BallBeamParams\.{field} must be a finite real number > 0"
    ):
        dataclasses.replace(BallBeamParams(), **{field: value})


def test_stop_must_sit_inside_the_lever_limit():
    with pytest.raises(ValueError, match=r"x3_stop must lie in \(0, asin\(d/l\)\)"):
        BallBeamParams(x3_stop=0.11)


def test_resolve_ball_forms_and_errors():
    assert resolve_ball("nominal") == NOMINAL_BALL
    assert resolve_ball({"mass": 0.03, "radius": 0.01, "inertia": 1e-6}).inertia == 1e-6
    with pytest.raises(ValueError, match=r"valid names are \['nominal', 'small'\]"):
        resolve_ball("large")
    with pytest.raises(ValueError, match="needs the keys 'mass' and 'radius'"):
        resolve_ball({"mass": 0.03})
    with pytest.raises(
        ValueError, match=r"Ball\.mass must be a finite real number in \[1e-06, 10\] kg, got -0\.03"
    ):
        resolve_ball({"mass": -0.03, "radius": 0.01})
