"""Load and fit a 10^6-row flow-bench file, as ``calibrate cd`` does, against a 10^4-row file.

SYNTHETIC data (not measured): the generator of ``datasets/generate_cd_runs.py`` scaled up: four
openings (0.25, 0.5, 0.8, 1.2 mm), Re log-uniform from 3 to 70, the true Cd of Eq. 28, the pressure
drop from Eq. 25 with the curtain area, and the bench noise model (flow 0.5 % of reading + 0.005 L/min,
pressure drop 0.25 % of reading + 0.1 kPa, one standard deviation); temperature 40 degC +- 0.3.
Seed 20261214 (printed with the figures). Written to a temporary CSV in the shipped format.

Measured, each in a fresh child process so that its peak resident memory is its own (``ru_maxrss``
of the child): ``load_bench_data`` + ``fit_discharge_coefficient`` (8 starts, three weighting passes,
the opening test), for the large file and, in the same run, for the small one; the table gives wall
time, peak RSS and the cost per row, and the ratio of the per-row costs.

Run: ``python benchmarks/bench_cd_large.py [--rows 1000000] [--small-rows 10000] [--seed 20261214]``.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from checkvalve.estimation.cd import BenchUncertainty, eq28_coefficients
from checkvalve.parameters import load_parameters
from checkvalve.physics.orifice import reynolds_coefficient, wu_discharge_coefficient
from checkvalve.physics.valve import curtain_area

SEED = 20261214
OPENINGS_MM = (0.25, 0.5, 0.8, 1.2)
RE_RANGE = (3.0, 70.0)
HEADER = "run,opening [mm],flow_rate [L/min],pressure_drop [kPa],temperature [degC]"


def write_synthetic_bench(path: Path, rows: int, seed: int = SEED) -> None:
    """Write ``rows`` SYNTHETIC bench points (Eq. 28 with the bench noise) to ``path`` as CSV."""
    p = load_parameters()
    rho, mu, d_port = p.fluid.rho, p.fluid.mu, p.disc.d_port
    coef = eq28_coefficients()
    u = BenchUncertainty()
    rng = np.random.default_rng(seed)
    x_mm = np.asarray(OPENINGS_MM)[np.arange(rows) % len(OPENINGS_MM)]
    re = np.exp(rng.uniform(*np.log(RE_RANGE), rows))
    Q = re / reynolds_coefficient(rho, mu, d_port)
    dP = 0.5 * rho * (Q / (wu_discharge_coefficient(re, *coef) * curtain_area(x_mm * 1e-3, d_port))) ** 2
    Q_meas = Q + rng.normal(0.0, 1.0, rows) * u.flow(Q)
    dP_meas = dP + rng.normal(0.0, 1.0, rows) * u.pressure_drop(dP)
    T = 40.0 + rng.normal(0.0, 0.3, rows)
    table = np.column_stack([np.arange(rows), x_mm, Q_meas * 60_000, dP_meas / 1e3, T])
    comment = (
        f"# SYNTHETIC flow-bench runs (not measured), benchmarks/bench_cd_large.py, seed {seed}, {rows} rows\n"
        f"# true Cd = Eq. 28: Cd_inf {coef[0]}, A {coef[1]}, B {coef[2]}, C {coef[3]}"
    )
    np.savetxt(
        path,
        table,
        fmt=["r%d", "%.2f", "%.6f", "%.5f", "%.2f"],
        delimiter=",",
        header=comment + "\n" + HEADER,
        comments="",
    )


def _child(path: str) -> None:
    """The measured part (run in a child process): load and fit, print wall time and the result as JSON."""
    from checkvalve.estimation.cd import fit_discharge_coefficient, load_bench_data

    pset = load_parameters()
    t0 = time.perf_counter()
    data = load_bench_data(path)
    t1 = time.perf_counter()
    fit = fit_discharge_coefficient(data, pset, starts=8)
    t2 = time.perf_counter()
    out = {
        "load_s": t1 - t0,
        "fit_s": t2 - t1,
        "rows": len(data),
        "success": fit.fit.success,
        "coefficients": fit.coefficients.tolist(),
        "p_value": fit.opening_test.get("p_value"),
    }
    print(json.dumps(out))


def measure(path: Path) -> dict:
    """Run :func:`_child` on ``path`` in a fresh interpreter; its figures plus its peak RSS [MiB]."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, __file__, "--child", str(path)], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB on Linux; the largest child so far
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["process_s"] = wall
    out["peak_rss_mib"] = peak / 1024 if peak > before else float("nan")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000, help="rows of the large file")
    ap.add_argument("--small-rows", type=int, default=10_000, help="rows of the comparison file")
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child)
        return
    print(f"SYNTHETIC flow-bench data from Eq. 28 with the bench noise model, seed {args.seed}")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        # the small file first: ru_maxrss of the children is a running maximum
        for rows in sorted({args.small_rows, args.rows}):
            path = Path(tmp) / f"bench_{rows}.csv"
            t0 = time.perf_counter()
            write_synthetic_bench(path, rows, args.seed)
            size = path.stat().st_size / 2**20
            print(f"  wrote {rows} rows ({size:.1f} MiB) in {time.perf_counter() - t0:.1f} s")
            results[rows] = measure(path)
    print()
    print(
        f"{'rows':>9s}{'load [s]':>10s}{'fit [s]':>10s}{'process [s]':>13s}{'peak RSS [MiB]':>16s}{'us/row':>9s}  fit"
    )
    for rows, r in results.items():
        per_row = 1e6 * (r["load_s"] + r["fit_s"]) / rows
        print(
            f"{rows:9d}{r['load_s']:10.2f}{r['fit_s']:10.2f}{r['process_s']:13.2f}{r['peak_rss_mib']:16.0f}"
            f"{per_row:9.2f}  {'converged' if r['success'] else 'NOT CONVERGED'}, "
            f"coefficients {np.array2string(np.array(r['coefficients']), precision=5)}, p = {r['p_value']:.3g}"
        )
    if len(results) == 2:
        (n_s, small), (n_l, large) = sorted(results.items())
        ratio = ((large["load_s"] + large["fit_s"]) / n_l) / ((small["load_s"] + small["fit_s"]) / n_s)
        print(f"per-row cost, {n_l} rows / {n_s} rows: {ratio:.2f}")


if __name__ == "__main__":
    main()
