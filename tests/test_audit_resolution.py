"""The audit knows its limits: slip it cannot see from the samples is reported as unresolved.

Known before the code ran: the single wheel on flat ground rolls without slip for any constant
omega (its relative slip, sampled finely, is ~5e-9, physics-notes section 3); at omega =
(1000, 0, 500) rad/s and 0.01 s between samples the wheel turns about 11 rad between samples, and
finite differences cannot follow it.
"""
import numpy as np

from wmr_casadi import FlatTerrain, Torus, WheelSimulator
from wmr_casadi.results.audit import MAX_ROTATION_PER_SAMPLE, RESOLUTION_LIMIT, audit_poses
from wmr_casadi.simulation.wheel import PAPER_WHEEL_Q0

FAST = [1000.0, 0.0, 500.0]
SLOW = [1.0, 0.0, 0.5]


def run(omega, dt, n=200):
    sim = WheelSimulator(Torus(0.05, 0.25), FlatTerrain(), omega)
    return sim.simulate(PAPER_WHEEL_Q0, t_end=n * dt, dt_out=dt)


def test_coarse_samples_of_a_fast_wheel_are_unresolved_not_slip():
    a = run(FAST, 0.01).audit()
    # the slip it sees is the sampling's: large, and flagged
    assert a.max_relative_slip > 1e-2
    assert not a.resolved
    assert a.suggested_dt() < 0.01
    note = a.resolution_note()
    assert "unresolved" in note and "sample at least every" in note
    assert note in a.summary()


def test_the_suggested_spacing_resolves_the_motion_and_finds_no_slip():
    """Following the advice (at most three times, each a necessary spacing) gives a resolved audit
    whose slip is the model's (rolling without slip: relative slip < 1e-6)."""
    dt = 0.01
    for _ in range(3):
        a = run(FAST, dt).audit()
        if a.resolved:
            break
        new = a.suggested_dt()
        assert new < dt
        dt = new
    assert a.resolved, a.resolution_note()
    assert a.max_relative_slip < RESOLUTION_LIMIT
    # the rotation per sample is then what the spacing promised
    assert float(np.max(a.rotation_per_sample)) <= 0.03 * 1.05


def test_well_sampled_runs_are_resolved():
    for omega, dt in ((SLOW, 0.01), (FAST, 1e-5)):
        a = run(omega, dt).audit()
        assert a.resolved, (omega, dt, a.resolution_note())
        assert np.isnan(a.suggested_dt()) and a.resolution_note() == ""
        assert a.max_relative_slip < 1e-7
        # the error estimate is at the level of the slip it accounts for, not above the limit
        assert a.max_fd_error <= RESOLUTION_LIMIT


def test_real_slip_stays_resolved_and_reported():
    """A rigid sliding drift of known size added to resolved poses: the audit still reports it (the
    differences of a linear function are exact, so the estimate does not grow)."""
    tr = run(SLOW, 0.01)
    drift = 1e-4
    shift = np.array([drift, 0.0, 0.0])[None, None, :] * tr.t[:, None, None]
    a = audit_poses(tr.t, tr.wheel_R, tr.wheel_center + shift, tr.contact_point + shift, tr.r1, tr.r2)
    assert a.resolved
    np.testing.assert_allclose(a.slip_speed[:, 0], drift, atol=1e-8)


def test_rotation_between_samples_is_measured():
    """Spin about the axle at a known rate, sampled at a known spacing: rotation per sample = omega dt."""
    t = np.linspace(0.0, 1.0, 101)
    w = 0.3  # rad/s about world x
    R = np.zeros((len(t), 1, 3, 3))
    c, s = np.cos(w * t), np.sin(w * t)
    R[:, 0, 0, 0] = 1.0
    R[:, 0, 1, 1], R[:, 0, 1, 2], R[:, 0, 2, 1], R[:, 0, 2, 2] = c, -s, s, c
    centre = np.zeros((len(t), 1, 3))
    centre[:, 0, 1] = -0.3 * w * t      # rolling without slip on radius 0.3: c' = -omega x (p - c)
    contact = centre + np.array([0.0, 0.0, -0.3])
    a = audit_poses(t, R, centre, contact, 0.05, 0.25)
    np.testing.assert_allclose(a.rotation_per_sample[:, 0], w * 0.01, rtol=1e-6)
    assert w * 0.01 < MAX_ROTATION_PER_SAMPLE and a.resolved
    assert a.max_slip_speed < 1e-9
