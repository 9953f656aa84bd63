"""Mouse-sensor CPI calibration from back-and-forth series.

Per series: reconstruct the path with the nominal CPI, take its main axis by PCA
(scikit-learn), project, find the turning points (the extremum of every half-wave
between zero crossings) and the stroke lengths. Across series, the per-sensor
distances solve ``S_sens l_sens = l_avg``; ``k_i = l_sens_i / l_ref`` gives
``cpi_effective = CPI_ref k_i`` and ``cpi_setting = CPI_ref / k_i``.

- ``l1`` (the report's): shares are the normalised absolute rolling-axis readings of
  the series' unit rotation — 1/2 for the facing sensor, 1/4 for the others.
- ``pinv`` (exact, default): the distance the S⁺ reconstruction gives along the main
  axis as a function of every sensor's scale; solved first linearly (its sensitivity
  matrix), then exactly (Gauss–Newton on the reconstruction itself).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise
from typing import Literal

import numpy as np
import pandas as pd
from scipy.optimize import least_squares
from sklearn.decomposition import PCA

from ..errors import ConfigError, InputError
from ..estimator import Estimator, learned
from ..profiles import Profile, resolve_profile
from ..reconstruct import trajectory
from ..results.calibration import CpiCalibration, SensorResult, SeriesResult, layout_of
from ..schema import require
from ..sensors import sensor_matrix

Method = Literal["pinv", "l1"]


def turning_points(s: np.ndarray, hysteresis: float = 0.2) -> np.ndarray:
    """Indices of the extremum of each half-wave of the centred signal ``s``.

    A half-wave runs between zero crossings; the sign only flips once ``|s|`` exceeds
    ``hysteresis`` × max|s|, so sensor noise near zero adds no spurious turning point.
    """
    thr = hysteresis * np.max(np.abs(s))
    sign = np.where(s > thr, 1, np.where(s < -thr, -1, 0))
    known = np.nonzero(sign)[0]
    if known.size == 0:
        return np.zeros(0, int)
    filled = sign[known][np.searchsorted(known, np.arange(s.size), side="right").clip(1) - 1]
    filled[: known[0]] = sign[known[0]]
    edges = np.nonzero(np.diff(filled) != 0)[0] + 1
    bounds = np.r_[0, edges, s.size]
    return np.array([a + int(np.argmax(np.abs(s[a:b]))) for a, b in pairwise(bounds)
                     if b > a], int)


def end_values(s: np.ndarray, turns: np.ndarray, tol: float) -> np.ndarray:
    """The position at each turning point: the median over the stopper plateau (samples
    within ``tol`` of the extremum, contiguous around it), not the noisy extremum itself,
    whose maximum over a plateau of noisy samples is biased outward."""
    out = np.empty(turns.size)
    for j, i in enumerate(turns):
        near = np.abs(s - s[i]) <= tol
        a = i
        while a > 0 and near[a - 1]:
            a -= 1
        b = i
        while b + 1 < s.size and near[b + 1]:
            b += 1
        out[j] = np.median(s[a:b + 1])
    return out


def analyse_series(log: pd.DataFrame, profile: Profile, min_explained: float = 0.95,
                   plateau_tol_m: float = 0.0003) -> SeriesResult:
    """One back-and-forth series: direction (body frame), facing sensor, strokes."""
    src = str(log.attrs.get("source", "run"))
    odo = profile.odometry
    assert odo.type == "mouse"
    cols = [f"mouse{i}_x" for i in range(len(odo.sensors))]
    require(log, cols, "the CPI calibration")
    if not np.any(log[cols].to_numpy()):
        raise InputError(f"{src}: every rolling-axis count is zero: the ball did not move "
                         "(or the sensors were not read)")
    traj = trajectory(log, profile)
    xy = traj[["x", "y"]].to_numpy()
    pca = PCA(n_components=2).fit(xy)
    explained = float(pca.explained_variance_ratio_[0])
    if explained < min_explained:
        raise InputError(f"{src}: no dominant axis of motion (the main axis explains "
                         f"{explained:.1%} of the motion, expected at least {min_explained:.0%}"
                         "): was the robot pushed along one line?")
    axis = pca.components_[0]
    yaw = float(np.median(log["yaw"].to_numpy()))
    c, s = np.cos(yaw), np.sin(yaw)
    body = np.array([c * axis[0] + s * axis[1], -s * axis[0] + c * axis[1]])
    dirs = np.array([d.direction[:2] for d in odo.sensors])
    facing = int(np.argmax(np.abs(dirs @ body)))
    if dirs[facing] @ body < 0:
        axis, body = -axis, -body
    proj = (xy - xy.mean(0)) @ axis
    turns = turning_points(proj)
    strokes = np.abs(np.diff(end_values(proj, turns, plateau_tol_m)))
    if strokes.size < 2:
        raise InputError(f"{src}: found {strokes.size} stroke(s) between stoppers, expected "
                         "at least two (push the robot back and forth several times)")
    return SeriesResult(src, float(np.rad2deg(np.arctan2(body[1], body[0]))), facing,
                        strokes.tolist(), float(strokes.mean()),
                        float(strokes.std(ddof=1)), explained, traj["t"].to_numpy(), xy,
                        axis, proj, turns)


def _unit_rotation(profile: Profile, direction_deg: float) -> np.ndarray:
    """Ball rotation relative to the body (body frame) for unit travel along a direction."""
    a = np.deg2rad(direction_deg)
    return np.array([-np.sin(a), np.cos(a), 0.0]) / profile.ball.radius


def l1_shares(profile: Profile, directions_deg: Sequence[float]) -> np.ndarray:
    """The ``l1`` method's shares: per series direction (degrees, body frame), each sensor's
    normalised absolute rolling-axis reading of a unit rotation."""
    odo = profile.odometry
    assert odo.type == "mouse"
    S = sensor_matrix(odo, profile.ball.radius)[0::2]
    rows = [np.abs(S @ _unit_rotation(profile, d)) for d in directions_deg]
    return np.array([r / r.sum() for r in rows])


def reconstructed_travel(profile: Profile, direction_deg: float, k: np.ndarray) -> np.ndarray:
    """Planar travel (body frame) the S⁺ reconstruction gives for unit true travel along
    ``direction_deg`` when the rolling axes read ``k`` times the truth."""
    odo = profile.odometry
    assert odo.type == "mouse"
    S = sensor_matrix(odo, profile.ball.radius)
    scale = np.ones(S.shape[0])
    scale[0::2] = k
    w = np.linalg.pinv(S) @ (scale * (S @ _unit_rotation(profile, direction_deg)))
    return profile.ball.radius * np.array([w[1], -w[0]])


def pinv_sensitivity(profile: Profile, directions_deg: Sequence[float]) -> np.ndarray:
    """∂(reconstructed distance)/∂k_j at k = 1, per series (rows sum to 1)."""
    odo = profile.odometry
    assert odo.type == "mouse"
    n = len(odo.sensors)
    S = sensor_matrix(odo, profile.ball.radius)
    P = np.linalg.pinv(S)
    r = profile.ball.radius
    rows = []
    for d in directions_deg:
        w0 = _unit_rotation(profile, d)
        u = np.array([r * w0[1], -r * w0[0]])  # unit travel direction
        row = []
        for j in range(n):
            dw = P[:, 2 * j] * (S[2 * j] @ w0)
            row.append(float(u @ np.array([r * dw[1], -r * dw[0]])))
        rows.append(row)
    return np.array(rows)


def solve(profile: Profile, series: Sequence[SeriesResult], method: Method,
          ref_distance_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-sensor scales k (ordered by sensor) and their covariance."""
    n = len(profile.odometry.sensors)  # type: ignore[union-attr]
    by = {s.facing_sensor: s for s in series}
    order = [by[i] for i in range(n)]
    dirs = [s.direction_deg for s in order]
    l_avg = np.array([s.mean_m for s in order])
    var = np.array([s.std_m**2 / len(s.strokes) for s in order])
    if method == "l1":  # the report's: the series runs along its facing sensor
        odo = profile.odometry
        assert odo.type == "mouse"
        facing = [float(np.rad2deg(np.arctan2(odo.sensors[i].direction[1],
                                              odo.sensors[i].direction[0]))) for i in range(n)]
        A = l1_shares(profile, facing)
    else:
        A = pinv_sensitivity(profile, dirs)
    k = np.linalg.solve(A, l_avg) / ref_distance_m
    J = A
    if method == "pinv":
        # exact: unknown true directions δ_i and scales k reproduce the measured length
        # and body-frame direction of every series (2 equations per series)
        meas = np.deg2rad(dirs)

        def resid(z: np.ndarray) -> np.ndarray:
            kk, delta = z[:n], z[n:]
            out = []
            for i in range(n):
                r = reconstructed_travel(profile, float(np.rad2deg(delta[i])), kk)
                ang = np.arctan2(r[1], r[0]) - meas[i]
                out += [np.hypot(*r) - l_avg[i] / ref_distance_m,
                        float(np.arctan2(np.sin(ang), np.cos(ang)))]
            return np.array(out)

        fit = least_squares(resid, np.r_[k, meas], xtol=1e-15, ftol=1e-15, gtol=1e-15)
        k = fit.x[:n]
        J = np.asarray(fit.jac)[0::2, :n]  # sensitivity of the lengths to the scales
    Jinv = np.linalg.inv(J)
    cov = Jinv @ np.diag(var / ref_distance_m**2) @ Jinv.T
    return k, cov


