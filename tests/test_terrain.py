"""Tests of wmr_casadi.terrain: height fields as Monge patches X = (x, y, h(x, y)).

Curvature sign (physics-notes section 1, checked by hand in
tests/test_surfaces.py::test_monge_sign_convention_simple_cases): the normal
of a terrain points up and K = -J^-T II J^-1, so along a 1-D profile z = h(x)
K[0, 0] = -h'' / (1 + h'^2)^(3/2): negative in a valley, positive on a ridge.

Tolerances of exact (non-spline) terrains are round-off: the AD graph is
exact, so 1e-12 relative is a generous multiple of the ~1e-16 ulp.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from wmr_casadi.errors import InputError, InputTypeError
from wmr_casadi.geometry.dem import DEMTerrain
from wmr_casadi.geometry.expressions import ExpressionTerrain
from wmr_casadi.geometry.terrain import BicubicPatch, FlatTerrain, InclinedPlane, RampTerrain

RTOL = 1e-12  # round-off of an exact AD graph (see module docstring)


def monge_reference(fx, fy, fxx, fxy, fyy):
    """Upward unit normal and K = -J^-T II J^-1 of a graph, written out in numpy."""
    Xu, Xv = np.array([1.0, 0.0, fx]), np.array([0.0, 1.0, fy])
    N = np.cross(Xu, Xv)
    n = N / np.linalg.norm(N)
    e1 = Xu / np.linalg.norm(Xu)
    e2 = np.cross(n, e1)
    J = np.c_[e1, e2].T @ np.c_[Xu, Xv]
    Jinv = np.linalg.inv(J)
    II = np.array([[fxx, fxy], [fxy, fyy]]) * n[2]  # X_ij = (0, 0, f_ij)
    return n, -Jinv.T @ II @ Jinv


# --------------------------------------------------------------------------
# DEM of an analytic surface: accuracy and convergence order of the spline
# --------------------------------------------------------------------------

A, KX, PH, KY, B = 0.1, 1.3, 0.2, 0.9, 0.03  # f = A sin(KX x + PH) cos(KY y) + B x y


def f_an(x, y):
    return A * np.sin(KX * x + PH) * np.cos(KY * y) + B * x * y


def f_derivs(x, y):
    S, C = np.sin(KX * x + PH), np.cos(KX * x + PH)
    cy, sy = np.cos(KY * y), np.sin(KY * y)
    fx = A * KX * C * cy + B * y
    fy = -A * KY * S * sy + B * x
    fxx = -A * KX ** 2 * S * cy
    fyy = -A * KY ** 2 * S * cy
    fxy = -A * KX * KY * C * sy + B
    return fx, fy, fxx, fxy, fyy


# Largest 4th-order partial derivative of f (the x y term has none):
# |d^a/dx^a d^b/dy^b f| <= A KX^a KY^b, a + b = 4, largest for a = 4.
F4 = A * KX ** 4

# Hall & Meyer (1976) bounds for cubic spline interpolation with grid step h:
# |s - f| <= 5/384 f4 h^4, |s' - f'| <= 1/24 f4 h^3, |s'' - f''| <= 3/8 f4 h^2.
# They are proved for the complete (clamped) 1-D spline; the library uses
# not-a-knot ends and a tensor product (errors of the x and y passes add, and
# K mixes second and first derivatives with O(1) factors), so we allow a
# safety factor of 10.  Observed errors are ~50x below the bare bounds, and an
# error in the fit (wrong knots, transposed coefficients) gives O(1e-2) errors,
# far above them.
SAFETY = 10.0
X_RANGE, Y_RANGE = (0.0, 3.0), (0.0, 2.0)


def dem_of(h):
    x = np.linspace(*X_RANGE, round((X_RANGE[1] - X_RANGE[0]) / h) + 1)
    y = np.linspace(*Y_RANGE, round((Y_RANGE[1] - Y_RANGE[0]) / h) + 1)
    X, Y = np.meshgrid(x, y, indexing="ij")
    return DEMTerrain(x, y, f_an(X, Y))


# Random off-grid points at least 0.6 m (6 cells at h = 0.1) from the boundary:
# with not-a-knot end conditions the error constant is larger in the first
# cells (about 3-4x here), which would blur the interior h^4 / h^2 estimates.
_rng = np.random.default_rng(20240611)
INTERIOR = _rng.uniform([0.6, 0.6], [2.4, 1.4], size=(40, 2))


def dem_errors(dem):
    """Max errors of height, normal and K over INTERIOR against the analytic surface."""
    x, y = INTERIOR.T
    e_h = np.abs(dem.height(x, y) - f_an(x, y)).max()
    e_n = e_k = 0.0
    for px, py in INTERIOR:
        g = dem.evaluate(px, py)
        n_ref, K_ref = monge_reference(*f_derivs(px, py))
        e_n = max(e_n, np.linalg.norm(g["F"][:, 2] - n_ref))
        e_k = max(e_k, np.abs(g["K"] - K_ref).max())
    return e_h, e_n, e_k


@pytest.fixture(scope="module")
def dem_error_table():
    return {h: dem_errors(dem_of(h)) for h in (0.1, 0.05)}


@pytest.mark.parametrize("h", [0.1, 0.05])
def test_dem_accuracy_within_spline_bounds(dem_error_table, h):
    e_h, e_n, e_k = dem_error_table[h]
    assert e_h <= SAFETY * 5 / 384 * F4 * h ** 4, e_h
    assert e_n <= SAFETY * 1 / 24 * F4 * h ** 3, e_n
    assert e_k <= SAFETY * 3 / 8 * F4 * h ** 2, e_k


def test_dem_convergence_order(dem_error_table):
    """Halving h: height error / 16 (h^4), normal / 8 (h^3), curvature / 4 (h^2).

    Thresholds leave room for the pre-asymptotic scatter of a max over 40
    random points (observed ratios ~15, ~8, ~3.7).
    """
    (h1, n1, k1), (h2, n2, k2) = dem_error_table[0.1], dem_error_table[0.05]
    assert h1 / h2 > 10
    assert n1 / n2 > 5
    assert k1 / k2 > 3


def test_dem_interpolates_grid_points_nonuniform_nonsquare():
    rng = np.random.default_rng(1)
    x = np.sort(np.r_[0.0, 2.0, rng.uniform(0.0, 2.0, 9)])        # 11 non-uniform abscissae
    y = np.linspace(-1.0, 1.0, 7)                                  # 7 ordinates: nx != ny
    z = rng.normal(size=(len(x), len(y)))
    dem = DEMTerrain(x, y, z)
    X, Y = np.meshgrid(x, y, indexing="ij")
    # interpolation: two dense solves of well-conditioned collocation systems, round-off only
    np.testing.assert_allclose(dem.height(X, Y), z, rtol=0, atol=RTOL * np.abs(z).max())
    g = dem.evaluate(x[3], y[5])
    np.testing.assert_allclose(g["X"].ravel(), [x[3], y[5], z[3, 5]], rtol=0, atol=RTOL * np.abs(z).max())


def test_dem_cubic_reproduces_bicubic_polynomial_off_grid():
    """A not-a-knot cubic spline contains every polynomial of degree <= 3 in each
    variable and interpolation is unique, so such a polynomial is reproduced
    exactly everywhere, with exact slope and curvature (round-off only)."""
    def p(x, y):
        return 1 + 0.5 * x - 0.3 * y + 0.7 * x ** 3 * y ** 2 - 0.2 * x ** 2 * y ** 3 + 0.1 * x ** 3 * y ** 3

    def p_derivs(x, y):
        fx = 0.5 + 2.1 * x ** 2 * y ** 2 - 0.4 * x * y ** 3 + 0.3 * x ** 2 * y ** 3
        fy = -0.3 + 1.4 * x ** 3 * y - 0.6 * x ** 2 * y ** 2 + 0.3 * x ** 3 * y ** 2
        fxx = 4.2 * x * y ** 2 - 0.4 * y ** 3 + 0.6 * x * y ** 3
        fxy = 4.2 * x ** 2 * y - 1.2 * x * y ** 2 + 0.9 * x ** 2 * y ** 2
        fyy = 1.4 * x ** 3 - 1.2 * x ** 2 * y + 0.6 * x ** 3 * y
        return fx, fy, fxx, fxy, fyy

    rng = np.random.default_rng(2)
    x = np.sort(np.r_[0.0, 1.0, rng.uniform(0.0, 1.0, 6)])
    y = np.linspace(-1.0, 1.0, 6)
    X, Y = np.meshgrid(x, y, indexing="ij")
    dem = DEMTerrain(x, y, p(X, Y))
    q = rng.uniform([0.0, -1.0], [1.0, 1.0], size=(15, 2))
    # 1e-12: round-off of the solves (observed ~4e-15); derivatives of the spline
    # divide by knot spacings (~0.05), so allow 1e-10 for K
    np.testing.assert_allclose(dem.height(q[:, 0], q[:, 1]), p(q[:, 0], q[:, 1]), rtol=0, atol=1e-12)
    for px, py in q[:5]:
        n_ref, K_ref = monge_reference(*p_derivs(px, py))
        g = dem.evaluate(px, py)
        np.testing.assert_allclose(g["F"][:, 2], n_ref, rtol=0, atol=1e-11)
        np.testing.assert_allclose(g["K"], K_ref, rtol=0, atol=1e-10)


def test_dem_degree5_interpolates_and_reproduces_quintic():
    def p5(x, y):
        return 0.3 * x ** 5 * y ** 4 - 0.2 * x ** 4 * y ** 5 + x * y

    x = np.linspace(0.0, 1.0, 9)
    y = np.linspace(-1.0, 1.0, 7)
    X, Y = np.meshgrid(x, y, indexing="ij")
    Z = p5(X, Y)
    dem5 = DEMTerrain(x, y, Z, degree=5)
    np.testing.assert_allclose(dem5.height(X, Y), Z, rtol=0, atol=RTOL)
    q = np.random.default_rng(3).uniform([0.0, -1.0], [1.0, 1.0], size=(20, 2))
    # degree 5 contains x^5 y^4 and x^4 y^5: exact up to round-off
    np.testing.assert_allclose(dem5.height(q[:, 0], q[:, 1]), p5(q[:, 0], q[:, 1]), rtol=0, atol=1e-12)
    # ... which the cubic spline on the same grid does not (control: error >> round-off)
    dem3 = DEMTerrain(x, y, Z, degree=3)
    assert np.abs(dem3.height(q[:, 0], q[:, 1]) - p5(q[:, 0], q[:, 1])).max() > 1e-4


def test_dem_domain_and_contains():
    x = np.linspace(0.5, 2.5, 6)
    y = np.linspace(-1.0, 1.0, 5)
    dem = DEMTerrain(x, y, np.zeros((6, 5)))
    assert dem.domain == ((0.5, 2.5), (-1.0, 1.0))
    assert dem.bounded()
    inside = dem.contains(np.array([0.5, 2.5, 1.0, 0.5, 2.5]), np.array([-1.0, 1.0, 0.0, 1.0, -1.0]))
    assert inside.all()  # corners and centre (closed rectangle)
    eps = 1e-9
    outside = dem.contains(np.array([0.5 - eps, 2.5 + eps, 1.0, 1.0]),
                           np.array([0.0, 0.0, -1.0 - eps, 1.0 + eps]))
    assert not outside.any()
    # margin shrinks the rectangle
    assert not dem.contains(0.55, 0.0, margin=0.1)
    assert dem.contains(0.65, 0.0, margin=0.1)


# --------------------------------------------------------------------------
# Bicubic patch
# --------------------------------------------------------------------------

XR, YR = (1.0, 3.0), (-1.0, 0.5)


def test_bicubic_from_points_reproduces_the_16_points():
    z = np.random.default_rng(4).normal(size=(4, 4))
    patch = BicubicPatch.from_points(z, XR, YR)
    s = np.arange(4) / 3.0
    X, Y = np.meshgrid(XR[0] + s * (XR[1] - XR[0]), YR[0] + s * (YR[1] - YR[0]), indexing="ij")
    # 4x4 Vandermonde solves (condition ~1e2): round-off ~1e-14
    np.testing.assert_allclose(patch.height(X, Y), z, rtol=0, atol=1e-12)
    assert patch.domain == (XR, YR)


def test_bicubic_from_coeffs_is_the_polynomial():
    a = np.random.default_rng(5).normal(size=(4, 4))
    patch = BicubicPatch(a, XR, YR)
    q = np.random.default_rng(6).uniform([XR[0], YR[0]], [XR[1], YR[1]], size=(30, 2))
    s = (q[:, 0] - XR[0]) / (XR[1] - XR[0])
    r = (q[:, 1] - YR[0]) / (YR[1] - YR[0])
    ref = sum(a[i, j] * s ** i * r ** j for i in range(4) for j in range(4))
    np.testing.assert_allclose(patch.height(q[:, 0], q[:, 1]), ref, rtol=0, atol=1e-12)
    # and via numpy's own 2-D polynomial evaluator
    np.testing.assert_allclose(patch.height(q[:, 0], q[:, 1]),
                               np.polynomial.polynomial.polyval2d(s, r, a), rtol=0, atol=1e-12)


def test_bicubic_linear_coefficients_give_a_plane():
    c, p, q = 0.4, 0.6, -0.3  # h = c + p s + q r
    a = np.zeros((4, 4))
    a[0, 0], a[1, 0], a[0, 1] = c, p, q
    patch = BicubicPatch(a, XR, YR)
    gx, gy = p / (XR[1] - XR[0]), q / (YR[1] - YR[0])  # constant gradient of the plane
    n_ref = np.array([-gx, -gy, 1.0]) / math.sqrt(1 + gx * gx + gy * gy)
    for x, y in [(1.0, -1.0), (2.2, 0.1), (3.0, 0.5)]:
        g = patch.evaluate(x, y)
        z_ref = c + gx * (x - XR[0]) + gy * (y - YR[0])
        np.testing.assert_allclose(g["X"].ravel(), [x, y, z_ref], rtol=0, atol=RTOL)
        np.testing.assert_allclose(g["F"][:, 2], n_ref, rtol=0, atol=RTOL)
        np.testing.assert_allclose(g["K"], 0, rtol=0, atol=RTOL)
        np.testing.assert_allclose(g["T"], 0, rtol=0, atol=RTOL)


# --------------------------------------------------------------------------
# Inclined plane, ramp, flat ground
# --------------------------------------------------------------------------

def test_inclined_plane():
    slope, origin = 0.2, (0.5, -1.0, 2.0)
    plane = InclinedPlane(slope=slope, downhill=(1, 1), origin=origin)
    d = np.array([1.0, 1.0]) / math.sqrt(2)
    t = math.tan(slope)
    for x, y in [(0.5, -1.0), (2.0, 0.3), (-1.0, 4.0)]:
        g = plane.evaluate(x, y)
        z_ref = 2.0 - t * ((x - 0.5) * d[0] + (y + 1.0) * d[1])
        np.testing.assert_allclose(g["X"].ravel(), [x, y, z_ref], rtol=0, atol=RTOL * 10)
        n = g["F"][:, 2]
        # angle with the vertical is the slope (arccos is ill-conditioned near 0 but
        # not at 0.2 rad: d(angle) ~ eps / sin(0.2) ~ 1e-15)
        assert abs(math.acos(n[2]) - slope) < 1e-12
        # horizontal part of the upward normal points downhill
        horiz = n[:2] / np.linalg.norm(n[:2])
        np.testing.assert_allclose(horiz, d, rtol=0, atol=RTOL)
        np.testing.assert_allclose(g["K"], 0, rtol=0, atol=RTOL)
        np.testing.assert_allclose(g["T"], 0, rtol=0, atol=RTOL)
    assert plane.height(0.5, -1.0) == pytest.approx(2.0, abs=1e-15)


SLOPE, BLEND = 0.25, 0.3
T_SLOPE = math.tan(SLOPE)


def ramp_profile(s):
    """h(s), h'(s), h''(s) of the ramp, derived by hand (independent of the code).

    With w = (s + b)/(2b): h' = t (3 w^2 - 2 w^3) (cubic smoothstep, 0 -> t),
    h = t * 2b (w^3 - w^4/2), h'' = 3 t w (1 - w) / b, for |s| <= b;
    h = 0 for s <= -b and h = t s for s >= b (then 2b (1 - 1/2) = b matches).
    """
    t, b = T_SLOPE, BLEND
    if s <= -b:
        return 0.0, 0.0, 0.0
    if s >= b:
        return t * s, t, 0.0
    w = (s + b) / (2 * b)
    return t * 2 * b * (w ** 3 - w ** 4 / 2), t * (3 * w ** 2 - 2 * w ** 3), 3 * t * w * (1 - w) / b


@pytest.fixture(scope="module")
def ramp_x():
    # crease along y through x = 1, rising toward +x: s = x - 1
    return RampTerrain(SLOPE, crease_point=(1.0, 0.0), uphill=(1.0, 0.0), blend=BLEND)


def test_ramp_heights(ramp_x):
    t, b = T_SLOPE, BLEND
    for s in [-2.0, -b - 1e-3, -b, b, b + 1e-3, 0.7, 3.0]:
        for y in (-5.0, 0.0, 2.5):  # independent of the position along the crease
            h = ramp_x.height(1.0 + s, y)
            assert h == pytest.approx(0.0 if s <= -b else t * s, abs=1e-15)
    # middle of the blend: w = 1/2, h = 2b t (1/8 - 1/32) = 3 t b / 16
    assert ramp_x.height(1.0, 0.0) == pytest.approx(3 * t * b / 16, rel=RTOL)
    # a rotated ramp: s = (x, y) - crease_point projected on the unit uphill direction
    rot = RampTerrain(SLOPE, crease_point=(1.0, 2.0), uphill=(3.0, 4.0), blend=BLEND, height=0.5)
    for x, y in [(0.0, 0.0), (1.1, 2.1), (1.0, 2.0), (3.0, 3.0), (1.2, 1.9)]:
        s = 0.6 * (x - 1.0) + 0.8 * (y - 2.0)
        assert rot.height(x, y) == pytest.approx(0.5 + ramp_profile(s)[0], abs=1e-14)


def test_ramp_normal_and_curvature_profile(ramp_x):
    """n = (-h', 0, 1)/sqrt(1+h'^2) and K = diag(-h''/(1+h'^2)^(3/2), 0) along the profile."""
    for s in np.linspace(-0.5, 0.5, 11):
        h, hp, hpp = ramp_profile(s)
        g = ramp_x.evaluate(1.0 + s, 0.7)
        np.testing.assert_allclose(g["F"][:, 2], np.array([-hp, 0.0, 1.0]) / math.sqrt(1 + hp * hp),
                                   rtol=0, atol=RTOL)
        K_ref = np.diag([-hpp / (1 + hp * hp) ** 1.5, 0.0])
        np.testing.assert_allclose(g["K"], K_ref, rtol=0, atol=RTOL)


def test_ramp_middle_of_blend(ramp_x):
    """At s = 0: h' = t/2 and h'' = 3 t / (4 b), the largest h'' in the blend;
    the foot of a ramp is a valley, so K[0,0] = -h''/(1 + h'^2)^(3/2) < 0."""
    t, b = T_SLOPE, BLEND
    g = ramp_x.evaluate(1.0, 0.0)
    expected = -(3 * t / (4 * b)) / (1 + t * t / 4) ** 1.5
    assert g["K"][0, 0] == pytest.approx(expected, rel=RTOL)
    # h'' recovered from the library's K and normal peaks at s = 0 with value 3t/(4b)
    s = np.linspace(-b, b, 41)  # contains s = 0
    hpp = []
    for si in s:
        gi = ramp_x.evaluate(1.0 + si, 0.0)
        n = gi["F"][:, 2]
        hp = -n[0] / n[2]
        hpp.append(-gi["K"][0, 0] * (1 + hp * hp) ** 1.5)
    hpp = np.array(hpp)
    assert s[np.argmax(hpp)] == pytest.approx(0.0, abs=1e-15)
    assert hpp.max() == pytest.approx(3 * t / (4 * b), rel=1e-12)
    # and no curvature anywhere exceeds that value (the denominator is >= 1)
    assert np.all(np.abs([ramp_x.evaluate(1.0 + si, 0.0)["K"][0, 0] for si in s]) <= 3 * t / (4 * b))


@pytest.mark.parametrize("edge", [-BLEND, BLEND])
def test_ramp_continuity_across_blend_edges(ramp_x, edge):
    """C2 at s = +-b: across a gap 2 delta the jumps are bounded by Lipschitz
    constants of the smooth profile: |dh| <= 2 delta max|h'| = 2 delta t,
    |dn| <= 2 delta max|h''| = 2 delta 3t/(4b), |dK| <= 2 delta max|h'''| (1 + small)
    with max|h'''| = 3t/(2b^2).  A C1-only blend would jump by ~3t/(4b) in K."""
    t, b, delta = T_SLOPE, BLEND, 1e-7
    lo = ramp_x.evaluate(1.0 + edge - delta, 0.3)
    hi = ramp_x.evaluate(1.0 + edge + delta, 0.3)
    assert abs(hi["X"][2, 0] - lo["X"][2, 0]) <= 2 * delta * t * 1.01
    assert np.linalg.norm(hi["F"][:, 2] - lo["F"][:, 2]) <= 2 * delta * 3 * t / (4 * b) * 1.01
    assert np.abs(hi["K"] - lo["K"]).max() <= 2 * delta * 3 * t / (2 * b * b) * 2
    # one-sided values at the edges themselves are those of the flat / inclined pieces
    outside = ramp_x.evaluate(1.0 + edge + (delta if edge > 0 else -delta), 0.3)
    np.testing.assert_allclose(outside["K"], 0, rtol=0, atol=1e-15)


def test_flat_terrain():
    flat = FlatTerrain(0.7)
    for x, y in [(0.0, 0.0), (12.3, -4.5), (-1e3, 2e3)]:
        g = flat.evaluate(x, y)
        np.testing.assert_array_equal(g["X"].ravel(), [x, y, 0.7])
        np.testing.assert_array_equal(g["F"], np.eye(3))
        np.testing.assert_array_equal(g["J"], np.eye(2))
        np.testing.assert_array_equal(g["K"], np.zeros((2, 2)))
        np.testing.assert_array_equal(g["T"], np.zeros((1, 2)))
    X, Y = np.meshgrid(np.linspace(-3, 3, 5), np.linspace(-2, 2, 4))
    np.testing.assert_array_equal(flat.height(X, Y), np.full(X.shape, 0.7))
    assert not flat.bounded()


# --------------------------------------------------------------------------
# Expression terrain
# --------------------------------------------------------------------------

def test_expression_string_equals_lambda_and_closed_form():
    import casadi as ca
    from_text = ExpressionTerrain("0.1*sin(x)*cos(y)")
    from_fun = ExpressionTerrain(lambda x, y: 0.1 * ca.sin(x) * ca.cos(y))
    for x, y in [(0.3, -0.2), (1.7, 2.4), (-3.0, 0.9)]:
        a, b = from_text.evaluate(x, y), from_fun.evaluate(x, y)
        for key in a:
            np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-15)
        fx, fy = 0.1 * math.cos(x) * math.cos(y), -0.1 * math.sin(x) * math.sin(y)
        fxx = fyy = -0.1 * math.sin(x) * math.cos(y)
        fxy = -0.1 * math.cos(x) * math.sin(y)
        n_ref, K_ref = monge_reference(fx, fy, fxx, fxy, fyy)
        assert a["X"][2, 0] == pytest.approx(0.1 * math.sin(x) * math.cos(y), abs=1e-16)
        np.testing.assert_allclose(a["F"][:, 2], n_ref, rtol=0, atol=RTOL)
        np.testing.assert_allclose(a["K"], K_ref, rtol=0, atol=RTOL)
    q = np.array([[0.1, 0.2], [1.0, -1.0]])
    np.testing.assert_allclose(from_text.height(q[:, 0], q[:, 1]),
                               0.1 * np.sin(q[:, 0]) * np.cos(q[:, 1]), rtol=0, atol=1e-16)


def test_expression_constants_and_powers():
    t = ExpressionTerrain("pi*x**2 - e*y + 2")
    assert t.height(0.5, 0.25) == pytest.approx(math.pi * 0.25 - math.e * 0.25 + 2, rel=1e-15)


@pytest.mark.parametrize("text, offending", [
    ("__import__('os')", "__import__('os')"),
    ("x.real", "x.real"),
    ("w*x", "w*x"),                 # unknown name: the message quotes the whole expression
    ("x + y.real", "y.real"),       # otherwise it quotes the offending sub-expression
    ("open('f')", "open('f')"),
    ("[x, y]", "[x, y]"),
    ("x if y else 1", "x if y else 1"),
    ("True*x", "True"),
])
def test_expression_forbidden_input(text, offending):
    with pytest.raises(ValueError) as info:
        ExpressionTerrain(text)
    assert isinstance(info.value, InputError)
    assert offending in str(info.value)


def test_expression_unknown_name_names_it():
    with pytest.raises(InputError, match=r"unknown name 'w' in 'w\*x'"):
        ExpressionTerrain("w*x")


def test_expression_syntax_error():
    with pytest.raises(InputError, match=r"not a valid expression: 'x \+\* y'"):
        ExpressionTerrain("x +* y")
    with pytest.raises(InputTypeError):
        ExpressionTerrain(3.0)


# Arithmetic and arity errors in an expression are input errors naming it.
@pytest.mark.parametrize("text", [
    "1/0",
    "9**9**9",
    "sin(x, y)",
    "atan2(x)",
])
def test_expression_bad_arithmetic_or_arity_gives_input_error(text):
    with pytest.raises(InputError) as info:
        ExpressionTerrain(text)
    assert text in str(info.value)


# --------------------------------------------------------------------------
# Bad DEM input
# --------------------------------------------------------------------------

GX, GY = np.linspace(0.0, 1.0, 5), np.linspace(0.0, 2.0, 6)

# The library echoes numpy scalars with repr(): under numpy >= 2 that reads
# "np.float64(0.25)" rather than "0.25".  Accept both spellings of the value.
NUM = r"(?:np\.float64\()?{}\)?"


def _z(**changes):
    z = np.zeros((5, 6))
    for (i, j), val in changes.get("at", {}).items():
        z[i, j] = val
    return z


@pytest.mark.parametrize("x, y, z, exc, key, cause", [
    (GX, GY, _z(at={(2, 3): np.nan}), ValueError, "z", "must be finite, got " + NUM.format("nan") + r" at index \(2, 3\)"),
    (GX, GY, _z(at={(4, 0): np.inf, (1, 1): -np.inf}), ValueError, "z", "must be finite, got " + NUM.format("-?inf")),
    (np.array([0.0, 0.25, 0.25, 0.75, 1.0]), GY, _z(), ValueError, "x",
     r"strictly increasing, but x\[1\] = " + NUM.format("0.25") + r" and x\[2\] = " + NUM.format("0.25")),
    (np.array([0.0, 0.5, 0.4, 0.75, 1.0]), GY, _z(), ValueError, "x",
     r"strictly increasing, but x\[1\] = " + NUM.format("0.5") + r" and x\[2\] = " + NUM.format("0.4")),
    (GX, np.array([0.0, 1.0, 2.0]), np.zeros((5, 3)), ValueError, "y", r"at least 4 points.*got 3"),
    (GX, GY, np.zeros((6, 5)), ValueError, "z", r"shape .*\(5, 6\), got \(6, 5\)"),
    (np.zeros((5, 2)), GY, _z(), ValueError, "x", r"one-dimensional, got shape \(5, 2\)"),
    (GX, GY, np.full((5, 6), "a"), TypeError, "z", r"array of numbers"),
    (np.array(list("abcde")), GY, _z(), TypeError, "x", r"array of numbers"),
    (GX, np.r_[GY[:-1], np.nan], _z(), ValueError, "y", "must be finite, got " + NUM.format("nan")),
])
def test_dem_bad_input(x, y, z, exc, key, cause):
    with pytest.raises(exc) as info:
        DEMTerrain(x, y, z, source="site.npz")
    assert isinstance(info.value, (InputError, InputTypeError))
    msg = str(info.value)
    assert msg.startswith("site.npz: ")
    assert f"`{key}`" in msg
    assert re.search(cause, msg), msg


def test_dem_bad_degree():
    with pytest.raises(InputError, match=r"`degree` must be 3 or 5, got 4"):
        DEMTerrain(GX, GY, _z(), degree=4)
    # degree 5 needs 6 points: x has 5
    with pytest.raises(InputError, match=r"`x` needs at least 6 points"):
        DEMTerrain(GX, GY, _z(), degree=5)


def test_dem_from_file_roundtrip(tmp_path):
    X, Y = np.meshgrid(GX, GY, indexing="ij")
    z = np.sin(X) * Y
    path = tmp_path / "dem.npz"
    np.savez(path, x=GX, y=GY, z=z)
    dem = DEMTerrain.from_file(path)
    np.testing.assert_allclose(dem.height(X, Y), z, rtol=0, atol=RTOL)
    # errors in the data name the file
    np.savez(path, x=GX, y=GY, z=np.where(X > 0.5, np.nan, z))
    with pytest.raises(InputError, match="^" + re.escape(str(path)) + ": `z` must be finite"):
        DEMTerrain.from_file(path)


def test_dem_from_file_missing(tmp_path):
    path = tmp_path / "nothere.npz"
    with pytest.raises(ValueError, match="does not exist") as info:
        DEMTerrain.from_file(path)
    assert str(path) in str(info.value)


def test_dem_from_file_lacking_z(tmp_path):
    path = tmp_path / "noz.npz"
    np.savez(path, x=GX, y=GY)
    with pytest.raises(ValueError, match=r"lacks the array\(s\) \['z'\]") as info:
        DEMTerrain.from_file(path)
    assert str(path) in str(info.value)


def test_dem_from_file_not_npz(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("x y z\n1 2 3\n")
    with pytest.raises(ValueError, match="not a readable .npz file") as info:
        DEMTerrain.from_file(path)
    assert str(path) in str(info.value)


def test_dem_from_file_npy(tmp_path):
    path = tmp_path / "grid.npy"
    np.save(path, np.zeros((5, 6)))
    with pytest.raises(ValueError) as info:
        DEMTerrain.from_file(path)
    assert str(path) in str(info.value)


def test_dem_from_file_corrupt_zip(tmp_path):
    path = tmp_path / "broken.npz"
    path.write_bytes(b"PK\x03\x04 this is not a zip archive")
    with pytest.raises(ValueError) as info:
        DEMTerrain.from_file(path)
    assert str(path) in str(info.value)
