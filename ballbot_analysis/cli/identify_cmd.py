"""``ballbot identify``: the planar model's constants from logs."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import typer

from .. import profiles
from ..errors import ConfigError, FitError
from ..io import read_log
from ..io.provenance.atomic import staged_outputs
from ..io.provenance.manifest import input_entry, manifest

if TYPE_CHECKING:
    from ..identify.result import IdentificationResult
    from ..results import Estimate
from .options import (
    calibration_option,
    input_paths,
    load_calibrations,
    options_named,
    overwrite_option,
    recover_option,
    robot_option,
)
from .progress import stage_progress


def _write_profile(prof: profiles.Profile, result: IdentificationResult, path: Path) -> None:
    """A copy of the profile's file with the identified body values (written to ``path``,
    which the caller stages)."""
    phys = result.physical.values()
    updates: dict[str, dict[str, str]] = {"body": {
        "mass": f"{phys['m_b']!r} kg", "com_distance": f"{phys['l_b']!r} m",
        "inertia": f"{phys['I_b']!r} kg*m^2"}}
    if result.friction:
        updates["friction"] = {
            "viscous": f"{max(0.0, result.combined['mu_v'].value)!r} N*m*s/rad",
            "coulomb": f"{max(0.0, result.combined['mu_c'].value)!r} N*m"}
    text = profiles.updated_toml(prof, updates, path.stem, f"{prof.description} (body "
                                 "identified by ballbot identify)")
    path.write_text(text, encoding="utf-8")


def _interval(e: Estimate, fmt: str) -> str:
    return "-" if e.ci95 is None else f"[{e.ci95[0]:{fmt}}, {e.ci95[1]:{fmt}}]"


def identify(logs: list[Path] = typer.Argument(...),
             robot: str = robot_option(),
             out: Path = typer.Option(..., "--out", help="params.json (ballbot.params/1)"),
             write_profile: Path | None = typer.Option(None, "--write-profile",
                                                       help="Also write a profile with "
                                                            "the identified body."),
             calibration: list[Path] | None = calibration_option(),
             friction: bool = typer.Option(False, "--friction",
                                           help="Also fit viscous and Coulomb friction."),
             segment: float | None = typer.Option(
                 None, "--segment", min=0.05,
                 help="Shooting segment length, s (default: four unstable time "
                      "constants of the profile's model)."),
             bootstrap: int = typer.Option(2000, "--bootstrap", min=50,
                                           help="Bootstrap replicates over segments."),
             seed: int = typer.Option(0, "--seed", min=0, help="Bootstrap seed."),
             sensor_bias: bool = typer.Option(True, "--sensor-bias/--no-sensor-bias",
                                              help="Fit each log's constant lean offset "
                                                   "and gyro bias per plane."),
             delay: bool = typer.Option(False, "--delay",
                                        help="Also estimate the actuation's "
                                             "command-to-effect delay (0 to 8 ticks), "
                                             "and fit the constants at it."),
             method: str = typer.Option(
                 "auto", "--method", metavar="METHOD",
                 help="kalman: the multiple-shooting fit refined by a prediction-error fit "
                      "with a Kalman predictor (consistent in the closed loop, narrower "
                      "intervals); shooting: the multiple-shooting fit alone; auto: kalman "
                      "when the logs have a gyro and numba is installed, else shooting."),
             write_failed: bool = typer.Option(False, "--write-failed",
                                               help="Write the outputs even when the fit "
                                                    "fails its verdict (exit code 1 "
                                                    "all the same)."),
             recover: bool = recover_option(),
             overwrite: bool = overwrite_option()) -> None:
    """Identify the planar model's constants from logs, with intervals and a verdict.

    Multiple shooting per plane, refined by a prediction-error fit with a Kalman
    predictor on logs with a gyro (--method), bootstrap intervals, ε/β check, held-out
    validation.

    The result carries a verdict (moved from its start by more than 0.01 std, a
    bootstrap centred on the estimate, well-conditioned, identified, the held-out
    prediction explaining the data, a physical body, ε/β consistent); a fit
    that fails it exits with code 1 and writes nothing unless --write-failed."""
    from ..identify import PlanarIdentifier
    from ..identify.result import EPS_BETA_STD_MAX, logs_truth
    from ..io.writers.figures import write_png

    if out.suffix != ".json":
        raise ConfigError(f"option --out {out}: expected a .json file")
    if write_profile is not None and write_profile.suffix != ".toml":
        raise ConfigError(f"option --write-profile {write_profile}: expected a .toml file")
    prof = profiles.load(robot)
    png = out.with_suffix(".png")
    targets = [out, png, *([write_profile] if write_profile is not None else [])]
    with staged_outputs("identify", targets, inputs=input_paths(prof, logs, calibration),
                        overwrite=overwrite) as stage:
        cal = load_calibrations(calibration, prof)
        dfs = [read_log(p, prof, recover=recover) for p in logs]
        with stage_progress("identify") as say, options_named(
                {"segment_s": "--segment", "bootstrap": "--bootstrap", "seed": "--seed",
                 "method": "--method"}):
            res = PlanarIdentifier(profile=prof, friction=friction, segment_s=segment,
                                   bootstrap=bootstrap, seed=seed, sensor_bias=sensor_bias,
                                   delay=delay, method=method
                                   ).fit(dfs, calibration=cal, progress=say).result_
        if not res.trustworthy and not write_failed:
            raise FitError("the identification is not trustworthy, nothing was written "
                           "(--write-failed writes it anyway):\n  "
                           + "\n  ".join(res.verdict.reasons))
        inputs = [input_entry(p, df) for p, df in zip(logs, dfs, strict=True)]
        res = res.with_manifest(manifest("identify", inputs, prof, {
            "calibration": [str(c) for c in calibration or []], "friction": friction,
            "segment_s": segment, "bootstrap": bootstrap, "seed": seed,
            "sensor_bias": sensor_bias, "delay": delay, "method": method, "recover": recover},
            outputs=[t.name for t in targets]), inputs=inputs)
        if write_profile is not None:
            _write_profile(prof, res, stage.path(write_profile))
        res.save(stage.path(out))
        write_png(res.plot(), stage.path(png), dpi=90)
    truth = logs_truth(dfs)
    against = res.against_truth(truth) if truth is not None else {}
    units = res.units
    for n, e in res.combined.items():
        cmp = against.get(n)
        beside = "" if cmp is None else (
            f"  truth {cmp['truth']:.6g}: error {100 * (cmp['relative_error'] or 0):+.2f} %"
            + (f" ({cmp['z']:+.1f} std)" if cmp["z"] is not None else ""))
        unit = f" {units[n]}" if n in units else ""
        typer.echo(f"{n:<6} {e.value:.6g} ± {e.std:.3g}{unit}  95% {_interval(e, '.6g')}"
                   f"{beside}")
    fits = {v.method for v in res.planes.values()}
    typer.echo("fit: " + ("the Kalman predictor's prediction-error fit (from the "
                          "multiple-shooting fit)" if fits == {"kalman"} else
                          "multiple shooting" if fits == {"shooting"} else
                          ", ".join(f"plane {k} {v.method}" for k, v in res.planes.items())))
    for plane, v in res.planes.items():
        for b in v.sensor_bias:
            gyro = ("no gyro (rates derived from the angles)" if b.gyro_bias_deg_s is None
                    else f"gyro bias {b.gyro_bias_deg_s:+.3f}°/s ± "
                         f"{b.gyro_bias_std_deg_s or 0.0:.3f}")
            typer.echo(f"plane {plane} {Path(b.source).name}: lean offset "
                       f"{b.lean_offset_deg:+.3f}° ± {b.lean_offset_std_deg:.3f}, {gyro}")
    true_delays = {(df.attrs.get("truth") or {}).get("actuation_delay_s") for df in dfs}
    true_delay = true_delays.pop() if len(true_delays) == 1 else None
    for k in sorted(res.delay or {}, key=lambda k: (k == "combined", k)):
        e = (res.delay or {})[k]
        lo, hi = e.ci95 or (np.nan, np.nan)
        typer.echo(f"actuation delay ({k if k == 'combined' else 'plane ' + k}) "
                   f"{1e3 * e.value:.1f} ms ± {1e3 * (e.std or 0.0):.1f} "
                   f"(95% [{1e3 * lo:.1f}, {1e3 * hi:.1f}] ms)"
                   + (f"  truth {1e3 * true_delay:.1f} ms"
                      if k == "combined" and isinstance(true_delay, float) else ""))
    ts = res.physical.torque_scale
    if ts is not None:
        typer.echo(f"torque scale {ts.value:.5g} ± {ts.std:.3g} N·m per command unit "
                   f"(95% {_interval(ts, '.5g')}; from the ball and the profile's body mass)")
    emf = res.physical.back_emf
    if emf is not None and res.physical.back_emf_held:
        typer.echo(f"back-EMF damping {emf.value:.4g} N·m·s/rad per plane, held at the "
                   "profile's drive.back_emf (not fitted)")
    elif emf is not None:
        typer.echo(f"back-EMF damping {emf.value:.4g} ± {emf.std or 0.0:.2g} N·m·s/rad per "
                   f"plane (95% {_interval(emf, '.4g')}; the voltage drive's torque lost per "
                   "rad/s of the ball's rolling, viscous friction included)")
    c = res.checks
    typer.echo(f"eps/beta {c.eps_over_beta:.4g} ± {c.eps_over_beta_std:.3g} vs g/r_w "
               f"{c.g_over_r_w:.4g} (" + {"not consistent": "NOT consistent",
                                          "cannot tell": "cannot tell: the interval is wider "
                                          f"than ±{EPS_BETA_STD_MAX:.0%}"}.get(
                   c.outcome, c.outcome) + ")")
    if write_profile is not None:
        typer.echo(f"wrote {write_profile}")
    typer.echo(f"wrote {out} and {png}")
    if not res.trustworthy:
        typer.echo("the fit failed its verdict:\n  " + "\n  ".join(res.verdict.reasons), err=True)
        raise typer.Exit(code=1)


def register(root: typer.Typer) -> None:
    root.command(epilog="Examples:\n\n  ballbot identify id.bag --robot simbot --out params.json"
                    "\n\n  ballbot identify a.mcap b.mcap --robot simbot --out params.json "
                    "--write-profile pipelines/robots/simbot_identified.toml")(identify)
