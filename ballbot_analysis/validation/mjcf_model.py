"""A 3-D rigid-body model of a robot profile in MuJoCo's MJCF.

Two bodies: the robot body (a free body: its frame's origin is the ball centre, z along
the body axis) and the ball, joined to it by a ball-and-socket joint at the ball
centre. Masses and inertias are the profile's: the body's ``m_b`` with its centre of
mass ``l_b`` up the body axis, inertia ``I_b`` about both lean axes and ``inertia_z``
about the body axis; the ball's ``m_w`` and ``I_w`` about every axis. The box drawn for
the body has the body's mass and inertias (it does not collide); the sphere is the
ball's contact with the floor.

The floor: a plane, the ball's contact with it rolls without slipping (sliding friction
2, no rolling or torsional friction, MuJoCo's no-slip solver) and does not bounce (a
critically damped contact, ``solref = (0.004 s, 1)``). The drive: a torque between ball
and body, applied by the caller each control tick (:class:`~.plant.MujocoPlant`): the
torque on the ball about the body's own axes, its reaction on the body. The MJCF has no
actuators, so a viewer shows the model falling; the caller's torques are the drive.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..model import PlanarParams

if TYPE_CHECKING:
    from ..profiles import Profile

#: MuJoCo's step (s): 5 steps per 200-Hz control tick; with RK4 the fall of the
#: planar model is followed to 0.01 % of the lean (measured, see docs/validation.md)
TIMESTEP = 0.001
CONTACT_SOLREF = (0.004, 1.0)   # time constant (s), damping ratio: critically damped
FRICTION = 2.0                  # sliding; the no-slip solver removes what creep is left


def box_half_sizes(m_b: float, I_b: float, I_z: float) -> tuple[float, float]:
    """Half sizes (a, c) of a box (2a × 2a × 2c) of mass ``m_b`` whose inertias about its
    centre are ``I_b`` about x and y and ``I_z`` about z (c floored at a/10 when the
    inertias are not a box's)."""
    a2 = 1.5 * I_z / m_b
    c2 = 3.0 * I_b / m_b - a2
    a = math.sqrt(a2)
    return a, math.sqrt(c2) if c2 > (a / 10) ** 2 else a / 10


def mjcf(profile: Profile, params: PlanarParams | None = None,
         timestep: float = TIMESTEP) -> str:
    """The MJCF text of ``profile``'s robot (``params``: other physical parameters, e.g.
    identified ones; default the profile's).

    >>> import mujoco
    >>> from ballbot_analysis import profiles
    >>> m = mujoco.MjModel.from_xml_string(mjcf(profiles.load("simbot")))
    >>> m.nbody, m.nq, m.nv  # world, body, ball; free + ball joints
    (3, 11, 9)
    """
    p = params or PlanarParams.from_profile(profile)
    I_z = profile.body.inertia_z
    a, c = box_half_sizes(p.m_b, p.I_b, I_z)
    t_c, zeta = CONTACT_SOLREF
    f = FRICTION

    def g(v: float) -> str:
        return repr(float(v))

    return f"""<mujoco model="{profile.name}">
  <!-- ballbot-analysis: the 3-D model of robot profile '{profile.name}'
       (version {profile.version}). Body: free, origin at the ball centre; ball: a
       ball-and-socket joint at the ball centre. The drive torque between ball and
       body is applied by ballbot-analysis each control tick (no actuators here). -->
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{g(timestep)}" gravity="0 0 {g(-p.g)}" integrator="RK4"
          cone="elliptic" noslip_iterations="10"/>
  <default>
    <geom condim="3" friction="{g(f)} 0 0" solref="{g(t_c)} {g(zeta)}"/>
  </default>
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="50 50 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="body" pos="0 0 {g(p.r_w)}">
      <freejoint name="body"/>
      <inertial pos="0 0 {g(p.l_b)}" mass="{g(p.m_b)}"
                diaginertia="{g(p.I_b)} {g(p.I_b)} {g(I_z)}"/>
      <geom name="body" type="box" size="{g(a)} {g(a)} {g(c)}" pos="0 0 {g(p.l_b)}"
            contype="0" conaffinity="0" rgba="0.3 0.5 0.8 0.6"/>
      <body name="ball" pos="0 0 0">
        <joint name="drive" type="ball" damping="{g(p.mu_v)}" frictionloss="{g(p.mu_c)}"/>
        <inertial pos="0 0 0" mass="{g(p.m_w)}" diaginertia="{g(p.I_w)} {g(p.I_w)} {g(p.I_w)}"/>
        <geom name="ball" type="sphere" size="{g(p.r_w)}" rgba="0.9 0.4 0.2 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
