"""``ballbot tune``: controller gains by Bayesian optimisation, simulated or real trials."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import typer

from .. import profiles
from ..errors import ConfigError, InputError
from ..io.provenance.atomic import staged_outputs
from ..io.provenance.manifest import input_entry, manifest
from .options import input_paths, options_named, overwrite_option, plant_of, robot_option


def tune(robot: str = robot_option(),
         out: Path = typer.Option(..., "--out", help="Output folder (also the optimiser's "
                                  "state for --ask / --tell)."),
         controller: str = typer.Option("pid", "--controller", help="pid or lqr."),
         trials: int = typer.Option(30, "--trials", min=2, max=500,
                                    help="Gain sets the optimiser tries (each scored on "
                                    "the cost config's runs)."),
         seed: int = typer.Option(0, "--seed", min=0,
                                  help="Seeds the optimiser and the trials."),
         params: Path | None = typer.Option(None, "--params", help="params.json from "
                                            "ballbot identify: tune against that plant."),
         cost: Path | None = typer.Option(None, "--cost", help="TOML of the cost weights "
                                          "and trials (lean, lean_rate, torque, "
                                          "push_recovery, fall, runs, duration, pushes, "
                                          "push_force, initial_lean_deg)."),
         pushes: bool = typer.Option(False, "--pushes", help="A push in every trial (tunes "
                                     "the station keeping too)."),
         write_profile: bool = typer.Option(False, "--write-profile", help="Also write "
                                            "PROFILE_tuned.toml with the tuned gains."),
         ask: bool = typer.Option(False, "--ask", help="Real robot: suggest the next gains "
                                  "to try (next.json) from the optimiser's state in --out."),
         tell: list[Path] | None = typer.Option(None, "--tell", help="Real robot: the logs "
                                                "of the suggested gains' trial(s); their "
                                                "cost goes back to the optimiser."),
         overwrite: bool = overwrite_option()) -> None:
    """Tune a controller's gains by Bayesian optimisation (a Gaussian process with a
    Matérn kernel, expected improvement, bounds that widen when the optimum sits on one).

    Against the simulator, each of --trials gain sets is scored on short noisy
    balancing trials (with --pushes, pushed) in one batch simulation; the best and the
    profile's gains are scored again on held-out seeds. With --ask / --tell the same
    optimiser tunes a real robot: --ask suggests gains, you run a trial, --tell LOG
    gives its cost back."""
    from ..tuning import CostConfig

    prof = profiles.load(robot)
    cfg = CostConfig.load(cost)
    if pushes:
        from dataclasses import replace

        cfg = replace(cfg, pushes=True)
    if ask and tell:
        raise ConfigError("options --ask and --tell: give one (ask for gains, then tell "
                          "the trial's logs)")
    with options_named({"controller": "--controller", "evaluations": "--trials",
                         "seed": "--seed"}):
        if ask or tell:
            _ask_tell(prof, out, controller, seed, cfg, ask, list(tell or []), overwrite)
            return
        _simulated(prof, out, controller, trials, seed, params, cfg, write_profile, overwrite)


def _simulated(prof: Any, out: Path, controller: str, trials: int, seed: int,
               params: Path | None, cfg: Any, write_profile: bool, overwrite: bool) -> None:
    from dataclasses import asdict, replace

    from ..model import PlanarParams
    from ..tuning import tune
    from ..tuning.report import write_files

    with staged_outputs("tune", folder=out, inputs=input_paths(prof, params),
                        overwrite=overwrite) as stage:
        plant = None
        if params is not None:
            from ..identify import IdentificationResult

            par = IdentificationResult.load(params)
            plant = replace(PlanarParams.from_profile(prof), **plant_of(par, params))

        def say(k: int, n: int, best: float) -> None:
            print(f"evaluation {k}/{n}: best cost {best:.5g}", file=sys.stderr)

        t = tune(prof, controller, trials, cfg, seed, plant, progress=say)
        files = write_files(t, stage.dir, manifest(
            "tune", [input_entry(params)] if params else [], prof,
            {"controller": controller, "trials": trials, "seed": seed,
             "cost": asdict(cfg), "write_profile": write_profile}),
            f"{prof.name}_tuned.toml" if write_profile else None)
    d = t.to_dict()
    typer.echo(f"tune: wrote {', '.join(files)} in {out}")
    typer.echo(f"  held-out cost {d['best']['cost']:.5g} (profile's gains "
               f"{d['baseline']['cost']:.5g}: {100 * d['improvement']:.1f} % lower): "
               + ", ".join(f"{k} = {v:.4g}" for k, v in d["best"]["gains"].items()))


def _ask_tell(prof: Any, out: Path, controller: str, seed: int, cfg: Any, ask: bool,
              logs: list[Path], overwrite: bool) -> None:
    from ..io import read_log
    from ..io.writers.canonical import write_json
    from ..tuning import BayesOpt, log_cost, search_space
    from ..tuning.report import load_state, state_dict

    state_path = out / "state.json"
    if state_path.exists():
        opt, pending = load_state(state_path, prof.name, controller)
    else:
        if logs:
            raise InputError(f"{state_path}: no tuning state yet: run --ask first")
        names, base, lo, hi = search_space(prof, controller, cfg)
        opt, pending = BayesOpt(names, lo, hi, seed=seed, start=base), None
    with staged_outputs("tune", folder=out, inputs=input_paths(prof, logs),
                        overwrite=True if state_path.exists() else overwrite) as stage:
        if logs:
            if pending is None:
                raise InputError(f"{state_path}: no suggested gains are waiting for a trial "
                                 "(run --ask first)")
            costs = [log_cost(read_log(p, prof), cfg) for p in logs]
            opt.tell(pending, float(sum(costs) / len(costs)))
            pending = None
            msg = f"told cost {sum(costs) / len(costs):.5g} of {len(logs)} log(s)"
        else:
            pending = opt.ask()
            msg = "next gains: " + ", ".join(f"{k} = {v:.5g}" for k, v in pending.items())
        write_json(stage.dir / "state.json",
                   state_dict(prof.name, controller, cfg, opt, pending))
        files = ["state.json"]
        if pending is not None:
            write_json(stage.dir / "next.json", {"gains": pending,
                                                 "evaluation": len(opt.history) + 1})
            files.append("next.json")
        if opt.history:
            best = opt.best()
            first = opt.history[0]
            write_json(stage.dir / "tuning.json", {
                "schema": "ballbot.tuning/1", "robot": prof.name, "controller": controller,
                "plant": "real trials", "best": {"gains": best["params"],
                                                 "cost": best["cost"]},
                "baseline": {"gains": first["params"], "cost": first["cost"]},
                "history": opt.history})
            files.append("tuning.json")
        write_json(stage.dir / "manifest.json", {
            **manifest("tune", [input_entry(p) for p in logs], prof,
                       {"controller": controller, "ask": ask, "tell": [str(p) for p in logs]}),
            "outputs": [*files, "manifest.json"]})
    typer.echo(f"tune: {msg} ({len(opt.history)} evaluations so far; state in {out})")


def register(root: typer.Typer) -> None:
    root.command(epilog="Examples:\n\n  ballbot tune --robot simbot --controller pid --trials "
                 "30 --out tuning/pid\n\n  ballbot tune --robot simbot --params params.json "
                 "--pushes --out tuning/lab --write-profile\n\n  ballbot tune --robot my_bot "
                 "--ask --out tuning/real   (then run the trial)\n\n  ballbot tune --robot "
                 "my_bot --tell trial1.bag --out tuning/real")(tune)
