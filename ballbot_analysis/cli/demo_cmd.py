"""``ballbot demo`` and ``ballbot sample-data``."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from .. import __version__
from ..io import write_json
from ..plots import overview
from ..sample_data import make_sample_data, run_sample, samples
from ..summary import log_summary


def _table(rows: list[dict[str, object]]) -> str:
    cols = ["scenario", "robot", "duration_s", "lean_max_deg", "torque_max_nm",
            "displacement_max_m", "final_offset_m", "fall_time_s"]
    head = ["scenario", "robot", "T [s]", "lean max [°]", "|τ| max [N m]", "disp. max [m]",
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
    def demo(out: Path = typer.Option(Path("reports/demo"), "--out",
                                      help="Run directory for summary.json and manifest.json."),
             ) -> None:
        """Simulate the sample scenarios, print a summary table, save one figure per run."""
        rows, seen = [], set()
        for s in samples():
            key = (s.scenario, s.robot, s.seed)
            if key in seen:
                continue
            seen.add(key)
            df = run_sample(s)
            figure = f"{s.name.split('.')[0]}.png"
            out.mkdir(parents=True, exist_ok=True)
            overview(df, f"{s.scenario} — {s.robot} (seed {s.seed})").savefig(out / figure,
                                                                                dpi=90)
            rows.append({"scenario": s.scenario, "robot": s.robot, "seed": s.seed,
                         "sample_file": s.name, "figure": figure, **log_summary(df)})
        typer.echo(_table(rows))
        write_json(out / "summary.json", {"schema": "ballbot.demo/1", "runs": rows})
        write_json(out / "manifest.json", {"schema": "ballbot.manifest/1", "command": "demo",
                                           "package_version": __version__, "inputs": [],
                                           "outputs": ["summary.json"]
                                           + [r["figure"] for r in rows]})
        typer.echo(f"\nwrote {out / 'summary.json'}")

    @app.command("sample-data", epilog="Example:\n\n  ballbot sample-data --out sample_data")
    def sample_data(out: Path = typer.Option(Path("sample_data"), "--out", help="Folder.")) -> None:
        """Regenerate the sample data (byte-identical for the same package versions)."""
        index = make_sample_data(out)
        typer.echo(json.dumps([{k: e[k] for k in ("file", "format", "scenario", "ticks")}
                               for e in index], indent=1))
