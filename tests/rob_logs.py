"""Logs the way a student ballbot's Python firmware writes them (a Raspberry Pi loop at a
jittery ~87 Hz, whitespace text with a header, lean in degrees, duty commands capped at
0.96, an abort flag that is 0 long before the motors turn, no gyro, gains per tick),
made from segments whose structure is the truth: an idle start, a launch that rings, a
settled stretch, a fall the firmware aborts per axis, a catch and a re-engagement beyond
the combined limit, a dead robot, a person tilting the robot with the motors off.

The signals are shaped, not simulated: what is tested is what the tool decides about a
log's structure, and the truth is the construction, never the tool's own rules."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

CAP = 0.96
ABORT_DEG = 25.0
COLUMNS = ["i", "t_now", "Tx", "Ty", "Tz", "u1", "u2", "u3", "theta_x", "theta_y", "theta_z",
           "psi_1", "psi_2", "psi_3", "abort", "kp_x", "ki_x", "kd_x", "kp_y", "ki_y", "kd_y"]


@dataclass
class Session:
    """Builds a log segment by segment; ``truth`` records what each segment was."""

    seed: int = 0
    rate_hz: float = 86.9
    rows: list[pd.DataFrame] = field(default_factory=list)
    truth: dict = field(default_factory=lambda: {"episodes": [], "settled": [], "falls": []})
    gains: tuple[float, float, float] = (8.5, 0.08, 0.2)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.t = 0.11
        self.lean = np.zeros(2)  # theta_x, theta_y (deg) at the end of the last segment

    def _times(self, seconds: float) -> np.ndarray:
        n = max(2, round(seconds * self.rate_hz))
        dt = (1.0 / self.rate_hz) * (1.0 + 0.15 * self.rng.uniform(-1, 1, n))
        t = self.t + np.cumsum(dt)
        self.t = float(t[-1])
        return t

    def _add(self, t: np.ndarray, thx: np.ndarray, thy: np.ndarray, tx: np.ndarray,
             ty: np.ndarray, abort: np.ndarray) -> None:
        kp, ki, kd = self.gains
        n = t.size
        self.rows.append(pd.DataFrame({
            "t_now": t, "Tx": tx, "Ty": ty, "Tz": np.zeros(n), "theta_x": thx, "theta_y": thy,
            "theta_z": np.zeros(n), "abort": abort.astype(float),
            "kp_x": kp, "ki_x": ki, "kd_x": kd, "kp_y": kp, "ki_y": ki, "kd_y": kd}))
        self.lean = np.array([thx[-1], thy[-1]])

    def _duty(self, thx: np.ndarray, thy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = 0.15  # duty per degree: the PID's proportional part, per radian 8.6
        noise = 0.01 * self.rng.standard_normal((2, thx.size))
        return (np.clip(-k * thy + noise[0], -CAP, CAP), np.clip(-k * thx + noise[1], -CAP, CAP))

    def idle(self, seconds: float, command: float = 0.0) -> None:
        """On the stand, abort flag 0, motors off: lean exactly 0 (the IMU not yet read);
        ``command`` a constant offset the firmware writes while idle."""
        t = self._times(seconds)
        z = np.zeros(t.size)
        self._add(t, z, z, z + command, z - command, z)

    def balance(self, seconds: float, launch_deg: float = 8.0, ring_s: float = 4.0,
                rms_deg: float = 0.8, start_deg: tuple[float, float] | None = None) -> None:
        """Placed on the ball and released: the lean rings down from ``launch_deg`` (or
        from ``start_deg``, a re-engagement) over ``ring_s``, then wobbles at ``rms_deg``
        per axis."""
        t = self._times(seconds)
        rel = t - t[0]
        start = np.array(start_deg if start_deg is not None else (launch_deg, -0.6 * launch_deg))
        env = np.exp(-3.0 * rel / ring_s) * (rel < ring_s)
        wobble = []
        for _ in range(2):  # a 1.2-Hz-ish wobble of the given RMS (AR(2))
            e = self.rng.standard_normal(t.size + 200)
            x = np.zeros_like(e)
            for k in range(2, e.size):
                x[k] = 1.9 * x[k - 1] - 0.91 * x[k - 2] + e[k]
            x = x[200:]
            wobble.append(rms_deg * x / np.sqrt(np.mean(x**2)))
        thx = start[0] * env * np.cos(2 * np.pi * 1.3 * rel) + wobble[0]
        thy = start[1] * env * np.cos(2 * np.pi * 1.1 * rel) + wobble[1]
        tx, ty = self._duty(thx, thy)
        t0 = float(t[0])
        # the ringing is over when its envelope falls below the wobble
        quiet = t0 + ring_s / 3.0 * np.log(max(1.0, float(np.abs(start).max()) / rms_deg))
        self.truth["episodes"].append({"start_s": t0, "end_s": float(t[-1]),
                                       "settled_from_s": quiet})
        self._pending = (quiet, t)
        self._add(t, thx, thy, tx, ty, np.zeros(t.size))

    def fall(self, axis: int = 0, seconds: float = 0.8) -> None:
        """The lean of one axis runs away; the firmware saturates, then aborts (motors
        off) once that axis passes 25°; the robot ends on the floor at 40°."""
        t = self._times(seconds)
        rel = t - t[0]
        lean = np.zeros((2, t.size)) + self.lean[:, None]
        lean[axis] = self.lean[axis] + np.sign(self.lean[axis] or 1.0) * np.minimum(
            40.0, 1.0 * np.expm1(rel / 0.12))
        abort = np.abs(lean).max(axis=0) > ABORT_DEG
        tx = np.where(abort, 0.0, -CAP * np.sign(lean[1]))
        ty = np.where(abort, 0.0, -CAP * np.sign(lean[0]))
        onset, _tt = self._pending
        self.truth["settled"].append((onset, float(t[0])))
        self.truth["falls"].append(float(t[int(np.argmax(abort))]))
        self.truth["episodes"][-1]["end_s"] = float(t[int(np.argmax(abort))])
        self.truth["episodes"][-1]["fall_onset_s"] = float(t[0])
        self._add(t, lean[0], lean[1], tx, ty, abort)

    def caught(self, seconds: float, to_deg: tuple[float, float]) -> None:
        """Held by a person, motors off (abort 1), lifted back toward ``to_deg``."""
        t = self._times(seconds)
        w = np.linspace(0, 1, t.size)
        thx = (1 - w) * self.lean[0] + w * to_deg[0]
        thy = (1 - w) * self.lean[1] + w * to_deg[1]
        z = np.zeros(t.size)
        self._add(t, thx, thy, z, z, np.ones(t.size))

    def end_settled(self) -> None:
        """The log ends while balancing: the last episode's settled part runs to the end."""
        onset, t = self._pending
        self.truth["settled"].append((onset, float(t[-1])))

    def hand_tilt(self, seconds: float, amplitude_deg: float = 31.0,
                  commands: bool = False) -> None:
        """Motors off, a person tilting the robot back and forth by hand; ``commands``:
        the firmware logs the commands its PID computes all the same."""
        t = self._times(seconds)
        rel = t - t[0]
        thx = amplitude_deg * np.sin(2 * np.pi * 0.3 * rel)
        thy = 0.4 * amplitude_deg * np.sin(2 * np.pi * 0.17 * rel)
        abort = np.abs(np.c_[thx, thy]).max(axis=1) > ABORT_DEG
        z = np.zeros(t.size)
        tx, ty = self._duty(thx, thy) if commands else (z, z)
        self._add(t, thx, thy, np.where(abort, 0.0, tx), np.where(abort, 0.0, ty), abort)

    def disturbance(self, seconds: float = 0.3, peak_deg: float = 28.0) -> None:
        """A knock mid-run: one axis swings to ``peak_deg`` and back within ``seconds``,
        the controller saturated against it (a firmware without an abort flag)."""
        t = self._times(seconds)
        rel = (t - t[0]) / (t[-1] - t[0])
        thx = self.lean[0] + peak_deg * np.sin(np.pi * rel) ** 0.3
        thy = np.full(t.size, self.lean[1])
        z = np.zeros(t.size)
        self.truth.setdefault("disturbances", []).append((float(t[0]), float(t[-1])))
        self._add(t, thx, thy, z - CAP * np.sign(thy[0] or 1.0), -CAP * np.sign(thx), z)

    def set_gains(self, kp: float, ki: float, kd: float) -> None:
        self.gains = (kp, ki, kd)

    def frame(self) -> pd.DataFrame:
        d = pd.concat(self.rows, ignore_index=True)
        n = len(d)
        # wheel commands and angles from the body torques (the firmware's own mixing)
        a = np.deg2rad(45.0)
        d["u1"] = -(1 / 3) * (-2 * d["Ty"] / np.cos(a))
        d["u2"] = -(1 / 3) * ((-np.sqrt(3) * d["Tx"] + d["Ty"]) / np.cos(a))
        d["u3"] = -(1 / 3) * ((np.sqrt(3) * d["Tx"] + d["Ty"]) / np.cos(a))
        dt = np.r_[0.0, np.diff(d["t_now"])]
        for k in (1, 2, 3):
            d[f"psi_{k}"] = np.cumsum(d[f"u{k}"] * 8.0 * dt)
        d.insert(0, "i", np.arange(1, n + 1))
        return d[COLUMNS]


