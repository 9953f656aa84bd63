"""``ballbot demo``: the main job on the shipped sample data."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from ..errors import ConfigError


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


def _task(res: Any, unit: str) -> dict[str, Any]:
    return next((t for t in res.summary["tasks"] if t["unit"] == unit), {"metrics": {}})


def demo(out: Path = typer.Option(Path("reports/demo"), "--out", help="Output root."),
         samples: Path = typer.Option(Path("sample_data"), "--samples",
                                      help="The sample data folder."),
         workers: int | None = typer.Option(None, "--workers", min=1,
                                            help="1: in this process; N: N local "
                                                 "processes (default: one per core)."),
         force: bool = typer.Option(False, "--force", help="Re-run every task.")) -> None:
    """Run the main job on the shipped sample data and compare it with the truth.

    The pipeline pipelines/demo.toml: ingest every format, calibrate the mouse sensors,
    reconstruct a drive, identify the model, write re-simulated reports; compare each
    with the logs' ground truth and print a summary (index.html in the output root)."""
    from ..demo import run_demo
    from .run_cmd import report_run

    if not samples.is_dir():
        raise ConfigError(f"option --samples {samples}: no such folder (run from the "
                          "repository, or regenerate it with `ballbot sample-data`)")
    res, extra = run_demo(samples, out, workers=workers, force=force)
    rows = [{"scenario": t["logs"][0], **t["metrics"]} for t in res.summary["tasks"]
            if t["stage"] == "ingest" and t["status"] == "passed"]
    typer.echo(_table(rows))
    agree = extra["formats_agree_max_abs"]
    if agree:
        typer.echo(f"\ningest: every format of the station-keeping run agrees with its "
                   f"CSV to {max(agree.values()):.1e}")
    c = _task(res, "cpi")["metrics"]
    if "relative_error" in c:
        typer.echo("CPI calibration (pinv): " + ", ".join(
            f"{e:.1f} (truth {t:.1f}, {r:+.3%})" for e, t, r in
            zip(c["cpi_effective"], c["cpi_true"], c["relative_error"], strict=True)))
    r = _task(res, "reconstruct/trajectory_simbot.parquet")["metrics"]
    if "max_error_m" in r:
        typer.echo(f"reconstruction of the {r['path_length_m']:.2f} m drive: max error "
                   f"{r['max_error_m'] * 1000:.2f} mm with the calibration")
    i = _task(res, "identify/identification_simbot.parquet")["metrics"]
    if "relative_error" in i:
        typer.echo("identification (true body 20 % off its profile): relative errors "
                   + ", ".join(f"{n} {e:+.2%} ({z:+.1f} std)" for n, e, z in
                               zip(("alpha", "beta", "gamma", "eps"), i["relative_error"],
                                   i["error_over_std"], strict=True)))
    sk = _task(res, "report/station_keeping_simbot.bag")["metrics"]
    if sk:
        typer.echo(f"report ({sk.get('kind')}): {sk.get('pushes_detected', 0)} push(es), "
                   f"largest displacement {sk.get('displacement_max_m', float('nan')):.3f} "
                   f"m, re-simulation fidelity {sk.get('fidelity', '-')}")
    report_run(res)


def register(root: typer.Typer) -> None:
    root.command(epilog="Examples:\n\n  ballbot demo\n\n  ballbot demo --out reports/demo "
                    "--workers 1\n\n  ballbot run pipelines/demo.toml   (the same job)")(demo)
