"""The ``calibrate`` command line. Argument parsing only: each subcommand calls the library.

Exit codes: 0 success, 2 bad input (unknown condition or key, bad value, bad file), 1 solver failure
or a periodic solution that did not converge. Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from collections.abc import Sequence

from checkvalve import __version__
from checkvalve.errors import CheckvalveError, ParameterError

__all__ = ["main"]

log = logging.getLogger("checkvalve")

_MAX_REVOLUTIONS = 1_000  # about 1e6 samples at 10 kHz
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2, like the library's input errors."""

    def error(self, message):  # pragma: no cover - exercised through main()
        self.exit(2, f"{self.prog}: error: {message}\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="calibrate", description="Identify, calibrate and simulate a piston pump and its disc check valves."
    )
    parser.add_argument("--version", action="version", version=f"checkvalve {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def parameter_options(p):
        p.add_argument(
            "--params",
            action="append",
            default=[],
            metavar="OVERLAY.toml",
            help="parameter overlay (repeatable, applied in order)",
        )
        p.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="KEY=VALUE",
            help="replace one value: a parameter (valve.delivery.k_seat=2e6, SI unless a unit is given: "
            "'valve.delivery.x_stop=1.0 mm'), a condition field (condition.speed=600 rpm) or a solver "
            "setting (solver.reltol=1e-9)",
        )

    sim = sub.add_parser(
        "simulate", help="the pump at cyclic steady state: delivery, valve timing, backflow, force budget"
    )
    sim.add_argument(
        "--condition",
        action="append",
        metavar="NAME",
        help="operating condition (repeatable, or 'all'; default baseline); see 'calibrate conditions'",
    )
    parameter_options(sim)
    sim.add_argument("--revolutions", type=int, default=1, metavar="N", help="revolutions written to --out (default 1)")
    sim.add_argument(
        "--from-rest",
        action="store_true",
        help="write a start-up transient from rest to --out instead of the periodic state",
    )
    sim.add_argument("--out", metavar="TRACES.h5", help="write traces (HDF5, 10 kHz) of the condition")
    sim.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    sim.add_argument(
        "--json", action="store_true", help="print the metrics as JSON (one object; keyed by condition if several)"
    )

    cd = sub.add_parser("cd", help="fit the discharge-coefficient correlation (Eq. 27) to flow-bench runs")
    cd.add_argument("csv", metavar="FILE.csv", help="flow-bench data: opening, flow_rate, pressure_drop with units")
    cd.add_argument("--out", metavar="DIR", help="output folder (default reports/cd/<file stem>/)")
    parameter_options(cd)
    cd.add_argument(
        "--columns", metavar="NAME=COLUMN,...", help="read other column names, e.g. flow_rate=Q,pressure_drop=dP"
    )
    cd.add_argument("--loss", choices=("linear", "soft_l1", "huber"), default="linear", help="robust loss for outliers")
    cd.add_argument("--starts", type=int, default=8, metavar="N", help="multi-start: starting points (default 8)")
    cd.add_argument("--drop-invalid", action="store_true", help="skip rows with non-finite or non-positive values")
    cd.add_argument("--absolute-sigma", action="store_true", help="take the uncertainties as absolute (no rescaling)")
    cd.add_argument("--force", action="store_true", help="overwrite existing result files")
    cd.add_argument("--json", action="store_true", help="print cd_fit.json instead of the table")

    def mc_options(p):
        p.add_argument("--trials", type=int, metavar="N", help="Monte Carlo trials (default: adaptive, JCGM 101 7.9)")
        p.add_argument("--seed", type=int, default=0, metavar="S", help="Monte Carlo seed (default 0)")
        p.add_argument("--force", action="store_true", help="overwrite existing result files")
        p.add_argument("--json", action="store_true", help="print the result JSON instead of the table")

    ri = sub.add_parser("refractive", help="refractive indices (Eq. 30) with Eq. 31, GUM and Monte Carlo uncertainties")
    ri.add_argument("toml", metavar="FILE.toml", help="the experiment: [sensor] and [materials.NAME] (paper Table 2)")
    ri.add_argument("--out", metavar="DIR", help="output folder (default reports/refractive/<file stem>/)")
    mc_options(ri)

    lts = sub.add_parser("lts", help="LTS actual scale factors (Eqs. 32-41) with their uncertainties")
    lts.add_argument("toml", metavar="FILE.toml", help="the geometry: [sensor], [indices], [manifolds.NAME] (Table 4)")
    lts.add_argument(
        "--indices", metavar="refractive.json", help="take n_oil and n_pmma from a calibrate refractive result"
    )
    lts.add_argument("--convert", metavar="TRACES.h5", help="turn a trace file's LTS voltages into positions")
    lts.add_argument("--out", metavar="DIR", help="output folder (default reports/lts/<file stem>/)")
    mc_options(lts)

    ct = sub.add_parser("contact", help="seat and stop stiffness and damping from valve-position traces")
    ct.add_argument("traces", nargs="+", metavar="TRACES.h5", help="trace files (fitted jointly)")
    ct.add_argument("--valve", required=True, choices=("inlet", "delivery"))
    ct.add_argument(
        "--free",
        metavar="NAME,...",
        help="free parameters (default k_seat,c_seat,k_stop,c_stop; also x_preload, mass, offset, delay)",
    )
    parameter_options(ct)
    ct.add_argument(
        "--lts", metavar="FILE", help="convert LTS voltages exactly: a calibrate lts result (lts.json) or geometry TOML"
    )
    ct.add_argument("--scale-factor", type=float, metavar="MM_PER_V", help="convert LTS voltages linearly (Eq. 41)")
    ct.add_argument(
        "--revolutions", metavar="LIST", help="complete revolutions to use, 0-based, e.g. 0,1 or 0-2 (default all)"
    )
    ct.add_argument("--phase-average", action="store_true", help="average the revolutions at equal crank angle first")
    ct.add_argument(
        "--phases", choices=("firm", "position", "all"), default="firm", help="which samples are fitted (default firm)"
    )
    ct.add_argument("--no-profiles", action="store_true", help="skip the profile likelihoods")
    ct.add_argument("--out", metavar="DIR", help="output folder (default reports/contact/<valve>/)")
    ct.add_argument("--force", action="store_true", help="overwrite existing result files")
    ct.add_argument("--json", action="store_true", help="print contact_fit.json instead of the table")

    par = sub.add_parser("params", help="print the resolved parameter set (Table 1 plus overlays) as TOML")
    parameter_options(par)

    sub.add_parser("conditions", help="list the operating conditions")

    def workflow_options(p):
        p.add_argument("--out", default="reports", metavar="DIR", help="where results go (default reports/)")
        p.add_argument(
            "--samples", type=int, metavar="N", help="Monte Carlo samples per condition (default: the pump recipe's)"
        )
        p.add_argument(
            "--scheduler",
            metavar="ADDRESS",
            help="run the Monte Carlo solves on a Dask cluster (tcp://HOST:PORT) instead of local processes",
        )
        p.add_argument("--workers", type=int, metavar="N", help="local processes (default: one per core)")
        p.add_argument("--force", action="store_true", help="ignore the cache: run every recipe again")

    run = sub.add_parser(
        "run", help="run one calibration recipe (and the recipes it needs, from the cache where unchanged)"
    )
    run.add_argument("recipe", metavar="RECIPE.toml", help="e.g. calibration/cd.toml")
    workflow_options(run)
    rep = sub.add_parser(
        "report",
        help="run every recipe in dependency order and write the uncertainty report (index.html, results.json)",
    )
    rep.add_argument("--recipes", default="calibration", metavar="DIR", help="recipe folder (default calibration/)")
    workflow_options(rep)
    return parser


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


