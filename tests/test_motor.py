"""Drives: allocation identities and limits."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ballbot_analysis.motor import OmniwheelDrive, StatorArray, drive_from_profile

TAU = st.lists(st.floats(-60, 60, allow_nan=False), min_size=3, max_size=3).map(np.array)


@pytest.fixture(scope="module")
def stators(simbot):
    return drive_from_profile(simbot)


def test_stator_geometry_matches_expanded_form():
    """Expanded f_si with the erratum corrected (s_beta s_phi), and p_si · f_si = 0."""
    s = StatorArray(n=6, elevation_deg=40, skew_deg=10, radius_m=0.1013)
    b, g = np.deg2rad(40), np.deg2rad(10)
    for i in range(6):
        ph = 2 * np.pi * i / 6
        f = np.array([-np.cos(ph) * np.sin(b) * np.cos(g) - np.sin(ph) * np.sin(g),
                      -np.sin(b) * np.sin(ph) * np.cos(g) + np.cos(ph) * np.sin(g),
                      np.cos(b) * np.cos(g)])
        p = 0.1013 * np.array([np.cos(ph) * np.cos(b), np.sin(ph) * np.cos(b), np.sin(b)])
        np.testing.assert_allclose(s.directions[i], f, atol=1e-12)
        np.testing.assert_allclose(s.positions[i], p, atol=1e-12)
        assert abs(p @ f) < 1e-12
        np.testing.assert_allclose(s.matrix[:, i], np.cross(p, f), atol=1e-12)
        printed = -np.sin(b) * np.cos(ph) * np.cos(g) + np.cos(ph) * np.sin(g)
        if abs(np.sin(ph) - np.cos(ph)) > 1e-6:
            assert abs(printed - f[1]) > 1e-6  # the printed form is wrong


@given(TAU)
@settings(max_examples=200, deadline=None)
def test_forces_are_the_least_norm_solution(tau):
    s = StatorArray(force_max=40.0)
    F = s.forces(tau)
    np.testing.assert_allclose(s.matrix @ F, tau, atol=1e-9)
    F_ls = np.linalg.lstsq(s.matrix, tau, rcond=None)[0]
    np.testing.assert_allclose(F, F_ls, atol=1e-9)


@given(TAU)
@settings(max_examples=300, deadline=None)
def test_limits_respect_force_max_and_keep_signs(tau):
    s = StatorArray(force_max=40.0)
    u, p = s.limit(tau, method="uniform"), s.limit(tau, method="per_axis")
    for out in (u, p):
        assert np.max(np.abs(s.forces(out))) <= 40.0 * (1 + 1e-12)
        assert np.all(np.sign(out) * np.sign(tau) >= 0)
        assert np.all(np.abs(out) <= np.abs(tau) + 1e-12)
    if np.max(np.abs(s.forces(tau))) <= 40.0:
        np.testing.assert_allclose(u, tau)
    # uniform keeps the direction
    if np.linalg.norm(tau) > 1e-9:
        np.testing.assert_allclose(u / np.linalg.norm(u), tau / np.linalg.norm(tau), atol=1e-9)
    # per-axis keeps at least as much of the minor (least saturated) axis
    j = int(np.argmin(np.abs(tau) / s.axis_torque_max))
    assert abs(p[j]) >= abs(u[j]) - 1e-9


def test_per_axis_keeps_far_more_when_saturated():
    s = StatorArray(force_max=40.0)
    rng = np.random.default_rng(0)
    tau = np.column_stack([rng.normal(0, 3, 2000), rng.normal(0, 3, 2000),
                           rng.normal(0, 20, 2000)])
    sat = np.max(np.abs(s.forces(tau)), 1) > 40
    keep_u = np.abs(s.limit(tau, method="uniform")[sat, :2]).sum()
    keep_p = np.abs(s.limit(tau, method="per_axis")[sat, :2]).sum()
    assert keep_p > 1.5 * keep_u


def test_omniwheel_jacobian_is_the_atlas_formula():
    z, r, rb = np.deg2rad(45), 0.05, 0.105
    d = OmniwheelDrive(zenith_rad=z, wheel_radius_m=r, ball_radius_m=rb)
    c, s = np.cos(z), np.sin(z)
    atlas = (2 * r / (3 * rb)) * np.array([
        [-1 / c, 1 / (2 * c), 1 / (2 * c)],
        [0.0, -np.sqrt(3) / (2 * c), np.sqrt(3) / (2 * c)],
        [1 / (2 * s)] * 3])
    np.testing.assert_allclose(d.jacobian, atlas, atol=1e-12)


def test_omniwheel_identities_and_power_balance():
    d = OmniwheelDrive(azimuths_rad=(0.1, 2.0, 4.0, 5.5), zenith_rad=0.8, signs=(1, -1, 1, 1),
                       wheel_torque_max=5.0)
    rng = np.random.default_rng(2)
    for _ in range(20):
        omega, tau = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(d.ball_rate(d.wheel_rates(omega)), omega, atol=1e-12)
        tw = d.wheel_torques(tau)
        np.testing.assert_allclose(d.torque(tw), tau, atol=1e-12)
        assert tau @ omega == pytest.approx(tw @ d.wheel_rates(omega), rel=1e-10)
        lim = d.limit(10 * tau)
        assert np.max(np.abs(d.wheel_torques(lim))) <= 5.0 * (1 + 1e-12)
