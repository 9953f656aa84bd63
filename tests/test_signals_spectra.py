"""The numpy Welch spectrum, zero-phase band-pass and Savitzky-Golay derivative against
scipy.signal's own (an independent implementation: the package does not import it)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, savgol_filter, sosfiltfilt, welch

from ballbot_analysis.signals import savgol_derivative, welch_psd, zero_phase_bandpass


@pytest.mark.parametrize(("n", "nperseg"), [(5000, 1024), (333, 64), (1001, 257), (50, 50)])
def test_welch_matches_scipy(n, nperseg):
    v = np.random.default_rng(n).standard_normal(n) + 0.3
    f, p = welch(v, fs=100.0, nperseg=nperseg)
    f2, p2 = welch_psd(v, 100.0, nperseg)
    np.testing.assert_allclose(f2, f)
    np.testing.assert_allclose(p2, p, rtol=1e-10, atol=1e-14 * p.max())


def test_welch_integrates_to_the_variance():
    v = np.random.default_rng(3).standard_normal(2 ** 14)
    f, p = welch_psd(v, 50.0, 512)
    assert np.sum(p) * (f[1] - f[0]) == pytest.approx(np.var(v), rel=0.05)


@pytest.mark.parametrize(("fs", "n"), [(100.0, 3000), (200.0, 4001), (97.3, 1234)])
def test_band_pass_matches_filtfilt_away_from_the_ends(fs, n):
    rng = np.random.default_rng(int(fs))
    t = np.arange(n) / fs
    x = (np.cumsum(rng.standard_normal((n, 2)), axis=0) * 0.01
         + np.sin(2 * np.pi * 2 * t)[:, None] + 0.5 * t[:, None])
    ref = sosfiltfilt(butter(2, [1.0, 5.0], btype="band", fs=fs, output="sos"), x, axis=0)
    got = zero_phase_bandpass(x, fs, 1.0, 5.0)
    k = int(2 * fs)  # the filters differ in how they start and end
    assert np.abs(got - ref)[k:-k].max() < 1e-3 * np.abs(ref).max()


def test_band_pass_gain_at_the_centre_and_outside():
    fs, n = 100.0, 20000
    t = np.arange(n) / fs
    centre = np.sqrt(1.0 * 5.0)
    for f, gain in ((centre, 1.0), (0.1, 0.0), (30.0, 0.0)):
        y = zero_phase_bandpass(np.sin(2 * np.pi * f * t), fs, 1.0, 5.0)[2000:-2000]
        assert np.sqrt(2) * y.std() == pytest.approx(gain, abs=0.01)


@pytest.mark.parametrize(("n", "window", "order"), [(500, 21, 3), (100, 99, 3), (7, 7, 3),
                                                    (9, 5, 2)])
def test_savgol_derivative_matches_scipy(n, window, order):
    x = np.cumsum(np.random.default_rng(n).standard_normal(n))
    ref = savgol_filter(x, window, order, deriv=1, delta=0.01)
    np.testing.assert_allclose(savgol_derivative(x, window, order, 0.01), ref,
                               atol=1e-10 * np.abs(ref).max())


def test_savgol_derivative_of_a_cubic_is_exact():
    t = np.linspace(0, 2, 201)
    got = savgol_derivative(1 + t - 2 * t ** 2 + 0.5 * t ** 3, 11, 3, t[1] - t[0])
    np.testing.assert_allclose(got, 1 - 4 * t + 1.5 * t ** 2, atol=1e-9)
    with pytest.raises(ValueError, match="window"):
        savgol_derivative(t[:5], 7, 3, 0.01)
