"""Parameter dataclass: the paper's Table 2 defaults and validation messages."""

import math

import pytest

from quad_env import QuadrotorParams


def test_defaults_are_table_2():
    p = QuadrotorParams()
    assert (p.mass, p.Ix, p.Iy, p.Iz, p.L) == (0.506, 2.38e-3, 3.85e-3, 5.9e-3, 0.15)
    assert (p.kt, p.kc, p.omega_max, p.g) == (2.3e-5, 2e-6, 350.0, 9.81)


def test_hover_speed_closed_form():
    p = QuadrotorParams()
    assert p.hover_omega == pytest.approx(math.sqrt(0.506 * 9.81 / (4 * 2.3e-5)), rel=1e-15)
    assert 4 * p.kt * p.hover_omega**2 == pytest.approx(p.mass * p.g, rel=1e-14)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mass", 0.0),
        ("mass", -1.0),
        ("Ix", float("nan")),
        ("kt", float("inf")),
        ("omega_max", -5.0),
        ("motor_tau", -0.01),
        ("L", "0.15"),
        ("g", True),
    ],
)
def test_invalid_parameter_names_field_and_range(field, value):
    with pytest.raises(ValueError, match=rf"QuadrotorParams\.{field}=.*must be a finite number in"):
        QuadrotorParams(**{field: value})


def test_replace_validates_and_rejects_unknown_fields():
    assert QuadrotorParams().replace(mass=0.6).mass == 0.6
    with pytest.raises(ValueError, match="unknown QuadrotorParams field"):
        QuadrotorParams().replace(weight=1.0)
    with pytest.raises(ValueError, match=r"QuadrotorParams\.mass"):
        QuadrotorParams().replace(mass=-1.0)


def test_params_are_frozen():
    with pytest.raises(AttributeError):
        QuadrotorParams().mass = 1.0  # type: ignore[misc]
