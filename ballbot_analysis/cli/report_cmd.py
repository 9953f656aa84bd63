"""``ballbot identify`` and ``ballbot report``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from .. import profiles
from ..io import read_log, write_json
from ..io.manifest import input_entry, manifest
from .options import calibration_option, recover_option, robot_option


def _write_profile(prof: profiles.Profile, result: dict[str, Any], path: Path) -> None:
    """A copy of the profile's file with the identified body values."""
    import tomllib

    from ..io.atomic import atomic_path

    src = Path(profiles.source_of(prof))
    data = tomllib.loads(src.read_text(encoding="utf-8"))
    phys = result["physical"]
    data["body"].update({"mass": phys["m_b"], "com_distance": phys["l_b"],
                         "inertia": phys["I_b"]})
    if "mu_v" in result["combined"]:
        data.setdefault("friction", {}).update(
            {"viscous": max(0.0, result["combined"]["mu_v"]["value"]),
             "coulomb": max(0.0, result["combined"]["mu_c"]["value"])})
    data["name"] = path.stem
    data["description"] = f"{prof.description} (body identified by ballbot identify)"
    profiles.load_dict(data, str(path))  # still valid

    def dump(d: dict[str, Any], prefix: str = "") -> list[str]:
        lines: list[str] = []
        tables: list[tuple[str, Any]] = []
        for k, v in d.items():
            if isinstance(v, dict):
                tables.append((k, v))
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                tables.append((k, v))
            else:
                lines.append(f"{k} = {json.dumps(v)}")
        for k, v in tables:
            name = f"{prefix}{k}"
            if isinstance(v, list):
                for item in v:
                    lines += ["", f"[[{name}]]", *dump(item, f"{name}.")]
            else:
                lines += ["", f"[{name}]", *dump(v, f"{name}.")]
        return lines

    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(dump(data)) + "\n", encoding="utf-8")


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
                 recover: bool = recover_option()) -> None:
        """Identify the planar model's lumped constants (MODEL.md §8): multiple shooting
        per plane, bootstrap-over-segments intervals, ε/β check, held-out validation."""
        from ..identify import PlanarIdentifier

        prof = profiles.load(robot)
        dfs = [read_log(p, prof, recover=recover) for p in logs]
        cal = list(calibration) if calibration else None
        res = PlanarIdentifier(profile=prof, friction=friction, segment_s=segment,
                               bootstrap=bootstrap, seed=seed, sensor_bias=sensor_bias
                               ).fit(dfs, calibration=cal).result_
        d = res.to_dict()
        d["inputs"] = [input_entry(p, df) for p, df in zip(logs, dfs, strict=True)]
        d["manifest"] = manifest("identify", d["inputs"], prof, {
            "calibration": [str(c) for c in calibration or []], "friction": friction,
            "segment_s": segment, "bootstrap": bootstrap, "seed": seed,
            "sensor_bias": sensor_bias, "recover": recover})
        if write_profile is not None:  # first: it is validated before anything is written
            _write_profile(prof, d, write_profile)
        write_json(out, d)
        from ..io.figures import write_png

        write_png(res.plot(), out.with_suffix(".png"), dpi=90)
        for n, e in d["combined"].items():
            typer.echo(f"{n:<6} {e['value']:.6g} ± {e['std']:.3g}  95% [{e['ci95'][0]:.6g}, "
                       f"{e['ci95'][1]:.6g}]")
        for plane, v in d["planes"].items():
            for b in v["sensor_bias"]:
                typer.echo(f"plane {plane} {Path(b['source']).name}: lean offset "
                           f"{b['lean_offset_deg']:+.3f}° ± {b['lean_offset_std_deg']:.3f}, "
                           f"gyro bias {b['gyro_bias_deg_s']:+.3f}°/s ± "
                           f"{b['gyro_bias_std_deg_s']:.3f}")
        c = d["checks"]
        typer.echo(f"eps/beta {c['eps_over_beta']:.4g} vs g/r_w {c['g_over_r_w']:.4g} "
                   f"({'consistent' if c['consistent'] else 'NOT consistent'})")
        for w in res.warnings:
            typer.echo(f"warning: {w}", err=True)
        if write_profile is not None:
            typer.echo(f"wrote {write_profile}")
        typer.echo(f"wrote {out} and {out.with_suffix('.png')}")

    @app.command(epilog="Examples:\n\n  ballbot report sk.bag --robot simbot --out reports/sk"
                        "\n\n  ballbot report run.mcap --robot simbot --params params.json "
                        "--out reports/run --check 'lean_max_deg<=0.5' --check "
                        "'pushes_detected>=1'")
    def report(log: Path = typer.Argument(...),
               robot: str = robot_option(),
               out: Path = typer.Option(..., "--out", help="Report folder."),
               kind: str = typer.Option("auto", "--kind",
                                        help="auto, balancing, station-keeping, trajectory"),
               calibration: list[Path] | None = calibration_option(),
               params: Path | None = typer.Option(None, "--params",
                                                  help="params.json from ballbot identify"),
               check: list[str] | None = typer.Option(None, "--check",
                                                      help="NAME<=NUMBER; failing checks "
                                                           "exit with code 1"),
               no_sim: bool = typer.Option(False, "--no-sim", help="Skip the re-simulation."),
               recover: bool = recover_option()) -> None:
        """Balancing / station-keeping / trajectory report, log beside simulation."""
        from ..report import build_report, write_report

        prof = profiles.load(robot)
        df = read_log(log, prof, recover=recover)
        par = None
        if params is not None:
            from ..identify import IdentificationResult

            par = IdentificationResult.load(params).to_dict()
        rep = build_report(df, prof, kind, list(calibration) if calibration else None, par,
                           list(check or []), simulate=not no_sim)
        rep.source = str(log)
        inputs = [input_entry(log, df), *(input_entry(p) for p in [*(calibration or []),
                                                                   *([params] if params else [])])]
        files = write_report(rep, out, manifest("report", inputs, prof, {
            "kind": kind, "check": list(check or []), "simulate": not no_sim,
            "recover": recover}))
        typer.echo(f"{rep.kind} report: wrote {', '.join(files)} in {out}")
        for c in rep.checks:
            typer.echo(f"{'PASS' if c['passed'] else 'FAIL'} {c['check']} (value {c['value']})")
        if not rep.passed:
            raise typer.Exit(code=1)
