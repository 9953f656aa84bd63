"""``ballbot run PIPELINE``: a batch pipeline over many logs."""

from __future__ import annotations

from pathlib import Path

import typer


def _plan_table(res: object) -> str:
    from ..pipeline import RunResult

    assert isinstance(res, RunResult)
    rows = [(p.task.step, p.task.unit.split("/", 1)[-1] if "/" in p.task.unit else "(all)",
             "run" if p.run else "cached", p.reason) for p in res.planned]
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(("step", "unit",
                                                                        "action", "why"))]
    lines = ["  ".join(h.ljust(n) for h, n in zip(("step", "unit", "action", "why"), w,
                                                  strict=True))]
    lines += ["  ".join(c.ljust(n) for c, n in zip(r, w, strict=True)) for r in rows]
    return "\n".join(lines)


def report_run(res: object) -> None:
    """Print the plan (dry run) or the outcome of a run, and exit with its code."""
    from ..pipeline import RunResult

    assert isinstance(res, RunResult)
    if res.dry_run:
        typer.echo(_plan_table(res))
        typer.echo(f"dry run: {res.ran} of {len(res.planned)} tasks would run; nothing "
                   "was written")
        return
    s = res.summary
    for f in s["failures"]:
        typer.echo(f"{f['status'].upper()} {f['unit']}: {f['reason']}", err=True)
    for t in s["tasks"]:
        for c in t["checks"]:
            if not c["passed"]:
                typer.echo(f"FAIL {t['unit']}: {c['check']} (value {c['value']})", err=True)
    c = s["counts"]
    typer.echo(f"{s['pipeline']}: {s['status']} — {c['tasks']} tasks ({res.ran} ran, "
               f"{len(res.planned) - res.ran} cached): {c['passed']} passed, "
               f"{c['check-failed']} with a failed check, {c['failed']} failed, "
               f"{c['skipped']} skipped")
    typer.echo(f"wrote {res.root}/index.html, summary.json, junit.xml, pipeline.log")
    if res.exit_code:
        raise typer.Exit(code=res.exit_code)


def run(pipeline: Path = typer.Argument(..., help="Pipeline file (ballbot.pipeline/1)."),
        out: Path | None = typer.Option(None, "--out", help="Output root (default: the "
                                        "file's 'output', relative to the file)."),
        inputs: Path | None = typer.Option(None, "--inputs", help="Where the input globs "
                                           "start (default: the file's 'inputs_root')."),
        workers: int | None = typer.Option(None, "--workers", min=1,
                                           help="1: in this process; N: N local "
                                                "processes (default: one per core)."),
        scheduler: str | None = typer.Option(None, "--scheduler",
                                             help="Address of a running Dask "
                                                  "distributed scheduler, e.g. "
                                                  "tcp://host:8786."),
        keep_going: bool = typer.Option(True, "--keep-going/--fail-fast",
                                        help="Go on after a failed task (its readers "
                                             "are skipped), or stop at the first."),
        force: bool = typer.Option(False, "--force", help="Re-run every task, cached "
                                                          "or not."),
        dry_run: bool = typer.Option(False, "--dry-run", help="Print what would run and "
                                                              "why; write nothing.")
        ) -> None:
    """Run a pipeline over many logs, re-running only what changed.

    Each stage re-runs only where its inputs, options, profile or versions changed;
    writes index.html, summary.json and junit.xml in the output root.

    Exit code 0 when every task passed, 1 when a check failed, 2 when an input or a
    stage failed (the other logs are processed all the same)."""
    from ..pipeline import run as run_pipeline
    from .options import options_named

    with options_named({"scheduler": "--scheduler", "workers and scheduler":
                        "--workers/--scheduler", "workers": "--workers",
                        "inputs": "--inputs"}):
        res = run_pipeline(pipeline, out, inputs=inputs, workers=workers,
                           scheduler=scheduler, fail_fast=not keep_going, force=force,
                           dry_run=dry_run)
    report_run(res)


def register(root: typer.Typer) -> None:
    root.command(epilog="Examples:\n\n  ballbot run pipelines/demo.toml\n\n"
                    "  ballbot run lab.toml --out reports/nightly --workers 2\n\n"
                    "  ballbot run lab.toml --dry-run\n\n"
                    "  ballbot run lab.toml --scheduler tcp://cluster:8786")(run)
