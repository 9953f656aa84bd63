"""A tuning's files: ``tuning.json``, the optimiser's state, figures, HTML, manifest."""

from __future__ import annotations

import html
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .bayesopt import BayesOpt
    from .cost import CostConfig
    from .tuner import Tuning


def history_figure(opt: BayesOpt) -> Any:
    """The cost of every evaluation, the best so far, and the GP's mean ± 2σ there."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    X = np.array([[h["params"][k] for k in opt.names] for h in opt.history])
    y = np.array([h["cost"] for h in opt.history])
    mu, sd = opt.predict(X)
    n = np.arange(1, y.size + 1)
    fig, ax = plt.subplots(figsize=(9, 3.8))
    ax.semilogy(n, y, "o", color="tab:blue", ms=4, label="cost")
    ax.semilogy(n, np.minimum.accumulate(y), "-", color="k", label="best so far")
    ax.semilogy(n, np.exp(mu), "-", color="tab:orange", lw=1, label="GP mean")
    ax.fill_between(n, np.exp(mu - 2 * sd), np.exp(mu + 2 * sd), color="tab:orange",
                    alpha=0.2, label="GP ± 2σ")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("cost")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def sensitivity_figure(opt: BayesOpt) -> Any:
    """The GP's cost (mean ± 2σ) along each gain through the best point, the others held."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    best = opt.best()["params"]
    d = len(opt.names)
    fig, axes = plt.subplots(1, d, figsize=(3.2 * d, 3.2), squeeze=False)
    for j, (ax, name) in enumerate(zip(axes[0], opt.names, strict=True)):
        grid = np.geomspace(opt.lower[j], opt.upper[j], 120)
        X = np.tile([best[k] for k in opt.names], (grid.size, 1))
        X[:, j] = grid
        mu, sd = opt.predict(X)
        ax.semilogx(grid, np.exp(mu), color="tab:orange")
        ax.fill_between(grid, np.exp(mu - 2 * sd), np.exp(mu + 2 * sd), color="tab:orange",
                        alpha=0.2)
        ax.axvline(best[name], color="k", ls=":")
        seen = np.array([h["params"][name] for h in opt.history])
        ax.plot(seen, np.full(seen.size, np.exp(mu).min()), "|", color="tab:blue")
        ax.set_xlabel(name)
        ax.set_ylabel("cost (GP)")
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig


CAPTIONS = {
    "cost_history": "The cost of every evaluation, the best so far, and the Gaussian "
                    "process's mean and ± 2σ at the evaluated gains.",
    "sensitivity": "The Gaussian process's cost along each gain through the best point "
                   "(dotted), the other gains held; ticks: the gains evaluated.",
}


