"""The reconstructed trajectory (``ballbot.trajectory/1``): the ball centre's path in the
world frame and what can be said of it (length, patch radius, the small-angle form's
largest difference, gaps), saved as a Parquet table with a JSON summary beside it.

>>> import pandas as pd
>>> path = pd.DataFrame({"t": [0.0, 0.1], "x": [0.0, 0.3], "y": [0.0, 0.4],
...                      "x_small": [0.0, 0.3], "y_small": [0.0, 0.4]})
>>> traj = Trajectory.from_frame(path, robot="simbot", odometry="mouse")
>>> traj.path_length_m, traj.patch_radius_m
(0.5, 0.25)
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..errors import ConfigError
from ..io.provenance.atomic import staged_outputs
from ..io.writers.canonical import read_json, read_parquet, write_json, write_parquet
from .base import Result

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: the ``schema`` of a trajectory result file
TRAJECTORY_SCHEMA = "ballbot.trajectory/1"
PATH_COLUMNS = ("t", "x", "y")


def patch_radius(traj: pd.DataFrame) -> float:
    """Radius of the smallest circle about the mean position holding the whole path."""
    x, y = traj["x"].to_numpy(), traj["y"].to_numpy()
    return float(np.max(np.hypot(x - x.mean(), y - y.mean())))


def plot_trajectory(traj: pd.DataFrame, truth: pd.DataFrame | None = None) -> Figure:
    """The path coloured by time, its patch circle, and the truth when given."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 5.5), layout="constrained")
    ax = fig.subplots()
    sc = ax.scatter(traj["x"], traj["y"], c=traj["t"], s=2, cmap="viridis")
    fig.colorbar(sc, ax=ax, label="t [s]")
    if truth is not None and {"true_x", "true_y"} <= set(truth.columns):
        ax.plot(truth["true_x"], truth["true_y"], "k--", lw=0.8, label="truth")
    if {"x_small", "y_small"} <= set(traj.columns):
        ax.plot(traj["x_small"], traj["y_small"], color="tab:red", lw=0.6, alpha=0.6,
                label="small-angle")
    cx, cy, rad = traj["x"].mean(), traj["y"].mean(), patch_radius(traj)
    a = np.linspace(0, 2 * np.pi, 200)
    ax.plot(cx + rad * np.cos(a), cy + rad * np.sin(a), color="0.6", lw=0.6,
            label=f"patch radius {rad:.3f} m")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="reconstructed ball path")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    return fig


