"""Per-plane signals for identification, from a canonical log.

Plane x: theta from the rolling rotation about +y, phi = lean_x, phi' its rate from
the gyro (gyro y when upright), T = tau_y. Plane y: theta from the rotation about -x,
phi = lean_y, phi' its rate (-gyro x when upright), T = -tau_x. The odometry's and the
gyro's body-frame readings are turned into the planar coordinates with the lean
(:func:`~ballbot_analysis.reconstruct.plane_rotation_increments`,
:func:`~ballbot_analysis.frames.lean_rates`). theta' comes from count increments
(centred over two ticks, so that it sits on the tick like the gyro), never from
differentiated angles.

Gaps (NaN in any signal, a missing tick) are not filled: ``valid`` marks the ticks whose
signals and neighbouring increments are all there and whose step is the log's usual
one, and the estimators use only windows made entirely of valid ticks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InputError
from ..frames import lean_rates
from ..profiles import Profile
from ..reconstruct import plane_rotation_increments, relative_rotation_increments
from ..results.calibration import effective_cpi
from ..schema import require


@dataclass(frozen=True)
class PlaneData:
    plane: str
    t: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    dtheta: np.ndarray
    dphi: np.ndarray
    torque: np.ndarray  # zero-order held from each tick to the next
    source: str
    valid: np.ndarray | None = None  # ticks usable by the estimators (None: all)
    #: friction known and held, not fitted: (mu_v, mu_c) in the torque's unit, e.g. a
    #: voltage drive's back-EMF from the profile
    known_friction: tuple[float, float] = (0.0, 0.0)
    #: mouse odometry: how theta moves per relative change of each axis's CPI,
    #: d theta / d ln(cpi_a), (axes, ticks); None for encoders
    theta_cpi: np.ndarray | None = None

    def usable(self) -> np.ndarray:
        """The ticks the estimators may use (all of them when no validity mask is set)."""
        return np.ones(self.t.size, bool) if self.valid is None else self.valid

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t)))


JITTER_MAX = 3.0


def engaged_ticks(log: pd.DataFrame, profile: Profile | None = None) -> np.ndarray:
    """Ticks inside the log's balancing episodes (start to fall, abort or motors off)."""
    from ..episodes import episode_mask, episodes

    taus = [c for c in ("tau_x", "tau_y") if c in log.columns]
    if taus and not np.any(np.nan_to_num(log[taus].to_numpy(float))):
        return np.ones(len(log), bool)  # the motors never driven: the free dynamics
    return episode_mask(log, episodes(log, profile))


def plane_data(log: pd.DataFrame, profile: Profile, calibration: Any = None,
               torque: bool = True, cpi_sensitivity: bool = True) -> dict[str, PlaneData]:
    """Both planes' signals; ``torque=False`` for logs without it (torque left NaN);
    ``cpi_sensitivity=False`` leaves out ``theta_cpi`` (what only the identification's
    intervals need)."""
    src = str(log.attrs.get("source", "log"))
    need = ["t", "lean_x", "lean_y", "rate_x", "rate_y"] + (["tau_x", "tau_y"] if torque
                                                              else [])
    require(log, need, f"identification (lean, gyro{' and torque' if torque else ''})")
    cpi = None
    if profile.odometry.type == "mouse":
        cpi = effective_cpi(profile, calibration)
    d_theta = _plane_increments(log, profile, cpi)
    t = log["t"].to_numpy(float)
    dt = np.diff(t)
    finite = np.all(np.isfinite(log[need].to_numpy(float)), axis=1)
    finite &= np.all(np.isfinite(d_theta), axis=1)
    step = np.r_[dt, np.median(dt)]
    # jitter is not a gap: an unbroken step up to JITTER_MAX x the median keeps its
    # ticks (the model holds the torque over each actual interval); a longer one is a gap
    regular = (step > 0) & (step <= JITTER_MAX * np.median(dt))
    # tick k needs its signals, the increments into k and k+1, and a regular step
    valid = finite & np.r_[finite[1:], False] & regular & np.r_[True, regular[:-1]]
    # and the controller driving the motors: idle rows (lying on the floor) and falls
    # are not the balancing dynamics the model describes
    engaged = engaged_ticks(log, profile)
    if not engaged.any():
        from ..episodes import no_balancing_reason

        raise InputError(f"{src}: no balancing episode to identify from (no balancing found: "
                         f"{no_balancing_reason(log, profile)})")
    valid &= engaged
    if not valid.any():
        raise InputError(f"{src}: no tick has all of {', '.join(need)} and the odometry "
                         "(all NaN, or no regular time step)")
    d_theta = np.nan_to_num(d_theta)
    out = {}
    nan = pd.Series(np.full(t.size, np.nan))
    tau_x, tau_y = (log["tau_x"], log["tau_y"]) if torque else (nan, nan)
    # the gyro's body rates as the leans' own rates (a sideways lean scales the y gyro
    # by its cosine); without a yaw rate, the body's yaw is taken as still
    w = log[["rate_x", "rate_y"]].to_numpy(float)
    w_z = log["rate_z"].to_numpy(float) if "rate_z" in log.columns else np.zeros(t.size)
    d_lx, d_ly = lean_rates(log["lean_x"].to_numpy(float), log["lean_y"].to_numpy(float),
                            np.column_stack([w, np.nan_to_num(w_z)]))
    sens = _cpi_sensitivity(log, profile, cpi) if cpi is not None and cpi_sensitivity \
        else None
    for j, (plane, inc, lean, rate, tq) in enumerate((
            ("x", d_theta[:, 0], log["lean_x"], d_lx, tau_y),
            ("y", d_theta[:, 1], log["lean_y"], d_ly, -tau_x))):
        theta = np.cumsum(inc)
        rate_mean = np.r_[0.0, inc[1:] / dt]  # mean over (t_k-1, t_k]
        dtheta = 0.5 * (rate_mean + np.r_[rate_mean[1:], rate_mean[-1]])
        out[plane] = PlaneData(plane, t, theta, lean.to_numpy(float), dtheta,
                               np.asarray(rate, float), np.asarray(tq, float), src, valid,
                               theta_cpi=None if sens is None else sens[:, :, j])
    return out


def _plane_increments(log: pd.DataFrame, profile: Profile, cpi: np.ndarray | None
                      ) -> np.ndarray:
    """Per tick the rolling rotation increments of both planes (ticks, 2)."""
    return plane_rotation_increments(log, relative_rotation_increments(log, profile, cpi))


CPI_STEP = 1e-4  # relative CPI change of the sensitivity's central difference


def _cpi_sensitivity(log: pd.DataFrame, profile: Profile, cpi: np.ndarray) -> np.ndarray:
    """d theta / d ln(cpi_a) per mouse axis a, per tick and plane (axes, ticks, 2), by a
    central difference (the increments are counts over CPIs, then turned through the
    lean: smooth in each CPI); NaN ticks count as no motion, like theta's own."""
    out = np.empty((cpi.size, len(log), 2))
    for a in range(cpi.size):
        up, down = cpi.copy(), cpi.copy()
        up[a] *= 1 + CPI_STEP
        down[a] *= 1 - CPI_STEP
        diff = (np.nan_to_num(_plane_increments(log, profile, up))
                - np.nan_to_num(_plane_increments(log, profile, down)))
        out[a] = np.cumsum(diff, axis=0) / (2 * CPI_STEP)
    return out
