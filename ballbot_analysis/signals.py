"""Signal processing shared by the stages: a smoothing differentiator for logs whose
time steps jitter, and body rates from the orientation angles for robots without a gyro.

The differentiator fits a quadratic to the samples within ``±window_s / 2`` of each
sample, by least squares on the *actual* time stamps (so jitter does not bias it), and
returns the fitted slope at that sample. For a symmetric window the slope's noise is
``sigma / sqrt(sum(tau_j**2))`` (``tau_j`` the neighbours' time offsets); that gain is
returned with the derivative so that a stage can weight the derived signal honestly.

The spectra are Welch's: the signal cut into half-overlapping segments, each with its
mean removed and a periodic Hann window applied, the periodograms averaged and scaled to
a one-sided density per hertz (so ``sum(psd) * df`` is the signal's variance).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from .frames import body_rates

DEFAULT_WINDOW_S = 0.05


def derivative_weights(t: np.ndarray, window_s: float = DEFAULT_WINDOW_S
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The local quadratic fit's slope as a weighted sum of neighbours, for the time
    stamps ``t``: ``(idx, weights, noise gain)``, each row one sample's window, so that
    the derivative of any signal on these stamps is ``sum(weights * v[idx], axis=1)``
    (:func:`apply_weights`). Rows whose fit is singular have NaN weights."""
    t = np.asarray(t, float)
    n = t.size
    step = float(np.median(np.diff(t)))
    k = max(2, round(window_s / 2 / step))
    k = min(k, (n - 1) // 2)
    offsets = np.arange(-k, k + 1)
    # near the ends the window slides inward (a one-sided fit) instead of shrinking
    i = np.arange(n)
    shift = np.clip(k - i, 0, None) - np.clip(i + k - (n - 1), 0, None)
    idx = i[:, None] + shift[:, None] + offsets[None, :]
    tau = t[idx] - t[:, None]
    # least squares y = a + b tau + c tau^2 per row: the slope row of (X'X)^-1 X'
    X = np.stack([np.ones_like(tau), tau, tau**2], axis=-1)
    XtX = np.einsum("nki,nkj->nij", X, X)
    good = np.abs(np.linalg.det(XtX)) > 0
    weights = np.full(tau.shape, np.nan)
    gain = np.full(n, np.nan)
    inv = np.linalg.inv(XtX[good])
    weights[good] = np.einsum("nj,nkj->nk", inv[:, 1, :], X[good])
    gain[good] = np.sqrt(inv[:, 1, 1])  # std of the slope per unit noise of v
    return idx, weights, gain


def apply_weights(idx: np.ndarray, weights: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The derivative of ``v`` with :func:`derivative_weights`' operator (NaN where a
    sample of the window is)."""
    y = np.asarray(v, float)[idx]
    return np.where(np.isfinite(y).all(axis=1), np.sum(weights * np.nan_to_num(y), axis=1),
                    np.nan)


def smooth_derivative(t: np.ndarray, v: np.ndarray, window_s: float = DEFAULT_WINDOW_S
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``(dv/dt, noise gain)`` per sample, from a local quadratic fit over ``window_s``.

    The window holds at least two neighbours on each side (fewer at the ends, where the
    fit is one-sided). A NaN inside a window makes that sample's derivative NaN; the
    noise gain is in 1/s (multiply by the noise of ``v``).
    """
    t = np.asarray(t, float)
    if t.size < 3:
        return np.full(t.size, np.nan), np.full(t.size, np.nan)
    idx, weights, gain = derivative_weights(t, window_s)
    return apply_weights(idx, weights, v), gain


def rates_from_angles(log: pd.DataFrame, window_s: float = DEFAULT_WINDOW_S
                      ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Body rates (what a gyro would read) from ``lean_x, lean_y`` (and ``yaw`` for
    ``rate_z``), by :func:`smooth_derivative` of the angles and the exact Euler-rate to
    body-rate map of :func:`ballbot_analysis.frames.body_rates`.

    Returns the columns and a description for ``attrs["derived"]`` (method, window,
    the median and largest noise gain in 1/s)."""
    t = log["t"].to_numpy(float)
    lx, ly = log["lean_x"].to_numpy(float), log["lean_y"].to_numpy(float)
    dlx, g = smooth_derivative(t, lx, window_s)
    dly, _ = smooth_derivative(t, ly, window_s)
    has_yaw = "yaw" in log.columns
    dyaw = smooth_derivative(t, log["yaw"].to_numpy(float), window_s)[0] if has_yaw \
        else np.zeros_like(t)
    w = body_rates(lx, ly, dyaw, dlx, dly)
    cols = {"rate_x": w[:, 0], "rate_y": w[:, 1]}
    if has_yaw:
        cols["rate_z"] = w[:, 2]
    finite = g[np.isfinite(g)]
    info = {"method": "local quadratic fit on the time stamps, body rates from the "
                      "angle rates", "window_s": float(window_s),
            "from": ["lean_x", "lean_y", *(["yaw"] if has_yaw else [])],
            "noise_gain_per_s_median": float(np.median(finite)) if finite.size else None,
            "noise_gain_per_s_max": float(np.max(finite)) if finite.size else None}
    return cols, info


def welch_psd(v: np.ndarray, fs: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """Welch's one-sided power spectral density of ``v`` sampled at ``fs`` Hz:
    ``(frequency Hz, PSD per Hz)``, from segments of ``nperseg`` samples (at most the
    signal's length) overlapping by half, each detrended by its mean and weighted by a
    periodic Hann window."""
    v = np.asarray(v, float)
    n = min(int(nperseg), v.size)
    if n < 2:
        return np.zeros(0), np.zeros(0)
    step = n - n // 2
    starts = np.arange(0, v.size - n + 1, step)
    segs = v[starts[:, None] + np.arange(n)]
    segs = segs - segs.mean(axis=1, keepdims=True)
    win = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)
    spec = np.abs(np.fft.rfft(segs * win, axis=1)) ** 2
    psd = spec.mean(axis=0) / (fs * float(np.sum(win ** 2)))
    psd[1:n // 2 + (n % 2)] *= 2.0  # one-sided: every bin but 0 (and Nyquist) twice
    return np.fft.rfftfreq(n, 1.0 / fs), psd


def zero_phase_bandpass(x: np.ndarray, fs: float, lo: float, hi: float, order: int = 2,
                        axis: int = 0) -> np.ndarray:
    """``x`` band-passed to ``lo``-``hi`` Hz with no phase shift: the gain of a
    Butterworth band-pass of ``order`` (designed by the bilinear transform) applied
    forward and back, ``1 / (1 + q**(2 order))`` with ``q = (W**2 - W0**2) / (B W)``,
    ``W = 2 fs tan(pi f / fs)`` the pre-warped frequency, ``W0**2`` the product and
    ``B`` the difference of the warped edges, applied in the frequency domain to the
    signal extended at both ends by its odd reflection (so its ends do not ring)."""
    x = np.moveaxis(np.asarray(x, float), axis, 0)
    n = x.shape[0]
    pad = min(n - 1, max(3, int(np.ceil(3.0 * fs / lo))))
    ext = np.concatenate([2 * x[:1] - x[pad:0:-1], x, 2 * x[-1:] - x[-2:-pad - 2:-1]])
    m = ext.shape[0]
    f = np.fft.rfftfreq(m, 1.0 / fs)
    warp = 2.0 * fs * np.tan(np.pi * np.minimum(f, 0.5 * fs * (1 - 1e-12)) / fs)
    w1, w2 = (2.0 * fs * np.tan(np.pi * e / fs) for e in (lo, hi))
    with np.errstate(divide="ignore"):
        q = (warp ** 2 - w1 * w2) / ((w2 - w1) * warp)
    gain = 1.0 / (1.0 + q ** (2 * order))
    shape = (-1,) + (1,) * (ext.ndim - 1)
    out = np.fft.irfft(np.fft.rfft(ext, axis=0) * gain.reshape(shape), n=m, axis=0)
    return np.moveaxis(out[pad:pad + n], 0, axis)


def savgol_derivative(v: np.ndarray, window: int, polyorder: int, delta: float
                      ) -> np.ndarray:
    """The first derivative of ``v`` (samples ``delta`` apart) by Savitzky-Golay: at
    each sample the slope of the least-squares polynomial of ``polyorder`` through the
    ``window`` (odd) samples centred on it; within half a window of either end, the
    slope of the polynomial through the first (last) ``window`` samples."""
    v = np.asarray(v, float)
    n, h = v.size, window // 2
    if window % 2 == 0 or window > n or polyorder >= window:
        raise ValueError(f"window: expected an odd length above the order {polyorder} "
                         f"and at most the signal's {n} samples, found {window}")
    pos = np.arange(window, dtype=float)
    fit = np.linalg.pinv(np.vander(pos - h, polyorder + 1, increasing=True))
    out = np.empty(n)
    out[h:n - h] = np.lib.stride_tricks.sliding_window_view(v, window) @ fit[1]
    if h:
        powers = np.arange(1, polyorder + 1)
        for seg, at, rows in ((v[:window], pos[:h] - h, slice(0, h)),
                              (v[n - window:], pos[-h:] - h, slice(n - h, n))):
            a = fit @ seg  # the end window's polynomial, about its centre
            out[rows] = (powers * a[1:]) @ (at[None, :] ** (powers - 1)[:, None])
    return out / delta
