"""Figure descriptions: thinning keeps the extremes and the gaps, the page JSON is safe
inside a script tag, and matplotlib draws every kind of series a report uses."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from ballbot_analysis.report import plotspec as P


def test_thinning_keeps_each_buckets_extremes_and_gaps():
    rng = np.random.default_rng(1)
    x = np.arange(100_003, dtype=float)
    y = rng.standard_normal(x.size)
    y[5000:5200] = np.nan
    y[77_777] = 50.0  # a spike
    tx, ty = P.thin(x, y, 2000)
    assert tx.size <= 2000 + 1000 and np.all(np.diff(tx) > 0)
    assert np.nanmax(ty) == 50.0 and np.nanmin(ty) == np.nanmin(y)
    assert np.isnan(ty).any()  # the gap still breaks the line
    # every bucket's maximum is kept: the thinned envelope is the true one
    size = -(-x.size // 1000)
    for b in (0, 49, 311, 989):
        seg = y[b * size:(b + 1) * size]
        kept = ty[(tx >= b * size) & (tx < (b + 1) * size)]
        assert np.nanmax(kept) == np.nanmax(seg)
    short_x, short_y = P.thin(x[:10], y[:10], 2000)
    assert np.array_equal(short_x, x[:10]) and np.array_equal(short_y, y[:10])


def test_the_page_json_cannot_close_its_script_tag():
    spec = P.figure("f", [P.panel([P.series("</script><b>", [0, 1], [1, np.nan])],
                                  xlabel="t [s]")])
    tag = P.html_figure(spec, "caption <i>")
    assert "</script><b>" not in tag and "caption &lt;i&gt;" in tag
    data = re.search(r"<script type='application/json'>(.*)</script>", tag).group(1)
    back = json.loads(data.replace("<\\/", "</"))
    assert back["panels"][0]["series"][0]["y"] == [1.0, None]  # NaN is null in JSON


def test_matplotlib_draws_every_kind():
    spec = P.figure("all", [
        P.panel([P.series("line", [0, 1, 2], [0, 1, 0]),
                 P.series("step", [0, 1, 2], [1, 2, 1], "step", dash=True)],
                spans=[{"x0": 0.5, "x1": 1.5}], vlines=[{"x": 1.0}], hlines=[{"y": 0.5}]),
        P.panel([P.series("pts", [0, 1], [1, 0], "points", c=[0.0, 1.0], c_label="s")],
                equal=True),
        P.panel([P.series(None, ["a", "b"], [0.5, 2.0], "bar", colors=["#1f77b4", "#ff7f0e"])],
                categories=["a", "b"], ylog=True, hspans=[{"y0": 0.7, "y1": 1.5}]),
    ], link_x=False)
    fig = P.to_matplotlib(spec)
    axes = fig.axes
    assert len(axes) >= 3  # three panels (and the colour bar)
    assert len(axes[0].lines) == 2 + 2  # two series, the vertical and horizontal lines
    assert axes[2].get_yscale() == "log" and len(axes[2].patches) >= 2


def test_a_reports_figure_is_drawn_on_request(simbot):
    from ballbot_analysis import sim
    from ballbot_analysis.report import build_report

    log = sim.simulate("balancing", simbot, seed=3, duration=3.0)
    rep = build_report(log, simbot, "balancing", simulate=False, figures=["lean"])
    assert list(rep.figures) == ["lean"]
    fig = rep.figure("lean")
    assert len(fig.axes) == 2 and fig.axes[0].lines
    with pytest.raises(KeyError, match="expected one of lean"):
        rep.figure("torque")
