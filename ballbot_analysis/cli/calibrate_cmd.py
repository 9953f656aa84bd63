"""``ballbot calibrate cpi|yaw`` and ``ballbot reconstruct``."""

from __future__ import annotations

from pathlib import Path

import typer

from .. import profiles
from ..calibration import CpiCalibrator, YawCalibrator
from ..errors import ConfigError
from ..io import read_log, write_json, write_parquet
from ..io.figures import write_png
from ..io.manifest import input_entry, manifest
from .options import calibration_option, recover_option, robot_option

app = typer.Typer(no_args_is_help=True, help="Mouse-sensor calibration.\n\nExamples:\n\n"
                  "  ballbot calibrate cpi s0.bag s1.bag s2.bag --robot simbot "
                  "--ref-distance 0.30 --out cal.json\n\n"
                  "  ballbot calibrate yaw turns.mcap --robot simbot --out yaw.json")


def _save_figures(figs: list, out: Path, names: list[str]) -> list[str]:
    written = []
    for fig, name in zip(figs, names, strict=False):
        written.append(write_png(fig, out.with_name(f"{out.stem}_{name}.png")).name)
    return written


@app.command()
def cpi(runs: list[Path] = typer.Argument(..., help="One back-and-forth series per sensor."),
        robot: str = robot_option(),
        out: Path = typer.Option(..., "--out", help="Calibration JSON (figures beside it)."),
        ref_distance: float | None = typer.Option(None, "--ref-distance",
                                                  help="Reference travel l_ref (m)."),
        stopper_spacing: float | None = typer.Option(None, "--stopper-spacing",
                                                     help="Stopper spacing L (m)."),
        offset: float | None = typer.Option(None, "--offset", help="Ball-centre-to-stopper "
                                            "offset l_x (m): l_ref = L - 2 l_x."),
        cpi_ref: float | None = typer.Option(None, "--cpi-ref",
                                             help="CPI_ref (default: the nominal CPI)."),
        method: str = typer.Option("pinv", "--method", help="pinv (exact) or l1 (report)."),
        recover: bool = recover_option()) -> None:
    """CPI calibration of the rolling axes (MODEL.md §7), JSON schema ballbot.cpi/1."""
    if ref_distance is None:
        if stopper_spacing is None or offset is None:
            raise ConfigError("give --ref-distance, or --stopper-spacing and --offset")
        ref_distance = stopper_spacing - 2 * offset
    prof = profiles.load(robot)
    logs = [read_log(r, prof, recover=recover) for r in runs]
    cal = CpiCalibrator(method=method, cpi_ref=cpi_ref,  # type: ignore[arg-type]
                        ref_distance_m=ref_distance, profile=prof).fit(logs)
    res = cal.result_
    figures = _save_figures(res.plot(), out, ["paths", "strokes", "sensors"])
    write_json(out, {**res.to_dict(), "figures": figures, "manifest": manifest(
        "calibrate cpi", [input_entry(r, d) for r, d in zip(runs, logs, strict=True)], prof,
        {"ref_distance_m": ref_distance, "cpi_ref": cpi_ref, "method": method,
         "recover": recover})})
    for s in res.sensors:
        typer.echo(f"sensor {s.sensor} {s.axis}: cpi_effective {s.cpi_effective:.1f} ± "
                   f"{s.cpi_effective_std:.1f}  cpi_setting {s.cpi_setting:.1f}  "
                   f"(scale {s.scale:.5f})")
    typer.echo(f"wrote {out} and {', '.join(figures)}")


@app.command()
def yaw(runs: list[Path] = typer.Argument(..., help="Logs of turns on the spot."),
        robot: str = robot_option(),
        out: Path = typer.Option(..., "--out"),
        recover: bool = recover_option()) -> None:
    """Yaw-axis scales: relative always, absolute from the IMU yaw when logged."""
    prof = profiles.load(robot)
    logs = [read_log(r, prof, recover=recover) for r in runs]
    res = YawCalibrator(prof).fit(logs).result_
    write_json(out, {**res.to_dict(), "manifest": manifest(
        "calibrate yaw", [input_entry(r, d) for r, d in zip(runs, logs, strict=True)], prof,
        {"recover": recover})})
    kind = "absolute (IMU yaw)" if res.extra.get("absolute") else "relative only (no IMU yaw)"
    for s in res.sensors:
        typer.echo(f"sensor {s.sensor} y: scale {s.scale:.5f}  cpi_effective "
                   f"{s.cpi_effective:.1f}")
    typer.echo(f"{kind}; wrote {out}")


def register(root: typer.Typer) -> None:
    root.add_typer(app, name="calibrate")

    @root.command(epilog="Examples:\n\n  ballbot reconstruct run.bag --robot simbot --out "
                         "traj.parquet\n\n  ballbot reconstruct run.mcap --robot simbot "
                         "--calibration cal.json --calibration yaw.json --out traj.parquet")
    def reconstruct(log: Path = typer.Argument(...),
                    robot: str = robot_option(),
                    out: Path = typer.Option(..., "--out", help="Trajectory .parquet "
                                             "(plot beside it)."),
                    calibration: list[Path] | None = calibration_option(),
                    recover: bool = recover_option()) -> None:
        """Global position of the ball from odometry and orientation (MODEL.md §6)."""
        from ..reconstruct import plot_trajectory, trajectory

        if out.suffix != ".parquet":
            raise ConfigError(f"option --out {out}: expected a .parquet file")
        prof = profiles.load(robot)
        df = read_log(log, prof, recover=recover)
        traj = trajectory(df, prof, calibration=list(calibration) if calibration else None)
        traj.attrs.update({"source": str(log), "source_sha256": df.attrs.get("sha256")})
        write_parquet(traj, out)
        png = out.with_suffix(".png")
        write_png(plot_trajectory(traj, df), png)
        a = traj.attrs
        typer.echo(f"wrote {out} and {png.name}: path {a['path_length_m']:.3f} m, patch "
                   f"radius {a['patch_radius_m']:.3f} m, small-angle difference up to "
                   f"{a['small_angle_diff_max_m'] * 1000:.2f} mm")
        write_json(out.with_suffix(".json"), {"schema": "ballbot.trajectory/1", **a,
                                              "manifest": manifest(
            "reconstruct", [input_entry(log, df), *(input_entry(c) for c in calibration or [])],
            prof, {"recover": recover})})