class CpiCalibrator(Estimator):
    """CPI calibration from one back-and-forth series per sensor (scikit-learn style).

    >>> from ballbot_analysis import sim
    >>> cpi = [3400, 3400, 3300, 3400, 3500, 3400]  # the sensors' true CPI: x0, y0, x1, ...
    >>> runs = [sim.simulate("cpi-series", "simbot", seed=i, facing_sensor=i, noise=False,
    ...                      cpi_true=cpi) for i in range(3)]
    >>> cal = CpiCalibrator(method="pinv", ref_distance_m=0.30).fit(runs)
    >>> [round(s.cpi_effective) for s in cal.result_.sensors]
    [3400, 3300, 3500]

    Parameters
    ----------
    method : {"pinv", "l1"}
        ``pinv``: the exact least-squares solution; ``l1``: each series attributed to
        its facing sensor (a report of how far that shortcut is off).
    cpi_ref : float or None
        The CPI the scales refer to (default: the profile's nominal CPI).
    ref_distance_m : float
        The reference travel of each stroke (stopper spacing minus twice the offset).
    profile : Profile, str or None
        The robot profile; None: the one the runs name in their ``attrs["robot"]`` (set
        by ingest and by the simulator).
    min_explained : float
        The least share of a series' motion along its main axis.
    """

    result_ = learned("the CpiCalibration")
    series_ = learned("the analysed series, by facing sensor")
    scales_ = learned("per-sensor scales against the reference travel")
    scales_cov_ = learned("their covariance")

    def __init__(self, method: Method = "pinv", cpi_ref: float | None = None,
                 ref_distance_m: float | None = None, profile: Profile | str | None = None,
                 min_explained: float = 0.95) -> None:
        self.method = method
        self.cpi_ref = cpi_ref
        self.ref_distance_m = ref_distance_m
        self.profile = profile
        self.min_explained = min_explained

    def fit(self, runs: Sequence[pd.DataFrame]) -> CpiCalibrator:
        """Fit the CPI to ``runs``: one back-and-forth series (canonical log) per sensor."""
        prof = resolve_profile(self.profile, runs)
        layout = layout_of(prof)
        if self.method not in ("pinv", "l1"):
            raise ConfigError(f"method: expected 'pinv' or 'l1', found {self.method!r}")
        if not (isinstance(self.ref_distance_m, int | float)
                and np.isfinite(self.ref_distance_m) and self.ref_distance_m > 0):
            raise ConfigError("ref_distance_m: expected the reference travel in metres "
                              f"(stopper spacing minus twice the offset), found "
                              f"{self.ref_distance_m!r}")
        n = layout["n_sensors"]
        series = [analyse_series(r, prof, self.min_explained) for r in runs]
        seen: dict[int, str] = {}
        for s in series:
            if s.facing_sensor in seen:
                raise InputError(f"{s.source} and {seen[s.facing_sensor]} both face sensor "
                                 f"{s.facing_sensor}: each series must face another sensor")
            seen[s.facing_sensor] = s.source
        if len(series) != n:
            missing = sorted(set(range(n)) - set(seen))
            raise InputError(f"expected one series per sensor ({n}), found {len(series)}; "
                             f"no series faces sensor(s) {missing}")
        odo = prof.odometry
        assert odo.type == "mouse"
        cpi_ref = float(self.cpi_ref or odo.nominal_cpi)
        k, cov = solve(prof, series, self.method, self.ref_distance_m)
        std = np.sqrt(np.clip(np.diag(cov), 0, None))
        sensors = [SensorResult(j, "x", float(k[j] * self.ref_distance_m), float(k[j]),
                                float(cpi_ref * k[j]), float(cpi_ref * std[j]),
                                float(cpi_ref / k[j])) for j in range(n)]
        self.series_ = sorted(series, key=lambda s: s.facing_sensor)
        self.scales_ = k
        self.scales_cov_ = cov
        try:
            self.result_ = CpiCalibration(self.method, cpi_ref, sensors, layout,
                                          ref_distance_m=self.ref_distance_m,
                                          series=self.series_)
        except InputError as err:
            raise InputError("CPI calibration from " + ", ".join(
                str(r.attrs.get('source', '?')) for r in runs) + f": {err}") from err
        return self
