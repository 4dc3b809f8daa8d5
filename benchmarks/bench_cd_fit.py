"""Speed of a 200-point discharge-coefficient fit with multi-start, against scipy's curve_fit.

SYNTHETIC data: 200 points from Eq. 28 (generator as in datasets/generate_cd_runs.py: five openings,
Re 3-70, the bench noise model; seed 7). Timed in the same run:

- **checkvalve** ``fit_discharge_coefficient`` with 8 starts (variable-projection start, three
  effective-variance passes, the opening test);
- **scipy curve_fit** of Eq. 27 to the same Cd, Re and weights from a generic start (0.6, -0.6, 0.1, 1).

Run: ``python benchmarks/bench_cd_fit.py [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import curve_fit

from checkvalve.estimation.cd import BenchData, BenchUncertainty, eq28_coefficients, fit_discharge_coefficient
from checkvalve.parameters import load_parameters
from checkvalve.physics.orifice import reynolds_coefficient, wu_discharge_coefficient
from checkvalve.physics.valve import curtain_area


def synthetic(pset, n_per=40, openings=(0.25e-3, 0.5e-3, 0.8e-3, 1.0e-3, 1.2e-3), seed=7):
    rng = np.random.default_rng(seed)
    rho, d = pset.fluid.rho, pset.disc.d_port
    k = reynolds_coefficient(rho, pset.fluid.mu, d)
    u = BenchUncertainty()
    x, Q, dP = [], [], []
    for xo in openings:
        re = np.geomspace(3, 70, n_per)
        q = re / k
        p = 0.5 * rho * (q / (wu_discharge_coefficient(re, *eq28_coefficients()) * curtain_area(xo, d))) ** 2
        x += [xo] * n_per
        Q += list(q + rng.normal(size=q.size) * u.flow(q))
        dP += list(p + rng.normal(size=p.size) * u.pressure_drop(p))
    x, Q, dP = map(np.array, (x, Q, dP))
    return BenchData(x, Q, dP, u.flow(Q), u.pressure_drop(dP))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    pset = load_parameters()
    data = synthetic(pset)
    fit_discharge_coefficient(data, pset)  # warm-up
    t = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        res = fit_discharge_coefficient(data, pset, starts=8)
        t.append(time.perf_counter() - t0)
    ours = min(t)
    tc = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        try:
            p, _ = curve_fit(
                lambda re, a, b, c, e: wu_discharge_coefficient(re, a, b, c, e),
                res.reynolds,
                res.cd,
                p0=[0.6, -0.6, 0.1, 1.0],
                sigma=res.cd_sigma,
                maxfev=20000,
            )
            ok = np.allclose(np.sort(p[2:]), np.sort(res.coefficients[2:]), rtol=1e-4)
        except RuntimeError:
            ok = False
        tc.append(time.perf_counter() - t0)
    print(f"{len(data)}-point Cd fit, 8 starts: {ours:.3f} s (best of {args.repeat}); converged {res.fit.success}")
    print(
        f"  coefficients {np.array2string(res.coefficients, precision=5)}, "
        f"opening test p = {res.opening_test['p_value']:.3f}"
    )
    print(f"scipy curve_fit, one start, one weighting pass: {min(tc):.3f} s; same solution: {ok}")
    print(f"ratio (ours / curve_fit): {ours / min(tc):.1f}")


if __name__ == "__main__":
    main()
