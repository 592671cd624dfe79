"""Tests of wmr_casadi.surfaces: contact frame, J, K, T from a parametrisation.

Every reference below is computed independently of the library (closed forms
from physics-notes section 1, or numpy formulas written out by hand from the
analytic derivatives of the parametrisation).

Sign convention (physics-notes section 1): n = Xu x Xv / |Xu x Xv| and
K = E^T [n_u n_v] J^-1 = -J^-T II J^-1 with II_ij = X_ij . n.  With this sign a
surface that bends *away* from its normal (convex body, normal outward) has
positive K.

Tolerances: the library evaluates exact AD expressions in double precision,
so agreement with a closed form is limited only by round-off, a few ulp times
the size of the quantity (~1e-16 relative); 1e-12 relative leaves margin for
the dozens of operations in the graph while still catching any wrong factor.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from wmr_casadi.errors import InputError, InputTypeError
from wmr_casadi.geometry.surfaces import Surface, Torus
from wmr_casadi.geometry.expressions import ExpressionTerrain

RTOL = 1e-12  # round-off of an exact AD graph in double precision (see module docstring)

R1, R2 = 0.05, 0.25  # the paper's torus wheel

# (u, v) points spread over the torus: outer side (sin u > 0), inner side
# (sin u < 0, where K22 < 0: a saddle), and the top/bottom lines.
TORUS_POINTS = [
    (math.pi / 2, 3 * math.pi / 2),
    (0.3, 1.1),
    (2.0, -0.7),
    (-1.0, 4.0),
    (3.0, 0.2),
    (-2.5, 2.6),
]


@pytest.fixture(scope="module")
def torus():
    return Torus(R1, R2)


def fd_jacobian(surface: Surface, u: float, v: float, h: float = 1e-6) -> np.ndarray:
    """[Xu Xv] by central differences of the point function alone (not of the AD graph)."""
    def X(a, b):
        return np.array(surface.point(ca.vertcat(a, b))).ravel()
    Xu = (X(u + h, v) - X(u - h, v)) / (2 * h)
    Xv = (X(u, v + h) - X(u, v - h)) / (2 * h)
    return np.c_[Xu, Xv]


def assert_frame(F: np.ndarray) -> None:
    """F orthonormal and right-handed (round-off level)."""
    np.testing.assert_allclose(F.T @ F, np.eye(3), rtol=0, atol=1e-14)
    assert abs(np.linalg.det(F) - 1.0) < 1e-14


# --------------------------------------------------------------------------
# Torus (paper eq. 3), closed forms of physics-notes section 1
# --------------------------------------------------------------------------

@pytest.mark.parametrize("u, v", TORUS_POINTS)
def test_torus_closed_forms(torus, u, v):
    g = torus.evaluate(u, v)
    rho = R2 + R1 * math.sin(u)

    # point
    X_ref = [R1 * math.cos(u), math.cos(v) * rho, math.sin(v) * rho]
    np.testing.assert_allclose(g["X"].ravel(), X_ref, rtol=0, atol=RTOL * (R1 + R2))

    # outward normal, by hand: Xu x Xv = r1 rho (cos u, sin u cos v, sin u sin v);
    # also the class's own closed-form normal (a separate code path)
    n_ref = np.array([math.cos(u), math.sin(u) * math.cos(v), math.sin(u) * math.sin(v)])
    np.testing.assert_allclose(g["F"][:, 2], n_ref, rtol=0, atol=RTOL)
    np.testing.assert_allclose(g["F"][:, 2], torus.normal(g["X"].ravel()), rtol=0, atol=1e-12)

    # orthogonal parametrisation: J = diag(|Xu|, |Xv|) = diag(r1, rho)
    np.testing.assert_allclose(g["J"], np.diag([R1, rho]), rtol=0, atol=RTOL * R2)
    # |Xu| = r1 and |Xv| = rho also from finite differences of the point alone
    # (central differences, h = 1e-6: truncation ~ h^2 |X'''| ~ 1e-13, round-off
    # ~ eps |X| / h ~ 1e-11; 1e-9 is safe)
    Xq = fd_jacobian(torus, u, v)
    np.testing.assert_allclose(np.linalg.norm(Xq, axis=0), [R1, rho], rtol=0, atol=1e-9)
    assert abs(Xq[:, 0] @ Xq[:, 1]) < 1e-9

    K_ref = np.diag([1 / R1, math.sin(u) / rho])
    np.testing.assert_allclose(g["K"], K_ref, rtol=0, atol=RTOL / R1)
    T_ref = [[0.0, math.cos(u) / rho]]
    np.testing.assert_allclose(g["T"], T_ref, rtol=0, atol=RTOL / (R2 - R1))


def test_torus_bottom_of_upright_wheel(torus):
    g = torus.evaluate(math.pi / 2, 3 * math.pi / 2)
    atol = RTOL  # every entry is O(r1 + r2) or O(1): round-off only
    np.testing.assert_allclose(g["X"].ravel(), [0, 0, -(R1 + R2)], rtol=0, atol=atol)
    e1, e2, n = g["F"].T
    np.testing.assert_allclose(n, [0, 0, -1], rtol=0, atol=atol)
    np.testing.assert_allclose(e1, [-1, 0, 0], rtol=0, atol=atol)
    np.testing.assert_allclose(e2, [0, 1, 0], rtol=0, atol=atol)
    np.testing.assert_allclose(g["K"], np.diag([1 / R1, 1 / (R1 + R2)]), rtol=0, atol=RTOL / R1)


# --------------------------------------------------------------------------
# Sphere of radius R in two parametrisations
# --------------------------------------------------------------------------

R_SPHERE = 2.0


def test_sphere_spherical_angles_outward_normal():
    """X = R (sin u cos v, sin u sin v, cos u), u = polar angle in (0, pi).

    Xu x Xv = R^2 sin u (sin u cos v, sin u sin v, cos u) = R sin u * X: for
    sin u > 0 this is the *outward* normal, n = X / R.  Then n_q = X_q / R and
    K = E^T X_q J^-1 / R = J J^-1 / R = I / R (positive: convex, normal out).
    The frame: e1 = Xu/R, e2 = (-sin v, cos v, 0) and e2 . de1/dv = cos u, so
    T = [0, cos u / (R sin u)].
    """
    R = R_SPHERE
    s = Surface(lambda u, v: R * ca.vertcat(ca.sin(u) * ca.cos(v), ca.sin(u) * ca.sin(v), ca.cos(u)),
                name="sphere")
    for u, v in [(0.4, 0.3), (1.2, -2.0), (2.5, 4.0)]:
        g = s.evaluate(u, v)
        X = g["X"].ravel()
        np.testing.assert_allclose(g["F"][:, 2], X / R, rtol=0, atol=RTOL)
        np.testing.assert_allclose(g["K"], np.eye(2) / R, rtol=0, atol=RTOL / R)
        np.testing.assert_allclose(g["J"], np.diag([R, R * math.sin(u)]), rtol=0, atol=RTOL * R)
        np.testing.assert_allclose(g["T"], [[0.0, math.cos(u) / (R * math.sin(u))]], rtol=0,
                                   atol=RTOL / (R * math.sin(u)))
        np.testing.assert_allclose(g["F"][:, 1], [-math.sin(v), math.cos(v), 0], rtol=0, atol=RTOL)
        assert_frame(g["F"])


def test_sphere_lower_hemisphere_monge_patch_inward_normal():
    """X = (u, v, -w), w = sqrt(R^2 - u^2 - v^2): the lower hemisphere as a graph.

    f_x = u/w, f_y = v/w, and Xu x Xv = (-f_x, -f_y, 1) points *up*.  With
    |(-f_x, -f_y, 1)| = R/w, n = (-u, -v, w)/R = -X/R: on the lower hemisphere
    up is *into* the sphere.  Then n_q = -X_q/R and K = -I/R exactly.
    At (u, v) with u*v != 0, Xu . Xv = f_x f_y != 0: the patch is not orthogonal,
    and J^T J must equal the metric [[1+fx^2, fx fy], [fx fy, 1+fy^2]].
    """
    R = R_SPHERE
    s = Surface(lambda u, v: ca.vertcat(u, v, -ca.sqrt(R ** 2 - u ** 2 - v ** 2)), name="bowl")
    for u, v in [(0.6, -0.8), (1.1, 0.9), (-0.3, -1.5)]:
        assert u * v != 0
        g = s.evaluate(u, v)
        X = g["X"].ravel()
        w = math.sqrt(R ** 2 - u ** 2 - v ** 2)
        np.testing.assert_allclose(X, [u, v, -w], rtol=0, atol=RTOL)
        n = g["F"][:, 2]
        assert n[2] > 0  # points up
        np.testing.assert_allclose(n, -X / R, rtol=0, atol=RTOL)
        # relative error of K amplified by the steepness (1 / n_z^3 ~ (R/w)^3 <= 8 here)
        np.testing.assert_allclose(g["K"], -np.eye(2) / R, rtol=0, atol=1e-11 / R)
        fx, fy = u / w, v / w
        metric = np.array([[1 + fx * fx, fx * fy], [fx * fy, 1 + fy * fy]])
        assert abs(metric[0, 1]) > 0.1  # genuinely non-orthogonal
        np.testing.assert_allclose(g["J"].T @ g["J"], metric, rtol=RTOL, atol=0)
        assert_frame(g["F"])


# --------------------------------------------------------------------------
# Plane under a non-orthogonal affine parametrisation
# --------------------------------------------------------------------------

def test_plane_nonorthogonal_affine():
    p0 = np.array([0.5, -1.0, 2.0])
    a = np.array([1.0, 0.5, 0.2])
    b = np.array([0.3, 1.2, -0.4])
    assert abs(a @ b - 0.82) < 1e-15  # a . b != 0
    s = Surface(lambda u, v: ca.DM(p0) + u * ca.DM(a) + v * ca.DM(b), name="plane")
    n_ref = np.cross(a, b) / np.linalg.norm(np.cross(a, b))
    metric = np.array([[a @ a, a @ b], [a @ b, b @ b]])
    for u, v in [(0.0, 0.0), (1.3, -0.7), (-2.0, 3.0)]:
        g = s.evaluate(u, v)
        np.testing.assert_allclose(g["X"].ravel(), p0 + u * a + v * b, rtol=0, atol=1e-14 * 10)
        np.testing.assert_allclose(g["K"], 0, rtol=0, atol=1e-14)
        np.testing.assert_allclose(g["T"], 0, rtol=0, atol=1e-14)
        np.testing.assert_allclose(g["J"].T @ g["J"], metric, rtol=RTOL, atol=0)
        np.testing.assert_allclose(g["F"][:, 2], n_ref, rtol=0, atol=RTOL)
        np.testing.assert_allclose(g["F"][:, 0], a / np.linalg.norm(a), rtol=0, atol=RTOL)
        assert_frame(g["F"])


# --------------------------------------------------------------------------
# Structure of F, J, K on the torus and a non-orthogonal Monge terrain
# --------------------------------------------------------------------------

MONGE_TEXT = "0.3*sin(x)*cos(y) + 0.2*x*y"
MONGE_POINTS = [(0.4, -0.7), (1.3, 0.5), (-1.5, -0.6), (2.2, -1.4)]


def monge_derivs(x, y):
    """Analytic derivatives of f = 0.3 sin x cos y + 0.2 x y (by hand)."""
    f = 0.3 * math.sin(x) * math.cos(y) + 0.2 * x * y
    fx = 0.3 * math.cos(x) * math.cos(y) + 0.2 * y
    fy = -0.3 * math.sin(x) * math.sin(y) + 0.2 * x
    fxx = -0.3 * math.sin(x) * math.cos(y)
    fxy = -0.3 * math.cos(x) * math.sin(y) + 0.2
    fyy = -0.3 * math.sin(x) * math.cos(y)
    return f, fx, fy, fxx, fxy, fyy


@pytest.fixture(scope="module")
def monge():
    return ExpressionTerrain(MONGE_TEXT)


def test_monge_points_are_non_orthogonal():
    # guard: the Monge test points really have f_x f_y != 0 (Xu . Xv != 0)
    for x, y in MONGE_POINTS:
        _, fx, fy, *_ = monge_derivs(x, y)
        assert abs(fx * fy) > 0.01


@pytest.mark.parametrize("which, u, v", [("torus", u, v) for u, v in TORUS_POINTS]
                         + [("monge", x, y) for x, y in MONGE_POINTS])
def test_frame_orthonormal_J_upper_triangular_K_symmetric(torus, monge, which, u, v):
    s = torus if which == "torus" else monge
    g = s.evaluate(u, v)
    F, J, K = g["F"], g["J"], g["K"]
    assert_frame(F)
    # J = E^T [Xu Xv] with e1 = Xu/|Xu|: e2 . Xu = 0 in exact arithmetic; round-off
    # leaves ~1e-18 on the torus, so compare with eps-level of |J|
    assert abs(J[1, 0]) <= 1e-14 * np.linalg.norm(J)
    assert J[0, 0] > 0 and J[1, 1] > 0
    np.testing.assert_array_equal(K, K.T)  # contract: K is returned exactly symmetric
    # e1 along Xu and n normal to both tangents, against finite differences of the point
    Xq = fd_jacobian(s, u, v)
    np.testing.assert_allclose(F[:, 0], Xq[:, 0] / np.linalg.norm(Xq[:, 0]), rtol=0, atol=1e-8)
    np.testing.assert_allclose(F[:, 2] @ Xq, 0, rtol=0, atol=1e-8)
    # J^T J is the metric Xq^T Xq (FD accuracy, see fd_jacobian)
    np.testing.assert_allclose(J.T @ J, Xq.T @ Xq, rtol=0, atol=1e-8 * np.abs(Xq).max() ** 2 + 1e-12)


# --------------------------------------------------------------------------
# Monge patch: K against an independent numpy computation and classical H, Kg
# --------------------------------------------------------------------------

def monge_frame(fx, fy):
    """Gram-Schmidt frame of X = (x, y, f) written out in numpy."""
    Xu, Xv = np.array([1.0, 0.0, fx]), np.array([0.0, 1.0, fy])
    N = np.cross(Xu, Xv)
    n = N / np.linalg.norm(N)
    e1 = Xu / np.linalg.norm(Xu)
    e2 = np.cross(n, e1)
    E = np.c_[e1, e2]
    return Xu, Xv, n, E, E.T @ np.c_[Xu, Xv]


def monge_K_reference(fx, fy, fxx, fxy, fyy):
    _, _, n, _, J = monge_frame(fx, fy)
    # Xuu = (0,0,fxx), Xuv = (0,0,fxy), Xvv = (0,0,fyy): II_ij = f_ij n_z
    II = np.array([[fxx, fxy], [fxy, fyy]]) * n[2]
    Jinv = np.linalg.inv(J)
    return -Jinv.T @ II @ Jinv


def monge_H_Kg(fx, fy, fxx, fxy, fyy):
    W2 = 1 + fx * fx + fy * fy
    H = ((1 + fy * fy) * fxx - 2 * fx * fy * fxy + (1 + fx * fx) * fyy) / (2 * W2 ** 1.5)
    Kg = (fxx * fyy - fxy * fxy) / W2 ** 2
    return H, Kg


def test_monge_sign_convention_simple_cases():
    """Sign check on z = c x^2 before trusting trace(K) = -2H in general.

    At (x, y): fx = 2cx, fxx = 2c, everything else 0, n = (-2cx, 0, 1)/W (up).
    K = -J^-T II J^-1 with J = diag(W, 1), II = diag(2c/W, 0):
    K = diag(-2c / W^3, 0), and H = 2c / (2 W^3) = c / W^3, so trace K = -2H.
    A valley (c > 0, concave seen from above) has K < 0; a ridge (c < 0) K > 0.
    """
    for c, x, y in [(0.5, 0.4, 0.3), (-1.0, 0.0, 0.0), (-1.0, -0.7, 1.2)]:
        t = ExpressionTerrain(lambda X, Y, c=c: c * X ** 2)
        g = t.evaluate(x, y)
        W = math.sqrt(1 + (2 * c * x) ** 2)
        np.testing.assert_allclose(g["K"], np.diag([-2 * c / W ** 3, 0.0]), rtol=0, atol=RTOL)
        H, _ = monge_H_Kg(2 * c * x, 0.0, 2 * c, 0.0, 0.0)
        assert abs(np.trace(g["K"]) + 2 * H) < RTOL
        assert np.sign(g["K"][0, 0]) == -np.sign(c)
    # z = -x^2 at the origin: ridge, K = diag(2, 0) exactly
    g = ExpressionTerrain("-x**2").evaluate(0.0, 0.0)
    np.testing.assert_allclose(g["K"], np.diag([2.0, 0.0]), rtol=0, atol=RTOL)


@pytest.mark.parametrize("x, y", MONGE_POINTS)
def test_monge_K_against_second_fundamental_form(monge, x, y):
    f, fx, fy, fxx, fxy, fyy = monge_derivs(x, y)
    g = monge.evaluate(x, y)
    np.testing.assert_allclose(g["X"].ravel(), [x, y, f], rtol=0, atol=RTOL)
    Xu, Xv, n, E, J = monge_frame(fx, fy)
    np.testing.assert_allclose(g["F"], np.c_[E, n], rtol=0, atol=RTOL)
    np.testing.assert_allclose(g["J"], J, rtol=0, atol=RTOL)
    np.testing.assert_allclose(g["K"], monge_K_reference(fx, fy, fxx, fxy, fyy), rtol=0, atol=RTOL)

    # principal curvatures: eigenvalues of K are -(H -+ sqrt(H^2 - Kg)) (trace K = -2H,
    # det K = Kg, with the sign fixed in test_monge_sign_convention_simple_cases)
    H, Kg = monge_H_Kg(fx, fy, fxx, fxy, fyy)
    k = np.linalg.eigvalsh(g["K"])
    disc = math.sqrt(H * H - Kg)
    np.testing.assert_allclose(k, sorted([-H - disc, -H + disc]), rtol=0, atol=RTOL)
    assert abs(np.trace(g["K"]) + 2 * H) < RTOL
    assert abs(np.linalg.det(g["K"]) - Kg) < RTOL


# --------------------------------------------------------------------------
# T against finite differences of the analytic e1
# --------------------------------------------------------------------------

def T_by_finite_differences(Xq_fun, u, v, h=1e-5):
    """T = e2^T [de1/du de1/dv] J^-1 with e1 = Xu/|Xu| from the analytic Xu,
    differentiated by central differences (truncation ~ h^2 |e1'''| ~ 1e-10,
    round-off ~ eps/h ~ 1e-11)."""
    def e1(a, b):
        Xu = Xq_fun(a, b)[:, 0]
        return Xu / np.linalg.norm(Xu)
    Xq = Xq_fun(u, v)
    N = np.cross(Xq[:, 0], Xq[:, 1])
    n = N / np.linalg.norm(N)
    E1 = e1(u, v)
    e2 = np.cross(n, E1)
    J = np.c_[E1, e2].T @ Xq
    de1 = np.c_[(e1(u + h, v) - e1(u - h, v)) / (2 * h), (e1(u, v + h) - e1(u, v - h)) / (2 * h)]
    return e2 @ de1 @ np.linalg.inv(J)


def monge_Xq(x, y):
    _, fx, fy, *_ = monge_derivs(x, y)
    return np.array([[1.0, 0.0], [0.0, 1.0], [fx, fy]])


def torus_Xq(u, v):
    rho = R2 + R1 * math.sin(u)
    Xu = [-R1 * math.sin(u), R1 * math.cos(u) * math.cos(v), R1 * math.cos(u) * math.sin(v)]
    Xv = [0.0, -math.sin(v) * rho, math.cos(v) * rho]
    return np.c_[Xu, Xv]


@pytest.mark.parametrize("x, y", MONGE_POINTS)
def test_T_monge_against_finite_differences(monge, x, y):
    T_ref = T_by_finite_differences(monge_Xq, x, y)
    assert np.abs(T_ref).max() > 1e-3  # non-trivial on this terrain
    # 1e-8: FD error budget above (~1e-10) with two orders of margin
    np.testing.assert_allclose(monge.evaluate(x, y)["T"].ravel(), T_ref, rtol=0, atol=1e-8)


@pytest.mark.parametrize("u, v", TORUS_POINTS[1:4])
def test_T_torus_against_finite_differences(torus, u, v):
    T_ref = T_by_finite_differences(torus_Xq, u, v)
    # T ~ 1/rho ~ 4/m here; same FD budget scaled by that size
    np.testing.assert_allclose(torus.evaluate(u, v)["T"].ravel(), T_ref, rtol=0, atol=1e-8 * 10)


# --------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------

@pytest.mark.parametrize("args, exc, key, echo", [
    ((0, 0.25), ValueError, "r1", "0"),
    ((-1, 2), ValueError, "r1", "-1"),
    ((0.3, 0.2), ValueError, "r2", "0.2"),
    ((0.3, 0.3), ValueError, "r2", "0.3"),
    (("a", 1), TypeError, "r1", "'a'"),
    ((float("nan"), 1), ValueError, "r1", "nan"),
    ((0.05, float("inf")), ValueError, "r2", "inf"),
    ((True, 2), TypeError, "r1", "True"),
])
def test_torus_bad_input(args, exc, key, echo):
    with pytest.raises(exc) as info:
        Torus(*args)
    assert isinstance(info.value, (InputError, InputTypeError))
    msg = str(info.value)
    assert f"`{key}`" in msg
    assert f"got {echo}" in msg


def test_torus_keyword_r1_zero():
    with pytest.raises(InputError, match=r"`r1` must be > 0.*got 0$"):
        Torus(r1=0, r2=0.25)


def test_surface_bad_param():
    with pytest.raises(InputTypeError, match="param"):
        Surface(42)
    with pytest.raises(InputError, match=r"3 components.*\(2, 1\)"):
        Surface(lambda u, v: ca.vertcat(u, v))
