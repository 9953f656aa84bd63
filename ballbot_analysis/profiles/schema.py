"""The robot profile schema (``ballbot.robot/1``), validated with pydantic.

Unknown keys are rejected everywhere (``extra="forbid"``). Physical values take a
plain number in SI or a string with a unit (see :mod:`.units`).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..schema import COLUMNS, column_spec, unit_of
from .units import (
    Acceleration,
    Angle,
    AngularRate,
    Force,
    Frequency,
    Inertia,
    Length,
    Mass,
    Torque,
    ViscousFriction,
    quantity,
)

#: the ``schema`` a robot profile declares
SCHEMA = "ballbot.robot/1"

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


RATE_MIN, RATE_MAX = 1.0, 20_000.0  # Hz: a control or IMU rate outside is a typo


# physical bounds: a value outside makes the physics (or the sensors) absurd, and the
# arithmetic overflow (a 1e300 kg body), long before it describes a robot
BODY_MASS_MAX, BODY_LENGTH_MAX, BODY_INERTIA_MAX = 1e4, 10.0, 1e4   # kg, m, kg m²
BALL_MASS_MAX, BALL_RADIUS_MAX, BALL_INERTIA_MAX = 1e3, 2.0, 1e3


class Body(Strict):
    mass: Mass = Field(gt=0, le=BODY_MASS_MAX, description="body mass m_b")
    com_distance: Length = Field(gt=0, le=BODY_LENGTH_MAX,
                                 description="ball centre to body centre of mass, l_b")
    inertia: Inertia = Field(gt=0, le=BODY_INERTIA_MAX,
                             description="body inertia about its COM (lean axes), I_b")
    inertia_z: Inertia = Field(gt=0, le=BODY_INERTIA_MAX,
                               description="body inertia about the body z axis (yaw)")


class Ball(Strict):
    mass: Mass = Field(gt=0, le=BALL_MASS_MAX)
    radius: Length = Field(gt=0, le=BALL_RADIUS_MAX)
    inertia: Inertia = Field(gt=0, le=BALL_INERTIA_MAX)


class Environment(Strict):
    gravity: Acceleration = Field(default=9.81, gt=0)


class Friction(Strict):
    viscous: ViscousFriction = Field(default=0.0, ge=0, description="mu_v, N m s/rad")
    coulomb: Torque = Field(default=0.0, ge=0, description="mu_c, N m")
    yaw_viscous: ViscousFriction = Field(default=0.5, ge=0, description="yaw damping, N m s/rad")


class SimDrive(Strict):
    """Spherical induction motor: stators on a sphere."""

    type: Literal["sim"]
    n_stators: int = Field(ge=3, le=64)
    elevation: Angle
    skew: Angle
    force_max: Force = Field(gt=0, description="force limit per stator")
    limit_method: Literal["uniform", "per_axis"] = "per_axis"


class OmniwheelGeometry(Strict):
    """Omniwheels pressing on the ball from above."""

    type: Literal["omniwheel"]
    azimuths: list[Angle] = Field(min_length=3, max_length=16,
                                  description="azimuth of each wheel's contact")
    zenith: Angle = Field(description="zenith angle of the contact points")
    wheel_radius: Length = Field(gt=0)
    signs: list[int] | None = Field(default=None, description="+1/-1 per wheel direction")
    wheel_torque_max: Torque = Field(gt=0)
    command: Literal["torque", "voltage"] = Field(
        default="torque", description="what the logged command is: a torque, or a duty / "
        "voltage whose torque falls with the wheel's speed (back-EMF); identify then fits "
        "that damping, or holds back_emf when given")
    back_emf: ViscousFriction | None = Field(
        default=None, ge=0, description="a voltage drive's torque lost per rad/s of wheel "
        "speed, per wheel (k_e, N m s/rad: the motor's torque and back-EMF constants over "
        "its resistance, times the gear ratio squared); when known, identify holds it "
        "instead of fitting it, and the model, simulation and controller analysis damp the "
        "rolling by it")

    @model_validator(mode="after")
    def _signs_match(self) -> OmniwheelGeometry:
        if self.back_emf is not None and self.command != "voltage":
            raise ValueError("back_emf: a torque drive (command = 'torque') has no back-EMF "
                             "in its command; set command = 'voltage', or remove back_emf")
        if self.signs is not None:
            if len(self.signs) != len(self.azimuths):
                raise ValueError(
                    f"signs: expected {len(self.azimuths)} entries (one per wheel), "
                    f"found {len(self.signs)}"
                )
            if any(s not in (-1, 1) for s in self.signs):
                raise ValueError(f"signs: expected +1 or -1 per wheel, found {self.signs}")
        return self


class MouseSensor(Strict):
    """One optical mouse sensor on the ball, in the body frame."""

    direction: Vec3 = Field(description="unit vector from the ball centre to the sensor")
    x_axis: Vec3 = Field(description="measuring axis x (senses rolling), unit tangent")
    y_axis: Vec3 = Field(description="measuring axis y (senses yaw), unit tangent")
    cpi_x: float | None = Field(default=None, gt=0, description="counts per inch, axis x")
    cpi_y: float | None = Field(default=None, gt=0, description="counts per inch, axis y")

    @model_validator(mode="after")
    def _geometry(self) -> MouseSensor:
        p, x, y = (np.asarray(v, float) for v in (self.direction, self.x_axis, self.y_axis))
        for name, v in (("direction", p), ("x_axis", x), ("y_axis", y)):
            if abs(np.linalg.norm(v) - 1.0) > 1e-6:
                raise ValueError(f"{name}: expected a unit vector, "
                                 f"found norm {np.linalg.norm(v):.6g}")
        for name, v in (("x_axis", x), ("y_axis", y)):
            if abs(float(p @ v)) > 1e-6:
                raise ValueError(f"{name}: expected a tangent (orthogonal to direction), "
                                 f"found dot product {float(p @ v):.6g}")
        return self


class MouseOdometry(Strict):
    type: Literal["mouse"]
    resolution_register: int = Field(default=0x44, gt=0, le=0xFFFF,
                                     description="nominal CPI = 50 * rv (a 16-bit register)")
    sensors: list[MouseSensor] = Field(min_length=2, max_length=16)
    cpi_tolerance: float = Field(
        default=0.05, ge=0, le=0.5,
        description="relative standard deviation of each axis's true CPI about the "
        "profile's (cpi_x, cpi_y or the register's nominal) where no calibration measured "
        "it: the identification widens its intervals by what such an error does to the "
        "constants; 0 when the profile's CPIs are measured values")

    @property
    def nominal_cpi(self) -> float:
        return 50.0 * self.resolution_register

    def cpi(self) -> np.ndarray:
        """CPI per axis in row order (x0, y0, x1, y1, ...)."""
        out = []
        for s in self.sensors:
            out += [s.cpi_x or self.nominal_cpi, s.cpi_y or self.nominal_cpi]
        return np.asarray(out, float)


class EncoderOdometry(Strict):
    type: Literal["encoders"]
    ticks_per_rev: int = Field(gt=0, le=10**9,
                               description="encoder resolution (after quadrature)")


class Imu(Strict):
    rate: Frequency = Field(default=200.0, ge=RATE_MIN, le=RATE_MAX)
    lean_noise: Angle = Field(default=0.0, ge=0, description="white noise std of each lean angle")
    yaw_noise: Angle = Field(default=0.0, ge=0)
    gyro_noise: AngularRate = Field(default=0.0, ge=0, description="white noise std per gyro axis")
    lean_bias: Angle = Field(default=0.0, description="std of the constant lean bias drawn per run")
    gyro_bias: AngularRate = Field(default=0.0, description="std of the constant gyro bias per run")
    mounting: list[Angle] | list[Vec3] | None = Field(
        default=None, description="the IMU's orientation in the body frame: [yaw, pitch, "
        "roll] (intrinsic Z-Y-X, with units) or a 3x3 matrix whose columns are the IMU's "
        "axes in body coordinates; applied at ingest to mapped lean, yaw and rates")

    @field_validator("mounting")
    @classmethod
    def _mounting(cls, v: list[float] | list[list[float]] | None
                  ) -> list[float] | list[list[float]] | None:
        if v is None:
            return v
        a = np.asarray(v, float)
        if a.shape == (3,):
            return v
        if a.shape != (3, 3):
            raise ValueError(f"expected 3 angles [yaw, pitch, roll] or a 3x3 matrix, found "
                             f"shape {a.shape}")
        if not np.allclose(a.T @ a, np.eye(3), atol=1e-6) or np.linalg.det(a) < 0:
            raise ValueError("expected a rotation matrix (orthonormal, determinant +1)")
        return v

    def mounting_matrix(self) -> np.ndarray | None:
        """R_BI: IMU axes in body coordinates (None: the IMU is aligned with the body)."""
        if self.mounting is None:
            return None
        a = np.asarray(self.mounting, float)
        if a.shape == (3, 3):
            return a
        from scipy.spatial.transform import Rotation

        return Rotation.from_euler("ZYX", a).as_matrix()


class MouseNoise(Strict):
    """What the simulator does to mouse counts (not used by the analysis)."""

    count_noise: float = Field(default=0.0, ge=0, description="white noise std, counts per tick")
    cpi_spread: float = Field(default=0.0, ge=0,
                              description="relative std of true CPI vs nominal, per axis; "
                              "drawn once per robot (its name and unit), the same in every "
                              "run and seed")
    unit: int = Field(default=0, ge=0, le=2**31,
                      description="which unit of this robot model: its mouse sensors' true "
                      "CPIs are drawn from the robot's name and this number")
    slip: float = Field(default=0.0, ge=0, lt=1, description="fraction of travel lost to slip")


class PidGains(Strict):
    kp: float = 750.0
    ki: float = 55.0
    kd: float = 55.0


class StationGains(Strict):
    kp: quantity("rad/m") = 0.0523598775598  # type: ignore[valid-type]
    kd: quantity("rad*s/m") = 0.0122173047640  # type: ignore[valid-type]


class LqrWeights(Strict):
    q: list[float] | list[list[float]] = Field(description="diagonal (4) or full 4x4 state weight")
    r: float = Field(default=1.0, gt=0)

    @field_validator("q")
    @classmethod
    def _shape(cls, v: list[float] | list[list[float]]) -> list[float] | list[list[float]]:
        a = np.asarray(v, float)
        if a.shape not in ((4,), (4, 4)):
            raise ValueError(f"expected 4 diagonal weights or a 4x4 matrix, found shape {a.shape}")
        q = np.diag(a) if a.ndim == 1 else a
        if not np.allclose(q, q.T) or np.min(np.linalg.eigvalsh(q)) < -1e-12:
            raise ValueError("expected a symmetric positive semi-definite weight")
        return v

    def q_matrix(self) -> np.ndarray:
        a = np.asarray(self.q, float)
        return np.diag(a) if a.ndim == 1 else a


class YawGains(Strict):
    enabled: bool = False
    kp: float = Field(default=5.0, ge=0, description="N m per rad")
    kd: float = Field(default=2.0, ge=0, description="N m per rad/s")


class Controller(Strict):
    type: Literal["pid", "lqr", "lqr_reduced"]
    rate: Frequency = Field(default=200.0, ge=RATE_MIN, le=RATE_MAX)
    torque_max: Torque = Field(gt=0, description="limit per component of the commanded torque")
    gain_unit: Literal["N*m", "command", "N*m/rad", "command/rad"] = Field(
        default="N*m", description="what the PID gains produce, per metre of the centre of "
        "mass's offset (N*m, command) or per radian of lean as most firmwares write them "
        "(N*m/rad, command/rad; divided by body.com_distance): N·m, or the firmware's "
        "normalised torque command (then multiplied by the torque scale N·m per unit, "
        "source.command_scale or the identified one, for analysis and simulation)")

    @property
    def command_gains(self) -> bool:
        """The PID gains produce a normalised command, not N·m."""
        return self.gain_unit.startswith("command")
    pid: PidGains = PidGains()
    station: StationGains = StationGains()
    lqr: LqrWeights = LqrWeights(q=[10.0, 100.0, 1.0, 1000.0], r=1.0)
    lqr_reduced: LqrWeights = LqrWeights(
        q=[[5.0, 5.0, 0, 0], [5.0, 5.0, 0, 0], [0, 0, 10.0, 10.0], [0, 0, 10.0, 10.0]], r=1.0
    )
    yaw: YawGains = YawGains()


class Safety(Strict):
    """How the log's balancing episodes are told apart: what counts as a fall, as the
    firmware's own abort rule states it, and how long an engagement must last."""

    fall_lean: Angle = Field(default=0.436332312998582, gt=0, le=1.5707963267948966,
                             description="the lean past which the robot has fallen")
    fall_test: Literal["combined", "per-axis"] = Field(
        default="combined", description="combined: the tilt (both planes together) is "
        "tested; per-axis: each plane's lean on its own, as many firmwares do")
    fall_hold: quantity("s") = Field(  # type: ignore[valid-type]
        default=0.2, ge=0, le=10, description="how long the lean must stay past fall_lean "
        "to be a fall (an engagement that ends first is a fall at once)")
    min_episode: quantity("s") = Field(  # type: ignore[valid-type]
        default=3.0, gt=0, le=600, description="engagements shorter than this are not "
        "balancing episodes (a catch that fails at once, a twitch of the motors)")
    command_floor: float = Field(
        default=0.01, gt=0, lt=1, description="the controller commands while |torque| "
        "exceeds this fraction of its limit (source.command_limit, or 1 for an "
        "unscaled command, or controller.torque_max)")


