"""Balancing episodes: the stretches of a log in which the controller balances the robot,
each split into its start-up transient, its settled part and its fall.

Real logs hold more than balancing: an idle start with the motors off (often with the
firmware's abort flag already clear), the launch from a hand-held lean, the fall, a catch
and a re-engagement, a robot that never ran, a person tilting the robot by hand with the
motors off. Steady-state metrics (lean RMS, spectrum, torque, displacement) mean
something only over the settled parts of real episodes.

- **Engaged**: the controller commands: ``|tau|`` (or the wheel commands ``u{i}``) above
  ``command_floor`` of its limit and of its own 99th percentile, with pauses shorter
  than ``gap_s`` bridged (a torque crossing zero) — and, where the log has it, the
  canonical ``enabled`` column is 1. A flag alone is not engagement: firmwares clear
  their abort flag long before the motors turn. A log with neither torque nor flag is
  one engagement ("whole log").
- **Episodes** are the engagements that last ``min_episode`` or more (shorter ones are
  catches that failed at once: counted, not analysed) and in which the lean moves (a
  robot that never ran has no episodes). No episode: **no balancing found**.
- **Fall**: the lean passing ``fall_lean`` (the tilt, or each plane's lean with
  ``fall_test = "per-axis"``) from inside it and staying past it for ``fall_hold`` (or
  until the motors stop). An episode that starts beyond the limit (a re-engagement at
  27° of a firmware that tests each axis against 25°) is launching, not falling: only a
  crossing after the lean was inside the limit counts.
- **Settled from**: the launch trimmed: the first time the tilt enters the settle band
  (each episode's own, :func:`settle_band`, or ``settle_deg``) and stays for ``hold_s``,
  and the tilt's RMS over 2 s has come down to within 1.6 × its typical level over the
  episode (a robot released by hand rings for seconds inside a wide band).
- **End** and why: the fall ("fall"), else the end of the engagement ("abort" when
  ``enabled`` went to 0, "motors off" when the torque stopped), else "end of log". When
  the controller goes on commanding after a fall (no abort flag), the lean's return
  inside the limit starts a new episode: a disturbance does not end the analysis.
- **Falling from**: for an episode that ends in a fall or an abort, the last time the
  tilt was at its typical settled level (its median) before the end; the settled part
  stops there.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from .frames import tilt

if TYPE_CHECKING:
    from .profiles import Profile

SETTLE_MIN_DEG, SETTLE_MAX_DEG = 0.25, 5.0
HOLD_S = 1.0
FALL_DEG = 25.0
GAP_S = 0.25
RMS_WINDOW_S = 2.0
RMS_QUIET = 1.6
MOVED_DEG = 0.1  # an episode whose tilt spans less than this never moved: nobody balanced


@dataclass(frozen=True)
class EpisodeRules:
    """What tells the episodes apart (the profile's ``[safety]``)."""

    fall_deg: float = FALL_DEG
    fall_test: str = "combined"          # or "per-axis"
    fall_hold_s: float = 0.2
    min_episode_s: float = 3.0
    command_floor: float = 0.01          # of the command's limit
    command_limit: float | None = None   # None: the floor is the log's own scale only

    @classmethod
    def from_profile(cls, profile: Profile, log: pd.DataFrame | None = None) -> EpisodeRules:
        """The profile's rules; the torque's limit in the unit ``log`` carries it in."""
        s = profile.safety
        unit = "N*m" if log is None else str(log.attrs.get("torque_unit", "N*m"))
        limit = (profile.source.command_limit or 1.0) if unit == "command" \
            else profile.controller.torque_max
        return cls(float(np.rad2deg(s.fall_lean)), s.fall_test, float(s.fall_hold),
                   float(s.min_episode), float(s.command_floor), float(limit))


@dataclass(frozen=True)
class Episode:
    index: int
    start_s: float
    end_s: float
    end_reason: str                 # fall, abort, motors off, end of log
    settled_from_s: float | None    # None: never settled
    settled_to_s: float | None
    engaged_from: str               # "enabled column and torque", "torque", ...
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


def _bridge(on: np.ndarray, t: np.ndarray, gap_s: float) -> np.ndarray:
    """``on`` with its pauses of ``gap_s`` or less filled in (not at the ends)."""
    on = on.copy()
    for a, b in _spans(~on):
        if 0 < a and b < t.size and t[b] - t[a - 1] <= gap_s:
            on[a:b] = True
    return on


def _command(log: pd.DataFrame) -> tuple[np.ndarray | None, str]:
    """The largest commanded torque component per tick (or wheel command), and its name."""
    taus = [c for c in ("tau_x", "tau_y") if c in log.columns]  # the balancing torques
    if not taus:
        taus = [c for c in log.columns if str(c).startswith("u") and str(c)[1:].isdigit()]
        if not taus:
            return None, ""
        name = "wheel commands"
    else:
        name = "torque"
    v = np.abs(log[taus].to_numpy(float))
    return np.nanmax(np.where(np.isfinite(v), v, 0.0), axis=1, initial=0.0), name


def engaged(log: pd.DataFrame, gap_s: float = GAP_S, rules: EpisodeRules | None = None
            ) -> tuple[np.ndarray, str]:
    """Per tick whether the controller balances (commands the motors, with ``enabled``
    where the log has it), and where that came from."""
    rules = rules or EpisodeRules()
    t = log["t"].to_numpy(float)
    mag, name = _command(log)
    flag = (np.nan_to_num(log["enabled"].to_numpy(float)) > 0.5
            if "enabled" in log.columns else None)
    if mag is None:
        if flag is not None:
            return flag, "enabled column"
        return np.ones(t.size, bool), "whole log"
    # commanding: above a floor of the command's own scale (its 99th percentile: a robot
    # that balances well commands little) and of its limit (an idle firmware's constant
    # 0.2 % offset is no command)
    floor = rules.command_floor * float(np.percentile(mag, 99)) if mag.size else 0.0
    if rules.command_limit is not None:
        floor = min(floor, rules.command_floor * rules.command_limit)
    on = mag > floor if floor > 0 else np.zeros(t.size, bool)
    on = _bridge(on, t, gap_s)
    if flag is not None:
        return on & flag, f"enabled column and {name}"
    return on, name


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


def rolling_rms(t: np.ndarray, v: np.ndarray, window_s: float = RMS_WINDOW_S) -> np.ndarray:
    """RMS of ``v`` over the ticks within ±window/2 of each tick (on the actual time
    stamps; NaN samples left out)."""
    ok = np.isfinite(v)
    c2 = np.r_[0.0, np.cumsum(np.where(ok, v, 0.0) ** 2)]
    cn = np.r_[0, np.cumsum(ok)]
    lo = np.searchsorted(t, t - window_s / 2)
    hi = np.searchsorted(t, t + window_s / 2, side="right")
    n = cn[hi] - cn[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt((c2[hi] - c2[lo]) / n)


def _beyond(lx: np.ndarray, ly: np.ndarray, tl: np.ndarray, rules: EpisodeRules) -> np.ndarray:
    lim = np.deg2rad(rules.fall_deg)
    if rules.fall_test == "per-axis":
        return np.nan_to_num(np.maximum(np.abs(lx), np.abs(ly)), nan=0.0) > lim
    return np.nan_to_num(tl, nan=0.0) > lim


def _fall(t: np.ndarray, beyond: np.ndarray, a: int, b: int, rules: EpisodeRules
          ) -> int | None:
    """The first tick in [a, b] (one past the engagement included: the abort that a fall
    triggers) at which the lean crosses the limit from inside and stays beyond it for the
    hold or until the engagement ends."""
    stop = min(b + 1, t.size)
    inside = np.nonzero(~beyond[a:stop])[0]
    if inside.size == 0:
        return None
    for s0, s1 in _spans(beyond[a + int(inside[0]):stop]):
        i, j = a + int(inside[0]) + s0, a + int(inside[0]) + s1
        if j >= b or t[j - 1] - t[i] >= rules.fall_hold_s:
            return i
    return None


def _settled_from(t: np.ndarray, tl: np.ndarray, a: int, stop: int, band: float,
                  hold_s: float) -> float | None:
    inside = np.nan_to_num(tl[a:stop + 1], nan=np.inf) <= band
    need = min(hold_s, 0.5 * (t[stop] - t[a]))
    start = None
    for s0, s1 in _spans(inside):
        if t[a + s1 - 1] - t[a + s0] >= need:
            start = a + s0
            break
    if start is None:
        return None
    seg_t, seg = t[a:stop + 1], tl[a:stop + 1]
    r = rolling_rms(seg_t, seg, min(RMS_WINDOW_S, 0.25 * (seg_t[-1] - seg_t[0]) or 1.0))
    level = float(np.nanmedian(r)) if np.isfinite(r).any() else 0.0
    quiet = np.nonzero((r <= RMS_QUIET * level) & (np.arange(r.size) >= start - a))[0]
    if quiet.size:
        start = a + int(quiet[0])
    return float(t[start])


def episodes(log: pd.DataFrame, profile: Profile | None = None, *,
             settle_deg: float | None = None, hold_s: float = HOLD_S,
             fall_deg: float | None = None, gap_s: float = GAP_S,
             rules: EpisodeRules | None = None) -> list[Episode]:
    """The log's balancing episodes, in time order. ``profile`` gives the rules (its
    ``[safety]`` and the torque's limit; else :class:`EpisodeRules`' defaults),
    ``rules`` overrides them, ``fall_deg`` the fall limit; ``settle_deg`` is a fixed
    settle band instead of each episode's own (:func:`settle_band`)."""
    rules = _rules(log, profile, rules)
    if fall_deg is not None:
        rules = EpisodeRules(**{**asdict(rules), "fall_deg": float(fall_deg)})
    return _episodes(log, rules, settle_deg, hold_s, gap_s)[0]


def brief_engagements(log: pd.DataFrame, profile: Profile | None = None,
                      rules: EpisodeRules | None = None) -> list[tuple[float, float]]:
    """The engagements too short (or too still) to be episodes: (start, end) in s."""
    return _episodes(log, _rules(log, profile, rules), None, HOLD_S, GAP_S)[1]


def _rules(log: pd.DataFrame, profile: Profile | None, rules: EpisodeRules | None
           ) -> EpisodeRules:
    """``rules`` when given, else the profile's, else the defaults."""
    if rules is not None:
        return rules
    return EpisodeRules.from_profile(profile, log) if profile is not None else EpisodeRules()


def _episodes(log: pd.DataFrame, rules: EpisodeRules, settle_deg: float | None,
              hold_s: float, gap_s: float
              ) -> tuple[list[Episode], list[tuple[float, float]]]:
    t = log["t"].to_numpy(float)
    if t.size == 0:
        return [], []
    on, source = engaged(log, gap_s, rules)
    if {"lean_x", "lean_y"} <= set(log.columns):
        lx, ly = log["lean_x"].to_numpy(float), log["lean_y"].to_numpy(float)
        has_lean = True
    else:
        lx = ly = np.zeros(t.size)
        has_lean = False
    tilt_rad = tilt(lx, ly)
    tl = np.rad2deg(tilt_rad)
    beyond = _beyond(lx, ly, tilt_rad, rules)
    # an episode shorter than min_episode is no episode, unless the log itself is short
    min_s = min(rules.min_episode_s, 0.5 * float(t[-1] - t[0]))
    out: list[Episode] = []
    brief: list[tuple[float, float]] = []
    todo = _spans(on)
    while todo:
        a, b = todo.pop(0)
        fall = _fall(t, beyond, a, b, rules)
        if fall is not None:
            stop, reason = max(a, min(fall, b - 1)), "fall"
            # the controller went on commanding (no abort flag): once the lean is back
            # inside the limit, what follows is an episode of its own (a catch, or a
            # robot that recovered from a disturbance)
            back = np.nonzero(~beyond[stop + 1:b])[0]
            if back.size:
                todo.insert(0, (stop + 1 + int(back[0]), b))
        elif b < t.size:
            stop = b - 1
            reason = "abort" if source.startswith("enabled") else "motors off"
        else:
            stop, reason = b - 1, "end of log"
        seg = tl[a:stop + 1]
        moved = has_lean and np.isfinite(seg).any() and \
            float(np.nanmax(seg) - np.nanmin(seg)) >= MOVED_DEG
        if t[stop] - t[a] < min_s or not moved:
            brief.append((float(t[a]), float(t[stop])))
            continue
        band = settle_band(seg) if settle_deg is None else float(settle_deg)
        settled_from = _settled_from(t, tl, a, stop, band, hold_s)
        settled_to = None
        if settled_from is not None:
            if reason in ("fall", "abort"):
                # the fall's onset: the last time the tilt was at its typical settled
                # level (a firmware drives hard against the lean while it grows)
                k0 = int(np.searchsorted(t, settled_from))
                typical = float(np.nanmedian(tl[k0:stop + 1]))
                inside = np.nonzero(np.nan_to_num(seg, nan=np.inf) <= min(band, typical))[0]
                settled_to = float(t[a + int(inside[-1])]) if inside.size else None
            else:
                settled_to = float(t[stop])
            if settled_to is None or settled_to <= settled_from:
                settled_from = settled_to = None
        out.append(Episode(len(out), float(t[a]), float(t[stop]), reason, settled_from,
                           settled_to, source, band))
    return out, brief


def settled_stretches(log: pd.DataFrame, eps: list[Episode]) -> list[np.ndarray]:
    """One mask of ticks per episode of ``eps`` that settled: its settled part."""
    t = log["t"].to_numpy(float)
    return [(t >= e.settled_from_s) & (t <= e.settled_to_s) for e in eps
            if e.settled_from_s is not None and e.settled_to_s is not None]


def episode_mask(log: pd.DataFrame, eps: list[Episode]) -> np.ndarray:
    """Ticks inside ``eps`` (from each episode's start to its end)."""
    t = log["t"].to_numpy(float)
    mask = np.zeros(t.size, bool)
    for e in eps:
        mask |= (t >= e.start_s) & (t <= e.end_s)
    return mask


def settled_mask(log: pd.DataFrame, eps: list[Episode]) -> np.ndarray:
    """Ticks inside the settled parts of ``eps``."""
    mask = np.zeros(len(log), bool)
    for part in settled_stretches(log, eps):
        mask |= part
    return mask


def no_balancing_reason(log: pd.DataFrame, profile: Profile | None = None,
                        rules: EpisodeRules | None = None) -> str:
    """Why a log has no episode, in a sentence."""
    rules = _rules(log, profile, rules)
    on, source = engaged(log, GAP_S, rules)
    if not on.any():
        if source.startswith("enabled") and "enabled" in log.columns and not np.any(
                np.nan_to_num(log["enabled"].to_numpy(float)) > 0.5):
            return "the controller was never enabled (the enabled column is 0 throughout)"
        mag, name = _command(log)
        peak = 0.0 if mag is None else float(np.nanmax(mag, initial=0.0))
        unit = str(log.attrs.get("torque_unit", "N*m"))
        return (f"the controller never commanded: the {name} stays within {peak:.3g} "
                f"{'command units' if unit == 'command' else unit}"
                + (f", below {rules.command_floor:g} × its limit {rules.command_limit:g}"
                   if rules.command_limit is not None and peak > 0 else ""))
    brief = _episodes(log, rules, None, HOLD_S, GAP_S)[1]
    if {"lean_x", "lean_y"} <= set(log.columns):
        tl = np.rad2deg(tilt(log["lean_x"].to_numpy(float), log["lean_y"].to_numpy(float)))
        if not np.isfinite(tl).any() or float(np.nanmax(tl) - np.nanmin(tl)) < MOVED_DEG:
            return f"the lean never moved (its tilt spans less than {MOVED_DEG:g}°)"
    longest = max((b - a for a, b in brief), default=0.0)
    return (f"{len(brief)} engagement(s), the longest {longest:.2f} s: none lasted the "
            f"{rules.min_episode_s:g} s of an episode (safety.min_episode) with the lean "
            "moving")
