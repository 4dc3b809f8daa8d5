"""The ``calibrate`` argument parser: every subcommand, its options and their help."""

from __future__ import annotations

import argparse

from checkvalve import __version__
from checkvalve.choices import LOSSES, PHASES, VALVES

__all__ = ["build_parser", "MAX_REVOLUTIONS"]

MAX_REVOLUTIONS = 1_000  # about 1e6 samples at 10 kHz


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2, like the library's input errors."""

    def error(self, message):  # pragma: no cover - exercised through main()
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``calibrate`` parser: global ``--version`` / ``--verbose`` and one subparser per subcommand.

    Returns
    -------
    argparse.ArgumentParser
        A parser whose usage errors print one line and exit with code 2; the parsed namespace's
        ``command`` names the subcommand (a key of :data:`checkvalve.cli.commands.COMMANDS`) and the
        other attributes are its options.
    """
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

    def out_folder_option(p, default):
        p.add_argument("--out", metavar="DIR", help=f"output folder (default {default})")

    def result_options(p, json_output):
        p.add_argument("--force", action="store_true", help="overwrite existing result files")
        p.add_argument("--json", action="store_true", help=f"print {json_output} instead of the table")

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
    out_folder_option(cd, "reports/cd/<file stem>/")
    parameter_options(cd)
    cd.add_argument(
        "--columns",
        metavar="NAME=COLUMN,...",
        help="read other column names (without their unit), e.g. opening=Öffnung,flow_rate=Q,pressure_drop=dP",
    )
    cd.add_argument("--loss", choices=LOSSES, default="linear", help="robust loss for outliers")
    cd.add_argument("--starts", type=int, default=8, metavar="N", help="multi-start: starting points (default 8)")
    cd.add_argument("--drop-invalid", action="store_true", help="skip rows with non-finite or non-positive values")
    cd.add_argument(
        "--sheet", metavar="NAME", help="the sheet of an .xlsx / .ods workbook (default: the first with the columns)"
    )
    cd.add_argument(
        "--drop-duplicates", action="store_true", help="fit a repeated row once (it is reported either way)"
    )
    cd.add_argument("--absolute-sigma", action="store_true", help="take the uncertainties as absolute (no rescaling)")
    result_options(cd, "cd_fit.json")

    def mc_options(p):
        p.add_argument("--trials", type=int, metavar="N", help="Monte Carlo trials (default: adaptive, JCGM 101 7.9)")
        p.add_argument("--seed", type=int, default=0, metavar="S", help="Monte Carlo seed (default 0)")
        result_options(p, "the result JSON")

    ri = sub.add_parser("refractive", help="refractive indices (Eq. 30) with Eq. 31, GUM and Monte Carlo uncertainties")
    ri.add_argument("toml", metavar="FILE.toml", help="the experiment: [sensor] and [materials.NAME] (paper Table 2)")
    out_folder_option(ri, "reports/refractive/<file stem>/")
    mc_options(ri)

    lts = sub.add_parser("lts", help="LTS actual scale factors (Eqs. 32-41) with their uncertainties")
    lts.add_argument("toml", metavar="FILE.toml", help="the geometry: [sensor], [indices], [manifolds.NAME] (Table 4)")
    lts.add_argument(
        "--indices", metavar="refractive.json", help="take n_oil and n_pmma from a calibrate refractive result"
    )
    lts.add_argument("--convert", metavar="TRACES.h5", help="turn a trace file's LTS voltages into positions")
    out_folder_option(lts, "reports/lts/<file stem>/")
    mc_options(lts)

    ct = sub.add_parser("contact", help="seat and stop stiffness and damping from valve-position traces")
    ct.add_argument("traces", nargs="+", metavar="TRACES.h5", help="trace files (fitted jointly)")
    ct.add_argument("--valve", required=True, choices=VALVES)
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
    ct.add_argument("--phases", choices=PHASES, default="firm", help="which samples are fitted (default firm)")
    ct.add_argument("--no-profiles", action="store_true", help="skip the profile likelihoods")
    ct.add_argument(
        "--seating-sigma",
        type=float,
        default=2.0,
        metavar="UM",
        help="seating repeatability assumed where the windows cannot measure it (one window of a contact), "
        "sd [um] (default 2; 0: no seating term)",
    )
    ct.add_argument(
        "--assume-seating",
        action="store_true",
        help="use --seating-sigma in every window instead of estimating it from the windows' scatter",
    )
    ct.add_argument(
        "--mask-invalid",
        action="store_true",
        help="leave invalid samples (NaN: dropouts, saturation, DAQ gaps) and positions beyond the valve's travel "
        "out of the fit (a window ends at them); without it they are an error",
    )
    ct.add_argument(
        "--keep-outliers", action="store_true", help="keep isolated spikes of the pressures and positions in the fit"
    )
    out_folder_option(ct, "reports/contact/<valve>/")
    result_options(ct, "contact_fit.json")

    imp = sub.add_parser(
        "import",
        help="a rig recording (TDMS, MDF4, MAT, CSV) to a trace file through a channel map",
        description="Read FILE (.tdms, .mf4/.mdf, .mat, .csv/.txt) through the channel map MAP.toml (sources, "
        "gains, offsets, units, delays, saturation ranges) and write the trace format (datasets/README.md); "
        "invalid samples become NaN. The map format is in datasets/README.md.",
    )
    imp.add_argument("file", metavar="FILE", help="the recording")
    imp.add_argument("--map", required=True, metavar="MAP.toml", help="the channel map")
    imp.add_argument("--out", required=True, metavar="TRACE.h5", help="the trace file to write")
    imp.add_argument("--force", action="store_true", help="replace an existing output file")

    des = sub.add_parser(
        "design",
        help="what to measure next: optimal experiments for the Cd correlation or the contact fit (cvxpy)",
    )
    design = des.add_subparsers(dest="design", required=True, parser_class=_Parser)
    dcd = design.add_parser(
        "cd",
        help="flow-bench runs that best determine Cd over the Reynolds range the pump visits",
        description="Candidates are (opening, flow) pairs within the bench's limits; each run's Fisher "
        "information comes from Eq. 27 at the current estimate and the bench's noise model. Writes cd_design.json, "
        "plan.csv (the runs to make, in order) and design_cd.png.",
    )
    dcd.add_argument("bench", nargs="?", metavar="BENCH.csv", help="the current flow-bench table (its limits, noise)")
    dcd.add_argument("--fit", metavar="cd_fit.json", help="the current estimate (default: fit BENCH.csv, or Eq. 28)")
    dcd.add_argument("--points", type=int, metavar="N", help="runs to plan (default: as many as the bench has)")
    dcd.add_argument(
        "--criterion",
        choices=("I", "D", "A"),
        default="I",
        help="I: mean variance of Cd over the pump's Reynolds range (default); D: log det; A: trace",
    )
    dcd.add_argument("--re-range", metavar="LO:HI", help="Reynolds range to predict (default: the pump's, simulated)")
    dcd.add_argument("--openings", metavar="LO:HI:N", help="candidate openings [mm] (default: the bench's, 8 levels)")
    dcd.add_argument(
        "--flow-max", type=float, metavar="Q", help="the largest flow the bench can run [L/min] (default: its data's)"
    )
    dcd.add_argument(
        "--flow-min", type=float, metavar="Q", help="the smallest flow the meter reads [L/min] (default: its data's)"
    )
    dcd.add_argument(
        "--condition",
        action="append",
        metavar="NAME",
        help="operating condition whose Reynolds range counts (repeatable; default all three)",
    )
    parameter_options(dcd)
    out_folder_option(dcd, "reports/design/cd/")
    result_options(dcd, "cd_design.json")
    dct = design.add_parser(
        "contact",
        help="rig conditions and revolutions that make the seat and stop parameters identifiable",
        description="Candidates are operating conditions (speed, load, charge pressure); each revolution's "
        "Fisher information comes from the contact fit's own transcription at the cyclic steady state of that "
        "condition. Writes contact_design.json.",
    )
    dct.add_argument("--valve", required=True, choices=VALVES)
    dct.add_argument("--fit", metavar="contact_fit.json", help="the current estimate (default: the parameter set)")
    dct.add_argument("--candidates", metavar="FILE.toml", help="a grid of conditions (default: around Table 5)")
    dct.add_argument("--revolutions", type=int, default=10, metavar="N", help="revolutions to plan (default 10)")
    dct.add_argument("--free", metavar="NAME,...", help="parameters to determine (default k_seat,c_seat,k_stop,c_stop)")
    dct.add_argument("--target", metavar="NAME", help="A-optimal for this parameter (default: D-optimal for all)")
    dct.add_argument(
        "--all-candidates",
        action="store_true",
        help="also plan conditions whose (Cd A)_vo is outside Table 1's plausible range (default: shown, not planned)",
    )
    parameter_options(dct)
    out_folder_option(dct, "reports/design/contact/<valve>/")
    result_options(dct, "contact_design.json")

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
        p.add_argument(
            "--force",
            action="store_true",
            help="ignore the cache: run every recipe again (and replace an index.html / results.json in --out that "
            "checkvalve did not write)",
        )
        p.add_argument(
            "--no-wait",
            action="store_true",
            help="if another run holds --out, stop at once (exit 2, naming its PID) instead of waiting for it",
        )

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
