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
from .signals import zero_phase_bandpass

# below these agreements a check cannot tell: the ball's acceleration is a double
# derivative of the odometry, much noisier than the torque (spurious fits at 0.37 seen)
AGREEMENT_MIN = {"torque": 0.3, "ball acceleration": 0.5}
ANGLE_WARN_DEG = 20.0
# the ball's acceleration and the lean are compared in this band (zero-phase): below it
# the lean's offset drifts, above it the odometry's double derivative is noise. The ball
# follows the lean at every frequency (x'' = g lean + l lean'' for a pendulum on a cart,
# in phase), so the band changes the agreement, not the angle; on a real robot's encoder
# log it lifted the agreement from 0.40 (cannot tell) to 0.83. (The torque is compared
# as logged, see _compare.)
BAND_HZ = (1.0, 5.0)


def band(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Columns of ``x`` (on time stamps ``t``) band-passed to :data:`BAND_HZ` (the gain
    of a second-order Butterworth filter run forward and back,
    :func:`~ballbot_analysis.signals.zero_phase_bandpass`; gaps bridged linearly, and
    NaN again afterwards)."""
    x = np.asarray(x, float)
    fs = 1.0 / float(np.median(np.diff(t)))
    hi = min(BAND_HZ[1], 0.4 * fs)
    bad = ~np.isfinite(x)
    if bad.all(axis=0).any() or x.shape[0] < 30:
        return x
    i = np.arange(x.shape[0])
    filled = np.column_stack([np.interp(i, i[~bad[:, j]], x[~bad[:, j], j])
                              for j in range(x.shape[1])])
    out = zero_phase_bandpass(filled, fs, BAND_HZ[0], hi, order=2)
    out[bad] = np.nan
    return out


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


def _verdict(name: str, fit: dict[str, Any]) -> str:
    """consistent, rotated, mirrored or cannot tell (the fix is :func:`advice`'s)."""
    rot, ref = fit["rotation_agreement"], fit["reflection_agreement"]
    if max(rot, ref) < AGREEMENT_MIN[name]:
        return "cannot tell"
    if ref > 1.2 * rot:
        return "mirrored"
    return "rotated" if abs(fit["rotation_deg"]) > ANGLE_WARN_DEG else "consistent"


def _acceleration(pos: pd.DataFrame, op: tuple[np.ndarray, np.ndarray] | None = None
                  ) -> np.ndarray:
    """The ball's acceleration in the body's heading frame, from a reconstructed path
    (``op``: the differentiator's :func:`~ballbot_analysis.signals.derivative_weights`
    on these time stamps, when the caller has it for several paths)."""
    from .signals import apply_weights, derivative_weights

    t = pos["t"].to_numpy(float)
    if op is None or op[0].shape[0] != t.size:
        op = derivative_weights(t, 0.2)[:2]
    acc = []
    for c in ("x", "y"):
        v = apply_weights(*op, pos[c].to_numpy(float))
        acc.append(apply_weights(*op, v))
    h = pos["heading"].to_numpy(float)
    ax, ay = acc
    return np.column_stack([np.cos(h) * ax + np.sin(h) * ay, -np.sin(h) * ax + np.cos(h) * ay])


def frame_consistency(log: pd.DataFrame, profile: Profile, calibration: Any = None,
                      position: pd.DataFrame | None = None, eps: list[Any] | None = None
                      ) -> dict[str, Any]:
    """The checks that the log allows (torque vs lean, ball acceleration vs lean, yaw vs
    odometry), each with its fitted angles and agreement, and warnings naming the fix.
    Before a fix is suggested it is applied and every check run again: a fix that the
    next check contradicts is never suggested (see :func:`advice`). ``position`` and
    ``eps``: the log's reconstructed trajectory and episodes, when the caller has them."""
    out: dict[str, Any] = {"checks": {}, "warnings": []}
    if not {"t", "lean_x", "lean_y"} <= set(log.columns) or len(log) < 50:
        out["missing"] = "needs t, lean_x and lean_y (and 50 ticks)"
        return out
    from .episodes import episode_mask, episodes, settled_mask

    # only while the controller balances: idle rows (lying on the floor, motors off) and
    # falls follow no control law
    eps = episodes(log, profile) if eps is None else eps
    if not eps:  # a robot that never ran, or moved by hand: no control law to check
        from .episodes import no_balancing_reason

        out["missing"] = f"no balancing found: {no_balancing_reason(log, profile)}"
        return out
    use = settled_mask(log, eps)
    if use.sum() < 50:  # short settled parts: the whole episodes
        use = episode_mask(log, eps)
    out["rows_used"] = int(use.sum())
    t = log["t"].to_numpy(float)
    lean = log[["lean_x", "lean_y"]].to_numpy(float)
    pairs: dict[str, np.ndarray] = {}
    if {"tau_x", "tau_y"} <= set(log.columns):
        pairs["torque"] = np.column_stack([log["tau_y"], -log["tau_x"]]).astype(float)
    try:
        from .reconstruct import trajectory

        pos = position if position is not None else trajectory(log, profile, calibration)
        pairs["ball acceleration"] = band(_acceleration(pos), t)
    except Exception as err:  # no odometry, or it cannot be reconstructed
        out["missing_odometry"] = str(err)[:200]
    for name, v in pairs.items():
        fit = _compare(name, lean, v, use, t)
        out["checks"][name] = {**fit, "result": _verdict(name, fit)}
    if "missing_odometry" not in out and "yaw" in log.columns:
        try:
            out["checks"]["yaw"] = yaw_check(log, profile, use)
        except Exception as err:  # odometry columns the reconstruction could read, but
            out["missing_yaw"] = str(err)[:200]  # not this way: say so, do not fail
    out["warnings"] = advice(log, profile, calibration, use, lean, pairs, out["checks"])
    return out


def _informative(checks: dict[str, Any]) -> list[str]:
    return [n for n in ("torque", "ball acceleration") if n in checks
            and checks[n]["result"] != "cannot tell"]


def _compare(name: str, lean: np.ndarray, v: np.ndarray, use: np.ndarray, t: np.ndarray
             ) -> dict[str, Any]:
    """:func:`fit_rotation` of the lean to the check ``name``'s signal ``v`` (the ball's
    acceleration already in :func:`band`) on the rows ``use``: the ball acceleration in
    the band, with the lean in the same band; the torque as logged (a controller's torque
    mixes the lean with its rate and the position, whose weights change with frequency,
    so a band would turn its angle)."""
    if name == "ball acceleration":
        lean = band(lean, t)
    return fit_rotation(lean[use], v[use])


def _consistent_under(lean: np.ndarray, pairs: dict[str, np.ndarray], names: list[str],
                      use: np.ndarray, t: np.ndarray) -> tuple[bool, float]:
    """Whether every check of ``names`` is consistent for these signals, and the worst
    agreement among them."""
    worst = 1.0
    for n in names:
        fit = _compare(n, lean, pairs[n], use, t)
        if _verdict(n, fit) != "consistent":
            return False, 0.0
        worst = min(worst, fit["rotation_agreement"])
    return True, worst


# (columns, signs) of the fixed (lean_x, lean_y), one per text below
LEAN_FIXES = (((0, 1), (1, -1)), ((0, 1), (-1, 1)), ((1, 0), (1, 1)), ((1, 0), (-1, -1)))
LEAN_FIX_TEXT = ("lean_y has its sign flipped", "lean_x has its sign flipped",
                 "lean_x and lean_y are swapped", "lean_x and lean_y are swapped and both "
                 "flipped")


def advice(log: pd.DataFrame, profile: Profile, calibration: Any, use: np.ndarray,
           lean: np.ndarray, pairs: dict[str, np.ndarray], checks: dict[str, Any]
           ) -> list[str]:
    """One consistent story for the failed checks. A fix of the lean (the IMU's mounting,
    swapped or flipped lean axes) changes every check, so it is suggested only when it
    makes both the torque and the ball-acceleration checks consistent; when only one of
    them can tell, the lean is one suspect among two. A check that fails alone points at
    its own signal: the torque's mapping (swapped or flipped tau_x / tau_y), or the
    odometry (for omniwheels: the wheels' order, signs or azimuths, each candidate
    reconstructed and checked). A failure no single candidate explains is said so."""
    bad = [n for n in ("torque", "ball acceleration") if n in checks
           and checks[n]["result"] in ("rotated", "mirrored")]
    out: list[str] = []
    t = log["t"].to_numpy(float)
    yaw = checks.get("yaw") or {}
    if not bad:
        if yaw.get("warning"):
            out.append(yaw["warning"])
        return out
    told = _informative(checks)
    # the lean's own fixes: the IMU turned about z (by each failed check's angle), or a
    # reflection of the lean axes
    lean_fixes: list[tuple[str, np.ndarray]] = []
    for n in bad:
        a = checks[n]["rotation_deg"] if checks[n]["result"] == "rotated" else None
        if a is not None:
            r = np.deg2rad(a)
            rot = np.array([[np.cos(r), -np.sin(r)], [np.sin(r), np.cos(r)]])
            lean_fixes.append((f"is the IMU mounted turned about z? set [imu] mounting = "
                               f"[\"{a:.0f} deg\", \"0 deg\", \"0 deg\"]", lean @ rot.T))
    for ((i, j), (si, sj)), text in zip(LEAN_FIXES, LEAN_FIX_TEXT, strict=True):
        lean_fixes.append((f"{text} in the profile's source.map (fix the field or set "
                           "sign = -1)", np.column_stack([si * lean[:, i], sj * lean[:, j]])))
    good_lean = [(text, _consistent_under(fixed, pairs, told, use, t)) for text, fixed in
                 lean_fixes]
    good_lean = [(text, ok) for text, ok in good_lean if ok[0]]
    if len(told) >= 2 and good_lean:
        text = good_lean[0][0]  # the torque's angle first: the more precise of the two
        return [f"{_describe(n, checks[n])}: {text}" for n in bad]
    if from_commands(log, profile) and "ball acceleration" in pairs:
        # the torque and the odometry come from the same wheels through one geometry:
        # fix them together
        fix = _odometry_fix(log, profile, calibration, lean, use, checks, commands=True)
        return [f"{'; '.join(_describe(n, checks[n]) for n in bad)}: the torque (from the "
                "wheel commands) and the odometry share the drive's geometry, so it is the "
                "suspect: " + (fix or "no change of the wheels' order, signs, azimuths or the "
                               "commands' sign makes both agree with the lean: check the "
                               "drive's geometry (wheel radius, zenith angle)")] + (
            [yaw["warning"]] if yaw.get("warning") else [])
    for n in bad:
        fix = (_torque_fix(profile, lean, pairs, use, t) if n == "torque"
               else _odometry_fix(log, profile, calibration, lean, use, checks))
        lean_text = [text for text, fixed in lean_fixes
                     if _consistent_under(fixed, pairs, [n], use, t)[0]]
        if len(told) < 2 and fix and lean_text:
            out.append(f"{_describe(n, checks[n])}; from this log alone it cannot tell "
                       f"which is wrong: the lean ({lean_text[0]}) or the {n}'s own "
                       f"mapping ({fix})")
        elif fix:
            suspect = ("the torque's mapping" if n == "torque" else
                       "the odometry (the wheels' order, signs or azimuths)")
            out.append(f"{_describe(n, checks[n])} while the "
                       f"{'ball acceleration' if n == 'torque' else 'torque'} agrees with "
                       f"the lean: the suspect is {suspect}, not the IMU: {fix}")
        else:
            other = "ball acceleration" if n == "torque" else "torque"
            out.append(f"{_describe(n, checks[n])}: cannot tell why — no change of the "
                       + ("torque's mapping" if n == "torque" else
                          "wheels' order, signs or azimuths" if profile.drive.type ==
                          "omniwheel" else "odometry") + " makes them agree"
                       + (f", and the {other} agrees with the lean" if other in told else "")
                       + (": check the odometry's scale and geometry (wheel radius, "
                          "encoder resolution, zenith angle)" if n != "torque" else ""))
    if yaw.get("warning"):
        out.append(yaw["warning"])
    return out


def from_commands(log: pd.DataFrame, profile: Profile) -> bool:
    """Whether the log's torque was made from its omniwheel commands ``u{i}``."""
    return (profile.drive.type == "omniwheel" and profile.odometry.type == "encoders"
            and str(log.attrs.get("torque_from", "")).startswith("wheel commands"))


def _describe(name: str, check: dict[str, Any]) -> str:
    if check["result"] == "mirrored":
        return (f"the lean and the {name} are mirrored (reflection at "
                f"{check['reflection_deg']:.0f}°, agreement {check['reflection_agreement']:.2f})")
    return (f"the lean and the {name} disagree by a rotation of about "
            f"{check['rotation_deg']:.0f}° (agreement {check['rotation_agreement']:.2f})")


def _field(profile: Profile, column: str) -> tuple[str, int]:
    m = next((m for m in profile.source.map if m.column == column), None)
    return (m.field, m.sign) if m is not None else (column, 1)


def _torque_fix(profile: Profile, lean: np.ndarray, pairs: dict[str, np.ndarray],
                use: np.ndarray, t: np.ndarray) -> str | None:
    """The swap and signs of tau_x / tau_y that make the torque follow the lean."""
    tau = {"tau_x": -pairs["torque"][:, 1], "tau_y": pairs["torque"][:, 0]}
    best: tuple[float, str] | None = None
    for a, b in (("tau_x", "tau_y"), ("tau_y", "tau_x")):
        for sa in (1, -1):
            for sb in (1, -1):
                if (a, sa, sb) == ("tau_x", 1, 1):
                    continue
                nx, ny = sa * tau[a], sb * tau[b]
                ok, agree = _consistent_under(lean, {"torque": np.column_stack([ny, -nx])},
                                              ["torque"], use, t)
                if ok and (best is None or agree > best[0]):
                    (fa, ga), (fb, gb) = _field(profile, a), _field(profile, b)
                    best = (agree, f"in the profile's source.map, map tau_x from {fa!r} with "
                                   f"sign = {sa * ga} and tau_y from {fb!r} with sign = "
                                   f"{sb * gb}")
    return None if best is None else best[1]


def _odometry_fix(log: pd.DataFrame, profile: Profile, calibration: Any, lean: np.ndarray,
                  use: np.ndarray, checks: dict[str, Any], commands: bool = False
                  ) -> str | None:
    """For omniwheels: the wheels' order, signs or azimuths under which the ball
    accelerates toward the lean (and the yaw check, where it can tell, does not fail),
    each candidate reconstructed; None when no candidate does, or for mouse odometry.

    ``commands``: the log's torque comes from its wheel commands ``u{i}`` through the
    same geometry, so a candidate must make the torque follow the lean too, with the
    commands as logged or of the opposite sign (a motor driver wired the other way round
    from its encoder)."""
    import itertools

    from .motor.stators import drive_from_profile
    from .reconstruct import trajectory

    drive = profile.drive
    if drive.type != "omniwheel" or profile.odometry.type != "encoders":
        return None
    n = len(drive.azimuths)
    cols = [f"wheel{i}" for i in range(n)]
    if not set(cols) <= set(log.columns):
        return None
    base = log[cols].to_numpy(float)
    # the wheels' order and signs, then every azimuth offset on a 15° grid (the fitted
    # angle is only a hint: the lean's own part of the ball's motion does not turn with
    # the wheels, so a wrong azimuth shows as a different angle)
    variants: list[tuple[tuple[int, ...], tuple[int, ...], float]] = [
        (perm, signs, 0.0) for perm in itertools.permutations(range(n))
        for signs in itertools.product((1, -1), repeat=n)][1:]
    variants += [(tuple(range(n)), (1,) * n, float(d)) for d in range(-165, 181, 15) if d]
    best: tuple[float, str] | None = None
    best_delta, best_angle = False, np.inf
    from .signals import derivative_weights

    t = log["t"].to_numpy(float)
    op = derivative_weights(t, 0.2)[:2]  # every path's time stamps
    u_all = log[[f"u{i}" for i in range(n)]].to_numpy(float) if commands else None
    # a candidate must not break a yaw check the log passes (one the log already fails
    # is the yaw's own warning: an azimuth offset leaves the yaw sense as it is)
    yaw_ok = checks.get("yaw", {}).get("result") not in (None, "cannot tell", "mirrored",
                                                          "scaled")
    for perm, signs, delta in variants:
        trial = log.copy()
        trial[cols] = base[:, list(perm)] * np.asarray(signs, float)
        prof = profile
        if delta:
            prof = profile.model_copy(update={"drive": drive.model_copy(update={
                "azimuths": [a + np.deg2rad(delta) for a in drive.azimuths]})})
        try:
            acc = band(_acceleration(trajectory(trial, prof, calibration), op), t)
        except Exception:
            continue
        ok, agree = _consistent_under(lean, {"ball acceleration": acc}, ["ball acceleration"],
                                      use, t)
        if not ok:
            continue
        # among the azimuth offsets the agreement is flat near the truth (the lean's own
        # part of the ball's motion does not turn): the one whose angle is nearest 0 wins
        angle = abs(_compare("ball acceleration", lean, acc, use, t)["rotation_deg"])
        if yaw_ok and yaw_check(trial, prof, use)["result"] in ("mirrored", "scaled"):
            continue
        flip = 1.0
        if u_all is not None:
            geometry = drive_from_profile(prof).geometry  # type: ignore[union-attr]
            tau = u_all[:, list(perm)] @ geometry
            trials = [(_consistent_under(lean, {"torque": c * np.column_stack(
                [tau[:, 1], -tau[:, 0]])}, ["torque"], use, t), c) for c in (1.0, -1.0)]
            good = [(a_t, c) for (ok_t, a_t), c in trials if ok_t]
            if not good:
                continue
            agree_t, flip = max(good)
            agree = min(agree, agree_t)
        # the simplest of equal fixes first (the order and signs before an azimuth
        # offset); among the offsets, the nearest 0°
        if best is None or (angle < best_angle if delta and best_delta
                            else agree > best[0] + 0.02):
            best_delta, best_angle = bool(delta), angle
            parts = []
            if perm != tuple(range(n)):
                parts.append("map " + ", ".join(
                    f"wheel{i} from {_field(profile, f'wheel{perm[i]}')[0]!r}"
                    for i in range(n)) + (", " + ", ".join(
                        f"u{i} from {_field(profile, f'u{perm[i]}')[0]!r}"
                        for i in range(n)) if commands else ""))
            if flip < 0:
                parts.append("the wheel commands push against their encoders: set "
                             + ", ".join(f"sign = {-_field(profile, f'u{i}')[1]} on u{i}"
                                         for i in range(n)) + " in the profile's source.map")
            if any(s < 0 for s in signs):
                new_signs = [s * g for s, g in zip(signs, drive.signs or [1] * n,
                                                   strict=True)]
                parts.append(f"set drive.signs = {new_signs}")
            if delta:
                parts.append("set drive.azimuths = [" + ", ".join(
                    f'"{(np.rad2deg(a) + delta) % 360:.0f} deg"' for a in drive.azimuths)
                    + "]")
            best = (agree, "; ".join(parts) + " (tried on this log: the ball then "
                    "accelerates toward the lean" + (" and the torque follows it" if commands
                                                    else "") + f", agreement {agree:.2f})")
    return None if best is None else best[1]


YAW_WINDOW_S = 0.25   # rotations summed per window: the tick-level ones are noise
YAW_TURN_MIN = 0.5    # rad turned in all before the check can tell
YAW_AGREEMENT_MIN = 0.7


def yaw_check(log: pd.DataFrame, profile: Profile, use: np.ndarray | None = None
              ) -> dict[str, Any]:
    """Where the robot turns, the ball does not spin on the floor: the odometry's ball
    rotation about the body's z, relative to the body, is minus the turn of the yaw.
    Both summed over windows of 0.25 s (of the ticks ``use``, default all: a robot
    carried by hand turns without rolling); the slope of one on the other should be 1."""
    from .reconstruct import relative_rotation_increments

    d = relative_rotation_increments(log, profile)[:, 2]
    yaw = log["yaw"].to_numpy(float)
    dy = -np.diff(yaw, prepend=yaw[:1])
    t = log["t"].to_numpy(float)
    win = np.floor((t - t[0]) / YAW_WINDOW_S).astype(int)
    ok = np.isfinite(d) & np.isfinite(dy)
    if use is not None:
        ok &= use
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
        out["why"] = (f"the yaw turned {np.rad2deg(turned):.0f}° in all, but the odometry's "
                      f"ball rotation about z does not follow it (agreement {abs(r):.2f}): "
                      "the odometry's geometry (wheel azimuths, zenith, signs) is off, or "
                      "the ball slips")
        return out
    if 0.8 <= slope <= 1.25:
        out["result"] = "consistent"
    elif slope < -0.3:
        out["result"] = "mirrored"
        size = "" if -1.25 <= slope <= -0.8 else (
            f", and {abs(slope):.2f}× its size: the odometry's yaw-sensing geometry (CPI, "
            "the wheels' zenith angle) is off too")
        out["warning"] = (f"the odometry turns the ball about z against the IMU's yaw "
                          f"(slope {slope:.2f}, agreement {abs(r):.2f}): the yaw has its sign "
                          "flipped (sign = -1 on its source.map entry), or the odometry's "
                          f"yaw-sensing axes (mouse y_axis, wheel signs) are reversed{size}")
    else:
        out["result"] = "scaled"
        out["warning"] = (f"the odometry's ball rotation about z is {slope:.2f}× the IMU's "
                          f"turn (agreement {abs(r):.2f}): the CPI of the yaw-sensing axes "
                          "(ballbot calibrate yaw), the sensors' directions or the wheels' "
                          "zenith angle are off")
    return out
