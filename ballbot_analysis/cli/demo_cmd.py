"""``ballbot demo`` and ``ballbot sample-data``."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ..errors import ConfigError
from ..sample_data import make_sample_data
from .options import overwrite_option


def _table(rows: list[dict[str, object]]) -> str:
    cols = ["scenario", "duration_s", "lean_max_deg", "torque_max_nm",
            "displacement_max_m", "final_offset_m", "fall_time_s"]
    head = ["log", "T [s]", "lean max [°]", "|τ| max [N m]", "disp. max [m]",
            "final [m]", "fall [s]"]

    def cell(v: object) -> str:
        if v is None:
            return "-"
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    body = [[cell(r.get(c)) for c in cols] for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body]
    return "\n".join(lines)


def register(app: typer.Typer) -> None:
    @app.command(epilog="Example:\n\n  ballbot demo --out reports/demo")
    def demo(out: Path = typer.Option(Path("reports/demo"), "--out", help="Run directory."),
             samples: Path = typer.Option(Path("sample_data"), "--samples",
                                          help="The sample data folder."),
             overwrite: bool = overwrite_option()) -> None:
        """The main job on the shipped sample data: ingest every format, calibrate the
        mouse sensors, reconstruct a drive, identify the model, write a report; print a
        summary."""
        from ..demo import run_demo

        if not samples.is_dir():
            raise ConfigError(f"option --samples {samples}: no such folder (run from the "
                              "repository, or regenerate it with `ballbot sample-data`)")
        s = run_demo(samples, out, overwrite=overwrite)
        rows = [{"scenario": name, "robot": "", **m} for name, m in s["logs"].items()]
        typer.echo(_table(rows))
        typer.echo("\ningest: every format of the station-keeping run agrees with its CSV to "
                   f"{max(s['formats_agree_max_abs'].values()):.1e}")
        c = s["calibration"]
        typer.echo("CPI calibration (pinv): " + ", ".join(
            f"{e:.1f} (truth {t:.1f}, {r:+.3%})" for e, t, r in
            zip(c["cpi_effective"], c["cpi_true"], c["relative_error"], strict=True)))
        r = s["reconstruction"]
        typer.echo(f"reconstruction of the {r['path_length_m']:.2f} m drive: max error "
                   f"{r['max_error_m_calibrated'] * 1000:.2f} mm calibrated, "
                   f"{r['max_error_m_nominal_cpi'] * 1000:.2f} mm with nominal CPI")
        i = s["identification"]
        typer.echo(f"identification ({i['duration_s']:.0f} s, true body 20 % off its profile): "
                   "relative errors "
                   + ", ".join(f"{n} {e:+.2%}" for n, e in
                               zip(("alpha", "beta", "gamma", "eps"), i["relative_error"],
                                   strict=True))
                   + f"; eps/beta vs g/r_w {i['checks']['relative_difference']:+.2%}")
        sk = s["report"]["metrics"].get("station_keeping", {})
        typer.echo(f"report ({s['report']['kind']}): {sk.get('pushes_detected', 0)} push(es), "
                   f"largest displacement {sk.get('displacement_max_m', float('nan')):.3f} m")
        typer.echo(f"\nwrote {out}/summary.json, cal.json, trajectory.parquet, params.json, "
                   "report/")

    @app.command("sample-data", epilog="Example:\n\n  ballbot sample-data --out sample_data")
    def sample_data(out: Path = typer.Option(Path("sample_data"), "--out", help="Folder."),
                    overwrite: bool = overwrite_option()) -> None:
        """Regenerate the sample data (byte-identical for the same package versions)."""
        index = make_sample_data(out, overwrite=overwrite)
        typer.echo(json.dumps([{k: e[k] for k in ("file", "format", "scenario", "ticks")}
                               for e in index], indent=1))
