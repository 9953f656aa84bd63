"""Figures described once, drawn twice: interactive in the HTML pages, as PNG on request.

A figure is a plain dict (JSON): ``{"name", "link_x", "panels": [panel, ...]}``, a panel
``{"title", "xlabel", "ylabel", "xlog", "ylog", "equal", "height", "categories",
"series", "spans", "hspans", "vlines", "hlines"}`` and a series ``{"label", "x", "y",
"kind": "line" | "step" | "points" | "bar" | "box", "dash", "color", "c", "c_label",
"names", "lo", "hi", "stats"}`` (``lo`` / ``hi``: an interval per point; ``stats``: a box
per category, :func:`box_stats`). A panel with ``xdate`` has UNIX times on its x axis,
shown as UTC dates. The
report and the index embed it in their page, where the bundled script
(``assets/bbplot.js``, offline, no dependencies) draws it as SVG with zoom, pan and
hover read-out; :func:`to_matplotlib` draws the same figure for a PNG.

Long series are thinned for the page to the minimum and maximum of each of about
:data:`MAX_POINTS` / 2 buckets, so peaks stay where they were; the PNG uses the same
points.
"""

from __future__ import annotations

import html
import json
from importlib import resources
from typing import Any

import numpy as np

from ..limits import is_finite_number

#: at most this many points of a series go into a page
MAX_POINTS = 4000


def thin(x: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS
         ) -> tuple[np.ndarray, np.ndarray]:
    """``(x, y)`` cut to at most about ``max_points``: in each of ``max_points / 2``
    buckets of consecutive samples, the samples of its minimum and its maximum (in
    order), and one not-a-number sample where the bucket has a gap, so lines break at
    gaps as they did."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = y.size
    if n <= max_points:
        return x, y
    k = max(1, max_points // 2)
    size = -(-n // k)
    pad = k * size - n
    yy = np.concatenate([y, np.full(pad, np.nan)]).reshape(k, size)
    finite = np.isfinite(yy)
    lo = np.where(finite, yy, np.inf).argmin(axis=1)
    hi = np.where(finite, yy, -np.inf).argmax(axis=1)
    base = np.arange(k) * size
    gap = (~finite).any(axis=1) & finite.any(axis=1)
    gap_at = (~finite).argmax(axis=1)
    keep = np.concatenate([base + np.minimum(lo, hi), base + np.maximum(lo, hi),
                           (base + gap_at)[gap]])
    keep = np.unique(keep[keep < n])
    return x[keep], y[keep]


def _values(v: Any) -> list[float | None]:
    """Finite values to six significant digits, the rest None (JSON has no NaN)."""
    a = np.asarray(v, float)
    return [float(f"{q:.6g}") if np.isfinite(q) else None for q in a.tolist()]


def series(label: str | None, x: Any, y: Any, kind: str = "line", *, thin_to: int = MAX_POINTS,
           **style: Any) -> dict[str, Any]:
    """A series of a panel (``x``, ``y`` thinned to ``thin_to`` points for lines and
    steps); ``style``: ``dash``, ``color``, ``width``, ``c`` (a value per point that
    colours ``points``), ``c_label``, ``colors`` (per bar)."""
    if kind in ("line", "step"):
        x, y = thin(np.asarray(x, float), np.asarray(y, float), thin_to)
    out: dict[str, Any] = {"label": label, "kind": kind,
                           "x": list(x) if kind in ("bar", "box") else _values(x),
                           "y": _values(y)}
    for k, v in style.items():
        if v is None:
            continue
        out[k] = _values(v) if k in ("c", "lo", "hi") else v
    return out


def box_stats(values: Any) -> dict[str, Any] | None:
    """A box of ``values``' finite entries: quartiles, median, whiskers at the furthest
    values within 1.5 interquartile ranges of the box, the values beyond as outliers;
    None for no value."""
    v = np.asarray([q for q in values if is_finite_number(q)], float)
    if not v.size:
        return None
    q1, med, q3 = (float(q) for q in np.percentile(v, [25, 50, 75]))
    reach = 1.5 * (q3 - q1)
    inside = v[(v >= q1 - reach) & (v <= q3 + reach)]
    inside = inside if inside.size else v  # (rounding of nearly equal values)
    g = _values
    return {"q1": g([q1])[0], "med": g([med])[0], "q3": g([q3])[0],
            "lo": g([inside.min()])[0], "hi": g([inside.max()])[0], "n": int(v.size),
            "out": g(np.sort(v[(v < q1 - reach) | (v > q3 + reach)]))}


def panel(series_: list[dict[str, Any]], *, xlabel: str = "", ylabel: str = "",
          title: str = "", height: int = 240, **extra: Any) -> dict[str, Any]:
    """A panel of a figure; ``extra``: ``xlog``, ``ylog``, ``equal``, ``categories``,
    ``spans`` (``{"x0", "x1", "color", "alpha"}``), ``hspans``, ``vlines`` (``{"x",
    "color", "dash"}``), ``hlines`` (``{"y", ...}``)."""
    out: dict[str, Any] = {"title": title, "xlabel": xlabel, "ylabel": ylabel,
                           "height": height, "series": series_}
    out.update({k: v for k, v in extra.items() if v is not None})
    for key, fields in (("spans", ("x0", "x1")), ("hspans", ("y0", "y1")),
                        ("vlines", ("x",)), ("hlines", ("y",))):
        for item in out.get(key, []):
            for f in fields:
                item[f] = float(f"{float(item[f]):.6g}")
    return out


def figure(name: str, panels: list[dict[str, Any]], link_x: bool = False,
           width: int = 1000) -> dict[str, Any]:
    """A figure: its panels stacked, their x ranges moving together with ``link_x``."""
    return {"name": name, "link_x": link_x, "width": width, "panels": panels}


def script() -> str:
    """The page script that draws the figures (shipped inside the package)."""
    return (resources.files(__package__) / "assets" / "bbplot.js").read_text(encoding="utf-8")


#: the style the page script's tooltips need
STYLE = (".bbfig{position:relative;margin:6px 0}.bbtip{position:absolute;display:none;"
         "background:rgba(255,255,255,.95);border:1px solid #999;padding:2px 6px;"
         "font-size:11px;pointer-events:none;white-space:nowrap;z-index:2}"
         ".bbpanel{display:block;user-select:none;cursor:crosshair}")


def page_assets() -> str:
    """The ``<style>`` and ``<script>`` a page with figures carries (inline: a page opens
    alone, offline, wherever it is copied)."""
    return f"<style>{STYLE}</style><script>{script()}</script>"


def html_figure(spec: dict[str, Any], caption: str = "") -> str:
    """The ``<figure>`` of a figure: its JSON for the page script, and its caption."""
    data = json.dumps(spec, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
    return (f"<figure><div class='bbfig' id='fig-{html.escape(spec['name'])}'>"
            f"<script type='application/json'>{data}</script></div>{cap}</figure>")


def to_matplotlib(spec: dict[str, Any]) -> Any:
    """The figure drawn by matplotlib (for a PNG)."""
    from matplotlib.figure import Figure

    panels = spec["panels"]
    heights = [p.get("height", 240) for p in panels]
    fig = Figure(figsize=(spec.get("width", 1000) / 100, sum(heights) / 100 + 0.3),
                 layout="constrained")
    axes = fig.subplots(len(panels), 1, sharex=bool(spec.get("link_x")) and len(panels) > 1,
                        squeeze=False, height_ratios=heights)[:, 0]
    for ax, p in zip(axes, panels, strict=True):
        _draw_panel(fig, ax, p)
    return fig


def as_array(v: list[float | None]) -> np.ndarray:
    """A series' values from its JSON (None for a missing value) as floats, NaN for None."""
    return np.array([np.nan if q is None else q for q in v], float)