def _cmd_simulate(args) -> int:
    from checkvalve.io.traces import write_traces
    from checkvalve.parameters import condition_names, load_condition, load_parameters
    from checkvalve.simulation import PumpSimulator, SolverSettings, apply_solver_settings, rest_state

    names = args.condition or ["baseline"]
    if "all" in names:
        names = condition_names()
    if args.out and len(names) != 1:
        raise ParameterError("--out writes one condition's traces: give a single --condition")
    if not 1 <= args.revolutions <= _MAX_REVOLUTIONS:
        raise ParameterError(f"--revolutions must be between 1 and {_MAX_REVOLUTIONS}, not {args.revolutions}")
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
        print(json.dumps(payload, indent=2))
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

    param_sets, condition_sets, solver_sets = _split_sets(args.set)
    if condition_sets or solver_sets:
        raise ParameterError("calibrate cd takes parameter keys only (no condition.* or solver.*)")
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
        force=args.force,
    )
    for problem in run.result.data.dropped:
        _warn(f"{args.csv}: dropped {problem}")
    if args.json:
        print(json.dumps(run.result.to_dict(), indent=2))
    else:
        print(run.result.summary())
    print(f"wrote {', '.join(str(f) for f in run.files)}", file=sys.stderr)
    if not run.result.fit.success:
        print(f"calibrate: error: the Cd fit did not converge ({run.result.fit.message})", file=sys.stderr)
        return 1
    return 0


