"""The plant the simulator integrates: both planes, yaw, odometry integrals, position.

State (first axis, 15; struct of arrays over the batch): plane x
``(theta, phi, theta', phi')``, plane y (same), ``(yaw, yaw')``, the integral
of the ball's rotation relative to the body (body frame, 3, what the mouse
sensors see), and the ball centre's world position (2).
Plane dynamics are the planar model's, in the yaw-rotated frame; the relative rotation
is the full 3-D ``Rᵀ ω_ball - w_b``, so sensor readings are exact, not
small-angle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..model import Lumped, PlanarParams, accelerations_lumped, rk4_step
from ..model.kernels import kernel as compiled

N_STATE = 15
TX, PX, DTX, DPX, TY, PY, DTY, DPY, YAW, DYAW = range(10)
OMEGA = slice(10, 13)
POS = slice(13, 15)


@dataclass(frozen=True)
class PlantBatch:
    """Plant constants for a batch of robots, each a (B,) array (broadcast over planes)."""

    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    eps: np.ndarray
    r_w: np.ndarray
    mu_v: np.ndarray
    mu_c: np.ndarray
    inertia_z: np.ndarray
    yaw_damping: np.ndarray
    coulomb_smoothing: float = 1e-3

    @classmethod
    def from_params(cls, params: PlanarParams | Sequence[PlanarParams], inertia_z: float,
                    yaw_damping: float) -> PlantBatch:
        plist = [params] if isinstance(params, PlanarParams) else list(params)
        lumped = np.array([p.lumped() for p in plist], float)
        col = np.asarray
        return cls(lumped[:, 0], lumped[:, 1], lumped[:, 2], lumped[:, 3],
                   col([p.r_w for p in plist]), col([p.mu_v for p in plist]),
                   col([p.mu_c for p in plist]), np.full(len(plist), float(inertia_z)),
                   np.full(len(plist), float(yaw_damping)), plist[0].coulomb_smoothing)

    @property
    def lumped2(self) -> Lumped:
        return Lumped(self.alpha, self.beta, self.gamma, self.eps)

    @property
    def size(self) -> int:
        return int(self.alpha.shape[0])

    def select(self, idx: np.ndarray | slice) -> PlantBatch:
        from dataclasses import replace

        names = ("alpha", "beta", "gamma", "eps", "r_w", "mu_v", "mu_c", "inertia_z",
                 "yaw_damping")
        return replace(self, **{f: getattr(self, f)[idx] for f in names})


def derivatives(p: PlantBatch, x: np.ndarray, torque: np.ndarray, tau_z: np.ndarray,
                force: np.ndarray, push_height: np.ndarray) -> np.ndarray:
    """dx/dt for states ``x`` (15, B), struct of arrays; torque and push (2, B), yaw frame."""
    phi = x[PX:PY + 1:4]      # rows PX, PY -> (2, B), a view
    dth = x[DTX:DTY + 1:4]
    dph = x[DPX:DPY + 1:4]
    th_dd, ph_dd = accelerations_lumped(
        p.lumped2, p.r_w, phi, dth, dph, torque, force, push_height, p.mu_v, p.mu_c,
        p.coulomb_smoothing)
    dx = np.empty_like(x)
    dx[TX:TY + 1:4] = dth
    dx[PX:PY + 1:4] = dph
    dx[DTX:DTY + 1:4] = th_dd
    dx[DPX:DPY + 1:4] = ph_dd
    dyaw = x[DYAW]
    dx[YAW] = dyaw
    dx[DYAW] = (tau_z - p.yaw_damping * dyaw) / p.inertia_z
    # ball world angular velocity in the yaw frame: z × v_h / r_w with v_h = r_w (theta' + phi')
    roll = dth + dph
    # relative rotation R^T omega - w_b, written out (see frames.relative_ball_rate)
    sp, cp = np.sin(phi[0]), np.cos(phi[0])
    sr, cr = np.sin(-phi[1]), np.cos(-phi[1])
    a0, a1 = -roll[1], roll[0]
    b0 = cp * a0
    b2 = sp * a0
    dp, dr = dph[0], -dph[1]
    dx[OMEGA.start] = b0 - (dr - dyaw * sp)
    dx[OMEGA.start + 1] = cr * a1 + sr * b2 - (dp * cr + dyaw * cp * sr)
    dx[OMEGA.start + 2] = -sr * a1 + cr * b2 - (-dp * sr + dyaw * cp * cr)
    c, s = np.cos(x[YAW]), np.sin(x[YAW])
    vx, vy = p.r_w * roll[0], p.r_w * roll[1]
    dx[POS.start] = c * vx - s * vy
    dx[POS.start + 1] = s * vx + c * vy
    return dx


def rk4(p: PlantBatch, x: np.ndarray, dt: float, n_sub: int, torque: np.ndarray,
        tau_z: np.ndarray, force: np.ndarray, push_height: np.ndarray) -> np.ndarray:
    """Classic RK4 over one control tick of length ``dt`` with ``n_sub`` substeps: the
    compiled kernel when numba is installed (:mod:`ballbot_analysis.model.kernels`), else
    :func:`rk4_numpy`."""
    kernel = compiled("rk4")
    if kernel is None:
        return rk4_numpy(p, x, dt, n_sub, torque, tau_z, force, push_height)
    def c(a: np.ndarray) -> np.ndarray:  # one layout and dtype: one compiled version
        return np.ascontiguousarray(a, np.float64)

    return kernel(c(x), float(dt), int(n_sub), c(p.alpha), c(p.beta), c(p.gamma), c(p.eps),
                  c(p.r_w), c(p.mu_v), c(p.mu_c), c(p.inertia_z), c(p.yaw_damping),
                  float(p.coulomb_smoothing), c(torque), c(tau_z), c(force), c(push_height))


def rk4_numpy(p: PlantBatch, x: np.ndarray, dt: float, n_sub: int, *inputs: np.ndarray
              ) -> np.ndarray:
    """:func:`rk4` in numpy (the path without numba, and the kernel's reference)."""
    h = dt / n_sub
    for _ in range(n_sub):
        x = rk4_step(lambda y: derivatives(p, y, *inputs), x, h)
    return x


def dop853(p: PlantBatch, x: np.ndarray, dt: float, *inputs: np.ndarray,
           rtol: float = 1e-12, atol: float = 1e-13) -> np.ndarray:
    """The same tick with scipy's adaptive DOP853, one robot at a time (reference)."""
    from scipy.integrate import solve_ivp

    out = np.empty_like(x)
    for i in range(x.shape[1]):
        sub = p.select(slice(i, i + 1))
        args = [np.asarray(a)[..., i:i + 1] for a in inputs]

        def f(_t: float, y: np.ndarray, sub: PlantBatch = sub, args: list = args) -> np.ndarray:
            return derivatives(sub, y[:, None], *args)[:, 0]

        sol = solve_ivp(f, (0.0, dt), x[:, i], method="DOP853", rtol=rtol, atol=atol)
        out[:, i] = sol.y[:, -1]
    return out