class SourceMap(Strict):
    """Where one canonical column comes from."""

    column: str = Field(description="canonical column, or x_NAME for an extra column")
    topic: str | None = Field(default=None, description="ROS topic (not for text logs)")
    field: str = Field(description="message field path (orientation, dx[0]) or text column")
    transform: Literal["none", "quat_lean_x", "quat_lean_y", "quat_yaw", "not"] = Field(
        default="none", description="quat_*: a quaternion field to lean/yaw; not: 1 where "
        "the source is 0 (an abort or e-stop flag mapped to 'enabled')")
    unit: str | None = Field(default=None, description="unit in the source, e.g. deg; "
                             "\"command\" for a torque logged as a normalised command")
    scale: float = 1.0
    sign: Literal[-1, 1] = 1
    align: Literal["nearest", "interp", "sum", "previous"] | None = None
    clock: Literal["header", "log"] | None = None
    optional: bool | None = Field(default=None, description="skip when the source lacks it "
                                  "(default: rates, commands, forces, references, mode, "
                                  "truth and x_ columns are optional)")

    @property
    def is_optional(self) -> bool:
        if self.optional is not None:
            return self.optional
        spec = column_spec(self.column)
        return spec is None or spec.optional

    @model_validator(mode="after")
    def _known(self) -> SourceMap:
        unit = unit_of(self.column)
        if self.scale == 0:
            raise ValueError(f"scale: column '{self.column}' would be all zeros; expected a "
                             "non-zero factor")
        if unit is None:
            raise ValueError(f"column: '{self.column}' is not a canonical column (expected "
                             f"one of {', '.join(COLUMNS)}, mouseN_x/y, wheelN, uN, "
                             "mode, true_NAME) nor an extra column named x_...")
        if self.transform == "not" and self.column != "enabled":
            raise ValueError(f"transform: 'not' inverts a flag and maps only to 'enabled', "
                             f"found column '{self.column}'")
        if self.transform.startswith("quat") and self.unit not in (None, "rad"):
            raise ValueError(f"unit: a quaternion transform gives radians, found {self.unit!r}")
        if self.unit == "command":
            if not self.column.startswith("tau_"):
                raise ValueError(f"unit: 'command' (a normalised torque command) applies to "
                                 f"tau_x / tau_y / tau_z, found column '{self.column}'")
            return self
        if self.unit is not None and unit not in ("count", "category", "1"):
            from .units import to_si

            try:
                to_si(f"1 {self.unit}", unit)
            except ValueError as err:
                raise ValueError(f"unit: column '{self.column}' is in {unit}; {err}") from err
        return self

    @property
    def default_align(self) -> str:
        return self.align or ("sum" if unit_of(self.column) == "count" else "nearest")


