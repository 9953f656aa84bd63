"""The cost of a controller's gains: short balancing trials, simulated or logged.

Per trial, with the lean ``phi`` and its rate in degrees and deg/s, the commanded plane
torques in N·m and, with pushes, the distance ``d`` from the start in cm:

    J = w_lean mean(phi_x² + phi_y²) + w_rate mean(phi_x'² + phi_y'²)
        + w_torque mean(T_x² + T_y²) + w_push mean(d²)       (+ w_fall if it fell)

The lean term alone favours stiff gains that oscillate at high frequency, so the rate
term penalises that; the torque term prefers less effort for the same lean (the
source's two amendments to its first cost). A gain set's cost is the mean over its
trials.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..profiles import parse_toml

WEIGHT_MAX = 1e9  # a weight (or force) beyond this makes a trial's cost overflow


@dataclass(frozen=True)
class CostConfig:
    """Weights of the cost terms and the trials each evaluation runs."""

    lean: float = 1.0            # per deg²
    lean_rate: float = 0.01      # per (deg/s)²
    torque: float = 0.005        # per (N·m)²
    push_recovery: float = 0.01  # per cm²
    fall: float = 1.0e4          # a trial that fell
    runs: int = 5                # trials per evaluation
    duration: float = 5.0        # s per trial
    pushes: bool = False         # a push in each trial (then station keeping is tuned too)
    push_force: float = 10.0     # N, at the body's centre of mass, for 0.5 s from 1 s
    initial_lean_deg: float = 0.5

    @classmethod
    def load(cls, path: str | Path | None) -> CostConfig:
        """A TOML file of these keys (all optional); unknown keys and bad values are
        errors naming the file and key."""
        if path is None:
            return cls()
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise ConfigError(f"{p}: not a readable TOML cost file ({err})") from err
        try:
            raw = parse_toml(text, "cost file", p)
        except ConfigError as err:
            raise ConfigError(f"{err} (not a readable TOML cost file)") from err
        known = {f.name: f for f in fields(cls)}
        out = cls()
        for key, value in raw.items():
            if key not in known:
                raise ConfigError(f"{p}: key '{key}': unknown; expected one of "
                                  f"{', '.join(known)}")
            kind = type(getattr(out, key))
            if kind is bool:
                ok = isinstance(value, bool)
            elif kind is int:
                ok = isinstance(value, int) and not isinstance(value, bool) and value >= 1
            else:
                ok = (isinstance(value, int | float) and not isinstance(value, bool)
                      and np.isfinite(value) and 0 <= value <= WEIGHT_MAX)
            if not ok or (key == "duration" and not 0.5 <= float(value) <= 60):
                want = ("true or false" if kind is bool else "a count >= 1" if kind is int
                        else "a number of 0.5 to 60 s" if key == "duration"
                        else f"a number from 0 to {WEIGHT_MAX:g} (a larger weight "
                        "overflows the cost)")
                raise ConfigError(f"{p}: key '{key}': expected {want}, found {value!r}")
            out = replace(out, **{key: kind(value)})
        return out


def trial_cost(lean: np.ndarray, rate: np.ndarray, torque: np.ndarray,
               distance: np.ndarray | None, fell: bool, cfg: CostConfig) -> float:
    """One trial's cost from its lean (n, 2) rad, lean rate (n, 2) rad/s, plane torques
    (n, 2) N·m and distance from the start (n,) m (or None)."""
    lean_d, rate_d = np.rad2deg(lean), np.rad2deg(rate)
    j = (cfg.lean * float(np.mean(np.sum(lean_d**2, 1)))
         + cfg.lean_rate * float(np.mean(np.sum(rate_d**2, 1)))
         + cfg.torque * float(np.mean(np.sum(np.asarray(torque) ** 2, 1))))
    if distance is not None and cfg.pushes:
        j += cfg.push_recovery * float(np.mean((100.0 * np.asarray(distance)) ** 2))
    if fell or not np.isfinite(j):
        j = cfg.fall + (0.0 if not np.isfinite(j) else j)
    return j


def log_cost(log: Any, cfg: CostConfig) -> float:
    """The cost of a real trial from its canonical log (``ballbot tune --tell``): the
    measured lean, the gyro's lean rates (or the derived ones), the commanded torque
    (``tau_y`` is plane x's, ``-tau_x`` plane y's) and the distance from the start when
    the log has a position."""
    need = ("lean_x", "lean_y", "tau_x", "tau_y")
    missing = [c for c in need if c not in log.columns]
    src = log.attrs.get("source", "the log")
    if missing:
        raise ConfigError(f"{src}: column {', '.join(missing)}: expected for the cost, "
                          "not in the log")
    lean = log[["lean_x", "lean_y"]].to_numpy(float)
    if {"rate_y", "rate_x"} <= set(log.columns):  # plane x leans about +y, plane y about -x
        rate = np.column_stack([log["rate_y"].to_numpy(float), -log["rate_x"].to_numpy(float)])
    else:
        t = log["t"].to_numpy(float)
        rate = np.gradient(lean, t, axis=0)
    torque = np.column_stack([log["tau_y"].to_numpy(float), -log["tau_x"].to_numpy(float)])
    dist = (np.hypot(log["x"] - log["x"].iloc[0], log["y"] - log["y"].iloc[0]).to_numpy(float)
            if {"x", "y"} <= set(log.columns) else None)
    fell = bool(np.nanmax(np.abs(lean)) > np.deg2rad(30))
    ok = np.isfinite(lean).all(1) & np.isfinite(rate).all(1) & np.isfinite(torque).all(1)
    if ok.sum() < 10:
        raise ConfigError(f"{src}: fewer than 10 ticks with a finite lean, rate and torque")
    return trial_cost(lean[ok], rate[ok], torque[ok], None if dist is None else dist[ok],
                      fell, cfg)
