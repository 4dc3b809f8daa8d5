"""The ``calibrate`` subcommands: each checks its options, calls one library function and prints the result."""

from __future__ import annotations

import logging
import math
import sys
from collections.abc import Sequence

from checkvalve.cli.parser import MAX_REVOLUTIONS
from checkvalve.errors import ParameterError
from checkvalve.io.output import check_output_file
from checkvalve.schemas import dumps

__all__ = ["COMMANDS"]

log = logging.getLogger("checkvalve")


def _warn(message: str) -> None:
    print(f"calibrate: warning: {message}", file=sys.stderr)


def _split_sets(sets: Sequence[str]) -> tuple[list[str], list[str], dict[str, str]]:
    """Route ``--set`` assignments to the parameter set, the condition or the solver settings."""
    params, condition, solver = [], [], {}
    for text in sets:
        key = text.partition("=")[0].strip()
        if key.startswith("condition."):
            condition.append(text)
        elif key.startswith("solver."):
            if "=" not in text:
                raise ParameterError(f"--set {text!r}: expected KEY=VALUE")
            solver[key.removeprefix("solver.")] = text.partition("=")[2].strip()
        else:
            params.append(text)
    return params, condition, solver


def _parameter_sets(args, command: str) -> list[str]:
    """The ``--set`` assignments of a subcommand that takes parameter keys only (``calibrate <command>``)."""
    param_sets, condition_sets, solver_sets = _split_sets(args.set)
    if condition_sets or solver_sets:
        raise ParameterError(f"calibrate {command} takes parameter keys only (no condition.* or solver.*)")
    return param_sets


def _print_result(args, result, files) -> None:
    """``result`` as JSON (``--json``) or as its table on stdout, and the files written on stderr."""
    print(result.to_json() if args.json else result.summary())
    print(f"wrote {', '.join(str(f) for f in files)}", file=sys.stderr)


def _cmd_simulate(args) -> int:
    from checkvalve.io.traces import write_traces
    from checkvalve.parameters import condition_names, load_condition, load_parameters
    from checkvalve.simulation import PumpSimulator, SolverSettings, apply_solver_settings, rest_state

    names = args.condition or ["baseline"]
    if "all" in names:
        names = condition_names()
    if args.out and len(names) != 1:
        raise ParameterError("--out writes one condition's traces: give a single --condition")
    if not 1 <= args.revolutions <= MAX_REVOLUTIONS:
        raise ParameterError(f"--revolutions must be between 1 and {MAX_REVOLUTIONS}, not {args.revolutions}")
    if args.out:
        check_output_file(args.out, overwrite=args.force)
    param_sets, condition_sets, solver_sets = _split_sets(args.set)
    pset = load_parameters(overlays=args.params, sets=param_sets)
    settings = apply_solver_settings(SolverSettings(), solver_sets)
    conditions = [load_condition(n, condition_sets) for n in names]  # all checked before any work

    sim = PumpSimulator(pset, settings)
    results = []
    for cond in conditions:
        log.info("solving the cyclic steady state of %s", cond.name)
        results.append(sim.steady_state(cond, progress=lambda k, r: log.info("  revolution %d: residual %.2e", k, r)))
    for r in results:
        for w in r.warnings:
            _warn(f"{r.condition.name}: {w}")
    converged = all(r.periodic.converged for r in results)
    if args.json:
        payload = (
            results[0].to_dict()
            if len(results) == 1
            else {"conditions": {r.condition.name: r.to_dict() for r in results}}
        )
        print(dumps(payload))
    else:
        print("\n\n".join(r.summary() for r in results))
    if not converged:
        print("calibrate: error: the cyclic steady state did not converge (see the warning above)", file=sys.stderr)
        return 1
    if args.out:
        res = results[0]
        if args.from_rest:
            z0 = rest_state(pset)
            log.info("integrating %d revolutions from rest", args.revolutions)
        else:
            z0 = res.periodic.z0
        traces = sim.traces(
            res.condition,
            z0,
            args.revolutions,
            vo_area=res.periodic.vo_area,
            progress=lambda k, n: log.info("  traces: revolution %d of %d", k, n),
        )
        path = write_traces(args.out, traces, overwrite=args.force)
        print(
            f"wrote {path} ({len(traces)} samples, {args.revolutions} revolution(s), "
            f"{'from rest' if args.from_rest else 'periodic'})",
            file=sys.stderr,
        )
    return 0