def _check_trials(args) -> None:
    if args.trials is not None and args.trials < 2:
        raise ParameterError(f"--trials must be at least 2, not {args.trials}")


def _cmd_refractive(args) -> int:
    from checkvalve.workflow.stages import calibrate_refractive

    _check_trials(args)
    run = calibrate_refractive(args.toml, args.out, args.trials, args.seed, args.force)
    if args.json:
        print(json.dumps(run.payload, indent=2))
    else:
        print(run.summary())
    print(f"wrote {', '.join(str(f) for f in run.files)}", file=sys.stderr)
    return 0


def _cmd_lts(args) -> int:
    from checkvalve.workflow.stages import calibrate_lts_geometry

    _check_trials(args)
    run = calibrate_lts_geometry(args.toml, args.out, args.indices, args.trials, args.seed, args.convert, args.force)
    if args.json:
        print(json.dumps(run.payload, indent=2))
    else:
        print(run.summary())
    print(f"wrote {', '.join(str(f) for f in run.files)}", file=sys.stderr)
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

    param_sets, condition_sets, solver_sets = _split_sets(args.set)
    if condition_sets or solver_sets:
        raise ParameterError("calibrate contact takes parameter keys only (no condition.* or solver.*)")
    if args.scale_factor is not None and not args.scale_factor > 0:
        raise ParameterError(f"--scale-factor must be positive, not {args.scale_factor}")
    settings = ContactSettings(
        revolutions=_revolution_list(args.revolutions), phase_average=args.phase_average, phases=args.phases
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
    fit = run.result
    if args.json:
        print(json.dumps(fit.to_dict(), indent=2))
    else:
        print(fit.summary())
    print(f"wrote {', '.join(str(f) for f in run.files)}", file=sys.stderr)
    return 0


def _cmd_params(args) -> int:
    from checkvalve.parameters import load_parameters, to_toml

    param_sets, condition_sets, solver_sets = _split_sets(args.set)
    if condition_sets or solver_sets:
        raise ParameterError("calibrate params takes parameter keys only (no condition.* or solver.*)")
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
        where = "cached" if st.cached else f"{st.wall_time_s:.1f} s"
        print(f"  {st.name:18s} {st.kind:11s} {st.status:8s} ({where}){'  ' + st.message if st.message else ''}")


def _cmd_run(args) -> int:
    from pathlib import Path

    from checkvalve.workflow import load_recipes, run_recipes

    path = Path(args.recipe)
    if not path.is_file():
        raise ParameterError(f"{path}: no such recipe")
    ctx = _workflow_context(args)
    recipes = load_recipes(path.parent)
    stages = run_recipes(recipes, [path.stem], ctx, strict_upstream=True)
    _print_stages(stages)
    target = stages[path.stem]
    print(f"results in {target.out_dir}", file=sys.stderr)
    return 0 if target.ok else 1


def _cmd_report(args) -> int:
    import time
    from pathlib import Path

    from checkvalve.report.content import write_report
    from checkvalve.workflow import load_recipes, run_recipes

    t0 = time.perf_counter()
    ctx = _workflow_context(args)
    recipes = load_recipes(args.recipes)
    stages = run_recipes(recipes, None, ctx)
    files = write_report(stages, Path(args.recipes), ctx.out_root, " ".join(["calibrate", *sys.argv[1:]]))
    _print_stages(stages)
    bad = [s.name for s in stages.values() if not s.ok]
    print(f"wrote {', '.join(str(f) for f in files)} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    if bad:
        print(f"calibrate: error: not every recipe succeeded: {', '.join(bad)} (see the report)", file=sys.stderr)
        return 1
    return 0


_COMMANDS = {
    "simulate": _cmd_simulate,
    "cd": _cmd_cd,
    "refractive": _cmd_refractive,
    "lts": _cmd_lts,
    "contact": _cmd_contact,
    "params": _cmd_params,
    "conditions": _cmd_conditions,
    "run": _cmd_run,
    "report": _cmd_report,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``) and return the exit code."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help, --version or a usage error
        return int(exc.code or 0)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s", stream=sys.stderr
    )
    # one BLAS thread per process: the solvers' matrices are small, and BLAS threads only fight over
    # the two cores with the worker processes (the user's own setting wins)
    for var in _THREAD_VARIABLES:
        os.environ.setdefault(var, "1")
    try:
        return _COMMANDS[args.command](args)
    except CheckvalveError as exc:
        print(f"calibrate: error: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
