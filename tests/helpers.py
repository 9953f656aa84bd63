"""Test helpers that build logs in the formats of other people's robots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ballbot_analysis import profiles, sim
from ballbot_analysis.motor import drive_from_profile


def omniwheel_text_log(path: Path, seed: int = 0, duration: float = 2.0) -> pd.DataFrame:
    """Simulate the ball rider and write its log the way the example robot's firmware
    does (ms, degrees, roll sign flipped, normalised commands, abort flag)."""
    prof = profiles.load("ball_rider")
    df = sim.simulate("balancing", prof, seed=seed, duration=duration)
    drive = drive_from_profile(prof)
    wheel_t = drive.wheel_torques(df[["tau_x", "tau_y", "tau_z"]].to_numpy())
    u = wheel_t / prof.drive.wheel_torque_max
    abort = np.zeros(len(df), int)
    abort[-5:] = 1
    table = pd.DataFrame({"time_ms": np.round(df["t"] * 1000, 3),
                          "pitch_deg": np.rad2deg(df["lean_x"]),
                          "roll_deg": -np.rad2deg(df["lean_y"]),
                          "enc0": df["wheel0"], "enc1": df["wheel1"], "enc2": df["wheel2"],
                          "cmd0": u[:, 0], "cmd1": u[:, 1], "cmd2": u[:, 2], "abort": abort})
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("# ballbot firmware 2.3 log\n")
        fh.write(" ".join(table.columns) + "\n")
        for row in table.itertuples(index=False):
            fh.write(" ".join(repr(float(v)) if isinstance(v, float) else str(v)
                              for v in row) + "\n")
    return df.assign(u0=u[:, 0], u1=u[:, 1], u2=u[:, 2])


def robot_session(seed: int = 0) -> tuple[pd.DataFrame, dict]:
    """A session as a real robot logs it: idle on the floor with the motors off, placed
    on its ball and launched from a 10° lean, balancing, a fall (motors cut when the tilt
    passes 25°: the abort flag), lying on the floor, re-engaged from 8°, balancing, a
    second fall. Built from simulator runs; returns the log (with ``enabled``) and the
    truth of its structure, known from the construction."""
    prof = profiles.load("simbot")
    rng = np.random.default_rng(seed)
    cols = ["lean_x", "lean_y", "yaw", "rate_x", "rate_y", "rate_z", "tau_x", "tau_y",
            "tau_z", *[f"mouse{i}_{a}" for i in range(3) for a in "xy"]]
    dt = 1.0 / prof.controller.rate
    parts: list[pd.DataFrame] = []
    truth: dict = {"episodes": [], "steady": []}

    def lying(seconds: float, tilt_deg: float) -> pd.DataFrame:
        n = round(seconds / dt)
        d = pd.DataFrame({c: np.zeros(n) for c in cols})
        d["lean_x"] = np.deg2rad(tilt_deg) + np.deg2rad(0.05) * rng.standard_normal(n)
        for c in cols:
            if c.startswith("mouse"):
                d[c] = d[c].astype(np.int64)
        d["enabled"] = 0.0
        return d

    def add(d: pd.DataFrame) -> float:
        t0 = sum(len(p) for p in parts) * dt
        parts.append(d.reset_index(drop=True))
        return t0

    add(lying(2.0, 12.0))
    for k, lean in enumerate((10.0, 8.0)):
        bal = sim.simulate("balancing", prof, seed=seed + k, duration=10.0 - 4 * k,
                           initial_lean_deg=lean)[cols].assign(enabled=1.0)
        start = add(bal)
        fall = sim.simulate("fall", prof, seed=seed + 10 + k, duration=3.0)
        tilt = np.rad2deg(np.hypot(fall["lean_x"], fall["lean_y"]))
        fall = fall[cols].assign(enabled=np.where(tilt > 25.0, 0.0, 1.0))
        # a firmware drives against the fall, harder as it leans, until it aborts
        on = fall["enabled"].to_numpy() > 0
        lim, kp = prof.controller.torque_max, prof.controller.pid.kp
        fall.loc[on, "tau_y"] = np.clip(kp * fall.loc[on, "lean_x"], -lim, lim)
        fall.loc[on, "tau_x"] = np.clip(-kp * fall.loc[on, "lean_y"], -lim, lim)
        f0 = add(fall)
        truth["episodes"].append({"start_s": start, "fall_s": f0 + float(
            np.argmax(tilt >= 25.0)) * dt, "motors_off_s": f0})
        truth["steady"].append((start + 4.0, f0))  # well after the launch, before the fall
        add(lying(1.5, 85.0))
    log = pd.concat(parts, ignore_index=True)
    log.insert(0, "t", np.arange(len(log)) * dt)
    log.attrs = {"source": "robot_session", "robot": "simbot"}
    return log, truth


def third_party_text_log(path: Path, seed: int = 0, drop: float = 0.4) -> dict:
    """The :func:`robot_session` written the way another lab's firmware logs it
    (:func:`write_third_party_text`). Returns the session's log (at every tick), its
    truth, the kept rows and the hidden torque scale."""
    log, truth = robot_session(seed)
    rows, scale = write_third_party_text(log, path, seed, drop)
    return {"log": log, "truth": truth, "rows": rows, "scale": scale}


BOOT_S = 123.456  # the firmware's clock at the session's first tick


def write_third_party_text(log: pd.DataFrame, path: Path, seed: int = 0, drop: float = 0.4,
                           scale: float = 8.0) -> tuple[pd.DataFrame, float]:
    """A canonical ``log`` as another lab's firmware writes it: a whitespace text log at
    an irregular rate (ticks dropped at random, never two in a row, so steps of one and
    two ticks), time in ms since the firmware booted (``BOOT_S`` before the log's t = 0),
    angles in degrees with the roll sign flipped, no gyro, the
    torque as a PWM command (hidden ``scale`` N·m per unit, clipped at ±0.96), mouse
    counts summed over the dropped ticks, an abort flag instead of an enable flag (all
    0 when the log has no ``enabled``). Returns the kept rows and the scale."""
    rng = np.random.default_rng(seed + 100)
    keep = rng.random(len(log)) > drop
    keep[1:] |= ~keep[:-1]  # never two ticks in a row: no gaps
    keep[0] = keep[-1] = True
    # a logged row carries every count since the previous logged row
    counts = [c for c in log.columns if c.startswith("mouse")]
    summed = log.groupby(np.r_[0, np.cumsum(keep)[:-1]])[counts].sum().to_numpy()
    rows = log[keep].reset_index(drop=True)
    rows[counts] = summed[: len(rows)]
    enabled = rows["enabled"] if "enabled" in rows else pd.Series(np.ones(len(rows)))
    table = pd.DataFrame({
        "time_ms": np.round((rows["t"] + BOOT_S) * 1000.0, 3),
        "pitch_deg": np.rad2deg(rows["lean_x"]), "roll_deg": -np.rad2deg(rows["lean_y"]),
        "yaw_deg": np.rad2deg(rows["yaw"]),
        **{f"m{c[5]}{c[-1]}": rows[c] for c in counts},
        "pwm_x": np.clip(rows["tau_x"] / scale, -0.96, 0.96),
        "pwm_y": np.clip(rows["tau_y"] / scale, -0.96, 0.96),
        "abort": (enabled < 0.5).astype(int)})
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("# balance firmware 0.9\n" + " ".join(table.columns) + "\n")
        for r in table.itertuples(index=False):
            fh.write(" ".join(repr(float(v)) if isinstance(v, float) else str(int(v))
                              for v in r) + "\n")
    return rows, scale


def text_profile(path: Path, header: str, maps: list[dict], base: str = "simbot") -> Path:
    """A shipped profile's robot with a text-log ``[source]``: ``header`` lines, then one
    ``[[source.map]]`` table per mapping (column, field, unit, sign, transform)."""
    text = (profiles.shipped_dir() / f"{base}.toml").read_text()
    tables = "".join("[[source.map]]\n" + "".join(
        f"{k} = {v!r}\n" if isinstance(v, int) else f'{k} = "{v}"\n' for k, v in m.items())
        for m in maps)
    path.write_text(text[:text.index("[source]")] + "[source]\nformat = \"text\"\n" + header
                    + tables)
    return path


THIRD_PARTY_MAPS = [
    {"column": "lean_x", "field": "pitch_deg", "unit": "deg"},
    {"column": "lean_y", "field": "roll_deg", "unit": "deg", "sign": -1},
    {"column": "yaw", "field": "yaw_deg", "unit": "deg"},
    {"column": "tau_x", "field": "pwm_x", "unit": "command"},
    {"column": "tau_y", "field": "pwm_y", "unit": "command"},
    {"column": "enabled", "field": "abort", "transform": "not"},
    *({"column": f"mouse{i}_{a}", "field": f"m{i}{a}"} for i in range(3) for a in "xy"),
]


def third_party_profile(path: Path, roll_sign: int = -1) -> Path:
    """simbot's body with the text mapping of :func:`third_party_text_log`."""
    maps = [m if m["column"] != "lean_y" or roll_sign == -1 else
            {k: v for k, v in m.items() if k != "sign"} for m in THIRD_PARTY_MAPS]
    return text_profile(path, 'delimiter = "whitespace"\ntime_column = "time_ms"\n'
                              'time_unit = "ms"\n', maps)


#: Identification data come from a finer integration than the identifier's predictor (RK4
#: at the log's tick): RK4 with this many substeps per tick, so that the estimator never
#: shares the data's discretisation.
ID_SUBSTEPS = 2


def identification_log(profile, **kw) -> pd.DataFrame:
    """An ``identification`` scenario log integrated with :data:`ID_SUBSTEPS` substeps."""
    return sim.simulate("identification", profile, substeps=ID_SUBSTEPS, **kw)


def _close(a, b, path: str = "") -> None:
    """JSON-like data equal, floats to within rounding (rtol 1e-9)."""
    if isinstance(a, float) or isinstance(b, float):
        assert a is not None and b is not None and np.isclose(a, b, rtol=1e-9, atol=1e-12), \
            (path, a, b)
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, sorted(a), sorted(b))
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    else:
        assert a == b, (path, a, b)


