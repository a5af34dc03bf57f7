"""Section 3.2: the least-squares EFD fit (Eq. 16), its derivatives and arc length."""

from __future__ import annotations

import numpy as np
import pytest

from trajectory import ArcLength, EllipticFourier, ShapeError, acquire_boundary, fit_efd
from trajectory.efd import reconstruction_error


def ellipse_points(a=30.0, b=12.0, count=400, x0=5.0, y0=-3.0):
    # Equally spaced in arc length so the chord parameter is the ellipse's own u only
    # for a circle; here we check the curve, not the parameter.
    u = np.linspace(0, 2 * np.pi, count, endpoint=False)
    return np.column_stack([x0 + a * np.cos(u), y0 + b * np.sin(u)])


def test_circle_is_recovered_exactly():
    u = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    points = np.column_stack([7.0 + 50.0 * np.cos(u), -2.0 + 50.0 * np.sin(u)])
    efd = fit_efd(points, 5)
    assert efd.a0 == pytest.approx(7.0, abs=1e-9)
    assert efd.c0 == pytest.approx(-2.0, abs=1e-9)
    # x = 50 cos u, y = 50 sin u: a1 = d1 = 50 (chord parameter of a regular polygon = u).
    np.testing.assert_allclose(efd.coefficients[0], [50.0, 0.0, 0.0, 50.0], atol=1e-9)
    np.testing.assert_allclose(efd.coefficients[1:], 0.0, atol=1e-9)
    assert reconstruction_error(efd, points)["max"] < 1e-9


def test_ellipse_fit_reconstructs_the_points():
    points = ellipse_points()
    # The chord-length parameter is not the ellipse's angle, so x(u), y(u) are not finite
    # Fourier series: the error falls with n but does not vanish.
    errors = [reconstruction_error(fit_efd(points, n), points)["max"] for n in (5, 10, 20)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.01
    err = reconstruction_error(fit_efd(points, 20), points)
    assert err["rms"] <= err["max"]


def test_analytic_derivatives_match_finite_differences():
    rng = np.random.default_rng(3)
    efd = EllipticFourier(1.0, 2.0, rng.normal(size=(7, 4)) / np.arange(1, 8)[:, None])
    u = np.linspace(0.0, 6.0, 50)
    h = 1e-5
    d1 = (efd.position(u + h) - efd.position(u - h)) / (2 * h)
    d2 = (efd.position(u + h) - 2 * efd.position(u) + efd.position(u - h)) / h**2
    np.testing.assert_allclose(efd.derivative(u, 1), d1, atol=1e-7)
    np.testing.assert_allclose(efd.derivative(u, 2), d2, atol=1e-3)


def test_circle_image_radius_within_half_a_pixel(circle_image):
    image, (cx, cy), radius = circle_image
    for method in ("contour", "tracking"):
        efd = fit_efd(acquire_boundary(image, method=method).points, 30)
        r = np.hypot(*(efd.sample(4096) - (cx, cy)).T)
        assert np.max(np.abs(r - radius)) < 0.5
        assert abs(efd.a0 - cx) < 0.05 and abs(efd.c0 - cy) < 0.05


def test_scaling_flips_y_and_centres():
    efd = EllipticFourier(10.0, 20.0, np.array([[3.0, 0.0, 0.0, 2.0]]))  # ccw in y-down px
    m = efd.scaled(1e-6)
    np.testing.assert_allclose(m.position([0.0]), [[3e-6, 0.0]], atol=1e-18)
    np.testing.assert_allclose(m.position([np.pi / 2]), [[0.0, -2e-6]], atol=1e-18)
    assert m.extent() == pytest.approx((6e-6, 4e-6), rel=1e-6)
    kept = efd.scaled(2.0, flip_y=False, origin=(0.0, 0.0))
    np.testing.assert_allclose(kept.position([0.0]), [[26.0, 40.0]])


def test_round_trip_dict():
    efd = fit_efd(ellipse_points(), 4)
    again = EllipticFourier.from_dict(efd.to_dict())
    np.testing.assert_array_equal(again.coefficients, efd.coefficients)
    assert (again.a0, again.c0, again.unit) == (efd.a0, efd.c0, efd.unit)


def test_arc_length_of_circle_and_its_inverse():
    efd = EllipticFourier(0.0, 0.0, np.array([[2.0, 0.0, 0.0, 2.0]]))
    arc = ArcLength(efd)
    assert arc.length == pytest.approx(4 * np.pi, rel=1e-12)
    s = np.linspace(0, 3 * arc.length, 101)  # three laps: the parameter wraps
    np.testing.assert_allclose(arc.parameter(s), s / 2.0, atol=1e-12)


def test_arc_length_inverse_on_an_ellipse():
    efd = EllipticFourier(0.0, 0.0, np.array([[3.0, 0.0, 0.0, 1.0], [0.0, 0.2, 0.1, 0.0]]))
    arc = ArcLength(efd)
    u = np.linspace(0, 2 * np.pi, 17)[:-1]
    np.testing.assert_allclose(arc.parameter(arc(u)), u, atol=1e-10)
    # Against a dense polygon's length.
    dense = efd.sample(200000)
    polygon = np.sum(np.hypot(*np.diff(np.vstack([dense, dense[:1]]), axis=0).T))
    assert arc.length == pytest.approx(polygon, rel=1e-8)


def test_too_few_points_for_the_harmonics():
    points = ellipse_points(count=40)
    with pytest.raises(ShapeError, match="too few for 30 harmonics"):
        fit_efd(points, 30)
    with pytest.raises(ValueError, match="harmonics"):
        fit_efd(points, 0)
