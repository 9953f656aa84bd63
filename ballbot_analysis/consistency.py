"""Frame consistency from the log alone: do the lean axes, the torque and the odometry
agree with each other?

A balancing robot catches its lean by rolling the ball toward it: the ball accelerates
toward the lean, and the controller's torque in each plane follows the lean of that
plane. So the plane vectors ``lean = (lean_x, lean_y)``, ``torque = (tau_y, -tau_x)``
(the planes' drive torques) and the ball's acceleration in the body's heading frame
should point the same way. For each pair the best 2-D rotation and the best reflection
between them are fitted:

- a rotation by about 0°: consistent;
- a rotation by a clear angle: the IMU is mounted turned about z relative to the drive
  (the fix is ``[imu] mounting = ["<angle> deg", "0 deg", "0 deg"]``);
- a reflection: two lean axes swapped, or one with its sign flipped (which one follows
  from the reflection's angle).

Where the robot turns, the ball does not spin on the floor, so the odometry's ball
rotation about z (relative to the body) must be minus the yaw's turn: a slope of -1
means the yaw or the odometry's yaw sense is flipped, another slope a wrong CPI of the
yaw-sensing axes or a wrong geometry.

The agreement (0-1) says how much the signals tell; below 0.3 (torque) or 0.5 (ball
acceleration) the check cannot tell. Only the settled parts of the balancing episodes
are used: idle rows and falls follow no control law.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from .profiles import Profile

# below these agreements a check cannot tell: the ball's acceleration is a double
# derivative of the odometry, much noisier than the torque (spurious fits at 0.37 seen)
AGREEMENT_MIN = {"torque": 0.3, "ball acceleration": 0.5}
ANGLE_WARN_DEG = 20.0


def fit_rotation(u: np.ndarray, v: np.ndarray) -> dict[str, Any]:
    """The rotation (and the reflection) of 2-D vectors ``u`` that best matches ``v``.

    Returns the angles in degrees and the agreement of each, 1 for a perfect match."""
    ok = np.all(np.isfinite(u), axis=1) & np.all(np.isfinite(v), axis=1)
    u, v = u[ok] - u[ok].mean(0), v[ok] - v[ok].mean(0)
    norm = float(np.sqrt(np.sum(u**2) * np.sum(v**2)))
    if norm == 0:
        return {"rotation_deg": 0.0, "rotation_agreement": 0.0, "reflection_deg": 0.0,
                "reflection_agreement": 0.0}
    c, s = float(np.sum(u * v)), float(np.sum(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]))
    m = u * [1.0, -1.0]  # reflected across the x axis
    cr, sr = float(np.sum(m * v)), float(np.sum(m[:, 0] * v[:, 1] - m[:, 1] * v[:, 0]))
    return {"rotation_deg": float(np.rad2deg(np.arctan2(s, c))),
            "rotation_agreement": float(np.hypot(c, s) / norm),
            "reflection_deg": float(np.rad2deg(np.arctan2(sr, cr))),
            "reflection_agreement": float(np.hypot(cr, sr) / norm)}


def _verdict(name: str, fit: dict[str, Any]) -> tuple[str, str | None]:
    rot, ref = fit["rotation_agreement"], fit["reflection_agreement"]
    if max(rot, ref) < AGREEMENT_MIN[name]:
        return "cannot tell", None
    if ref > 1.2 * rot:
        a = fit["reflection_deg"]
        fix = min(((0.0, "lean_y has its sign flipped"), (180.0, "lean_x has its sign "
                   "flipped"), (90.0, "lean_x and lean_y are swapped"), (-90.0, "lean_x and "
                   "lean_y are swapped and both flipped")),
                  key=lambda f: abs((a - f[0] + 180) % 360 - 180))[1]
        return "mirrored", (f"the lean and the {name} are mirrored (reflection at {a:.0f}°, "
                            f"agreement {ref:.2f}): {fix} in the profile's source.map "
                            "(fix the field or set sign = -1)")
    a = fit["rotation_deg"]
    if abs(a) > ANGLE_WARN_DEG:
        return "rotated", (f"the lean and the {name} disagree by a rotation of about {a:.0f}° "
                           f"(agreement {rot:.2f}): is the IMU mounted turned about z? set "
                           f"[imu] mounting = [\"{a:.0f} deg\", \"0 deg\", \"0 deg\"]")
    return "consistent", None


def frame_consistency(log: pd.DataFrame, profile: Profile, calibration: Any = None,
                      position: pd.DataFrame | None = None, eps: list[Any] | None = None
                      ) -> dict[str, Any]:
    """The checks that the log allows (torque vs lean, ball acceleration vs lean), each
    with its fitted angles and agreement, and warnings naming the likely fix.
    ``position`` and ``eps``: the log's reconstructed trajectory and episodes, when the
    caller has them."""
    out: dict[str, Any] = {"checks": {}, "warnings": []}
    if not {"t", "lean_x", "lean_y"} <= set(log.columns) or len(log) < 50:
        out["missing"] = "needs t, lean_x and lean_y (and 50 ticks)"
        return out
    from .episodes import episodes, settled_mask

    # only while the controller balances: idle rows (lying on the floor, motors off) and
    # falls follow no control law
    use = settled_mask(log, episodes(log, profile) if eps is None else eps)
    if use.sum() < 50:
        use = np.ones(len(log), bool)
    out["rows_used"] = int(use.sum())
    lean = log[["lean_x", "lean_y"]].to_numpy(float)
    pairs: dict[str, np.ndarray] = {}
    if {"tau_x", "tau_y"} <= set(log.columns):
        pairs["torque"] = np.column_stack([log["tau_y"], -log["tau_x"]]).astype(float)
    try:
        from .reconstruct import trajectory
        from .signals import smooth_derivative

        pos = position if position is not None else trajectory(log, profile, calibration)
        t = pos["t"].to_numpy(float)
        acc = []
        for c in ("x", "y"):
            v, _ = smooth_derivative(t, pos[c].to_numpy(float), 0.2)
            acc.append(smooth_derivative(t, v, 0.2)[0])
        h = pos["heading"].to_numpy(float)
        ax, ay = acc
        pairs["ball acceleration"] = np.column_stack([np.cos(h) * ax + np.sin(h) * ay,
                                                      -np.sin(h) * ax + np.cos(h) * ay])
    except Exception as err:  # no odometry, or it cannot be reconstructed
        out["missing_odometry"] = str(err)[:200]
    for name, v in pairs.items():
        fit = fit_rotation(lean[use], v[use])
        state, warning = _verdict(name, fit)
        out["checks"][name] = {**fit, "result": state}
        if warning:
            out["warnings"].append(warning)
    if "missing_odometry" not in out and "yaw" in log.columns:
        try:
            out["checks"]["yaw"] = yaw_check(log, profile)
        except Exception as err:  # odometry columns the reconstruction could read, but
            out["missing_yaw"] = str(err)[:200]  # not this way: say so, do not fail
        else:
            if out["checks"]["yaw"].get("warning"):
                out["warnings"].append(out["checks"]["yaw"]["warning"])
    return out


YAW_WINDOW_S = 0.25   # rotations summed per window: the tick-level ones are noise
YAW_TURN_MIN = 0.5    # rad turned in all before the check can tell
YAW_AGREEMENT_MIN = 0.7


def yaw_check(log: pd.DataFrame, profile: Profile) -> dict[str, Any]:
    """Where the robot turns, the ball does not spin on the floor: the odometry's ball
    rotation about the body's z, relative to the body, is minus the turn of the yaw.
    Both summed over windows of 0.25 s; the slope of one on the other should be 1."""
    from .reconstruct import relative_rotation_increments

    d = relative_rotation_increments(log, profile)[:, 2]
    yaw = log["yaw"].to_numpy(float)
    dy = -np.diff(yaw, prepend=yaw[:1])
    t = log["t"].to_numpy(float)
    win = np.floor((t - t[0]) / YAW_WINDOW_S).astype(int)
    ok = np.isfinite(d) & np.isfinite(dy)
    D = np.bincount(win[ok], d[ok])
    Y = np.bincount(win[ok], dy[ok])
    turned = float(np.sum(np.abs(Y)))
    out: dict[str, Any] = {"turned_rad": turned, "slope": None, "agreement": None}
    if turned < YAW_TURN_MIN or np.dot(Y, Y) <= 0:
        out["result"] = "cannot tell"
        out["why"] = f"the robot turned {np.rad2deg(turned):.0f}° in all (needs ~30°)"
        return out
    slope = float(np.dot(D, Y) / np.dot(Y, Y))
    r = float(np.corrcoef(D, Y)[0, 1]) if np.std(D) > 0 else 0.0
    out.update(slope=slope, agreement=abs(r))
    if abs(r) < YAW_AGREEMENT_MIN:
        out["result"] = "cannot tell"
        return out
    if 0.8 <= slope <= 1.25:
        out["result"] = "consistent"
    elif -1.25 <= slope <= -0.8:
        out["result"] = "mirrored"
        out["warning"] = (f"the odometry turns the ball about z against the IMU's yaw "
                          f"(slope {slope:.2f}, agreement {abs(r):.2f}): the yaw has its sign "
                          "flipped (sign = -1 on its source.map entry), or the odometry's "
                          "yaw-sensing axes (mouse y_axis, wheel signs) are reversed")
    else:
        out["result"] = "scaled"
        out["warning"] = (f"the odometry's ball rotation about z is {slope:.2f}× the IMU's "
                          f"turn (agreement {abs(r):.2f}): the CPI of the yaw-sensing axes "
                          "(ballbot calibrate yaw), the sensors' directions or the wheels' "
                          "zenith angle are off")
    return out
