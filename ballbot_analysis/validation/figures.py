"""Figures of a model validation (matplotlib, headless)."""

from __future__ import annotations

from typing import Any

import numpy as np

COLORS = {"linear": "tab:orange", "nonlinear": "tab:blue", "mujoco": "tab:green"}
LABELS = {"linear": "linear (ZOH)", "nonlinear": "nonlinear planar", "mujoco": "MuJoCo 3-D"}


def _grid(n: int) -> tuple[Any, np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 2
    rows = (n + 1) // 2
    fig, axes = plt.subplots(rows, cols, figsize=(11, 3.4 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def response_figure(open_loop: dict[str, dict[str, Any]]) -> Any:
    """The three models' plane-x lean per scenario, crossings marked."""
    fig, axes = _grid(len(open_loop))
    for ax, (name, r) in zip(axes, open_loop.items(), strict=False):
        for m in ("linear", "nonlinear", "mujoco"):
            ax.plot(r["t"], np.rad2deg(r[m]), color=COLORS[m], label=LABELS[m],
                    ls="--" if m == "mujoco" else "-")
        for row in r["crossings"]:
            sign = np.sign(r["nonlinear"][-1])
            ax.plot(row["t_s"], sign * row["lean_deg"], "o", color="k", ms=4)
        ax.set_title(name)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("lean x (deg)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def error_figure(open_loop: dict[str, dict[str, Any]], relative: bool) -> Any:
    """|model − nonlinear| lean per scenario on a log scale (relative % or degrees)."""
    fig, axes = _grid(len(open_loop))
    for ax, (name, r) in zip(axes, open_loop.items(), strict=False):
        nl = r["nonlinear"]
        for m in ("linear", "mujoco"):
            e = np.abs(r[m] - nl)
            y = 100.0 * e / np.maximum(np.abs(nl), 1e-12) if relative else np.rad2deg(e)
            ax.semilogy(r["t"], np.where(y > 0, y, np.nan), color=COLORS[m], label=LABELS[m])
        for row in r["crossings"]:
            ax.axvline(row["t_s"], color="k", ls=":", lw=0.8)
            ax.text(row["t_s"], 1.0, f"{row['lean_deg']:g}°", transform=ax.get_xaxis_transform(),
                    fontsize=7, ha="center", va="bottom")
        ax.set_title(name, pad=12)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("relative lean error (%)" if relative else "lean error (deg)")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def closed_loop_figure(logs: dict[str, tuple[Any, Any]], controller: str) -> Any:
    """Per case: lean per plane and distance from the reference, planar and 3-D."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(logs), 2, figsize=(11, 2.8 * len(logs)), squeeze=False)
    for row, (name, (planar, mujoco)) in zip(axes, logs.items(), strict=True):
        for log, ls, label in ((planar, "-", "planar"), (mujoco, "--", "MuJoCo")):
            t = log["t"].to_numpy(float)
            for col, c in (("true_lean_x", "tab:blue"), ("true_lean_y", "tab:red")):
                row[0].plot(t, np.rad2deg(log[col].to_numpy(float)), ls, color=c,
                            label=f"{label} {col[-1]}")
            ref = (log[["x_ref", "y_ref"]].to_numpy(float) if "x_ref" in log.columns
                   else np.zeros((t.size, 2)))
            err = np.hypot(log["true_x"].to_numpy(float) - ref[:, 0],
                           log["true_y"].to_numpy(float) - ref[:, 1])
            row[1].plot(t, err, ls, color="k", label=label)
        row[0].set_title(f"{controller}: {name}, lean")
        row[0].set_ylabel("deg")
        row[1].set_title(f"{controller}: {name}, distance from the reference")
        row[1].set_ylabel("m")
        for ax in row:
            ax.grid(alpha=0.3)
            ax.set_xlabel("t (s)")
    axes[0][0].legend(fontsize=7, ncol=2)
    axes[0][1].legend(fontsize=7)
    fig.tight_layout()
    return fig
