"""Turn recorded traces into a canonical log, ground truth in ``true_*``."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from .. import __version__
from ..schema import MODES
from .engine import Traces
from .plant import DPX, DPY, DTX, DTY, DYAW, OMEGA, POS, PX, PY, TX, TY, YAW


def canonical_frame(tr: Traces, mode: str, odometry_kind: str, r_w: float,
                    attrs: dict[str, Any], member: int = 0) -> pd.DataFrame:
    """The canonical log of batch member ``member``."""
    s = {k: v[member] for k, v in tr.signals.items()}
    cols: dict[str, Any] = {"t": tr.t.astype(float)}
    cols["lean_x"], cols["lean_y"] = s["lean"][:, 0], s["lean"][:, 1]
    cols["yaw"] = s["yaw"]
    for j, ax in enumerate("xyz"):
        cols[f"rate_{ax}"] = s["rates"][:, j]
    odo = s["odometry"]
    if odometry_kind == "mouse":
        for i in range(odo.shape[1] // 2):
            cols[f"mouse{i}_x"] = odo[:, 2 * i].astype(np.int64)
            cols[f"mouse{i}_y"] = odo[:, 2 * i + 1].astype(np.int64)
    else:
        for i in range(odo.shape[1]):
            cols[f"wheel{i}"] = odo[:, i]
    for j, ax in enumerate("xyz"):
        cols[f"tau_{ax}"] = s["tau"][:, j]
    cols["force_x"], cols["force_y"] = s["force"][:, 0], s["force"][:, 1]
    cols["lean_x_ref"], cols["lean_y_ref"] = s["lean_ref"][:, 0], s["lean_ref"][:, 1]
    cols["x_ref"], cols["y_ref"] = s["x_ref"][:, 0], s["x_ref"][:, 1]
    cols["mode"] = pd.Categorical([mode] * tr.t.size, categories=list(MODES))
    x = s["state"]
    cols["true_x"], cols["true_y"] = x[:, POS.start], x[:, POS.start + 1]
    roll_x = r_w * (x[:, DTX] + x[:, DPX])
    roll_y = r_w * (x[:, DTY] + x[:, DPY])
    c, sn = np.cos(x[:, YAW]), np.sin(x[:, YAW])
    cols["true_vx"], cols["true_vy"] = c * roll_x - sn * roll_y, sn * roll_x + c * roll_y
    cols["true_theta_x"], cols["true_theta_y"] = x[:, TX], x[:, TY]
    cols["true_dtheta_x"], cols["true_dtheta_y"] = x[:, DTX], x[:, DTY]
    cols["true_lean_x"], cols["true_lean_y"] = x[:, PX], x[:, PY]
    cols["true_dlean_x"], cols["true_dlean_y"] = x[:, DPX], x[:, DPY]
    cols["true_yaw"], cols["true_dyaw"] = x[:, YAW], x[:, DYAW]
    for j, ax in enumerate("xyz"):
        cols[f"true_rot_{ax}"] = x[:, OMEGA.start + j]
    for j, ax in enumerate("xyz"):
        cols[f"true_rate_{ax}"] = s["true_rates"][:, j]
    for j, ax in enumerate("xyz"):
        cols[f"true_tau_req_{ax}"] = s["tau_requested"][:, j]
    df = pd.DataFrame(cols)
    df.attrs.update(attrs)
    df.attrs.setdefault("package_version", __version__)
    return df