def _draw_panel(fig: Any, ax: Any, p: dict[str, Any]) -> None:
    for s in p.get("spans", []):
        ax.axvspan(s["x0"], s["x1"], color=s.get("color", "tab:green"),
                   alpha=s.get("alpha", 0.1), lw=0)
    for s in p.get("hspans", []):
        ax.axhspan(s["y0"], s["y1"], color=s.get("color", "tab:green"),
                   alpha=s.get("alpha", 0.12), lw=0)
    for v in p.get("vlines", []):
        ax.axvline(v["x"], color=v.get("color", "0.6"), lw=0.6,
                   ls=":" if v.get("dash", True) else "-")
    for h in p.get("hlines", []):
        ax.axhline(h["y"], color=h.get("color", "0.5"), lw=0.6,
                   ls="--" if h.get("dash", True) else "-")
    labelled = False
    for s in p["series"]:
        y = as_array(s["y"])
        style = {"label": s.get("label"), "color": s.get("color")}
        labelled |= bool(s.get("label"))
        if s["kind"] == "bar":
            ax.bar(range(len(y)), np.where(np.isfinite(y), y, 0.0),
                   color=s.get("colors") or s.get("color"), label=s.get("label"))
            continue
        if s["kind"] == "box":
            boxes = [{"med": b["med"], "q1": b["q1"], "q3": b["q3"], "whislo": b["lo"],
                      "whishi": b["hi"], "fliers": b["out"]} if b else
                     {"med": np.nan, "q1": np.nan, "q3": np.nan, "whislo": np.nan,
                      "whishi": np.nan, "fliers": []} for b in s["stats"]]
            ax.bxp(boxes, positions=range(len(boxes)), showfliers=True)
            continue
        x = as_array(s["x"])
        if p.get("xdate"):
            x = x.astype("datetime64[s]")
        if "lo" in s:
            ax.vlines(x, as_array(s["lo"]), as_array(s["hi"]), color=s.get("color"), lw=1.0)
        if s["kind"] == "points":
            c = as_array(s["c"]) if "c" in s else None
            sc = ax.scatter(x, y, c=c, s=2, cmap="viridis" if c is not None else None,
                            label=s.get("label"), color=None if c is not None else s.get("color"))
            if c is not None:
                fig.colorbar(sc, ax=ax, label=s.get("c_label", ""))
        elif s["kind"] == "step":
            ax.step(x, y, where="post", lw=0.9, ls="--" if s.get("dash") else "-", **style)
        else:
            ax.plot(x, y, lw=s.get("width", 0.8), ls="--" if s.get("dash") else "-", **style)
    if p.get("categories"):
        ax.set_xticks(range(len(p["categories"])), p["categories"], fontsize=8)
    if p.get("xlog"):
        ax.set_xscale("log")
    if p.get("ylog"):
        ax.set_yscale("log")
    if p.get("equal"):
        ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel=p.get("xlabel", ""), ylabel=p.get("ylabel", ""))
    if p.get("title"):
        ax.set_title(p["title"], fontsize=9)
    if labelled:
        ax.legend(fontsize=7, loc="upper right")