class SourceFile(Strict):
    """Another text file of the same run (one logger's states, another's effort), joined
    to the main file's rows on a column both have."""

    suffix: str = Field(min_length=1, description="replaces the main file's suffix in its "
                        "name, e.g. _effort.txt")
    join: str = Field(min_length=1, description="the column whose values pair the rows "
                      "(a tick counter)")
    columns: list[str] | None = Field(default=None, min_length=1)
    header: Literal["none", "first-line", "replace"] | None = None
    extra_values: Literal["error", "ignore"] = "error"

    @property
    def header_mode(self) -> str:
        return self.header or ("none" if self.columns else "first-line")


class LogSource(Strict):
    """How the robot's logs map to canonical columns."""

    format: Literal["ros", "text"] = "ros"
    tick: str | None = Field(default=None, description="topic whose messages are the ticks")
    clock: Literal["header", "log"] = "header"
    max_age: float = Field(default=0.05, gt=0, description="s; older nearest samples are gaps")
    time_column: str = "t"
    time_unit: str = Field(default="s", description="the time column's unit (s, ms, us, "
                           "ns, min)")

    @field_validator("time_unit")
    @classmethod
    def _a_time(cls, v: str) -> str:
        from .units import to_si

        try:
            to_si(f"1 {v}", "s")
        except ValueError as err:
            raise ValueError(f"expected a unit of time (s, ms, us, ns, min), found {v!r}"
                             ) from err
        return v
    command_scale: Torque | None = Field(
        default=None, description="N·m per unit of a torque logged as a normalised command "
        "(unit = \"command\" in the map); unknown if absent: identification estimates it")
    command_limit: float | None = Field(
        default=None, gt=0, description="the firmware's cap on a torque logged as a command "
        "(e.g. 0.96), in command units: the saturation limit of the report")
    delimiter: Literal["whitespace", ",", ";", "tab"] = "whitespace"
    comment: str = Field(default="#", min_length=1, max_length=1,
                         description="the one character that starts a comment line")
    columns: list[str] | None = Field(
        default=None, min_length=1, description="the text file's column names, in order "
        "(for a file without a header, or one whose header is wrong)")
    header: Literal["none", "first-line", "replace"] | None = Field(
        default=None, description="first-line: the first line names the columns; none: "
        "every line is data (names from columns); replace: skip the first line and use "
        "columns. Default: none with columns, first-line without")
    extra_values: Literal["error", "ignore"] = Field(
        default="error", description="a row with more values than names: an error, or "
        "keep the first ones")
    suffix: str | None = Field(default=None, description="the end of the main file's name "
                               "that the names of the other files (files) replace; "
                               "default: its extension")
    files: list[SourceFile] = Field(default_factory=list, description="other text files "
                                    "of the same run, joined to the main one on a column")
    definitions: dict[str, str] = Field(default_factory=dict,
                                        description="msgtype -> .msg text, for files without")
    map: list[SourceMap] = Field(default_factory=list)

    @property
    def header_mode(self) -> str:
        return self.header or ("none" if self.columns else "first-line")

    @model_validator(mode="after")
    def _tick(self) -> LogSource:
        if self.header_mode in ("none", "replace") and not self.columns:
            raise ValueError(f"header: '{self.header_mode}' needs the column names "
                             "(source.columns = [...])")
        if self.columns and self.header_mode == "first-line":
            raise ValueError("columns: names for the file's columns need header = \"none\" "
                             "(a file without a header) or \"replace\" (skip a wrong one), "
                             "found header = \"first-line\"")
        if self.columns and len(set(self.columns)) < len(self.columns):
            dup = sorted({c for c in self.columns if self.columns.count(c) > 1})
            raise ValueError(f"columns: named twice: {', '.join(dup)}")
        if self.format == "ros" and self.map and not self.tick:
            raise ValueError("tick: expected the topic that defines the control tick")
        cols = [m.column for m in self.map]
        dup = sorted({c for c in cols if cols.count(c) > 1})
        if dup:
            raise ValueError(f"map: column(s) mapped twice: {', '.join(dup)}")
        return self


