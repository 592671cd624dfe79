"""The planning surface (wmr_casadi.grids.closing): the closing of a height grid by a ball, against closed forms.

Notation: ``R`` the wheel's outer radius (``r1 + r2`` of the paper's vehicle, 0.3 m), ``R' = (1 + e) R``
the closing ball, ``d`` the grid step, ``b(u) = sqrt(r^2 - u^2)`` the upper half of a circle of radius
``r`` and ``K(r, u) = r^2 / (r^2 - u^2)^(3/2) = |b''(u)|`` its curvature term.  The wheel's centre
height over a profile ``f`` at ``y`` is the upper envelope ``c_f(y) = max_s f(s) + b(s - y)``
(physics notes, section 6); the tests compute it by brute force over a fine lattice of ``s``
(step ``d / 50``, aligned with the nodes), for the true profile ``h`` and for the piecewise-linear
interpolant of the closed grid.

Tolerances, derived once (``eta`` below).  At a node ``y_j``:

* lower side: ``c_closed(y_j) >= max over nodes of C_i + b(y_i - y_j) = dilate(C)_j`` (the nodes are
  among the ``s``), and for ``e = 0`` ``dilate(C) = dilate(z)`` exactly (a closing); ``dilate(z)_j`` is
  the envelope of ``h`` sampled at the nodes, short of ``c_h(y_j)`` by at most
  ``(d / 2)^2 / 2 max |g''|`` with ``g = h + b``, where the maximum of ``g`` is at a smooth point
  (corners of the test profiles are at nodes, and a concave corner is never a maximum):
  ``d^2 / 8 (max |h''| + K(R, u_L + d))``, ``u_L = R L / sqrt(1 + L^2)`` the offset of a contact of
  slope ``L = max |h'|`` from the centre (the contact slope is the ground's);
* upper side: on a segment of the interpolant ``C + b`` lies below the chord of its end values plus
  the chord error of ``b``, ``d^2 / 8 K(R, u_L + d)`` (the closing's slopes are at most ``L`` away from
  the edges: dilation and erosion are maxima and minima of translates).

The brute force itself misses a smooth maximum by at most ``(d / 50)^2 / 8`` times the same ``|g''|``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from wmr_casadi.errors import InputError, InputTypeError
from wmr_casadi.grids.closing import (ClosedSurface, close_grid, concave_curvature, curvature_reading_bound,
                                      dilate, erode)
from wmr_casadi.grids.generate import add_rocks, generate_terrain
from wmr_casadi.models.vehicle import VehicleParams

R = VehicleParams().r1 + VehicleParams().r2          # the paper's vehicle: 0.3 m
E = 0.2
RP = (1 + E) * R
EPS = np.finfo(float).eps


def K(r, u):
    """|b''(u)| for the circle of radius r: the largest second derivative of its arc within offset u."""
    return r * r / (r * r - u * u) ** 1.5


def eta(r, d, slope, h2):
    """The sampling / chord error at a node (module docstring): d^2 / 8 (max|h''| + K(r, u_L + d))."""
    u = r * slope / math.sqrt(1 + slope * slope) + d
    return d * d / 8 * (h2 + K(r, u))


def envelope(f, at, r, lo, hi, step):
    """Brute force: max over s = y + k step in [lo, hi], |s - y| <= r, of f(s) + b(s - y), for each y in ``at``."""
    n = int(math.floor(r / step))
    k = step * np.arange(-n, n + 1)
    cap = np.sqrt(np.maximum(r * r - k * k, 0.0))
    out = np.empty(len(at))
    for a in range(0, len(at), 64):
        s = at[a:a + 64, None] + k[None, :]
        val = np.where((s >= lo - 1e-12) & (s <= hi + 1e-12), f(np.clip(s, lo, hi)) + cap, -np.inf)
        out[a:a + 64] = val.max(axis=1)
    return out


def profile_grid(h, half, d, rows=3):
    """A grid whose heights are h(y), the same on every row (a vertical profile): x, y, z."""
    n = int(round(half / d))
    y = d * np.arange(-n, n + 1)
    x = d * np.arange(rows)
    return x, y, np.tile(h(y), (rows, 1))


# --------------------------------------------------------------------------------------------
# the profiles: a V trough narrower than the wheel, and a stone
# --------------------------------------------------------------------------------------------

W, DEPTH = 0.1, 0.1                                    # V trough: rims at +-W, slope 1, apex at 0


def v_trough(s):
    return -DEPTH / W * np.maximum(W - np.abs(s), 0.0)


A, SIGMA = 0.05, 0.04                                  # stone: 5 cm high, 8 cm between inflections
CUT = np.exp(-8.0)                                     # cut to flat ground at 4 sigma (slope jump 2e-3)


def stone(s):
    g = (np.exp(-s * s / (2 * SIGMA ** 2)) - CUT) / (1 - CUT)
    return A * np.maximum(g, 0.0)


def stone_slope(s):
    return -s / SIGMA ** 2 * A * np.exp(-s * s / (2 * SIGMA ** 2)) / (1 - CUT)


# (profile, step, largest |h'|, largest |h''|): the V's corners are at nodes and its flanks straight
PROFILES = {
    "V trough": (v_trough, 0.01, DEPTH / W, 0.0),
    "stone": (stone, 0.005, A / SIGMA * math.exp(-0.5) / (1 - CUT), A / SIGMA ** 2 / (1 - CUT)),
}
HALF = 1.5                                             # profiles on [-1.5, 1.5] m
INNER = 0.45                                           # |y| <= 0.45: farther than 2 R' + R from the edges


def wheel_centres(name, margin, at_mid=False):
    """Closed surface, the nodes checked, the true and the closed centre heights there, and eta."""
    h, d, slope, h2 = PROFILES[name]
    x, y, z = profile_grid(h, HALF, d)
    surf = close_grid(x, y, z, R, margin=margin)
    at = y[np.abs(y) <= INNER] + (d / 2 if at_mid else 0.0)
    step = d / 50
    true = envelope(h, at, R, y[0], y[-1], step)
    closed = envelope(lambda s: np.interp(s, y, surf.z[0]), at, R, y[0], y[-1], step)
    brute = step ** 2 / 8 * (h2 + K(R, R * slope / math.sqrt(1 + slope ** 2) + d))
    return surf, at, true, closed, eta(R, d, slope, h2) + brute


@pytest.mark.parametrize("name", PROFILES)
def test_the_wheel_on_the_closing_by_R_has_the_true_centre_heights(name):
    surf, at, true, closed, tol = wheel_centres(name, margin=0.0)
    assert np.ptp(surf.z, axis=0).max() == 0.0                   # the rows stay equal: a profile
    assert surf.radius == R and surf.margin == 0.0
    assert surf.bound <= 1e-12                                    # dilate(closing) = dilate(z) at the nodes
    assert np.max(np.abs(closed - true)) <= tol, (np.max(np.abs(closed - true)), tol)
    assert surf.max_fill > 10 * tol          # the closing changed the profile: the equality is not trivial


def test_the_V_is_filled_by_the_arc_of_the_ball():
    """The ball centred over the apex rests on the rims (nodes): its arc fills the V, ``sqrt(r^2 - W^2) - r`` at 0."""
    h, d, slope, _ = PROFILES["V trough"]
    x, y, z = profile_grid(h, HALF, d)
    for margin in (0.0, E):
        surf = close_grid(x, y, z, R, margin=margin)
        r = surf.radius
        inside = np.abs(y) <= W
        arc = math.sqrt(r * r - W * W) - np.sqrt(r * r - y[inside] ** 2)
        # the rims, the flat ground and the apex ball are at nodes: no sampling error at all
        assert np.max(np.abs(surf.z[0, inside] - arc)) <= 1e-12
        assert np.array_equal(surf.z[0, ~inside], z[0, ~inside])
    # the true centre over the apex rests on the rims (the brute force agrees with the closed form)
    true0 = envelope(h, np.array([0.0]), R, y[0], y[-1], d / 50)[0]
    assert abs(true0 - math.sqrt(R * R - W * W)) <= 1e-12


@pytest.mark.parametrize("name", PROFILES)
def test_the_planning_closing_raises_the_centre_by_at_most_the_bound_and_by_the_bound(name):
    surf, at, true, closed, tol = wheel_centres(name, margin=E)
    excess = closed - true
    assert surf.radius == pytest.approx(RP) and surf.wheel_radius == R and surf.margin == E
    assert np.all(excess >= -tol)                                 # never lower than on the true ground
    assert excess.max() <= surf.bound + tol                       # at most the reported bound
    assert excess.max() >= surf.bound - tol                       # and attained: not vacuous
    assert surf.bound > 10 * tol                                  # far from round-off or sampling
    assert np.all(surf.centre_excess >= 0) and surf.centre_excess.max() == surf.bound


def test_the_bound_of_the_V_is_the_closed_form():
    """Over the apex the wheel sits in the R' arc, at ``sqrt(R'^2 - W^2) - R' + R``, and on the truth at
    ``sqrt(R^2 - W^2)``: the excess ``f(R) - f(R')``, ``f(r) = r - sqrt(r^2 - W^2)``, is the largest
    (away from the apex the wheel reaches the rim).  Rims and apex are nodes, so at the apex both grid
    quantities are exact; elsewhere the grid excess is short of the exact one by at most ``eta``."""
    h, d, slope, h2 = PROFILES["V trough"]
    x, y, z = profile_grid(h, HALF, d)
    surf = close_grid(x, y, z, R, margin=E)
    f = lambda r: r - math.sqrt(r * r - W * W)  # noqa: E731
    exact = f(R) - f(RP)
    assert exact == pytest.approx(2.989e-3, abs=1e-6)
    assert exact - 1e-12 <= surf.bound <= exact + eta(R, d, slope, h2)
    assert surf.bound_at[1] == pytest.approx(0.0, abs=1e-12)
    assert surf.max_fill == pytest.approx(DEPTH - f(RP), abs=1e-12)     # the apex
    assert surf.max_fill_at[1] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("name", PROFILES)
def test_between_nodes_the_excess_stays_within_its_bound(name):
    """Between nodes the lower side still holds to ``eta`` (the nodes are among the contacts sampled), and
    the excess is at most ``bound_between_nodes``: Lipschitz from the nearest node plus the chord term.
    The term is needed: midway between nodes the wheel over the stone's filled base rises 2.60 mm above
    the truth, past the 2.35 mm of the nodes (the grid's balls sit at nodes)."""
    for margin in (0.0, E):
        surf, at, true, closed, tol = wheel_centres(name, margin=margin, at_mid=True)
        excess = closed - true
        assert np.all(excess >= -tol)
        assert math.isfinite(surf.bound_between_nodes)
        assert excess.max() <= surf.bound_between_nodes + tol


def fillet(r):
    """The ball of radius r resting on the ground and touching the stone: (s_f, t_f).

    Tangent to the stone at s_f with its centre at height r: ``(r - h)^2 (1 + h'^2) = r^2`` with
    ``h' < 0``, on the stone's convex cap (|s| < sigma), by bisection; ``t_f = s_f + sqrt(r^2 - (r - h)^2)``
    is where it touches the ground."""
    def phi(s):
        return stone_slope(s) * (r - stone(s)) + math.sqrt(r * r - (r - stone(s)) ** 2)
    lo, hi = 1e-9, SIGMA
    assert phi(lo) > 0 > phi(hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if phi(mid) > 0 else (lo, mid)
    s_f = 0.5 * (lo + hi)
    return s_f, s_f + math.sqrt(r * r - (r - stone(s_f)) ** 2)


def test_the_stone_keeps_its_crest_and_its_base_is_filled_by_arcs_of_R_prime():
    """Closed form: the ball rolling over the stone touches its convex cap at s(t) in [0, s_f] while
    its centre t is in [0, t_f], and the ground beyond.  So the closing is the stone on |s| <= s_f
    (crest kept), the arc ``A(s) = R' - sqrt(R'^2 - (|s| - t_f)^2)`` of the ball at t_f on
    s_f <= |s| <= t_f (base filled), the ground beyond.

    Grid: at a crest node p, ``0 <= C - z <= min over nodes t of c(t) - b(t - p) - h(p)``, with c the
    exact dilation (``dilate(z) <= c``), smooth and concave near ``t*(p)`` (a convex contact), so the
    miss is at most ``d^2 / 8 K(R', u + d / 2)``.  In the base, the ball's centre sits at a node:
    ``C <= R' - sqrt(R'^2 - (|s| - t_b)^2)`` with ``t_b`` the first node past t_f (the ground ball there),
    a first-order lift, and ``C >= A - eta`` (``dilate(z) >= c - eta``)."""
    h, d, slope, h2 = PROFILES["stone"]
    x, y, z = profile_grid(h, HALF, d)
    surf = close_grid(x, y, z, R, margin=E)
    C = surf.z[0]
    s_f, t_f = fillet(RP)
    assert 0.015 < s_f < 0.025 and 0.18 < t_f < 0.2                 # the stone is narrow for the ball
    # the ball at t_f has its centre at R' (brute force: resting on the ground and the stone at once)
    c_tf = envelope(h, np.array([t_f]), RP, y[0], y[-1], d / 50)[0]
    assert abs(c_tf - RP) <= 1e-6
    ay = np.abs(y)
    # crest: nodes whose touching ball t*(p) is a node spacing short of the kink at t_f
    slope_c = -stone_slope(s_f)
    t_star = ay + RP * np.abs(stone_slope(ay)) / np.sqrt(1 + stone_slope(ay) ** 2)
    crest = (ay <= s_f) & (t_star + d <= t_f)
    assert crest.sum() >= 7
    tol_crest = d * d / 8 * K(RP, RP * slope_c / math.sqrt(1 + slope_c ** 2) + d / 2)
    assert C[ay == 0] == z[0, ay == 0]                             # the top: the ball right above it
    assert np.all(C[crest] - z[0, crest] <= tol_crest)
    # base: between the two arcs, the exact one and the one of the ground ball at the next node
    base = (ay > s_f) & (ay < t_f)
    t_b = d * math.ceil(t_f / d)
    upper = RP - np.sqrt(RP * RP - (ay[base] - t_b) ** 2)
    exact = RP - np.sqrt(RP * RP - (ay[base] - t_f) ** 2)
    assert np.all(C[base] <= upper + 1e-12)
    assert np.all(C[base] >= exact - eta(RP, d, slope, h2))
    # filled, not kept: where the exact arc is above the stone by more than 2 eta, so is the closing
    clear = exact - z[0, base] > 2 * eta(RP, d, slope, h2)
    assert clear.sum() > 0.8 * base.sum() and np.all(C[base][clear] > z[0, base][clear])
    assert np.max(upper - exact) < d * 0.7                         # the lift is below d times the slope
    # beyond: the ground is kept
    assert np.max(C[ay >= t_b] - z[0, ay >= t_b]) <= 1e-12


# --------------------------------------------------------------------------------------------
# curvature
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", PROFILES)
def test_the_closed_profile_is_less_concave_than_the_wheel(name):
    """``curvature_reading_bound`` is what the reading can be on a profile touched from above at every
    node by discs of R' (the balls of the erosion), given its largest one-sided slope: ``1 / R'`` up
    to ``O(d^2 / R'^2)``.  It is below the wheel's ``1 / R``; the input is far more concave."""
    h, d, _, _ = PROFILES[name]
    x, y, z = profile_grid(h, HALF, d)
    surf = close_grid(x, y, z, R, margin=E)
    kx, ky = concave_curvature(x, y, surf.z)
    assert kx == 0.0
    s1 = np.max(np.abs(np.diff(surf.z[0]))) / d
    bound = curvature_reading_bound(RP, d, s1)
    roundoff = 8 * EPS * np.max(np.abs(surf.z)) / d ** 2           # of a second difference of the heights
    assert ky <= bound + roundoff
    assert 1 / RP < bound < 1 / RP * (1 + d * d / RP ** 2)
    assert bound < 1 / R
    assert concave_curvature(x, y, z)[1] > 2 / R
    if name == "V trough":
        # the arc over the apex is centred at a node: its reading there is 2 / (R' + sqrt(R'^2 - d^2))
        assert ky >= 2 / (RP + math.sqrt(RP * RP - d * d)) - 1e-9
    # a closing by R itself conforms to the wheel: its arcs read 1 / R, more than the planning bound
    assert concave_curvature(x, y, close_grid(x, y, z, R, margin=0.0).z)[1] > bound


def test_the_reading_bound_is_the_reading_on_the_arc():
    d, r = 0.02, RP
    # at the top of an arc: 2 (r - sqrt(r^2 - d^2)) / d^2, a hair above 1 / r
    top = 2 / (r + math.sqrt(r * r - d * d))
    assert curvature_reading_bound(r, d, 0.0) == pytest.approx(top, rel=1e-9)
    # sampled on an arc of r, the reading never exceeds the bound
    xs = d * np.arange(-10, 11)
    for c in (0.0, 0.013, -0.071):
        f = -np.sqrt(r * r - (xs - c) ** 2)
        s1 = np.max(np.abs(np.diff(f))) / d
        _, k = concave_curvature(np.array([0.0]), xs, f[None, :])
        assert k <= curvature_reading_bound(r, d, s1)
    with pytest.raises(InputError, match="no curvature bound"):
        curvature_reading_bound(0.05, 0.02, 3.0)
    with pytest.raises(InputError, match="`slope` must be >= 0"):
        curvature_reading_bound(r, d, -1.0)


def test_a_resolved_stone_on_a_slope_in_2d_is_less_concave_than_the_wheel():
    """In 2-D the reading's cross-slope can differ from the touching ball's, and the proof of the
    reading bound does not apply; the reading tends to 1 / R' as the grid is refined (2.84, 2.80, 2.79
    at 2, 1, 0.5 cm for this stone).  What the wheel needs is below its own 1 / R."""
    d = 0.02
    x = d * np.arange(-25, 26)
    X, Y = np.meshgrid(x, x, indexing="ij")
    z = A * np.exp(-(X ** 2 + Y ** 2) / (2 * SIGMA ** 2)) + 0.1 * X
    surf = close_grid(x, x, z, R, margin=E)
    assert max(concave_curvature(x, x, surf.z)) < 1 / R
    assert max(concave_curvature(x, x, z)) > 2 / R


# --------------------------------------------------------------------------------------------
# what a closing is: extensive, increasing, idempotent; edges; a brute-force reference
# --------------------------------------------------------------------------------------------

def rough_grid():
    x, y, z = generate_terrain((0.0, 1.98, 0.0, 1.58), 0.02, 0.035, 0.35, seed=3)
    return x, y, add_rocks(x, y, z, 20, seed=3) + 1234.5        # heights far from 0, as on a real DEM


def test_the_closing_is_above_the_input_increasing_and_idempotent():
    x, y, z = rough_grid()
    surf = close_grid(x, y, z, R, margin=E)
    C = surf.z
    roundoff = 16 * EPS * (np.max(np.abs(z)) + RP)
    assert np.all(C >= z)                                           # exactly: not up to round-off
    assert np.max(np.abs(close_grid(x, y, C, R, margin=E).z - C)) <= roundoff
    # the ball's centre heights are those of the input (the adjunction), for the ball R'
    step = (0.02, 0.02)
    assert np.max(np.abs(dilate(C, step, RP) - dilate(z, step, RP))) <= roundoff
    assert np.max(np.abs(erode(dilate(z, step, RP), step, RP) - C)) <= roundoff
    # increasing: more ground, more closing
    bump = np.zeros_like(z)
    bump[40:45, 30:33] = 0.03
    assert np.all(close_grid(x, y, z + bump, R, margin=E).z >= C - roundoff)
    # e = 0: the wheel's centre heights are unchanged, so the bound is round-off
    assert close_grid(x, y, z, R, margin=0.0).bound <= roundoff
    assert surf.bound > 0


def brute_dilate(x, y, z, r):
    X, Y = np.meshgrid(x, y, indexing="ij")
    out = np.empty_like(z)
    for i in range(len(x)):
        for j in range(len(y)):
            rho2 = (X - x[i]) ** 2 + (Y - y[j]) ** 2
            inside = rho2 <= r * r
            out[i, j] = np.max(z[inside] + np.sqrt(r * r - rho2[inside]))
    return out


def test_against_a_brute_force_closing_with_its_edges():
    """Node by node over the grid only (what lies outside is not there), on a grid with dx != dy and a
    high wall along the first row: nothing wraps to the last row."""
    rng = np.random.default_rng(11)
    x, y = 1.0 + 0.05 * np.arange(13), -2.0 + 0.04 * np.arange(11)
    z = rng.normal(0.0, 0.03, (13, 11))
    z[0, :] += 1.0
    r_wheel = 0.137 / 1.2                                            # no offset within 1e-3 of the sphere
    surf = close_grid(x, y, z, r_wheel, margin=E)
    ref = -brute_dilate(x, y, -brute_dilate(x, y, z, 0.137), 0.137)
    assert np.max(np.abs(surf.z - np.maximum(ref, z))) <= 1e-12
    no_wall = z.copy()
    no_wall[0, :] -= 1.0
    far = np.abs(x - x[-1]) <= 0.137                                  # 0.47 m from the wall, > 2 R'
    assert np.array_equal(surf.z[far], close_grid(x, y, no_wall, r_wheel, margin=E).z[far])
    ex = brute_dilate(x, y, surf.z, r_wheel) - brute_dilate(x, y, z, r_wheel)
    assert surf.bound == pytest.approx(ex.max(), abs=1e-12)


# --------------------------------------------------------------------------------------------
# 2-D: a pit, planes
# --------------------------------------------------------------------------------------------

def test_a_pit_narrower_than_the_wheel_is_filled():
    """A round pit 0.5 m deep, radius a = 0.15 m (nodes with |p| < a).  The ball over the centre node
    rests on the nearest ground nodes, at exactly a: ``C <= sqrt(R'^2 - a^2) - sqrt(R'^2 - |p|^2)``
    within R' of the centre.  Every point of the rim circle has a ground node within ``d sqrt 2``, so the
    ball centred anywhere over the pit rests no lower than on a rim of radius ``a + d sqrt 2``, and the
    centre of the pit is closed at least to ``sqrt(R'^2 - (a + d sqrt 2)^2) - R'``."""
    d, a, depth = 0.01, 0.15, 0.5
    x = d * np.arange(-60, 61)
    X, Y = np.meshgrid(x, x, indexing="ij")
    rho = np.hypot(X, Y)
    z = np.where(rho < a, -depth, 0.0)
    surf = close_grid(x, x, z, R, margin=E)
    C = surf.z
    near = rho <= RP
    cap = math.sqrt(RP ** 2 - a ** 2) - np.sqrt(RP ** 2 - rho[near] ** 2)
    assert np.all(C[near] <= np.maximum(cap, 0.0) + 1e-12)
    centre = C[60, 60]
    assert math.sqrt(RP ** 2 - (a + d * math.sqrt(2)) ** 2) - RP <= centre <= math.sqrt(RP ** 2 - a ** 2) - RP + 1e-12
    assert np.all(C >= z) and np.min(C[rho < a]) > -0.05                # 0.5 m deep, closed to under 5 cm
    assert surf.max_fill > depth - 0.05
    assert surf.bound > 0.0


def test_a_flat_plane_is_unchanged_and_an_inclined_one_nearly():
    """Horizontal: every ball rests on its own node; exactly unchanged.  Inclined, slope g: the ball
    touching p is centred at t* = p - R' g / sqrt(1 + g^2), between nodes; the nearest node misses by at
    most ``(dx^2 + dy^2) / 8 K(R', |u*| + h / 2)`` (away from the edges, where the ball comes from outside)."""
    dx, dy = 0.02, 0.025
    x, y = dx * np.arange(80), 10.0 + dy * np.arange(60)
    flat = np.full((80, 60), 2.5)
    surf = close_grid(x, y, flat, R, margin=E)
    assert np.array_equal(surf.z, flat) and surf.bound == 0.0 and surf.max_fill == 0.0
    g = np.array([0.3, -0.2])
    plane = 2.5 + g[0] * x[:, None] + g[1] * y[None, :]
    C = close_grid(x, y, plane, R, margin=E).z
    gn = float(np.hypot(*g))
    u = RP * gn / math.sqrt(1 + gn * gn) + math.hypot(dx, dy) / 2
    tol = (dx * dx + dy * dy) / 8 * K(RP, u)
    inner = (slice(int(2 * RP / dx) + 1, -int(2 * RP / dx) - 1), slice(int(2 * RP / dy) + 1, -int(2 * RP / dy) - 1))
    lift = C[inner] - plane[inner]
    assert np.all(lift >= 0) and lift.max() <= tol
    assert np.all(C >= plane)                                          # the edges too


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------

X0, Y0 = 0.02 * np.arange(30), 0.02 * np.arange(20)
Z0 = np.zeros((30, 20))


@pytest.mark.parametrize("kwargs, error, match", [
    ({"z": np.where(np.arange(600).reshape(30, 20) == 47, np.nan, 0.0)}, InputError,
     r"`z` must hold finite heights: 1 are NaN or infinite, the first at index \(2, 7\)"),
    ({"z": np.zeros((20, 30))}, InputError, r"`z` must be shape \(len\(x\), len\(y\)\) = \(30, 20\)"),
    ({"wheel_radius": 0.0}, InputError, r"`wheel_radius` must be > 0 \(m\), got 0.0"),
    ({"wheel_radius": -0.3}, InputError, r"`wheel_radius` must be > 0"),
    ({"wheel_radius": float("nan")}, InputError, r"`wheel_radius` must be finite"),
    ({"wheel_radius": "0.3"}, InputTypeError, r"`wheel_radius` must be a number"),
    ({"margin": -0.1}, InputError, r"`margin` must be >= 0"),
    ({"margin": float("inf")}, InputError, r"`margin` must be finite"),
    ({"x": 0.5 * np.arange(30)}, InputError, r"shorter than the grid step along x, 0.5 m.*resample the grid"),
    ({"x": np.r_[0.02 * np.arange(29), 0.6]}, InputError, r"`x` must be uniformly spaced"),
    ({"y": Y0[::-1]}, InputError, r"`y` must be strictly increasing"),
    ({"x": np.zeros((30, 1))}, InputError, r"`x` must be a 1-D array"),
])
def test_bad_input_is_refused_with_the_argument_named(kwargs, error, match):
    args = {"x": X0, "y": Y0, "z": Z0, "wheel_radius": R, "margin": E} | kwargs
    with pytest.raises(error, match=match):
        close_grid(**args)


def test_a_grid_far_finer_than_the_wheel_is_refused():
    x = 1e-4 * np.arange(700)
    with pytest.raises(InputError, match="offsets, more than"):
        close_grid(x, x, np.zeros((700, 700)), R)


def test_the_result_type():
    surf = close_grid(X0, Y0, Z0 + 0.1, R)
    assert isinstance(surf, ClosedSurface) and surf.margin == E and surf.radius == pytest.approx(RP)
    assert surf.z.shape == Z0.shape and surf.centre_excess.shape == Z0.shape