def _cmd_cd(args) -> int:
    from checkvalve.workflow.stages import calibrate_cd

    param_sets = _parameter_sets(args, "cd")
    if args.starts < 1:
        raise ParameterError(f"--starts must be at least 1, not {args.starts}")
    run = calibrate_cd(
        args.csv,
        args.out,
        overlays=args.params,
        sets=param_sets,
        columns=args.columns,
        loss=args.loss,
        starts=args.starts,
        drop_invalid=args.drop_invalid,
        absolute_sigma=args.absolute_sigma,
        sheet=args.sheet,
        drop_duplicates=args.drop_duplicates,
        force=args.force,
    )
    for problem in run.result.data.dropped:
        _warn(f"{args.csv}: dropped {problem}")
    _print_result(args, run.result, run.files)
    if not run.result.fit.success:
        print(f"calibrate: error: the Cd fit failed ({run.result.fit.message})", file=sys.stderr)
        return 1
    return 0


def _check_trials(args) -> None:
    if args.trials is not None and args.trials < 2:
        raise ParameterError(f"--trials must be at least 2, not {args.trials}")


def _cmd_refractive(args) -> int:
    from checkvalve.workflow.optics_stages import calibrate_refractive

    _check_trials(args)
    run = calibrate_refractive(args.toml, args.out, args.trials, args.seed, args.force)
    _print_result(args, run.payload, run.files)
    return 0


def _cmd_lts(args) -> int:
    from checkvalve.workflow.optics_stages import calibrate_lts_geometry

    _check_trials(args)
    run = calibrate_lts_geometry(args.toml, args.out, args.indices, args.trials, args.seed, args.convert, args.force)
    _print_result(args, run.payload, run.files)
    return 0


def _revolution_list(text: str | None) -> tuple[int, ...] | None:
    if not text:
        return None
    out = []
    try:
        for part in text.split(","):
            a, sep, b = part.partition("-")
            out += list(range(int(a), int(b) + 1)) if sep else [int(a)]
    except ValueError:
        raise ParameterError(f"--revolutions {text!r}: expected indices like 0,1 or 0-2") from None
    return tuple(out)


def _cmd_contact(args) -> int:
    from checkvalve.estimation.contact import ContactSettings
    from checkvalve.workflow.stages import calibrate_contact

    param_sets = _parameter_sets(args, "contact")
    if args.scale_factor is not None and not args.scale_factor > 0:
        raise ParameterError(f"--scale-factor must be positive, not {args.scale_factor}")
    if not (args.seating_sigma >= 0 and math.isfinite(args.seating_sigma)):
        raise ParameterError(f"--seating-sigma must be zero or positive [um], not {args.seating_sigma}")
    settings = ContactSettings(
        seating_sigma=args.seating_sigma * 1e-6,
        seating_estimate=not args.assume_seating,
        revolutions=_revolution_list(args.revolutions),
        phase_average=args.phase_average,
        phases=args.phases,
        mask_invalid=args.mask_invalid,
        reject_outliers=not args.keep_outliers,
    )
    free = [f.strip() for f in args.free.split(",")] if args.free else None
    run = calibrate_contact(
        args.traces,
        args.valve,
        free,
        overlays=args.params,
        sets=param_sets,
        out_dir=args.out,
        lts=args.lts,
        scale_factor=args.scale_factor * 1e-3 if args.scale_factor else None,
        settings=settings,
        profiles=not args.no_profiles,
        force=args.force,
        progress=lambda m: print(f"  {m}", file=sys.stderr),
    )
    _print_result(args, run.result, run.files)
    return 0


def _cmd_import(args) -> int:
    from checkvalve.io.rig import import_recording

    summary = import_recording(args.file, args.map, args.out, overwrite=args.force)
    print(summary.summary())
    print(f"wrote {summary.output}", file=sys.stderr)
    return 0


def _cmd_design(args) -> int:
    from checkvalve.workflow.design_stages import plan_cd, plan_contact

    param_sets = _parameter_sets(args, f"design {args.design}")
    if args.design == "cd":
        run = plan_cd(
            args.bench,
            args.out,
            fit=args.fit,
            overlays=args.params,
            sets=param_sets,
            points=args.points,
            criterion=args.criterion,
            re_range=args.re_range,
            openings=args.openings,
            flow_max=args.flow_max,
            flow_min=args.flow_min,
            conditions=args.condition,
            force=args.force,
        )
    else:
        run = plan_contact(
            args.valve,
            args.out,
            fit=args.fit,
            candidates=args.candidates,
            revolutions=args.revolutions,
            free=[f.strip() for f in args.free.split(",")] if args.free else None,
            target=args.target,
            plausible_only=not args.all_candidates,
            overlays=args.params,
            sets=param_sets,
            force=args.force,
            progress=lambda m: print(f"  {m}", file=sys.stderr),
        )
    _print_result(args, run.result, run.files)
    return 0


