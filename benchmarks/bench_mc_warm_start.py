"""Monte Carlo solves of the pump stage: each draw's own slow-direction Jacobian against the nominal's.

For each operating condition, in the same run and process, the same draws (the delivery seat stiffness
and the inlet seat damping each moved by a log-normal factor of sd 0.3, seed 1; the report's draws are
tighter than this):

- **own Jacobian** (before): :func:`checkvalve.workflow.prediction.solve_points` without a Jacobian:
  each cyclic steady state computes its sensitivities (about three revolutions' worth) at its start;
- **nominal's Jacobian** (the report's Monte Carlo draws and GUM points now): the same with the nominal's
  (:func:`checkvalve.simulation.periodic.slow_jacobian` at the nominal periodic state), recomputed only
  if the iteration stops converging fast.

Printed: wall times and their ratio, and the largest difference of each prediction between the two
against a reference solved with tolerances 1000x tighter (both are within the solver's tolerance of it).

Run: ``python benchmarks/bench_mc_warm_start.py [--draws 8] [--conditions baseline ...]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from checkvalve.parameters import load_condition, load_parameters, with_values
from checkvalve.simulation import PumpSimulator, SolverSettings
from checkvalve.workflow.prediction import PREDICTIONS, nominal_state, prediction_values, solve_points


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=8)
    ap.add_argument("--conditions", nargs="+", default=["baseline", "high_pressure", "high_speed"])
    args = ap.parse_args()
    pset = load_parameters()
    flat = pset.flat()
    rng = np.random.default_rng(1)
    reference = dataclasses.replace(SolverSettings(), periodic_tol=1e-9, slow_tol=1e-7)
    print(f"{'condition':14s}{'own [s]':>9s}{'nominal [s]':>13s}{'ratio':>7s}   largest |own - ref| / |nominal - ref|")
    for name in args.conditions:
        c = load_condition(name)
        r, jac = nominal_state((pset, c))
        z0, vo = r.periodic.z0, r.periodic.vo_area
        points = [
            {
                "valve.delivery.k_seat": flat["valve.delivery.k_seat"] * float(np.exp(rng.normal(0, 0.3))),
                "valve.inlet.c_seat": flat["valve.inlet.c_seat"] * float(np.exp(rng.normal(0, 0.3))),
            }
            for _ in range(args.draws)
        ]
        t = time.perf_counter()
        own = solve_points((pset, c, points, z0, vo))
        t_own = time.perf_counter() - t
        t = time.perf_counter()
        warm = solve_points((pset, c, points, z0, vo, jac))
        t_warm = time.perf_counter() - t
        ref = []
        for p in points:
            sim = PumpSimulator(with_values(pset, p, "ref"), reference)
            ref.append(prediction_values(sim.steady_metrics(c, z0, vo)[1], sim.displaced_volume))
        errs = []
        for key in PREDICTIONS:
            e_own = max(abs(o[key] - f[key]) for (o, _), f in zip(own, ref, strict=True) if f[key] is not None)
            e_warm = max(abs(w[key] - f[key]) for (w, _), f in zip(warm, ref, strict=True) if f[key] is not None)
            errs.append(f"{key} {e_own:.1e}/{e_warm:.1e}")
        print(f"{name:14s}{t_own:9.2f}{t_warm:13.2f}{t_warm / t_own:7.2f}   " + "; ".join(errs))


if __name__ == "__main__":
    main()
