"""Calibration results: typed values with to_dict / save / load, and the layout they fit."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, InputError
from ..profiles import Profile

CPI_SCHEMA = "ballbot.cpi/1"
YAW_SCHEMA = "ballbot.yaw/1"


def layout_of(profile: Profile) -> dict[str, Any]:
    """The sensor layout a calibration belongs to: count and directions of the sensors."""
    odo = profile.odometry
    if odo.type != "mouse":
        raise ConfigError(f"robot profile '{profile.name}': CPI calibration needs mouse "
                          f"sensors (key 'odometry.type' is '{odo.type}')")
    return {"robot": profile.name, "n_sensors": len(odo.sensors),
            "directions": [list(map(float, s.direction)) for s in odo.sensors]}


def check_layout(layout: dict[str, Any], profile: Profile, source: str) -> None:
    """A calibration applies only to the sensor layout it was made for."""
    mine = layout_of(profile)
    same = layout.get("n_sensors") == mine["n_sensors"]
    if same:
        theirs = np.asarray(layout.get("directions", []), float)
        same = theirs.shape == (mine["n_sensors"], 3) and bool(
            np.allclose(theirs, np.asarray(mine["directions"]), atol=1e-6))
    if not same:
        raise ConfigError(f"{source}: calibration is for a different sensor layout "
                          f"({layout.get('n_sensors')} sensors of robot "
                          f"'{layout.get('robot')}'), not robot profile '{profile.name}' "
                          f"({mine['n_sensors']} sensors at {mine['directions']})")


@dataclass(frozen=True)
class SeriesResult:
    source: str
    direction_deg: float
    facing_sensor: int
    strokes: list[float]
    mean_m: float
    std_m: float
    explained_variance: float
    # for the figures (not written to JSON)
    t: np.ndarray = field(repr=False, compare=False, default_factory=lambda: np.zeros(0))
    xy: np.ndarray = field(repr=False, compare=False, default_factory=lambda: np.zeros((0, 2)))
    axis: np.ndarray = field(repr=False, compare=False, default_factory=lambda: np.zeros(2))
    projection: np.ndarray = field(repr=False, compare=False,
                                   default_factory=lambda: np.zeros(0))
    turning: np.ndarray = field(repr=False, compare=False,
                                default_factory=lambda: np.zeros(0, int))

    def to_dict(self) -> dict[str, Any]:
        return {"source": self.source, "direction_deg": self.direction_deg,
                "facing_sensor": self.facing_sensor, "strokes": self.strokes,
                "mean_m": self.mean_m, "std_m": self.std_m,
                "explained_variance": self.explained_variance}


@dataclass(frozen=True)
class SensorResult:
    sensor: int
    axis: str
    distance_m: float | None
    scale: float
    cpi_effective: float
    cpi_effective_std: float | None
    cpi_setting: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Calibration:
    """A CPI (``ballbot.cpi/1``) or yaw-axis (``ballbot.yaw/1``) calibration."""

    schema: str
    method: str
    cpi_ref: float
    ref_distance_m: float | None
    series: list[SeriesResult]
    sensors: list[SensorResult]
    layout: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for s in self.sensors:
            v = s.cpi_effective
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(f"calibration: sensor {s.sensor} axis {s.axis}: the effective "
                                 f"CPI is {v!r}; expected a positive finite number (do the "
                                 "logs move this sensor's axis at all?)")

    def to_dict(self) -> dict[str, Any]:
        return {"schema": self.schema, "method": self.method, "cpi_ref": self.cpi_ref,
                "ref_distance_m": self.ref_distance_m,
                "series": [s.to_dict() for s in self.series],
                "sensors": [s.to_dict() for s in self.sensors], "layout": self.layout,
                **self.extra}

    def to_frame(self) -> Any:
        import pandas as pd

        return pd.DataFrame([s.to_dict() for s in self.sensors])

    def save(self, path: str | os.PathLike[str]) -> Path:
        from ..io import write_json

        return write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Calibration:
        from ..io.writers.canonical import read_json

        p = Path(path)
        d = read_json(p, f"calibration ({CPI_SCHEMA} or {YAW_SCHEMA})")
        if d.get("schema") not in (CPI_SCHEMA, YAW_SCHEMA):
            raise ConfigError(f"{p}: key 'schema': expected {CPI_SCHEMA} or {YAW_SCHEMA}, "
                              f"found {d.get('schema')!r}")
        try:
            series = [SeriesResult(**s) for s in d.get("series", [])]
            sensors = [SensorResult(**s) for s in d["sensors"]]
            extra = {k: v for k, v in d.items() if k not in (
                "schema", "method", "cpi_ref", "ref_distance_m", "series", "sensors", "layout")}
            return cls(d["schema"], d["method"], float(d["cpi_ref"]), d.get("ref_distance_m"),
                       series, sensors, d["layout"], extra)
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise ConfigError(f"{p}: calibration JSON is missing or has a bad key ({err})") \
                from err

    def plot(self) -> list[Any]:
        from .figures import calibration_figures

        return calibration_figures(self)


def load_checked(paths: Sequence[str | os.PathLike[str]] | None,
                 profile: Profile) -> list[Calibration] | None:
    """Calibration files read and checked against the robot's sensor layout before any
    work (a bad file is an error naming it, never a silently skipped stage)."""
    if not paths:
        return None
    out = []
    for p in paths:
        cal = Calibration.load(p)
        check_layout(cal.layout, profile, str(p))
        out.append(cal)
    return out
