"""Regenerate the pictures in docs/img from the code's own conventions:
``python docs/make_figures.py`` (needs the package installed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from ballbot_analysis import profiles
from ballbot_analysis.motor import drive_from_profile


def omniwheel_azimuths(out: Path) -> None:
    """Top view of the ball_rider profile's drive: contacts and drive directions, as
    :class:`OmniwheelDrive` computes them."""
    drive = drive_from_profile(profiles.load("ball_rider"))
    fig = Figure(figsize=(5, 5), layout="constrained")
    ax = fig.subplots()
    ax.add_patch(Circle((0, 0), 1.0, fill=False))
    for i, (c, d, a) in enumerate(zip(drive.contacts, drive.drive_directions,
                                      drive.azimuths_rad, strict=True)):
        p = c[:2] / np.hypot(*c[:2])
        ax.plot(*p, "o", color="tab:blue", ms=10)
        ax.annotate("", xy=p + 0.45 * d[:2], xytext=p,
                    arrowprops={"arrowstyle": "->", "color": "tab:orange", "lw": 2})
        ax.text(*(1.55 * p), f"wheel {i}\nazimuth {np.rad2deg(a):.0f}°", ha="center",
                va="center", fontsize=9)
    ax.annotate("", xy=(1.9, -1.9), xytext=(1.2, -1.9), arrowprops={"arrowstyle": "->"})
    ax.annotate("", xy=(1.2, -1.2), xytext=(1.2, -1.9), arrowprops={"arrowstyle": "->"})
    ax.text(1.95, -1.9, "+x", va="center")
    ax.text(1.2, -1.1, "+y", ha="center")
    ax.set(xlim=(-2.2, 2.2), ylim=(-2.2, 2.2), aspect="equal",
           title="seen from above: contacts (blue), drive direction with sign +1 (orange)")
    ax.title.set_fontsize(9)
    ax.axis("off")
    fig.savefig(out, metadata={"Date": None})


if __name__ == "__main__":
    omniwheel_azimuths(Path(__file__).parent / "img" / "omniwheel_azimuths.svg")