def write_files(t: Tuning, out: Path, manifest: dict[str, Any],
                profile_out: str | None = None) -> list[str]:
    """The tuning's files into the existing folder ``out``."""
    import matplotlib.pyplot as plt

    from ..io import write_json
    from ..io.writers.figures import embed_figures

    data = t.to_dict()
    files = ["tuning.json", "state.json", "tuning.html"]
    write_json(out / "tuning.json", data)
    write_json(out / "state.json", state_dict(t.profile.name, t.controller, t.cfg, t.opt))
    figs = {"cost_history": history_figure(t.opt), "sensitivity": sensitivity_figure(t.opt)}
    pngs, imgs = embed_figures(figs, out, CAPTIONS.__getitem__)
    for fig in figs.values():
        plt.close(fig)
    files += pngs
    if profile_out:
        (out / profile_out).write_text(tuned_profile_toml(t), encoding="utf-8")
        files.append(profile_out)
    rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{data['baseline']['gains'][k]:.4g}</td>"
                   f"<td>{data['best']['gains'][k]:.4g}</td></tr>"
                   for k in data["best"]["gains"])
    loop = data["loop"]
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>tuning</title><style>"
            "body{font-family:sans-serif;max-width:1000px;margin:auto}td,th{padding:2px 10px;"
            "border-bottom:1px solid #ddd}img{max-width:100%}</style></head><body>"
            f"<h1>Gain tuning: {html.escape(data['robot'])}, {html.escape(data['controller'])}"
            f"</h1><p>{len(data['history'])} evaluations on the {html.escape(data['plant'])}'s "
            f"plant; held-out cost {data['best']['cost']:.4g} against the profile's "
            f"{data['baseline']['cost']:.4g} ({100 * data['improvement']:.1f} % lower)</p>"
            f"<table><tr><th>gain</th><th>profile</th><th>tuned</th></tr>{rows}</table>"
            "<h2>Closed loop (linearised, at the control rate)</h2><table><tr><th></th>"
            "<th>profile</th><th>tuned</th></tr>"
            + "".join(f"<tr><th>{k}</th><td>{_f(loop['baseline'][k])}</td>"
                      f"<td>{_f(loop['best'][k])}</td></tr>"
                      for k in ("largest_pole_magnitude", "stable", "gain_margin_db",
                                "phase_margin_deg"))
            + "</table>" + "".join(imgs) + "</body></html>")
    (out / "tuning.html").write_text(page, encoding="utf-8")
    write_json(out / "manifest.json", {**manifest, "outputs": [*files, "manifest.json"]})
    return [*files, "manifest.json"]


def _f(v: Any) -> str:
    return "–" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))


STATE_SCHEMA = "ballbot.tuning-state/1"


def state_dict(robot: str, controller: str, cfg: CostConfig, opt: BayesOpt,
               pending: dict[str, float] | None = None) -> dict[str, Any]:
    """What ``--ask`` / ``--tell`` resume from: the optimiser, the controller, the cost,
    and the gains suggested and waiting for a trial."""
    from dataclasses import asdict

    return {"schema": STATE_SCHEMA, "robot": robot, "controller": controller,
            "cost": asdict(cfg), "optimiser": opt.to_dict(), "pending": pending}


def load_state(path: Path, robot: str, controller: str
               ) -> tuple[BayesOpt, dict[str, float] | None]:
    """The optimiser and the pending suggestion of a :func:`state_dict` file; an error
    names the file and key when it is not one, or tunes another robot or controller."""
    import json

    from ..errors import ConfigError
    from .bayesopt import BayesOpt

    try:
        state = json.loads(path.read_text(encoding="utf-8"))
        opt = BayesOpt.from_dict(state["optimiser"])
        pending = state.get("pending")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as err:
        raise ConfigError(f"{path}: not a tuning state ({err})") from err
    for key, want in (("robot", robot), ("controller", controller)):
        if state.get(key) != want:
            raise ConfigError(f"{path}: key '{key}': the state tunes {state.get(key)!r}, "
                              f"not {want!r}")
    return opt, pending


def tuned_profile_toml(t: Tuning) -> str:
    """The profile's own TOML with the tuned gains, renamed ``NAME_tuned`` (a new file:
    the profile itself is untouched); validated as a profile."""
    from ..profiles import updated_toml

    best = t.best()["params"]
    c = t.profile.controller
    ctl: dict[str, Any] = {}
    if t.controller == "pid":
        ctl["pid"] = {k: float(best[k]) for k in ("kp", "ki", "kd")}
        if "kp_s" in best:
            ctl["station"] = {"kp": f"{best['kp_s']!r} rad/m", "kd": f"{best['kd_s']!r} rad*s/m"}
    else:
        ctl["lqr"] = {"q": [float(best[k]) for k in ("q_theta", "q_phi", "q_dtheta", "q_dphi")],
                      "r": float(c.lqr.r)}
    return updated_toml(t.profile, {"controller": ctl}, f"{t.profile.name}_tuned",
                        f"{t.profile.name} with gains tuned by ballbot tune "
                        f"({t.controller}, {len(t.opt.history)} evaluations)")
