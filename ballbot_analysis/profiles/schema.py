"""The robot profile schema (``ballbot.robot/1``), validated with pydantic.

Unknown keys are rejected everywhere (``extra="forbid"``). Physical values take a
plain number in SI or a string with a unit (see :mod:`.units`).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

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

SCHEMA = "ballbot.robot/1"

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Body(Strict):
    mass: Mass = Field(gt=0, description="body mass m_b")
    com_distance: Length = Field(gt=0, description="ball centre to body centre of mass, l_b")
    inertia: Inertia = Field(gt=0, description="body inertia about its COM (lean axes), I_b")
    inertia_z: Inertia = Field(gt=0, description="body inertia about the body z axis (yaw)")


class Ball(Strict):
    mass: Mass = Field(gt=0)
    radius: Length = Field(gt=0)
    inertia: Inertia = Field(gt=0)


class Environment(Strict):
    gravity: Acceleration = Field(default=9.81, gt=0)


class Friction(Strict):
    viscous: ViscousFriction = Field(default=0.0, ge=0, description="mu_v, N m s/rad")
    coulomb: Torque = Field(default=0.0, ge=0, description="mu_c, N m")
    yaw_viscous: ViscousFriction = Field(default=0.5, ge=0, description="yaw damping, N m s/rad")


class SimDrive(Strict):
    """Spherical induction motor: stators on a sphere (MODEL.md §4)."""

    type: Literal["sim"]
    n_stators: int = Field(ge=3)
    elevation: Angle
    skew: Angle
    force_max: Force = Field(gt=0, description="force limit per stator")
    limit_method: Literal["uniform", "per_axis"] = "per_axis"


class OmniwheelDrive(Strict):
    """Omniwheels pressing on the ball from above (MODEL.md §10)."""

    type: Literal["omniwheel"]
    azimuths: list[Angle] = Field(min_length=3, description="azimuth of each wheel's contact")
    zenith: Angle = Field(description="zenith angle of the contact points")
    wheel_radius: Length = Field(gt=0)
    signs: list[int] | None = Field(default=None, description="+1/-1 per wheel direction")
    wheel_torque_max: Torque = Field(gt=0)

    @model_validator(mode="after")
    def _signs_match(self) -> OmniwheelDrive:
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
    """One optical mouse sensor on the ball (MODEL.md §5), in the body frame."""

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
    resolution_register: int = Field(default=0x44, gt=0, description="nominal CPI = 50 * rv")
    sensors: list[MouseSensor] = Field(min_length=2)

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
    ticks_per_rev: int = Field(gt=0, description="encoder resolution (after quadrature)")


class Imu(Strict):
    rate: Frequency = Field(default=200.0, gt=0)
    lean_noise: Angle = Field(default=0.0, ge=0, description="white noise std of each lean angle")
    yaw_noise: Angle = Field(default=0.0, ge=0)
    gyro_noise: AngularRate = Field(default=0.0, ge=0, description="white noise std per gyro axis")
    lean_bias: Angle = Field(default=0.0, description="std of the constant lean bias drawn per run")
    gyro_bias: AngularRate = Field(default=0.0, description="std of the constant gyro bias per run")


class MouseNoise(Strict):
    """What the simulator does to mouse counts (not used by the analysis)."""

    count_noise: float = Field(default=0.0, ge=0, description="white noise std, counts per tick")
    cpi_spread: float = Field(default=0.0, ge=0,
                              description="relative std of true CPI vs nominal, per axis")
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
    rate: Frequency = Field(default=200.0, gt=0)
    torque_max: Torque = Field(gt=0, description="limit per component of the commanded torque")
    pid: PidGains = PidGains()
    station: StationGains = StationGains()
    lqr: LqrWeights = LqrWeights(q=[10.0, 100.0, 1.0, 1000.0], r=1.0)
    lqr_reduced: LqrWeights = LqrWeights(
        q=[[5.0, 5.0, 0, 0], [5.0, 5.0, 0, 0], [0, 0, 10.0, 10.0], [0, 0, 10.0, 10.0]], r=1.0
    )
    yaw: YawGains = YawGains()


class Profile(Strict):
    """A robot, described by data (LOGS.md "Robot profile")."""

    schema_: Literal["ballbot.robot/1"] = Field(alias="schema")
    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    version: str
    description: str = ""
    body: Body
    ball: Ball
    environment: Environment = Environment()
    friction: Friction = Friction()
    drive: Annotated[SimDrive | OmniwheelDrive, Field(discriminator="type")]
    odometry: Annotated[MouseOdometry | EncoderOdometry, Field(discriminator="type")]
    imu: Imu = Imu()
    mouse_noise: MouseNoise = MouseNoise()
    controller: Controller

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
