"""The ``cpi-series`` scenario: the robot hangs in a frame (lean locked) and is pushed
back and forth between two stoppers along one body-frame direction.

Kinematic: the ball centre follows min-jerk strokes of exactly ``ref_distance``; the
body keeps a constant yaw chosen so that the requested sensor faces the motion.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError
from ..limits import finite_number
from ..sensors import ImuModel, MouseArray
from .engine import Traces
from .plant import N_STATE, OMEGA, POS, YAW

if TYPE_CHECKING:
    from ..profiles import Profile

OPTIONS = ("facing_sensor", "direction_deg", "ref_distance", "strokes", "speed", "pause")
TURN_OPTIONS = ("amplitude_deg", "rate_deg_s", "turns", "pause")


def stroke_profile(dt: float, ref_distance: float, strokes: int, speed: float, pause: float,
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Times and 1-D positions (0 … ref_distance … 0 …) of the back-and-forth runs."""
    T = 1.875 * ref_distance / speed  # min-jerk peak speed is 1.875 d / T
    n_pause, n_stroke = round(pause / dt), max(2, round(T / dt))
    tau = np.arange(1, n_stroke + 1) / n_stroke
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    parts = [np.zeros(n_pause + 1)]
    at = 0.0
    for _ in range(strokes):
        target = ref_distance - at
        parts.append(at + (target - at) * s)
        at = target
        parts.append(np.full(n_pause, at))
    x = np.concatenate(parts)
    return np.arange(x.size) * dt, x


def _check(scenario: str, options: dict[str, Any], known: tuple[str, ...],
           profile: Profile) -> None:
    """Unknown options and robots without mouse sensors are errors that say so."""
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ConfigError(f"scenario '{scenario}': unknown option(s) {', '.join(unknown)}; "
                          f"known: {', '.join(known)}")
    if profile.odometry.type != "mouse":
        raise ConfigError(f"scenario '{scenario}': robot profile '{profile.name}' has no mouse "
                          f"sensors (key 'odometry.type' = '{profile.odometry.type}')")
    for key, value in options.items():  # every option of these scenarios is a number
        name = f"scenario '{scenario}': option '{key}'"
        if key in _COUNTS:
            if isinstance(value, bool) or not isinstance(value, int) \
                    or value < _COUNTS[key]:
                raise ConfigError(f"{name}: expected a whole number of at least "
                                  f"{_COUNTS[key]}, found {value!r}")
        else:
            finite_number(value, name, positive=key in _POSITIVE,
                          minimum=0.0 if key == "pause" else None)


_COUNTS = {"facing_sensor": 0, "strokes": 1, "turns": 1}   # whole numbers, their minimum
_POSITIVE = ("ref_distance", "speed", "rate_deg_s", "amplitude_deg")


def kinematic_traces(t: np.ndarray, x: np.ndarray, rates: np.ndarray, imu: ImuModel,
                     mouse: MouseArray, rng: np.random.Generator) -> Traces:
    """Sensor readings along a prescribed state history ``x`` (n, 15) with body rates
    (n, 3): the robot is moved by hand, so no controller and no torque."""
    n = t.size
    zeros2, zeros3 = np.zeros((1, 2)), np.zeros((1, 3))
    store: dict[str, list[np.ndarray]] = {k: [] for k in (
        "lean", "yaw", "rates", "odometry", "tau", "tau_requested", "force", "x_ref",
        "lean_ref", "state", "true_rates")}
    prev = x[0, OMEGA][None, :]
    for k in range(n):
        lean = x[k, [1, 5]][None, :]
        lm, ym, rm = imu.measure(rng, lean, x[k, YAW][None], rates[k][None, :])
        counts = mouse.counts(rng, x[k, OMEGA][None, :] - prev)
        prev = x[k, OMEGA][None, :]
        for name, v in (("lean", lm), ("yaw", ym), ("rates", rm), ("odometry", counts),
                        ("tau", zeros3), ("tau_requested", zeros3), ("force", zeros2),
                        ("x_ref", zeros2), ("lean_ref", zeros2), ("state", x[k][None, :]),
                        ("true_rates", rates[k][None, :])):
            store[name].append(v)
    return Traces(t, {k: np.stack(v, 1) for k, v in store.items()}, np.zeros(1, bool),
                  np.full(1, np.nan), np.full(1, -1))