def _cmd_params(args) -> int:
    from checkvalve.parameters import load_parameters, to_toml

    param_sets = _parameter_sets(args, "params")
    print(to_toml(load_parameters(overlays=args.params, sets=param_sets)), end="")
    return 0


def _cmd_conditions(args) -> int:
    from checkvalve.parameters import condition_names, load_condition

    for name in condition_names():
        c = load_condition(name)
        target = (
            f"mean load pressure {c.load_pressure_mean / 1e6:.4g} MPa"
            if c.load_pressure_mean is not None
            else f"(Cd A)_vo {c.vo_area:.4g} m^2"
        )
        print(
            f"{name:15s} {c.speed_rpm:7.1f} rpm, P_charge {c.charge_pressure / 1e6:.3g} MPa, {target}"
            f"  ({c.description})"
        )
    return 0


def _workflow_context(args):
    from pathlib import Path

    from checkvalve.workflow import RunContext, print_progress

    if args.samples is not None and args.samples < 2:
        raise ParameterError(f"--samples must be at least 2, not {args.samples}")
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be at least 1, not {args.workers}")
    if args.scheduler:
        from checkvalve.workflow.executors import check_scheduler

        check_scheduler(args.scheduler)  # a wrong address fails before the calibrations run
    return RunContext(
        out_root=Path(args.out),
        samples=args.samples,
        scheduler=args.scheduler,
        workers=args.workers,
        force=args.force,
        progress=print_progress,
    )


def _print_stages(stages) -> None:
    for st in stages.values():
        print(st.summary())


def _cmd_run(args) -> int:
    from dataclasses import replace
    from pathlib import Path

    from checkvalve.io.lock import folder_lock
    from checkvalve.workflow import load_recipes, run_recipes

    path = Path(args.recipe)
    if not path.is_file():
        raise ParameterError(f"{path}: no such recipe")
    ctx = replace(_workflow_context(args), command="calibrate run")
    recipes = load_recipes(path.parent)
    with folder_lock(ctx.out_root, wait=not args.no_wait, say=ctx.say):
        stages = run_recipes(recipes, [path.stem], ctx, strict_upstream=True)
    _print_stages(stages)
    target = stages[path.stem]
    print(f"results in {target.out_dir}", file=sys.stderr)
    return 0 if target.ok else 1


def _cmd_report(args) -> int:
    import time
    from dataclasses import replace
    from pathlib import Path

    from checkvalve.io.lock import folder_lock
    from checkvalve.io.ownership import claim_files
    from checkvalve.report.content import REPORT_FILES, write_report
    from checkvalve.workflow import load_recipes, run_recipes

    t0 = time.perf_counter()
    ctx = replace(_workflow_context(args), command="calibrate report")
    recipes = load_recipes(args.recipes)
    with folder_lock(ctx.out_root, wait=not args.no_wait, say=ctx.say):
        claim_files(ctx.out_root, REPORT_FILES, ctx.command, force=args.force)
        stages = run_recipes(recipes, None, ctx)
        files = write_report(stages, Path(args.recipes), ctx.out_root, " ".join(["calibrate", *args.argv]))
    _print_stages(stages)
    bad = [s.name for s in stages.values() if not s.ok]
    print(f"wrote {', '.join(str(f) for f in files)} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    if bad:
        print(f"calibrate: error: not every recipe succeeded: {', '.join(bad)} (see the report)", file=sys.stderr)
        return 1
    return 0


#: subcommand name -> its handler, ``handler(args: argparse.Namespace) -> int`` (the exit code)
COMMANDS = {
    "simulate": _cmd_simulate,
    "cd": _cmd_cd,
    "refractive": _cmd_refractive,
    "lts": _cmd_lts,
    "contact": _cmd_contact,
    "import": _cmd_import,
    "design": _cmd_design,
    "params": _cmd_params,
    "conditions": _cmd_conditions,
    "run": _cmd_run,
    "report": _cmd_report,
}
