"""Calibration results: the CPI calibration of the rolling axes (``ballbot.cpi/1``) and
the yaw-axis calibration (``ballbot.yaw/1``), the sensor layout they belong to, and the
effective CPI a set of them gives."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, InputError
from ..profiles import Profile
from .base import Result
from .calibration_figures import calibration_figures

#: the ``schema`` of a CPI calibration file
CPI_SCHEMA = "ballbot.cpi/1"
#: the ``schema`` of a yaw calibration file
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
        """The series as JSON data (without the arrays kept for the figures)."""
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
        """The sensor axis's result as JSON data."""
        return asdict(self)


@dataclass(frozen=True)
class Calibration(Result):
    """What both calibrations share: per-sensor results for one sensor layout.

    ``Calibration.load(path)`` reads either kind (by its ``schema``) and returns a
    :class:`CpiCalibration` or a :class:`YawCalibration`. ``manifest`` and ``figures``
    (the names of the figure files beside the JSON) are provenance, written when set.
    """

    method: str
    cpi_ref: float
    sensors: list[SensorResult]
    layout: dict[str, Any]
    manifest: dict[str, Any] | None = field(default=None, compare=False)
    figures: list[str] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        for s in self.sensors:
            v = s.cpi_effective
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(f"calibration: sensor {s.sensor} axis {s.axis}: the effective "
                                 f"CPI is {v!r}; expected a positive finite number (do the "
                                 "logs move this sensor's axis at all?)")

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the calibration (manifest included when it has one)."""
        raise NotImplementedError

    def _base_dict(self) -> dict[str, Any]:
        return {"schema": self.schema, "method": self.method, "cpi_ref": self.cpi_ref,
                "sensors": [s.to_dict() for s in self.sensors], "layout": self.layout,
                **({"manifest": self.manifest} if self.manifest is not None else {}),
                **({"figures": list(self.figures)} if self.figures is not None else {})}

    @staticmethod
    def _common(d: dict[str, Any]) -> dict[str, Any]:
        return {"method": d["method"], "cpi_ref": float(d["cpi_ref"]),
                "sensors": [SensorResult(**s) for s in d["sensors"]], "layout": d["layout"],
                "manifest": d.get("manifest"), "figures": d.get("figures")}

    def to_frame(self) -> Any:
        """One row per calibrated sensor axis."""
        import pandas as pd

        return pd.DataFrame([s.to_dict() for s in self.sensors])

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Calibration:
        """A calibration from its JSON object; the kind comes from ``d["schema"]``."""
        kinds: dict[str, type[Calibration]] = {CPI_SCHEMA: CpiCalibration,
                                               YAW_SCHEMA: YawCalibration}
        kind = kinds.get(d.get("schema", ""))
        if kind is None or (cls is not Calibration and kind is not cls):
            want = cls.schema or f"{CPI_SCHEMA} or {YAW_SCHEMA}"
            raise ConfigError(f"key 'schema': expected {want}, found {d.get('schema')!r}")
        return kind._from_dict(d)

    malformed = "calibration JSON is missing or has a bad key ({err})"

    @classmethod
    def file_kind(cls) -> str:
        """``calibration (SCHEMA)``, either schema for the base class."""
        return f"calibration ({cls.schema or f'{CPI_SCHEMA} or {YAW_SCHEMA}'})"

    def plot(self) -> list[Any]:
        """The calibration's figures (matplotlib, one per view)."""
        return calibration_figures(self)


@dataclass(frozen=True)
class CpiCalibration(Calibration):
    """The rolling-axis (x) CPI calibration from back-and-forth series (``ballbot.cpi/1``):
    per sensor the scale against the reference travel, the effective CPI with its
    standard deviation and the CPI setting that would make the sensor read true."""

    ref_distance_m: float | None = None
    series: list[SeriesResult] = field(default_factory=list)

    schema = CPI_SCHEMA

    def to_dict(self) -> dict[str, Any]:
        d = self._base_dict()
        d.update({"ref_distance_m": self.ref_distance_m,
                  "series": [s.to_dict() for s in self.series]})
        return d

    @classmethod
    def _from_dict(cls, d: dict[str, Any]) -> CpiCalibration:
        return cls(**cls._common(d), ref_distance_m=d.get("ref_distance_m"),
                   series=[SeriesResult(**s) for s in d.get("series", [])])


