"""Report metrics against truth computed by hand from signals whose answers are known in
closed form (not from the simulator: no shared code with the metrics)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ballbot_analysis.report import metrics as M

FS = 200.0


def _balancing_log(duration=40.0, a_x=0.4, f_x=1.7, a_y=0.25, f_y=0.6, yaw_rate=0.01):
    t = np.arange(int(duration * FS)) / FS
    lean_x = np.deg2rad(a_x) * np.sin(2 * np.pi * f_x * t)
    lean_y = np.deg2rad(a_y) * np.cos(2 * np.pi * f_y * t)
    log = pd.DataFrame({"t": t, "lean_x": lean_x, "lean_y": lean_y, "yaw": yaw_rate * t,
                        "tau_x": 0.5 * np.sin(2 * np.pi * 0.3 * t) + 0.6,
                        "tau_y": 0.4 * np.cos(2 * np.pi * 0.2 * t) - 0.6,
                        "enabled": np.ones(t.size)})
    log.attrs["source"] = "synthetic"
    return log


def test_lean_rms_peak_frequency_and_yaw_drift(simbot):
    a_x, f_x, a_y, yaw_rate = 0.4, 1.7, 0.25, 0.01
    log = _balancing_log(a_x=a_x, f_x=f_x, a_y=a_y, yaw_rate=yaw_rate)
    m = M.balancing(log, simbot, None)
    ep = m["episodes"][0]
    assert m["episodes_count"] == 1 and m["falls"] == 0
    lo, hi = ep["settled_from_s"], ep["settled_to_s"]
    assert hi - lo > 30  # a steady signal is settled nearly all along
    # a sinusoid's RMS is its amplitude over √2 (the window holds many periods)
    assert m["lean_x_rms_deg"] == pytest.approx(a_x / np.sqrt(2), rel=0.01)
    assert m["lean_y_rms_deg"] == pytest.approx(a_y / np.sqrt(2), rel=0.01)
    assert m["lean_x_max_deg"] == pytest.approx(a_x, rel=1e-3)
    # the spectrum peaks at the sinusoid's frequency, within Welch's resolution
    assert m["lean_x_peak_frequency_hz"] == pytest.approx(f_x, abs=0.2)
    # the yaw turns at a known rate over the settled stretch
    assert m["yaw_drift_deg"] == pytest.approx(np.rad2deg(yaw_rate * (hi - lo)), rel=0.01)
    assert m["torque_x_max_nm"] == pytest.approx(1.1, rel=1e-3)


def test_tracking_error_against_a_known_offset():
    t = np.arange(int(20 * FS)) / FS
    x_ref, y_ref = np.clip(0.1 * t, 0, 1.0), np.zeros(t.size)
    amp, w = 0.02, 2 * np.pi * 0.5
    err = amp * np.sin(w * t)  # the path leaves the reference sideways by err
    log = pd.DataFrame({"t": t, "x_ref": x_ref, "y_ref": y_ref,
                        "lean_x": np.zeros(t.size), "lean_y": np.zeros(t.size)})
    pos = pd.DataFrame({"t": t, "x": x_ref, "y": y_ref + err})
    out = M.trajectory_metrics(log, pos, tolerance_m=0.03)
    assert out["tracking_error_max_m"] == pytest.approx(amp, rel=1e-4)
    # 10 whole periods: the RMS of a sine is its amplitude over √2
    assert out["tracking_error_rms_m"] == pytest.approx(amp / np.sqrt(2), rel=1e-3)
    # the plan ends when the reference stops (t = 10 s); arrival: the first time the path
    # is within the tolerance of the goal (1, 0), from 5 s before that on
    near = (np.hypot(x_ref - 1.0, err) <= 0.03) & (t >= 5.0)
    assert out["arrival_time_s"] == pytest.approx(t[np.argmax(near)], abs=1e-9)
    assert 9.7 < out["arrival_time_s"] < 10.0
    assert out["lateness_s"] == pytest.approx(out["arrival_time_s"] - 10.0, abs=2 / FS)


def test_return_time_after_a_push(simbot):
    t0, rise, tau, peak, tol = 5.0, 1.0, 0.8, 0.2, 0.05
    t = np.arange(int(20 * FS)) / FS
    fx = np.where((t >= t0) & (t < t0 + 0.1), 30.0, 0.0)
    d = np.where(t < t0, 0.0, np.where(t < t0 + rise, peak * (t - t0) / rise,
                                       peak * np.exp(-(t - t0 - rise) / tau)))
    log = pd.DataFrame({"t": t, "force_x": fx, "force_y": np.zeros(t.size)})
    pos = pd.DataFrame({"t": t, "x": d, "y": np.zeros(t.size)})
    out = M.station_keeping(log, pos, simbot, tolerance_m=tol)
    assert out["push_source"] == "force sensor" and out["pushes_detected"] == 1
    p = out["pushes"][0]
    assert p["t"] == pytest.approx(t0, abs=1 / FS)
    assert p["peak_force_n"] == pytest.approx(30.0)
    assert p["displacement_max_m"] == pytest.approx(peak, rel=1e-3)
    # back within the tolerance when peak e^(-s/tau) = tol
    want = rise + tau * np.log(peak / tol)
    assert p["return_time_s"] == pytest.approx(want, abs=1.5 / FS)
    assert p["return_offset_m"] == pytest.approx(peak * np.exp(-(15.0 - rise) / tau), abs=1e-6)
