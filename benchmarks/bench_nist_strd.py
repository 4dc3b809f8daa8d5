"""The least-squares engine on the NIST StRD nonlinear-regression problems, against scipy in the same run.

For each of the 27 certified problems and both starting points (54 problem-starts), the log relative
error (digits of agreement, LRE) of the estimates and of the standard errors against the certified
values, for:

- **checkvalve** ``fit_curve`` (exact Jacobian by CasADi, LM with a scaled and an unscaled run, Gauss-Newton polish);
- **scipy least_squares** with its defaults (``trf``, two-point finite-difference Jacobian), standard
  errors from ``s^2 (J^T J)^-1`` of its returned Jacobian;
- **scipy curve_fit** with its defaults (MINPACK ``lm``, finite differences).

Run: ``python benchmarks/bench_nist_strd.py [--strd ../shared/nist_strd] [--verbose]``.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import curve_fit, least_squares

from checkvalve.estimation import fit_curve
from checkvalve.estimation.strd import log_relative_error, read_strd

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "nist_strd"


def ours(pr, start):
    r = fit_curve(pr.model, pr.x, pr.y, start)
    return r.values, r.stderr


def scipy_least_squares(pr, start):
    sol = least_squares(lambda b: pr.model(pr.x, b) - pr.y, start)
    J = sol.jac
    dof = pr.y.size - start.size
    cov = np.linalg.pinv(J.T @ J) * (2 * sol.cost / dof)
    return sol.x, np.sqrt(np.diag(cov))


def scipy_curve_fit(pr, start):
    p, cov = curve_fit(lambda x, *b: pr.model(x, np.array(b)), pr.x, pr.y, p0=start, maxfev=20000)
    return p, np.sqrt(np.diag(cov))


METHODS = {"checkvalve": ours, "least_squares": scipy_least_squares, "curve_fit": scipy_curve_fit}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strd", type=Path, default=DEFAULT, help="folder of the StRD .dat files")
    ap.add_argument("--verbose", action="store_true", help="one line per problem-start")
    args = ap.parse_args(argv)
    files = sorted(args.strd.glob("*.dat"))
    if not files:
        raise SystemExit(f"no StRD files in {args.strd}")
    counts = {m: [0, 0] for m in METHODS}
    times = dict.fromkeys(METHODS, 0.0)
    n = 0
    for f in files:
        pr = read_strd(f)
        for k, start in enumerate(pr.starts):
            n += 1
            row = []
            for name, method in METHODS.items():
                t0 = time.perf_counter()
                try:
                    with warnings.catch_warnings(), np.errstate(all="ignore"):
                        warnings.simplefilter("ignore")
                        est, se = method(pr, start)
                    le = float(log_relative_error(est, pr.certified).min())
                    ls = float(log_relative_error(se, pr.certified_stderr).min())
                except Exception:  # noqa: BLE001 - a failed fit scores zero digits
                    le = ls = 0.0
                times[name] += time.perf_counter() - t0
                counts[name][0] += le >= 6
                counts[name][1] += ls >= 6
                row.append(f"{le:5.1f} {ls:5.1f}")
            if args.verbose:
                print(f"{pr.name:10s} start {k + 1}  " + "   ".join(row))
    print(f"\nproblem-starts reaching 6 digits (of {n}), estimates / standard errors, and total time:")
    for name in METHODS:
        e, s = counts[name]
        print(f"  {name:14s} {e:3d} / {s:3d}    {times[name]:6.2f} s")


if __name__ == "__main__":
    main()
