"""Signal processing shared by the stages: a smoothing differentiator for logs whose
time steps jitter, and body rates from the orientation angles for robots without a gyro.

The differentiator fits a quadratic to the samples within ``±window_s / 2`` of each
sample, by least squares on the *actual* time stamps (so jitter does not bias it), and
returns the fitted slope at that sample. For a symmetric window the slope's noise is
``sigma / sqrt(sum(tau_j**2))`` (``tau_j`` the neighbours' time offsets); that gain is
returned with the derivative so that a stage can weight the derived signal honestly.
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