class Profile(Strict):
    """A robot, described by data."""

    schema_: Literal["ballbot.robot/1"] = Field(alias="schema")
    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    version: str
    description: str = ""
    body: Body
    ball: Ball
    environment: Environment = Environment()
    friction: Friction = Friction()
    drive: Annotated[SimDrive | OmniwheelGeometry, Field(discriminator="type")]
    odometry: Annotated[MouseOdometry | EncoderOdometry, Field(discriminator="type")]
    imu: Imu = Imu()
    mouse_noise: MouseNoise = MouseNoise()
    controller: Controller
    source: LogSource = LogSource()
    safety: Safety = Safety()

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True,
                              allow_inf_nan=False)

    @model_validator(mode="after")
    def _consistent(self) -> Profile:
        if self.odometry.type == "encoders" and self.drive.type != "omniwheel":
            raise ValueError("odometry: wheel encoders need omniwheels, but drive.type is "
                             f"'{self.drive.type}'; use odometry.type = \"mouse\" or an "
                             "omniwheel drive")
        if self.controller.command_gains and not any(
                m.unit == "command" or (m.column[:1] == "u" and m.column[1:].isdigit())
                for m in self.source.map):
            raise ValueError(f"controller.gain_unit: {self.controller.gain_unit!r} gains need a "
                             "torque logged as a command (a [[source.map]] with unit = "
                             "\"command\", or the wheel commands u0, u1, ...), found none")
        return self
