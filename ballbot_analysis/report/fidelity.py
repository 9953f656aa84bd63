"""How far a re-simulation can be trusted as a stand-in for the log.

A balancing log is driven by noise, so the simulated and logged lean are not compared
tick by tick over the whole run. Three numbers are:

* the **transient NRMSE**: over the first second after the shared initial state,
  ``rms(sim - log) / rms(log)`` of the lean, worst plane, when the log has a transient
  there (its lean RMS at least 3 times the settled one, e.g. a launch from a lean): both
  runs then follow the same deterministic response.
* the **RMS ratios** ``rms(sim) / rms(log)`` of the lean per plane (and of the torque
  when both are in the same unit) over the settled part: the size of the motion.
* the **spectral distance**: the mean absolute ratio in dB of the lean's power in octave
  bands from 0.5 Hz to a quarter of the sampling rate (at most 20 Hz; Welch spectra),
  both planes: the shape of the motion.

The verdict is ``good`` when every RMS ratio lies within 1/1.5 to 1.5, the spectra
within 6 dB and the transient NRMSE at most 0.25; ``fair`` within 1/2 to 2, 10 dB and
0.6; ``poor`` otherwise.
"""

from __future__ import annotations

from itertools import pairwise
from typing import Any

import numpy as np
import pandas as pd

from ..signals import welch_psd

GOOD = {"ratio": 1.5, "spectrum_db": 6.0, "transient_nrmse": 0.25}
FAIR = {"ratio": 2.0, "spectrum_db": 10.0, "transient_nrmse": 0.6}
TRANSIENT_S = 1.0
PLANES = ("lean_x", "lean_y")


def _rms(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(v**2))) if v.size else float("nan")


def fidelity(log: pd.DataFrame, sim: pd.DataFrame, settled_from_s: float | None = None,
             same_torque_unit: bool = True, settled_to_s: float | None = None
             ) -> dict[str, Any]:
    """Compare the re-simulation ``sim`` (its ``t`` from 0) with the stretch of ``log``
    it re-runs (``t`` from the same initial state); ``settled_from_s`` and
    ``settled_to_s`` bound the log's settled part, relative to the stretch's start
    (default: after the transient, to the end; a fall's onset is not settled motion)."""
    t_log = log["t"].to_numpy(float) - float(log["t"].iloc[0])
    t_sim = sim["t"].to_numpy(float) - float(sim["t"].iloc[0])
    end = min(t_log[-1], t_sim[-1])
    if settled_to_s is not None and settled_to_s > (settled_from_s or 0.0):
        end = min(end, settled_to_s)
    settle = TRANSIENT_S if settled_from_s is None else max(0.0, settled_from_s)
    tr_end = min(TRANSIENT_S, end)
    out: dict[str, Any] = {"transient_s": tr_end, "settled_from_s": settle,
                           "compared_until_s": end}
    ls, ss = (t_log >= settle) & (t_log <= end), (t_sim >= settle) & (t_sim <= end)
    # the transient, tick by tick (the simulation interpolated at the log's times), when
    # the log has one: its lean well above the settled motion
    on = t_log <= tr_end
    nrmse = []
    for c in PLANES:
        if c in log and c in sim and on.sum() > 3:
            ref = log[c].to_numpy(float)[on]
            if ls.sum() > 16 and _rms(ref) < 3 * _rms(log[c].to_numpy(float)[ls]):
                continue  # starts settled: noise, not a response
            s = np.interp(t_log[on], t_sim, sim[c].to_numpy(float))
            nrmse.append(_rms(s - ref) / max(_rms(ref), 1e-12))
    out["transient_nrmse"] = max(nrmse) if nrmse else None
    # the settled motion: size and spectrum
    ratios: dict[str, float] = {}
    dist = []
    cols = list(PLANES) + (["tau_x", "tau_y"] if same_torque_unit else [])
    for c in cols:
        if c in log and c in sim and ls.sum() > 16 and ss.sum() > 16:
            a, b = log[c].to_numpy(float)[ls], sim[c].to_numpy(float)[ss]
            ratios[c] = _rms(b - np.nanmean(b)) / max(_rms(a - np.nanmean(a)), 1e-12)
            if c in PLANES:
                d = _spectral_distance(a, t_log[ls], b, t_sim[ss])
                if d is not None:
                    dist.append(d)
    out["rms_ratio"] = ratios
    out["spectrum_distance_db"] = float(np.mean(dist)) if dist else None
    out["verdict"] = _verdict(out)
    return out