def assert_same_sample(shipped: Path, made: Path) -> None:
    """A regenerated sample file is the shipped one: the same bytes, or (on a machine
    whose floating-point library rounds the last bit differently, e.g. numpy's vectorised
    sin and cos on another CPU) the same content to within rounding: the same columns,
    values within 1e-9 relative, the same metadata."""
    import json

    from ballbot_analysis.io import read_log
    from ballbot_analysis.io.provenance.hashing import sha256_path

    if sha256_path(shipped) == sha256_path(made):
        return
    assert shipped.suffix != ".md", f"{shipped.name}: the text differs"
    if shipped.suffix == ".json":
        _close(json.loads(shipped.read_text()), json.loads(made.read_text()), shipped.name)
        return
    robot = "ball_rider" if "ball_rider" in shipped.name else "simbot"
    a, b = read_log(shipped, robot), read_log(made, robot)
    assert list(a.columns) == list(b.columns), shipped.name
    for c in a.columns:
        x, y = a[c].to_numpy(), b[c].to_numpy()
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12, err_msg=f"{shipped.name} {c}")
        else:
            assert (x == y).all(), (shipped.name, c)
    skip = {"source", "sha256"}
    _close({k: v for k, v in a.attrs.items() if k not in skip},
           {k: v for k, v in b.attrs.items() if k not in skip}, shipped.name)
