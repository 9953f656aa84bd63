"""The profile-only workflow on a real robot's logs, beside truth computed from the raw
columns with numpy.

    python benchmarks/real_logs.py DIR

DIR holds the text logs of a ROB 311 student ballbot (a clone of the public repository
brandmcd/rob311-ballbot: main_control_1.txt, main_control_11.txt,
main_control_autotune_1.txt, main_control_autotune_7.txt; none of them is part of this
project). Each log is reported with ``benchmarks/real_logs/rob311.toml`` through the
real command line (``ballbot report``), and the tool's episodes, settled lean RMS and time
at the duty cap are printed beside numbers computed here from the raw columns:
engagement = abort 0 and a command above 1 % of the cap; a fall = either axis past 25°
(the firmware's own abort rule); the settled window = from the end of the launch (the
first time the tilt's 2-s RMS is within 1.6x its median over the episode) to the last
time before the fall the tilt was at its median — rules written out here, independently
of the tool's code.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
PROFILE = HERE / "real_logs" / "rob311.toml"
LOGS = ("main_control_1.txt", "main_control_11.txt", "main_control_autotune_1.txt",
        "main_control_autotune_7.txt")
CAP, ABORT_DEG, MIN_EPISODE_S = 0.96, 25.0, 3.0


def _runs(on: np.ndarray) -> list[tuple[int, int]]:
    e = np.diff(np.r_[0, on.astype(int), 0])
    return list(zip(np.nonzero(e == 1)[0], np.nonzero(e == -1)[0], strict=True))


def truth(path: Path) -> dict:
    d = pd.read_csv(path, sep=r"\s+")
    t = d["t_now"].to_numpy(float)
    thx, thy = d["theta_x"].to_numpy(float), d["theta_y"].to_numpy(float)
    cmd = np.abs(d[["Tx", "Ty"]].to_numpy(float)).max(axis=1)
    on = cmd > 0.01 * CAP
    for a, b in _runs(~on):  # a command crossing zero for a few ticks is no pause
        if a > 0 and b < t.size and t[b] - t[a - 1] <= 0.25:
            on[a:b] = True
    on &= d["abort"].to_numpy(float) == 0
    tilt = np.hypot(thx, thy)
    out = {"rate_hz": 1 / float(np.median(np.diff(t))), "episodes": []}
    keep = np.zeros(t.size, bool)
    sat = np.zeros(2)
    dt = np.r_[np.diff(t), np.median(np.diff(t))]
    for a, b in _runs(on):
        if t[b - 1] - t[a] < MIN_EPISODE_S or np.ptp(tilt[a:b]) < 0.1:
            continue
        beyond = np.maximum(np.abs(thx), np.abs(thy)) > ABORT_DEG
        first_in = a + int(np.argmax(~beyond[a:b]))
        fall = [i for i in range(first_in, min(b + 1, t.size)) if beyond[i]]
        end = fall[0] if fall else b - 1
        seg_t, seg = t[a:end + 1], tilt[a:end + 1]
        c2 = np.r_[0, np.cumsum(seg**2)]
        lo, hi = np.searchsorted(seg_t, seg_t - 1), np.searchsorted(seg_t, seg_t + 1, "right")
        rms = np.sqrt((c2[hi] - c2[lo]) / (hi - lo))
        s0 = a + int(np.argmax(rms <= 1.6 * np.median(rms)))
        s1 = end
        if fall:
            med = np.median(tilt[s0:end + 1])
            s1 = s0 + int(np.nonzero(tilt[s0:end + 1] <= med)[0][-1])
        keep[s0:s1 + 1] = True
        sat += [np.sum(dt[a:end + 1][np.abs(d[c].to_numpy(float)[a:end + 1]) >= 0.99 * CAP])
                for c in ("Tx", "Ty")]
        out["episodes"].append({"start": t[a], "end": t[end], "fall": bool(fall),
                                "settled": (t[s0], t[s1])})
    out["balanced_s"] = sum(e["end"] - e["start"] for e in out["episodes"])
    out["settled_s"] = float(np.sum(dt[keep]))
    out["rms"] = (float(np.sqrt(np.mean(thy[keep] ** 2))) if keep.any() else None,
                  float(np.sqrt(np.mean(thx[keep] ** 2))) if keep.any() else None)
    out["saturated_s"] = tuple(sat[::-1])  # canonical x is the firmware's Tx... plane
    gains = [c for c in d.columns if c[:2] in ("kp", "ki", "kd")]
    if gains:
        out["gain_changes"] = int(np.sum(np.any(np.diff(d[gains].to_numpy(float), axis=0)
                                                != 0, axis=1)))
    return out


def tool(path: Path, out: Path) -> tuple[dict, str]:
    res = subprocess.run([sys.executable, "-m", "ballbot_analysis", "report", str(path),
                          "--robot", str(PROFILE), "--out", str(out), "--no-sim", "--check",
                          "lean_x_rms_deg<=2"], capture_output=True, text=True, check=False)
    if not (out / "metrics.json").exists():
        raise SystemExit(f"{path}: the report failed:\n{res.stdout}{res.stderr}")
    return json.loads((out / "metrics.json").read_text()), res.stdout.strip().splitlines()[-1]


def _f(v: float | None, nd: int = 2) -> str:
    return "-" if v is None else f"{v:.{nd}f}"


def main() -> None:
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    root = Path(sys.argv[1])
    with tempfile.TemporaryDirectory() as tmp:
        for name in LOGS:
            path = root / name
            if not path.exists():
                print(f"{name}: not in {root}, skipped")
                continue
            tr = truth(path)
            m, check = tool(path, Path(tmp) / name)
            bal = m["metrics"]["balancing"]
            off = bal.get("time_offset_s", 0.0)
            print(f"== {name}  (loop {tr['rate_hz']:.1f} Hz)")
            print(f"  episodes      tool {bal['episodes_count']:>2}   truth {len(tr['episodes'])}")
            for e, te in zip(bal["episodes"], tr["episodes"], strict=False):
                sf = e["settled_from_s"]
                st = e["settled_to_s"]
                print(f"    tool  {e['start_s'] + off:6.2f}-{e['end_s'] + off:6.2f} "
                      f"{e['end_reason']:<10} settled {_f(sf and sf + off)}-{_f(st and st + off)}"
                      f"\n    truth {te['start']:6.2f}-{te['end']:6.2f} "
                      f"{'fall' if te['fall'] else 'end':<10} settled "
                      f"{te['settled'][0]:.2f}-{te['settled'][1]:.2f}")
            print(f"  balanced [s]  tool {bal['balanced_duration_s']:6.2f}  truth "
                  f"{tr['balanced_s']:6.2f}")
            print(f"  settled  [s]  tool {bal['settled_duration_s']:6.2f}  truth "
                  f"{tr['settled_s']:6.2f}")
            print(f"  lean RMS [°]  tool {_f(bal.get('lean_x_rms_deg'), 3)} / "
                  f"{_f(bal.get('lean_y_rms_deg'), 3)}   truth {_f(tr['rms'][0], 3)} / "
                  f"{_f(tr['rms'][1], 3)}")
            print(f"  at the cap [s] (episodes) tool "
                  f"{_f(bal.get('torque_x_saturated_episodes_s'))} / "
                  f"{_f(bal.get('torque_y_saturated_episodes_s'))}   truth "
                  f"{tr['saturated_s'][0]:.2f} / {tr['saturated_s'][1]:.2f}")
            if "gain_changes" in tr:
                print(f"  gain changes  tool {bal.get('gain_changes', 0)}  truth "
                      f"{tr['gain_changes']} (rows where any gain changes)")
            if not bal["balancing_found"]:
                print(f"  no balancing: {bal['missing']['episodes']}")
            print(f"  check         {check}")


if __name__ == "__main__":
    main()