def _band_powers(v: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Lean power per octave band from 0.5 Hz (Welch, segments of a quarter of the data
    or 256 samples, so every band averages several periodograms)."""
    v = v[np.isfinite(v)]
    if v.size < 64:
        return None
    fs = 1.0 / float(np.median(np.diff(t)))
    f, p = welch_psd(v - v.mean(), fs, max(32, min(256, v.size // 4)))
    edges = 0.5 * 2.0 ** np.arange(0, 8)
    edges = edges[edges <= min(20.0, fs / 4)]
    bands = [(lo, hi) for lo, hi in pairwise(edges)
             if np.sum((f >= lo) & (f < hi)) >= 2]
    if not bands:
        return None
    return (np.array([lo for lo, _ in bands]),
            np.array([p[(f >= lo) & (f < hi)].sum() for lo, hi in bands]))


def _spectral_distance(a: np.ndarray, ta: np.ndarray, b: np.ndarray, tb: np.ndarray
                       ) -> float | None:
    """Mean |dB| between the octave-band powers of two signals, over their common bands."""
    pa, pb = _band_powers(a, ta), _band_powers(b, tb)
    if pa is None or pb is None:
        return None
    common, ia, ib = np.intersect1d(pa[0], pb[0], return_indices=True)
    ok = (pa[1][ia] > 0) & (pb[1][ib] > 0)
    if not common.size or not ok.any():
        return None
    return float(np.mean(np.abs(10 * np.log10(pb[1][ib][ok] / pa[1][ia][ok]))))


def _within(out: dict[str, Any], lim: dict[str, float]) -> bool:
    r = out["rms_ratio"]
    if any(not (1 / lim["ratio"] <= v <= lim["ratio"]) for v in r.values()):
        return False
    if out["spectrum_distance_db"] is not None and out["spectrum_distance_db"] > \
            lim["spectrum_db"]:
        return False
    return not (out["transient_nrmse"] is not None
                and out["transient_nrmse"] > lim["transient_nrmse"])


def _verdict(out: dict[str, Any]) -> str:
    if not out["rms_ratio"] and out["transient_nrmse"] is None:
        return "not measured"
    if _within(out, GOOD):
        return "good"
    return "fair" if _within(out, FAIR) else "poor"


def summary(f: dict[str, Any]) -> str:
    """One sentence for the report's headline."""
    parts = []
    lean = [f"{f['rms_ratio'][c]:.2f}" for c in PLANES if c in f["rms_ratio"]]
    if lean:
        parts.append("lean RMS sim/log " + " / ".join(lean))
    if f.get("spectrum_distance_db") is not None:
        parts.append(f"spectra {f['spectrum_distance_db']:.1f} dB apart")
    if f.get("transient_nrmse") is not None:
        parts.append(f"transient NRMSE {f['transient_nrmse']:.2f}")
    return f"re-simulation fidelity {f['verdict']}" + (f" ({', '.join(parts)})" if parts
                                                       else "")


def figure(f: dict[str, Any]) -> dict[str, Any]:
    """Bars of the RMS ratios (log scale, the good band shaded) and the verdict, as a
    figure description (:mod:`.plotspec`)."""
    from . import plotspec as P

    names = list(f["rms_ratio"])
    vals = [f["rms_ratio"][n] for n in names]
    if f.get("transient_nrmse") is not None:
        names.append("transient NRMSE")
        vals.append(f["transient_nrmse"])
    colors = ["#1f77b4"] * len(f["rms_ratio"]) + ["#ff7f0e"] * (len(names) - len(
        f["rms_ratio"]))
    return P.figure("fidelity", [P.panel(
        [P.series(None, names, np.maximum(vals, 1e-3), "bar", colors=colors)],
        ylabel="sim / log (RMS); NRMSE", ylog=True, height=300,
        categories=[n.replace("_", " ") for n in names],
        title=summary(f).replace("re-simulation fidelity", "fidelity:"),
        hspans=[{"y0": 1 / GOOD["ratio"], "y1": GOOD["ratio"], "color": "#2ca02c",
                 "alpha": 0.12}], hlines=[{"y": 1.0, "color": "#808080", "dash": False}])],
        width=720)
