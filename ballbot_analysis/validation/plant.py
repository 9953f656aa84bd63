"""The 3-D model stepped in MuJoCo, read as the planar models' states.

:class:`MujocoPlant` holds a MuJoCo model made from a profile (:func:`.mjcf.mjcf`) and
steps it with the drive torque held over each control tick (zero-order hold): the
torque on the ball about the body's own axes, its reaction on the body, and a push on
the body at a height along its axis. It reads back what the planar models describe:
per plane the lean ``phi`` (from the body's orientation, ``R = Rz(yaw) Ry(lean_x)
Rx(-lean_y)``) and the ball's rotation relative to the body ``theta = x / r_w - phi``
(rolling without slip; ``x`` the ball centre's travel), their rates, the yaw, and the
15-state of the project's simulator (:meth:`MujocoPlant.sim_state`), so the simulator's
own sensing and control loop can run on it (:meth:`MujocoPlant.stepper`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError
from ..frames import body_rates, euler_from_rotation, rotation
from ..model import PlanarParams
from .mjcf_model import TIMESTEP, mjcf

if TYPE_CHECKING:
    from ..profiles import Profile


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError as err:
        raise ConfigError("model validation needs MuJoCo: pip install 'ballbot-analysis"
                          "[mujoco]' (or pip install mujoco)") from err
    return mujoco


@dataclass(frozen=True)
class PlanarState:
    """The 3-D model's state as the planar models see it (both planes, rad and rad/s)."""

    theta: np.ndarray   # (2,) ball rotation relative to the body, per plane
    phi: np.ndarray     # (2,) lean per plane
    dtheta: np.ndarray  # (2,)
    dphi: np.ndarray    # (2,)
    yaw: float
    dyaw: float
    position: np.ndarray  # (2,) ball centre, world x, y (m)


class MujocoPlant:
    """A profile's robot in MuJoCo (one robot).

    >>> from ballbot_analysis import profiles
    >>> plant = MujocoPlant(profiles.load("simbot"))
    >>> plant.reset(lean=(0.01, 0.0))
    >>> plant.step(np.zeros(3), duration=0.1)
    >>> bool(plant.state().phi[0] > 0.01)  # it starts to fall
    True
    """

    def __init__(self, profile: Profile, params: PlanarParams | None = None,
                 timestep: float = TIMESTEP) -> None:
        mj = _mujoco()
        self.mj = mj
        self.params = params or PlanarParams.from_profile(profile)
        self.xml = mjcf(profile, self.params, timestep)
        self.model = mj.MjModel.from_xml_string(self.xml)
        self.data = mj.MjData(self.model)
        self.body = self.model.body("body").id
        self.ball = self.model.body("ball").id
        self.timestep = float(self.model.opt.timestep)
        self.r_w = self.params.r_w
        self._origin = np.zeros(2)
        self._omega = np.zeros(3)  # the integral of the ball's relative rate, body frame
        # an omniwheel drive delivers the torque through its wheels: the ball torque of
        # the least-norm wheel torques (the wheel geometry's projection; the identity
        # when the wheels span every axis)
        self._through: np.ndarray | None = None
        from ..motor import OmniwheelDrive, drive_from_profile

        drive = drive_from_profile(profile)
        if isinstance(drive, OmniwheelDrive):
            self._through = np.asarray(drive.torque(drive.wheel_torques(np.eye(3)))).T

    def reset(self, lean: tuple[float, float] = (0.0, 0.0),
              rate: tuple[float, float] = (0.0, 0.0),
              velocity: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0) -> None:
        """Start at lean (rad) and lean rate (rad/s) per plane, the ball rolling at
        ``velocity`` (m/s, world) without slipping, ball centre over the origin."""
        mj, d = self.mj, self.data
        mj.mj_resetData(self.model, d)
        rot = rotation(np.array(yaw), np.array(lean[0]), np.array(lean[1]))
        q = rot.as_quat()  # x, y, z, w
        d.qpos[0:3] = (0.0, 0.0, self.r_w)
        d.qpos[3:7] = (q[3], q[0], q[1], q[2])
        d.qpos[7:11] = (1.0, 0.0, 0.0, 0.0)
        w_body = body_rates(np.array(lean[0]), np.array(lean[1]), np.array(0.0),
                            np.array(rate[0]), np.array(rate[1]))
        d.qvel[0:3] = (velocity[0], velocity[1], 0.0)
        d.qvel[3:6] = w_body
        R = rot.as_matrix()
        w_ball = np.array([-velocity[1], velocity[0], 0.0]) / self.r_w  # rolling
        d.qvel[6:9] = R.T @ w_ball - w_body  # the joint's rate, in the ball's (= body's) axes
        mj.mj_forward(self.model, d)
        self._origin = np.zeros(2)
        self._omega = np.zeros(3)

    def step(self, tau_body: np.ndarray, force: tuple[float, float] = (0.0, 0.0),
             height: float = 0.0, duration: float | None = None) -> None:
        """Advance ``duration`` (s; one MuJoCo step if None) with the drive torque
        ``tau_body`` (3,) on the ball about the body's axes (its reaction on the body;
        an omniwheel robot's through its wheel geometry)
        and a horizontal push ``force`` (N, world x, y) on the body ``height`` (m) up
        its axis, both held."""
        mj, m, d = self.mj, self.model, self.data
        n = 1 if duration is None else max(1, round(duration / self.timestep))
        tau_body = np.asarray(tau_body, float)
        if self._through is not None:
            tau_body = self._through @ tau_body
        f = np.array([force[0], force[1], 0.0])
        for _ in range(n):
            R = d.xmat[self.body].reshape(3, 3)
            tau = R @ tau_body
            d.xfrc_applied[:] = 0.0
            d.xfrc_applied[self.ball, 3:6] = tau
            point = d.xpos[self.body] + R[:, 2] * height
            d.xfrc_applied[self.body, 0:3] = f
            d.xfrc_applied[self.body, 3:6] = -tau + np.cross(point - d.xipos[self.body], f)
            self._omega += self.timestep * self._relative_rate()
            mj.mj_step(m, d)

    def _relative_rate(self) -> np.ndarray:
        """The ball's rotation rate relative to the body, in the body's axes."""
        out = np.empty(3)  # the joint's rate is in the ball's axes: rotate by the joint
        self.mj.mju_rotVecQuat(out, self.data.qvel[6:9], self.data.qpos[7:11])
        return out

    def state(self) -> PlanarState:
        """The planar models' view of the state now."""
        from scipy.spatial.transform import Rotation

        d = self.data
        q = d.qpos[3:7]
        yaw, lx, ly = (float(v[0]) for v in euler_from_rotation(
            Rotation.from_quat([q[1], q[2], q[3], q[0]])))
        w = d.qvel[3:6]  # body angular velocity, body axes: invert frames.body_rates
        p, r = lx, -ly
        sp, cp, sr, cr = np.sin(p), np.cos(p), np.sin(r), np.cos(r)
        dp = w[1] * cr - w[2] * sr
        dy = (w[1] * sr + w[2] * cr) / cp
        dr = w[0] + dy * sp
        phi = np.array([lx, ly])
        dphi = np.array([dp, -dr])
        pos = d.qpos[0:2] - self._origin
        vel = d.qvel[0:2]
        return PlanarState(pos / self.r_w - phi, phi, vel / self.r_w - dphi, dphi,
                           float(yaw), float(dy), pos.copy())

    def sim_state(self) -> np.ndarray:
        """The project simulator's 15-state (``sim.plant``'s layout), (15,)."""
        from ..sim.plant import DPX, DPY, DTX, DTY, DYAW, OMEGA, POS, PX, PY, TX, TY, YAW

        s = self.state()
        x = np.zeros(15)
        x[TX], x[TY], x[PX], x[PY] = s.theta[0], s.theta[1], s.phi[0], s.phi[1]
        x[DTX], x[DTY], x[DPX], x[DPY] = s.dtheta[0], s.dtheta[1], s.dphi[0], s.dphi[1]
        x[YAW], x[DYAW] = s.yaw, s.dyaw
        x[OMEGA] = self._omega
        x[POS] = s.position
        return x

    def stepper(self, dt: float) -> Stepper:
        """This plant as the simulator's loop steps it (``sim.simulate(...,
        plant_step=plant.stepper(dt))``), one control tick of ``dt`` at a time."""
        return Stepper(self, dt)