def write(d: pd.DataFrame, path: Path, header: bool = True, columns: list[str] | None = None
          ) -> Path:
    """The firmware's text: space-separated, a header line of names (or none)."""
    lines = [" ".join(columns or COLUMNS)] if header else []
    vals = d.to_numpy(float)
    lines += [" ".join(repr(float(v)) if j else str(int(v)) for j, v in enumerate(row))
              for row in vals]
    path.write_text("\n".join(lines) + "\n")
    return path


PROFILE = '''schema = "ballbot.robot/1"
name = "rob311_like"
version = "1.0.0"

[body]
mass = "2.5 kg"
com_distance = "0.15 m"
inertia = "0.06 kg*m^2"
inertia_z = "0.01 kg*m^2"

[ball]
mass = "0.62 kg"
radius = "0.121 m"
inertia = "0.0061 kg*m^2"

[drive]
type = "omniwheel"
azimuths = ["90 deg", "210 deg", "330 deg"]
zenith = "45 deg"
wheel_radius = "0.048 m"
signs = [1, 1, 1]
wheel_torque_max = "1 N*m"

[odometry]
type = "encoders"
ticks_per_rev = 4480

[imu]
rate = "87 Hz"
lean_noise = "0.05 deg"

[controller]
type = "pid"
rate = "87 Hz"
torque_max = "2 N*m"

[safety]
fall_lean = "25 deg"
fall_test = "{fall_test}"

[source]
format = "text"
time_column = "t_now"
command_limit = 0.96
{source_extra}

[[source.map]]
column = "lean_x"
field = "theta_y"
unit = "deg"

[[source.map]]
column = "lean_y"
field = "theta_x"
unit = "deg"
sign = -1

[[source.map]]
column = "tau_x"             # the firmware's Ty acts on its roll: canonical plane y
field = "Ty"
unit = "command"
sign = -1

[[source.map]]
column = "tau_y"             # its Tx on its pitch: canonical plane x
field = "Tx"
unit = "command"
sign = -1

{enabled}
{map_extra}
'''

ENABLED = '''[[source.map]]
column = "enabled"
field = "abort"
transform = "not"
'''


def profile(path: Path, fall_test: str = "per-axis", source_extra: str = "",
            map_extra: str = "", enabled: bool = True) -> Path:
    path.write_text(PROFILE.format(fall_test=fall_test, source_extra=source_extra,
                                   map_extra=map_extra, enabled=ENABLED if enabled else ""))
    return path