@dataclass(frozen=True)
class YawCalibration(Calibration):
    """The yaw-axis (y) scales from turns on the spot (``ballbot.yaw/1``): relative
    between the sensors always, absolute (``absolute``) when the log has the IMU's
    yaw."""

    absolute: bool = False
    relative_scales: list[float] = field(default_factory=list)

    schema = YAW_SCHEMA

    def to_dict(self) -> dict[str, Any]:
        d = self._base_dict()
        d.update({"ref_distance_m": None, "series": [], "absolute": self.absolute,
                  "relative_scales": list(self.relative_scales)})
        return d

    @classmethod
    def _from_dict(cls, d: dict[str, Any]) -> YawCalibration:
        return cls(**cls._common(d), absolute=bool(d.get("absolute", False)),
                   relative_scales=[float(x) for x in d.get("relative_scales", [])])


def load_checked(paths: Sequence[str | os.PathLike[str]] | None,
                 profile: Profile) -> list[Calibration] | None:
    """Calibration files read and checked against the robot's sensor layout before any
    work (a bad file is an error naming it, never a silently skipped stage)."""
    if not paths:
        return None
    out = []
    for p in paths:
        cal = Calibration.load(p)
        check_calibration(cal, profile, str(p))
        out.append(cal)
    return out


def as_calibrations(calibration: Any) -> list[tuple[Calibration, str]]:
    """Calibrations given as objects, JSON paths or a list of either, with where each
    came from (for the messages)."""
    if calibration is None:
        return []
    items = calibration if isinstance(calibration, Sequence) and not isinstance(
        calibration, str | bytes) else [calibration]
    out = []
    for c in items:
        if isinstance(c, Calibration):
            out.append((c, "calibration"))
        elif isinstance(c, str | os.PathLike):
            out.append((Calibration.load(c), str(c)))
        else:
            raise ConfigError(f"calibration: expected a Calibration or a JSON path, found "
                              f"{type(c).__name__}")
    return out


def effective_cpi(profile: Profile, calibration: Any = None) -> np.ndarray:
    """CPI per mouse axis (x0, y0, x1, …): the profile's, overridden by calibrations."""
    odo = profile.odometry
    if odo.type != "mouse":
        raise ConfigError(f"robot profile '{profile.name}' has no mouse sensors")
    cpi = odo.cpi().copy()
    for axis, s in calibrated_axes(profile, calibration):
        cpi[axis] = s.cpi_effective
    return cpi


def calibrated_axes(profile: Profile, calibration: Any = None
                    ) -> list[tuple[int, SensorResult]]:
    """Each axis a calibration measured, as its index in (x0, y0, x1, …) and its result,
    every calibration checked against the robot first."""
    out = []
    for cal, source in as_calibrations(calibration):
        check_calibration(cal, profile, source)
        out += [(2 * s.sensor + (0 if s.axis == "x" else 1), s)
                for s in getattr(cal, "sensors", [])]
    return out


def cpi_uncertainty(profile: Profile, calibration: Any = None) -> np.ndarray:
    """Relative standard deviation of each mouse axis's CPI (x0, y0, x1, …) as
    :func:`effective_cpi` gives it: a calibrated axis's own (its ``cpi_effective_std``,
    0 when the calibration has none), else the profile's ``odometry.cpi_tolerance``."""
    odo = profile.odometry
    if odo.type != "mouse":
        raise ConfigError(f"robot profile '{profile.name}' has no mouse sensors")
    tol = np.full(odo.cpi().size, float(odo.cpi_tolerance))
    for axis, s in calibrated_axes(profile, calibration):
        std = s.cpi_effective_std
        tol[axis] = abs(std / s.cpi_effective) if std is not None and s.cpi_effective else 0.0
    return tol


def check_calibration(cal: Calibration, profile: Profile, source: str) -> None:
    """A calibration applies to this robot: its sensor layout, and every CPI entry names
    one of its sensors and axes (the CPI itself is checked when the calibration is
    made)."""
    check_layout(cal.layout, profile, source)
    n = len(getattr(profile.odometry, "sensors", []))
    for i, s in enumerate(getattr(cal, "sensors", [])):
        where = f"{source}: key 'sensors[{i}]'"
        if isinstance(s.sensor, bool) or not isinstance(s.sensor, int) \
                or not 0 <= s.sensor < n:
            raise ConfigError(f"{where}.sensor: expected a sensor of the robot "
                              f"'{profile.name}' (0 to {n - 1}), found {s.sensor!r}")
        if s.axis not in ("x", "y"):
            raise ConfigError(f"{where}.axis: expected 'x' or 'y', found {s.axis!r}")
