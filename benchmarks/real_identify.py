"""Frame check and identification on a real robot's duty-command logs.

    python benchmarks/real_identify.py DIR

DIR holds the text logs of a ROB 311 student ballbot (a clone of the public repository
brandmcd/rob311-ballbot; none of its files is part of this project). For each log:

1. **The frame check** (``ballbot inspect``) with the profile a person writes first (the
   wheels at 90°, 210°, 330°, the duty commands as logged), beside the answer read from
   the firmware's own source and checked on the raw columns here: the firmware of
   2 December 2025 (main_control_11) sends its mixing as computed; the later firmware
   (main_control_1, main_control_autotune_*) sends it rotated by one wheel and negated.
   On the raw columns, with the firmware's own kinematics, the ball accelerates toward
   the lean (lean -> ball acceleration, a positive diagonal) only under the expected
   order, and a command that pushes the ball pushes the body back (torque -> lean
   acceleration, a negative diagonal) only with the expected sign.
2. **Identification** (``ballbot identify --delay``) with the corrected wheel-command
   profile (``real_logs/rob311_wheels.toml``, ``rob311_early_wheels.toml``): the
   held-out NRMSE and residual over noise per plane, the delay, the torque per duty
   unit and the back-EMF damping, and the verdict.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent / "real_logs"
LOGS = {"main_control_11.txt": ("rob311_early_wheels.toml", ["180 deg", "300 deg", "60 deg"],
                                1),
        "main_control_1.txt": ("rob311_wheels.toml", ["300 deg", "60 deg", "180 deg"], -1),
        "main_control_autotune_1.txt": ("rob311_wheels.toml",
                                        ["300 deg", "60 deg", "180 deg"], -1)}
R_W, R_K = 0.048, 0.121


def _second_derivative(x: np.ndarray, dt: float) -> np.ndarray:
    from scipy.signal import savgol_filter

    return savgol_filter(x, 21, 3, deriv=2, delta=dt)


def raw_check(path: Path, shift: int, sign: int) -> tuple[np.ndarray, np.ndarray]:
    """On the raw columns, the wheel channels read ``shift`` places round (the firmware's
    kinematics, ``phi`` from ``psi``) and the commands times ``sign``: the diagonal of
    lean -> ball acceleration and of the body torque -> lean acceleration (the torque
    from the commands by the firmware's mixing inverted)."""
    d = pd.read_csv(path, sep=r"\s+")
    dt = float(np.median(np.diff(d["t_now"])))
    psi = np.roll(d[["psi_1", "psi_2", "psi_3"]].to_numpy(float), shift, axis=1)
    u = sign * np.roll(d[["u1", "u2", "u3"]].to_numpy(float), shift, axis=1)
    k = R_W / R_K
    phi_x = np.sqrt(2 / 3) * k * (psi[:, 1] - psi[:, 2])
    phi_y = np.sqrt(2) / 3 * k * (-2 * psi[:, 0] + psi[:, 1] + psi[:, 2])
    # the firmware's mixing u = M [Tx, Ty] (Tz = 0), inverted by least squares
    c = np.cos(np.pi / 4)
    M = np.array([[0, -2 / (3 * c)], [-np.sqrt(3) / (3 * c), 1 / (3 * c)],
                  [np.sqrt(3) / (3 * c), 1 / (3 * c)]])
    T = u @ np.linalg.pinv(M).T
    thx, thy = np.deg2rad(d["theta_x"]), np.deg2rad(d["theta_y"])
    on = ((d["abort"] == 0) & (np.abs(u).max(axis=1) > 0.01)
          & (np.hypot(thx, thy) < np.deg2rad(15))).to_numpy()
    lean = np.column_stack([thy, -thx])          # the planes' leans: toward +x, +y
    ball = np.column_stack([_second_derivative(phi_x, dt), _second_derivative(phi_y, dt)])
    torque = np.column_stack([T[:, 0], T[:, 1]])  # Tx drives plane x (pitch), Ty plane y
    lean_acc = np.column_stack([_second_derivative(lean[:, 0], dt),
                                _second_derivative(lean[:, 1], dt)])

    def diag(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        X = np.column_stack([x[on], np.ones(on.sum())])
        A, *_ = np.linalg.lstsq(X, y[on], rcond=None)
        return np.diag(A[:2])

    # Tx acts about the body's y axis: a positive Tx pushes the ball toward -x, the body
    # toward +x; Ty about x, the ball toward +y
    return diag(lean, ball), diag(torque * [-1, 1], lean_acc)


def naive_profile(base: Path, folder: Path) -> Path:
    text = re.sub(r'azimuths = \[.*?\]', 'azimuths = ["90 deg", "210 deg", "330 deg"]',
                  base.read_text())
    for i in range(3):
        text = text.replace(f'column = "u{i}"\nfield = "u{i + 1}"\nsign = -1\n',
                            f'column = "u{i}"\nfield = "u{i + 1}"\n')
    p = folder / "naive.toml"
    p.write_text(text)
    return p


def main(folder: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for name, (prof, azimuths, sign) in LOGS.items():
            path = folder / name
            if not path.exists():
                print(f"== {name}: not in {folder}, skipped")
                continue
            print(f"== {name}")
            shift = {"180 deg": 0, "300 deg": 1, "60 deg": 2}[azimuths[0]]
            for s, sg in ((shift, sign), (shift, -sign), ((shift + 1) % 3, sign)):
                ball, torque = raw_check(path, s, sg)
                mark = "expected" if (s, sg) == (shift, sign) else "other   "
                print(f"  raw columns, {mark} order {s} sign {sg:+d}: lean->ball acc "
                      f"{np.round(ball, 1)} (both > 0?), torque->lean acc "
                      f"{np.round(torque, 2)} (both < 0?)")
            naive = naive_profile(HERE / prof, Path(tmp))
            res = subprocess.run([sys.executable, "-m", "ballbot_analysis", "inspect",
                                  str(path), "--robot", str(naive)],
                                 capture_output=True, text=True, check=False)
            fix = re.search(r"suspect(?: is|:) (.*)", res.stdout)
            print(f"  frame check, naive profile: {fix.group(1) if fix else res.stdout[-400:]}")
            print(f"  expected from the firmware: azimuths {azimuths}"
                  + (", commands negated" if sign < 0 else ", commands as sent"))
            out = Path(tmp) / f"{name}.json"
            res = subprocess.run([sys.executable, "-m", "ballbot_analysis", "identify",
                                  str(path), "--robot", str(HERE / prof), "--delay",
                                  "--write-failed", "--out", str(out), "--overwrite"],
                                 capture_output=True, text=True, check=False)
            if not out.exists():
                print("  identify failed:", res.stdout[-600:], res.stderr[-600:])
                continue
            d = json.loads(out.read_text())
            for k, v in d["validation"].items():
                print(f"  plane {k}: held-out lean NRMSE {v['nrmse_lean']:.3f}, residual "
                      f"{v['residual_over_noise']['lean']:.1f}x the lean noise, "
                      f"{v['segments']} segments; feature: {v.get('residual_feature')}")
            ph = d["physical"]
            delay = d.get("delay_s", {}).get("combined", {})
            print(f"  delay {1e3 * delay.get('value', float('nan')):.1f} ms, torque per duty "
                  f"unit {ph['torque_scale']['value']:.3g} N·m, back-EMF "
                  f"{ph.get('back_emf', {}).get('value', float('nan')):.3g} N·m·s/rad")
            verdict = d["verdict"]
            print(f"  verdict: {'trustworthy' if verdict['trustworthy'] else 'NOT trusted'}"
                  f" ({len(verdict['reasons'])} checks failed)")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