class Stepper:
    """A :class:`MujocoPlant` behind the simulator's plant-step protocol: ``reset(x)``
    takes the simulator's initial 15-state (15, 1) and returns the plant's own;
    calling it with ``(x, plane torque (2, 1), tau_z (1,), push in the yaw frame (2, 1),
    height (1,))`` advances one control tick and returns the 15-state (15, 1)."""

    def __init__(self, plant: MujocoPlant, dt: float) -> None:
        self.plant, self.dt = plant, dt

    def reset(self, x: np.ndarray) -> np.ndarray:
        from ..sim.plant import DPX, DPY, DTX, DTY, PX, PY, YAW

        if x.shape[1] != 1:
            raise ConfigError(f"the MuJoCo plant runs one robot; the batch has {x.shape[1]}")
        r = self.plant.r_w
        x0 = x[:, 0]
        self.plant.reset(lean=(x0[PX], x0[PY]), rate=(x0[DPX], x0[DPY]),
                         velocity=(r * (x0[DTX] + x0[DPX]), r * (x0[DTY] + x0[DPY])),
                         yaw=float(x0[YAW]))
        return self.plant.sim_state()[:, None]

    def __call__(self, x: np.ndarray, plane_torque: np.ndarray, tau_z: np.ndarray,
                 f_plane: np.ndarray, height: np.ndarray) -> np.ndarray:
        from ..sim.plant import YAW

        tau = np.array([-plane_torque[1, 0], plane_torque[0, 0], tau_z[0]])
        c, s = np.cos(x[YAW, 0]), np.sin(x[YAW, 0])
        fx, fy = f_plane[0, 0], f_plane[1, 0]
        self.plant.step(tau, (c * fx - s * fy, s * fx + c * fy), float(height[0]), self.dt)
        return self.plant.sim_state()[:, None]
