"""Balancing episodes: the stretches of a log in which the controller drives the motors,
each split into its start-up transient, its settled part and its fall.

Real logs hold more than balancing: an idle start with the motors off, the launch from
a hand-held lean, the fall, a catch and a re-engagement. Steady-state metrics (lean RMS,
spectrum, torque, displacement) mean something only over the settled parts.

- **Engaged**: the canonical ``enabled`` column (1 while the balancing controller
  drives the motors) where the log has it; otherwise inferred from the torque: engaged
  while ``|tau|`` is above a small threshold, with pauses shorter than ``gap_s`` bridged.
  A log with neither is one episode.
- **Settled from**: the first time the tilt enters the settle band (each episode's own,
  :func:`settle_band`, or ``settle_deg``) and stays in it for ``hold_s``.
- **End** and why: the first tilt beyond ``fall_deg`` ("fall"; also when it is what
  disengaged the motors, on the tick after the stretch), else the end of the
  engaged stretch ("abort" when ``enabled`` went to 0, "motors off" when inferred from
  the torque), else "end of log".
- **Falling from**: for an episode that ends in a fall or an abort, the last time the
  tilt left the band before the end; the settled part stops there.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pandas as pd

from .frames import tilt

SETTLE_MIN_DEG, SETTLE_MAX_DEG = 0.25, 5.0
HOLD_S = 1.0
FALL_DEG = 25.0
GAP_S = 0.25


@dataclass(frozen=True)
class Episode:
    index: int
    start_s: float
    end_s: float
    end_reason: str                 # fall, abort, motors off, end of log
    settled_from_s: float | None    # None: never settled
    settled_to_s: float | None
    engaged_from: str               # "enabled column", "torque", "whole log"
    settle_band_deg: float

    @property
    def settled_s(self) -> float:
        if self.settled_from_s is None or self.settled_to_s is None:
            return 0.0
        return max(0.0, self.settled_to_s - self.settled_from_s)

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "duration_s": self.end_s - self.start_s,
                "settled_s": self.settled_s}


def _spans(on: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index pairs of the runs of True."""
    edges = np.diff(np.r_[0, on.astype(int), 0])
    return list(zip(np.nonzero(edges == 1)[0].tolist(), np.nonzero(edges == -1)[0].tolist(),
                    strict=True))


def engaged(log: pd.DataFrame, gap_s: float = GAP_S) -> tuple[np.ndarray, str]:
    """Per tick whether the controller drives the motors, and where that came from."""
    t = log["t"].to_numpy(float)
    if "enabled" in log.columns:
        return np.nan_to_num(log["enabled"].to_numpy(float)) > 0.5, "enabled column"
    taus = [c for c in ("tau_x", "tau_y", "tau_z") if c in log.columns]
    if not taus:
        return np.ones(t.size, bool), "whole log"
    mag = np.nanmax(np.abs(log[taus].to_numpy(float)), axis=1, initial=0.0)
    scale = float(np.nanmax(mag, initial=0.0))
    if scale == 0.0:
        return np.ones(t.size, bool), "whole log"  # motors never driven: one episode
    on = mag > 1e-3 * scale
    for a, b in _spans(~on):  # bridge short pauses (a torque crossing zero)
        if 0 < a and b < t.size and t[b] - t[a - 1] <= gap_s:
            on[a:b] = True
    return on, "torque"


def settle_band(tilt_deg: np.ndarray) -> float:
    """The settle band of one episode (degrees of tilt): its typical tilt plus four
    robust standard deviations, over the middle half of the episode (away from the launch
    and the fall), within [0.25°, 5°]. A robot that holds 0.05° gets a tight band; one
    that wobbles by 1° a wide one."""
    n = tilt_deg.size
    mid = tilt_deg[n // 4: max(n // 4 + 1, 3 * n // 4)]
    mid = mid[np.isfinite(mid)]
    if mid.size == 0:
        return SETTLE_MAX_DEG
    med = float(np.median(mid))
    spread = 1.4826 * float(np.median(np.abs(mid - med)))
    return float(np.clip(med + 4 * spread, SETTLE_MIN_DEG, SETTLE_MAX_DEG))


def episodes(log: pd.DataFrame, settle_deg: float | None = None, hold_s: float = HOLD_S,
             fall_deg: float = FALL_DEG, gap_s: float = GAP_S) -> list[Episode]:
    """The log's balancing episodes, in time order (``settle_deg``: a fixed settle band
    instead of each episode's own, see :func:`settle_band`)."""
    t = log["t"].to_numpy(float)
    on, source = engaged(log, gap_s)
    if {"lean_x", "lean_y"} <= set(log.columns):
        tl = np.rad2deg(tilt(log["lean_x"].to_numpy(float), log["lean_y"].to_numpy(float)))
    else:
        tl = np.zeros(t.size)
    out: list[Episode] = []
    for a, b in _spans(on):
        # a fall may be what disengaged the motors (an abort at the fall threshold): look
        # one tick past the engaged stretch too
        fall = np.nonzero(tl[a:min(b + 1, t.size)] >= fall_deg)[0]
        if fall.size:
            stop, reason = min(a + int(fall[0]), b - 1), "fall"
        elif b < t.size:
            stop, reason = b - 1, "abort" if source == "enabled column" else "motors off"
        else:
            stop, reason = b - 1, "end of log"
        band = settle_band(tl[a:stop + 1]) if settle_deg is None else float(settle_deg)
        inside = np.nan_to_num(tl[a:stop + 1], nan=np.inf) <= band
        settled_from = settled_to = None
        # an episode shorter than twice the hold needs only half its length in the band
        need = min(hold_s, 0.5 * (t[stop] - t[a]))
        for s0, s1 in _spans(inside):
            if t[a + s1 - 1] - t[a + s0] >= need:
                settled_from = float(t[a + s0])
                break
        if settled_from is not None:
            if reason in ("fall", "abort"):
                last_in = np.nonzero(inside)[0]
                settled_to = float(t[a + int(last_in[-1])])
            else:
                settled_to = float(t[stop])
        out.append(Episode(len(out), float(t[a]), float(t[stop]), reason, settled_from,
                           settled_to, source, band))
    return out


def settled_stretches(log: pd.DataFrame, eps: list[Episode]) -> list[np.ndarray]:
    """One mask of ticks per episode of ``eps`` that settled: its settled part."""
    t = log["t"].to_numpy(float)
    return [(t >= e.settled_from_s) & (t <= e.settled_to_s) for e in eps
            if e.settled_from_s is not None and e.settled_to_s is not None]


def settled_mask(log: pd.DataFrame, eps: list[Episode]) -> np.ndarray:
    """Ticks inside the settled parts of ``eps``."""
    mask = np.zeros(len(log), bool)
    for part in settled_stretches(log, eps):
        mask |= part
    return mask
