import numpy as np
import pytest

from contactplan.pushing.geometry import standard_slider
from contactplan.pushing.limit_surface import LimitSurface, polar_moment_abs, torque_arm_ratio


def square(side):
    h = side / 2
    return np.array([[-h, -h], [h, -h], [h, h], [-h, h]])


@pytest.mark.parametrize("side", [0.2, 1.0, 3.0])
def test_square_ratio_is_0_382598_side(side):
    assert torque_arm_ratio([square(side)]) == pytest.approx(0.382598 * side, rel=2e-6)


def test_disk_ratio_is_two_thirds_radius():
    theta = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    disk = 0.05 * np.c_[np.cos(theta), np.sin(theta)]
    assert torque_arm_ratio([disk]) == pytest.approx(2 * 0.05 / 3, rel=1e-7)


def test_union_of_parts_matches_the_outline():
    tee = standard_slider("tee")
    assert torque_arm_ratio(list(tee.parts)) == pytest.approx(polar_moment_abs(tee.outline) / tee.area, rel=1e-12)


def test_closed_form_matches_numerical_integration():
    tri = standard_slider("triangle").outline
    from shapely.geometry import Point, Polygon

    poly = Polygon(tri)
    xs = np.linspace(tri[:, 0].min(), tri[:, 0].max(), 801)
    ys = np.linspace(tri[:, 1].min(), tri[:, 1].max(), 801)
    X, Y = np.meshgrid(xs, ys)
    inside = np.array([poly.contains(Point(x, y)) for x, y in zip(X.ravel(), Y.ravel())])
    r = np.hypot(X.ravel(), Y.ravel())
    numeric = r[inside].mean()
    assert torque_arm_ratio([tri]) == pytest.approx(numeric, rel=2e-3)


def test_default_constants_for_the_box():
    ls = LimitSurface.for_slider(list(standard_slider("box").parts), 0.1, 0.5, 9.81)
    assert ls.f_max == pytest.approx(0.5 * 0.1 * 9.81)
    assert ls.tau_max == pytest.approx(ls.f_max * 0.382598 * 0.2, rel=2e-6)
