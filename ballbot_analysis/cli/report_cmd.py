"""``ballbot identify`` and ``ballbot report``."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Any

import typer

from .. import profiles
from ..errors import ConfigError, FitError
from ..io import read_log, write_json
from ..io.provenance.atomic import staged_outputs
from ..io.provenance.manifest import input_entry, manifest
from .options import (
    calibration_option,
    input_paths,
    load_calibrations,
    overwrite_option,
    recover_option,
    robot_option,
)


def _write_profile(prof: profiles.Profile, result: dict[str, Any], path: Path) -> None:
    """A copy of the profile's file with the identified body values (written to ``path``,
    which the caller stages)."""
    phys = result["physical"]
    updates: dict[str, dict[str, str]] = {"body": {
        "mass": f"{phys['m_b']!r} kg", "com_distance": f"{phys['l_b']!r} m",
        "inertia": f"{phys['I_b']!r} kg*m^2"}}
    if "mu_v" in result["combined"]:
        updates["friction"] = {
            "viscous": f"{max(0.0, result['combined']['mu_v']['value'])!r} N*m*s/rad",
            "coulomb": f"{max(0.0, result['combined']['mu_c']['value'])!r} N*m"}
    text = profiles.updated_toml(prof, updates, path.stem, f"{prof.description} (body "
                                 "identified by ballbot identify)")
    path.write_text(text, encoding="utf-8")


def time_window(df: Any, start: float | None, end: float | None, source: Path) -> Any:
    """The rows of ``df`` with ``start <= t <= end`` (attrs kept, the window recorded)."""
    from ..errors import InputError

    t = df["t"].to_numpy(float)
    keep = (t >= (start if start is not None else -float("inf"))) & \
        (t <= (end if end is not None else float("inf")))
    if keep.sum() < 2:
        raise InputError(f"{source}: options --start/--end keep {int(keep.sum())} ticks of the "
                         f"log's {t[0]:g}-{t[-1]:g} s; expected a window inside it")
    out = df[keep].reset_index(drop=True)
    out.attrs = {**df.attrs, "window_s": [start, end]}
    return out


class ReportKind(StrEnum):
    auto = "auto"
    balancing = "balancing"
    station_keeping = "station-keeping"
    trajectory = "trajectory"


def register(app: typer.Typer) -> None:
    @app.command(epilog="Examples:\n\n  ballbot identify id.bag --robot simbot --out params.json"
                        "\n\n  ballbot identify a.mcap b.mcap --robot simbot --out params.json "
                        "--write-profile pipelines/robots/simbot_identified.toml")
    def identify(logs: list[Path] = typer.Argument(...),
                 robot: str = robot_option(),
                 out: Path = typer.Option(..., "--out", help="params.json (ballbot.params/1)"),
                 write_profile: Path | None = typer.Option(None, "--write-profile",
                                                           help="Also write a profile with "
                                                                "the identified body."),
                 calibration: list[Path] | None = calibration_option(),
                 friction: bool = typer.Option(False, "--friction",
                                               help="Also fit viscous and Coulomb friction."),
                 segment: float = typer.Option(0.5, "--segment", min=0.05,
                                               help="Shooting segment length, s."),
                 bootstrap: int = typer.Option(2000, "--bootstrap", min=50,
                                               help="Bootstrap replicates over segments."),
                 seed: int = typer.Option(0, "--seed", help="Bootstrap seed."),
                 sensor_bias: bool = typer.Option(True, "--sensor-bias/--no-sensor-bias",
                                                  help="Fit each log's constant lean offset "
                                                       "and gyro bias per plane."),
                 write_failed: bool = typer.Option(False, "--write-failed",
                                                   help="Write the outputs even when the fit "
                                                        "fails its verdict (exit code 1 "
                                                        "all the same)."),
                 recover: bool = recover_option(),
                 overwrite: bool = overwrite_option()) -> None:
        """Identify the planar model's lumped constants: multiple shooting per plane,
        bootstrap-over-segments intervals, ε/β check, held-out validation.

        The result carries a verdict (moved from its start, estimates inside their own
        intervals, well-conditioned, identified, a physical body, ε/β consistent); a fit
        that fails it exits with code 1 and writes nothing unless --write-failed."""
        from ..identify import PlanarIdentifier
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
            res = PlanarIdentifier(profile=prof, friction=friction, segment_s=segment,
                                   bootstrap=bootstrap, seed=seed, sensor_bias=sensor_bias
                                   ).fit(dfs, calibration=cal).result_
            if not res.trustworthy and not write_failed:
                raise FitError("the identification is not trustworthy, nothing was written "
                               "(--write-failed writes it anyway):\n  "
                               + "\n  ".join(res.verdict["reasons"]))
            d = res.to_dict()
            d["inputs"] = [input_entry(p, df) for p, df in zip(logs, dfs, strict=True)]
            d["manifest"] = manifest("identify", d["inputs"], prof, {
                "calibration": [str(c) for c in calibration or []], "friction": friction,
                "segment_s": segment, "bootstrap": bootstrap, "seed": seed,
                "sensor_bias": sensor_bias, "recover": recover},
                outputs=[t.name for t in targets])
            if write_profile is not None:
                _write_profile(prof, d, stage.path(write_profile))
            write_json(stage.path(out), d)
            write_png(res.plot(), stage.path(png), dpi=90)
        for n, e in d["combined"].items():
            typer.echo(f"{n:<6} {e['value']:.6g} ± {e['std']:.3g}  95% [{e['ci95'][0]:.6g}, "
                       f"{e['ci95'][1]:.6g}]")
        for plane, v in d["planes"].items():
            for b in v["sensor_bias"]:
                typer.echo(f"plane {plane} {Path(b['source']).name}: lean offset "
                           f"{b['lean_offset_deg']:+.3f}° ± {b['lean_offset_std_deg']:.3f}, "
                           f"gyro bias {b['gyro_bias_deg_s']:+.3f}°/s ± "
                           f"{b['gyro_bias_std_deg_s']:.3f}")
        ts = d["physical"].get("torque_scale")
        if ts:
            typer.echo(f"torque scale {ts['value']:.5g} ± {ts['std']:.3g} N·m per command unit "
                       f"(95% [{ts['ci95'][0]:.5g}, {ts['ci95'][1]:.5g}]; from the ball and "
                       "the profile's body mass)")
        c = d["checks"]
        typer.echo(f"eps/beta {c['eps_over_beta']:.4g} vs g/r_w {c['g_over_r_w']:.4g} "
                   f"({'consistent' if c['consistent'] else 'NOT consistent'})")
        for w in res.warnings:
            typer.echo(f"warning: {w}", err=True)
        if write_profile is not None:
            typer.echo(f"wrote {write_profile}")
        typer.echo(f"wrote {out} and {png}")
        if not res.trustworthy:
            typer.echo("the fit failed its verdict:\n  " + "\n  ".join(res.verdict["reasons"]),
                       err=True)
            raise typer.Exit(code=1)

    @app.command(epilog="Examples:\n\n  ballbot report sk.bag --robot simbot --out reports/sk"
                        "\n\n  ballbot report run.mcap --robot simbot --params params.json "
                        "--out reports/run --check 'lean_max_deg<=0.5' --check "
                        "'pushes_detected>=1'")
    def report(log: Path = typer.Argument(...),
               robot: str = robot_option(),
               out: Path = typer.Option(..., "--out", help="Report folder."),
               kind: ReportKind = typer.Option(ReportKind.auto, "--kind",
                                               help="What the log shows (auto: decided from "
                                                    "the log)."),
               calibration: list[Path] | None = calibration_option(),
               params: Path | None = typer.Option(None, "--params",
                                                  help="params.json from ballbot identify"),
               check: list[str] | None = typer.Option(None, "--check",
                                                      help="NAME<=NUMBER; failing checks "
                                                           "exit with code 1"),
               no_sim: bool = typer.Option(False, "--no-sim", help="Skip the re-simulation."),
               start: float | None = typer.Option(None, "--start", help="Analyse the log from "
                                                  "this time on (s, the log's t); default: "
                                                  "the episodes found in it."),
               end: float | None = typer.Option(None, "--end", help="... up to this time (s)."),
               recover: bool = recover_option(),
               overwrite: bool = overwrite_option()) -> None:
        """Balancing / station-keeping / trajectory report, log beside simulation.

        Metrics are computed over the settled parts of the log's balancing episodes (the
        idle start, the launch transient and the falls are left out and listed);
        --start/--end restrict the analysis to a time window."""
        from ..limits import finite_number

        for name, v in (("--start", start), ("--end", end)):
            if v is not None:
                finite_number(v, f"option {name}")
        if start is not None and end is not None and not start < end:
            raise ConfigError(f"options --start {start} and --end {end}: expected start < end")
        from ..report import build_report, parse_checks, write_report_files

        checks = list(check or [])
        parse_checks(checks)  # a malformed --check fails before any work
        prof = profiles.load(robot)
        with staged_outputs("report", folder=out,
                            inputs=input_paths(prof, log, calibration, params),
                            overwrite=overwrite) as stage:
            cal = load_calibrations(calibration, prof)
            par = None
            if params is not None:
                from ..identify import IdentificationResult

                par = IdentificationResult.load(params).to_dict()
            df = read_log(log, prof, recover=recover)
            if start is not None or end is not None:
                df = time_window(df, start, end, log)
            rep = build_report(df, prof, kind.value, cal, par, checks, simulate=not no_sim)
            rep.source = str(log)
            inputs = [input_entry(log, df),
                      *(input_entry(p) for p in [*(calibration or []),
                                                 *([params] if params else [])])]
            files = write_report_files(rep, stage.dir, manifest("report", inputs, prof, {
                "kind": kind.value, "check": checks, "simulate": not no_sim,
                "start_s": start, "end_s": end, "recover": recover}))
        typer.echo(f"{rep.kind} report: wrote {', '.join(files)} in {out}")
        for c in rep.checks:
            typer.echo(f"{'PASS' if c['passed'] else 'FAIL'} {c['check']} (value {c['value']})")
        if not rep.passed:
            raise typer.Exit(code=1)
