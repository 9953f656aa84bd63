"""Yaw-axis calibration from turns on the spot.

Under a pure rotation about z every y axis should read alike: the relative scales
equalise them. When the log has the IMU yaw, the absolute scale of each axis follows
from the travel the yaw implies, ``S_y · (0, 0, -Δyaw)``: cumulative counts are fitted
against the turned angle (levels, so that white IMU noise does not bias the slope).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from ..errors import InputError
from ..estimator import Estimator, learned
from ..profiles import Profile, resolve_profile
from ..results.calibration import SensorResult, YawCalibration, layout_of
from ..schema import require
from ..sensors import INCH, sensor_matrix


class YawCalibrator(Estimator):
    """Yaw-axis (y) scales of the mouse sensors from turns on the spot (scikit-learn
    style): relative between the sensors always, absolute when the logs have the IMU's
    yaw.

    >>> from ballbot_analysis import sim
    >>> turns = sim.simulate("yaw-turns", "simbot", seed=4, noise=False)
    >>> cal = YawCalibrator(profile="simbot").fit([turns])
    >>> cal.result_.absolute, len(cal.result_.sensors)
    (True, 3)

    Parameters
    ----------
    profile : Profile, str or None
        The robot profile (object, name or path); None: the one the runs name in their
        ``attrs["robot"]``.
    min_turn_deg : float
        The least total turn a run must make.
    """

    result_ = learned("the YawCalibration")
    scales_ = learned("per-sensor scales (absolute when the yaw is logged, else relative)")
    relative_scales_ = learned("per-sensor scales relative to their mean")
    absolute_ = learned("whether the IMU's yaw gave absolute scales")

    def __init__(self, profile: Profile | str | None = None, min_turn_deg: float = 30.0) -> None:
        self.profile = profile
        self.min_turn_deg = min_turn_deg

    def fit(self, runs: Sequence[pd.DataFrame]) -> YawCalibrator:
        """Fit the scales to ``runs`` (canonical logs of turns on the spot)."""
        prof = resolve_profile(self.profile, runs)
        layout = layout_of(prof)
        odo = prof.odometry
        assert odo.type == "mouse"
        n = layout["n_sensors"]
        S = sensor_matrix(odo, prof.ball.radius)[1::2]
        nominal = odo.cpi()[1::2]
        meas, pred = [], []
        absolute = True
        for r in runs:
            src = str(r.attrs.get("source", "run"))
            cols = [f"mouse{i}_y" for i in range(n)]
            require(r, cols, "the yaw-axis calibration")
            d = r[cols].to_numpy(float) * INCH / nominal
            if not np.any(d):
                raise InputError(f"{src}: every yaw-axis count is zero: no turn was measured")
            # levels, not increments: white IMU noise on yaw would bias a fit of increments
            levels = np.cumsum(d, axis=0)
            meas.append(levels)
            # the turn the sensors' own counts say (each y axis sees -turn * S[j, z]): a
            # run that does not turn gives scales of noise, not of the sensors
            with np.errstate(all="ignore"):
                by_counts = float(np.rad2deg(np.ptp(np.median(-levels / S[:, 2], axis=1))))
            by_imu = (float(np.rad2deg(np.ptp(r["yaw"].to_numpy(float))))
                      if "yaw" in r.columns else None)
            if max(by_counts, by_imu or 0.0) < self.min_turn_deg or not np.isfinite(
                    by_counts):
                imu = f"{by_imu:.3g}° by the IMU's yaw, " if by_imu is not None else ""
                raise InputError(f"{src}: the robot turns only {imu}{by_counts:.3g}° by the "
                                 "sensors' yaw counts; a yaw calibration needs turns on the "
                                 f"spot of at least {self.min_turn_deg:g}° "
                                 "(e.g. ballbot simulate yaw-turns)")
            if "yaw" in r.columns and np.ptp(r["yaw"]) > np.deg2rad(self.min_turn_deg):
                turned = r["yaw"].to_numpy(float) - float(r["yaw"].iloc[0])
                pred.append(np.outer(-turned, S[:, 2]))
            else:
                absolute = False
        m = np.vstack(meas)
        if absolute:
            p = np.vstack(pred)
            k = (m * p).sum(0) / (p * p).sum(0)
        else:  # relative only: each axis against the mean of all
            ref = m.mean(1, keepdims=True)
            k = (m * ref).sum(0) / (ref * ref).sum(0)
        rel = k / k.mean()
        cpi_ref = float(odo.nominal_cpi)
        sensors = [SensorResult(j, "y", None, float(k[j] if absolute else rel[j]),
                                float(nominal[j] * (k[j] if absolute else rel[j])), None, None)
                   for j in range(n)]
        self.scales_ = k if absolute else rel
        self.relative_scales_ = rel
        self.absolute_ = absolute
        try:
            self.result_ = YawCalibration("imu-yaw" if absolute else "relative", cpi_ref,
                                          sensors, layout, absolute=absolute,
                                          relative_scales=rel.tolist())
        except InputError as err:
            raise InputError("yaw calibration from " + ", ".join(
                str(r.attrs.get('source', '?')) for r in runs) + f": {err}") from err
        return self