@dataclass(frozen=True, eq=False)
class Trajectory(Result):
    """A reconstructed path: the table (``t, x, y, vx, vy, omega_x, omega_y, omega_z,
    heading, x_small, y_small``; :meth:`to_frame`) and its summary.

    ``body_rotation`` says whether the body's own rotation came from the gyro or from the
    logged orientation; ``gap_ticks`` counts the ticks without odometry or orientation
    (the path stands still over them, so the position after ``gap_first_t_s`` is
    uncertain). :meth:`save` writes ``NAME.parquet`` and ``NAME.json`` together, the
    bytes the command line writes for the same manifest.
    """

    path: pd.DataFrame = field(repr=False)
    source: str | None = None
    robot: str = ""
    odometry: str = ""
    body_rotation: str = ""
    calibrated: bool = False
    small_angle_diff_max_m: float = 0.0
    patch_radius_m: float = 0.0
    path_length_m: float = 0.0
    gap_ticks: int = 0
    gap_first_t_s: float | None = None
    source_sha256: str | None = None
    manifest: dict[str, Any] | None = None

    schema = TRAJECTORY_SCHEMA

    @classmethod
    def from_frame(cls, path: pd.DataFrame, **summary: Any) -> Trajectory:
        """A trajectory of the table ``path``: the summary from its ``attrs`` and
        ``summary``; the length, patch radius and small-angle difference computed when
        not given."""
        known = {f.name for f in fields(cls)} - {"path"}
        given: dict[Any, Any] = {**path.attrs, **summary}
        s = {k: v for k, v in given.items() if k in known}
        if "path_length_m" not in s:
            s["path_length_m"] = float(np.hypot(np.diff(path["x"]), np.diff(path["y"])).sum())
        if "patch_radius_m" not in s:
            s["patch_radius_m"] = patch_radius(path)
        if "small_angle_diff_max_m" not in s and {"x_small", "y_small"} <= set(path.columns):
            s["small_angle_diff_max_m"] = float(np.max(np.hypot(
                path["x"] - path["x_small"], path["y"] - path["y_small"])))
        table = path.copy()
        traj = cls(table, **s)
        table.attrs = {k: v for k, v in traj.summary().items()}
        return traj

    def summary(self) -> dict[str, Any]:
        """The summary (everything but the table and the manifest), as JSON data."""
        out = {f.name: getattr(self, f.name) for f in fields(self)
               if f.name not in ("path", "manifest")}
        if out["gap_first_t_s"] is None:
            del out["gap_first_t_s"]
        return out

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Trajectory) and self.summary() == other.summary()
                and self.path.equals(other.path))

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self, table: bool = False) -> dict[str, Any]:
        """The JSON summary (``ballbot.trajectory/1``, what :meth:`save` writes beside the
        table), its manifest included when set; ``table=True`` adds the table's columns
        under ``"path"`` (lists), so that :meth:`from_dict` can rebuild the trajectory."""
        out = {"schema": TRAJECTORY_SCHEMA, **self.summary(),
               **({"manifest": self.manifest} if self.manifest is not None else {})}
        if table:
            out["path"] = {c: self.path[c].tolist() for c in self.path.columns}
        return out

    @classmethod
    def _from_dict(cls, d: dict[str, Any]) -> Trajectory:
        if "path" not in d:
            raise ConfigError("key 'path': missing; the summary alone (the JSON beside the "
                              ".parquet) holds no table: use Trajectory.load(the .parquet), "
                              "or to_dict(table=True)")
        cols = d["path"]
        frame = pd.DataFrame({c: np.asarray(v, float) for c, v in cols.items()})
        missing = [c for c in PATH_COLUMNS if c not in frame.columns]
        if missing:
            raise ConfigError(f"key 'path': missing column(s) {', '.join(missing)}")
        known = {f.name for f in fields(cls)} - {"path"}
        return cls.from_frame(frame, **{k: v for k, v in d.items() if k in known})

    def to_frame(self) -> pd.DataFrame:
        """The path table (a copy), its summary in ``attrs``."""
        out = self.path.copy()
        out.attrs = {k: v for k, v in self.summary().items()}
        return out

    def plot(self, truth: pd.DataFrame | None = None) -> Figure:
        """The path coloured by time, its patch circle, the small-angle form and, when
        given (a log with ``true_x``, ``true_y``), the truth."""
        return plot_trajectory(self.path, truth)

    @staticmethod
    def _paths(path: str | os.PathLike[str]) -> tuple[Path, Path]:
        p = Path(path)
        if p.suffix != ".parquet":
            raise ConfigError(f"{p}: expected a .parquet path for a trajectory (its JSON "
                              "summary goes beside it)")
        return p, p.with_suffix(".json")

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write ``path`` (.parquet, the table) and the JSON summary beside it, together."""
        table, summary = self._paths(path)
        with staged_outputs("trajectory", [table, summary], overwrite=True) as stage:
            write_parquet(self.to_frame(), stage.path(table))
            write_json(stage.path(summary), self.to_dict())
        return table

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Trajectory:
        """Read a saved trajectory (the .parquet and the JSON beside it); an error names
        the file and the key."""
        table, summary = cls._paths(path)
        d = read_json(summary, cls.file_kind())
        if d.get("schema") != TRAJECTORY_SCHEMA:
            raise ConfigError(f"{summary}: key 'schema': expected {TRAJECTORY_SCHEMA}, found "
                              f"{d.get('schema')!r}")
        try:
            frame = read_parquet(table)
        except (OSError, ValueError) as err:
            raise ConfigError(f"{table}: not a readable trajectory table ({err})") from err
        missing = [c for c in PATH_COLUMNS if c not in frame.columns]
        if missing:
            raise ConfigError(f"{table}: missing column(s) {', '.join(missing)} of a "
                              f"trajectory; the table has {', '.join(frame.columns)}")
        known = {f.name for f in fields(cls)} - {"path"}
        try:
            return cls.from_frame(frame, **{k: v for k, v in d.items() if k in known})
        except (TypeError, ValueError) as err:
            raise ConfigError(f"{summary}: " + cls.malformed.format(what=cls.file_kind(),
                                                                    err=err)) from err