def run_cpi_series(profile: Profile, rng: np.random.Generator, dt: float, imu: ImuModel,
                   mouse: MouseArray, options: dict[str, Any],
                   duration: float | None) -> tuple[Traces, dict[str, Any]]:
    _check("cpi-series", options, OPTIONS, profile)
    assert profile.odometry.type == "mouse"
    sensors = profile.odometry.sensors
    if "direction_deg" in options:
        direction = np.deg2rad(float(options["direction_deg"]))
        facing = None
    else:
        facing = int(options.get("facing_sensor", 0))
        if not 0 <= facing < len(sensors):
            raise ConfigError(f"scenario 'cpi-series': option 'facing_sensor': expected 0.."
                              f"{len(sensors) - 1}, found {facing}")
        d = sensors[facing].direction
        direction = float(np.arctan2(d[1], d[0]))
    l_ref = float(options.get("ref_distance", 0.30))
    t, s = stroke_profile(dt, l_ref, int(options.get("strokes", 6)),
                          float(options.get("speed", 0.15)), float(options.get("pause", 0.3)))
    if duration is not None:
        if duration + 1e-9 < t[-1]:
            raise ConfigError(f"scenario 'cpi-series': duration {duration} s is shorter than the "
                              f"{t[-1]:.2f} s the strokes need; lower 'strokes' or raise duration")
        extra = round((duration - t[-1]) / dt)
        s = np.concatenate([s, np.full(extra, s[-1])])
        t = np.arange(s.size) * dt
    yaw = -direction  # body direction `direction` points along world +x
    r_w = profile.ball.radius
    n = t.size
    x = np.zeros((n, N_STATE))
    x[:, POS.start] = s
    x[:, YAW] = yaw
    # body fixed: omega_rel = R^T omega_W, integrated exactly; omega_W = (0, x, 0) / r_w
    c, sn = np.cos(yaw), np.sin(yaw)
    x[:, OMEGA.start] = sn * s / r_w
    x[:, OMEGA.start + 1] = c * s / r_w
    traces = kinematic_traces(t, x, np.zeros((n, 3)), imu, mouse, rng)
    meta = {"ref_distance_m": l_ref, "direction_body_deg": float(np.rad2deg(direction)),
            "facing_sensor": facing, "strokes": int(options.get("strokes", 6)),
            "yaw_rad": yaw}
    return traces, meta


def run_yaw_turns(profile: Profile, rng: np.random.Generator, dt: float, imu: ImuModel,
                  mouse: MouseArray, options: dict[str, Any],
                  duration: float | None) -> tuple[Traces, dict[str, Any]]:
    """The robot hangs in the frame and its body is turned back and forth about z, the
    ball held still: the ball's rotation relative to the body is ``(0, 0, -yaw')``."""
    _check("yaw-turns", options, TURN_OPTIONS, profile)
    amp = np.deg2rad(float(options.get("amplitude_deg", 180.0)))
    rate = np.deg2rad(float(options.get("rate_deg_s", 45.0)))
    t, yaw = stroke_profile(dt, amp, int(options.get("turns", 4)), rate,
                            float(options.get("pause", 0.3)))
    if duration is not None and duration + 1e-9 < t[-1]:
        raise ConfigError(f"scenario 'yaw-turns': duration {duration} s is shorter than the "
                          f"{t[-1]:.2f} s the turns need")
    n = t.size
    x = np.zeros((n, N_STATE))
    x[:, YAW] = yaw
    x[:, OMEGA.start + 2] = -yaw
    rates = np.zeros((n, 3))
    rates[:, 2] = np.gradient(yaw, dt)
    traces = kinematic_traces(t, x, rates, imu, mouse, rng)
    return traces, {"amplitude_deg": float(np.rad2deg(amp)), "turns": int(options.get(
        "turns", 4))}
