"""The contact fit's window starts: how much of the inlet's seat damping the noise of their first samples decides.

SYNTHETIC records of the shipped regime (``bench_coverage.py``'s contact case: inlet, Table 1's seat, one
record of four complete revolutions at each of baseline, high_pressure and high_speed, 3 um on positions and
3 kPa on each pressure, the j-th record's noise seeded ``[seed, j]``, the first's ``seed``). For each noise seed
the records are fitted with k_seat free at c_seat held at the truth (1e4 N s/m) and at 1e6 N s/m (where the
contact's slow time constant c / k is 1 ms, ten samples), with each window's first state under its prior
(``ContactSettings.velocity_sigma`` 0.1 m/s, now) and free (``inf``, before). Printed per seed: the misfit
difference chi2(1e4) - chi2(1e6) (positive: the data prefer the large damping), split by the sample's place in
its window (the first sample, samples 1-10, the rest); then its mean and standard deviation over the seeds. The
data's own say about the damping is the rest; what the first samples add is the start fitting noise.

Run: ``python benchmarks/bench_contact_start.py [--seeds 6] [--first-seed 0] [--workers 2]``.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from bench_contact import with_noise
from bench_coverage import CONTACT_FREE, _contact_case, _positive
from checkvalve.estimation import contact as cf
from checkvalve.parameters import with_values

VALVE, CONDITIONS, REVOLUTIONS = "inlet", ("baseline", "high_pressure", "high_speed"), 4
#: the damping held: the truth, and one where the contact's slow time constant spans ten samples
DAMPINGS = (1e4, 1e6)
#: the sample's place in its window: the first, 1-10, the rest
PLACES = ((0, 1), (1, 11), (11, math.inf))


def _misfit_by_place(seed: int, velocity_sigma: float) -> dict[float, np.ndarray]:
    """Per held damping, the fit's squared standardised residuals summed by place in the window."""
    pset, truth, records = _contact_case(VALVE, 1.0, REVOLUTIONS, CONDITIONS)
    settings = cf.ContactSettings(velocity_sigma=velocity_sigma)
    experiments = [
        cf.prepare_experiment(with_noise(r, [seed, j] if j else seed), VALVE, pset, settings, c)
        for j, (r, c) in enumerate(zip(records, CONDITIONS, strict=True))
    ]
    out = {}
    for c in DAMPINGS:
        held = with_values(pset, {f"valve.{VALVE}.c_seat": c}, "c_seat held")
        fit = cf.fit_contact(experiments, held, VALVE, ("k_seat",), settings)
        sums = np.zeros(len(PLACES))
        for e, model in zip(experiments, fit.fitted_positions, strict=True):
            for w in e.windows:
                r2 = ((e.position[w.start : w.stop + 1] - model[w.start : w.stop + 1]) / e.sigma_x) ** 2
                place = np.arange(r2.size)
                for i, (lo, hi) in enumerate(PLACES):
                    sums[i] += r2[(place >= lo) & (place < hi)].sum()
        out[c] = sums
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=_positive, default=6, help="noise seeds (default 6)")
    ap.add_argument("--first-seed", type=int, default=0, help="the first seed (default 0)")
    ap.add_argument("--workers", type=_positive, default=2, help="processes (default 2)")
    args = ap.parse_args(argv)
    assert CONTACT_FREE[1] == "c_seat"  # the damping this benchmark holds is the study's
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    priors = {"prior 0.1 m/s (now)": 0.1, "free start (before)": math.inf}
    runs = [(seed, sigma) for sigma in priors.values() for seed in seeds]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("fork")) as pool:
        results = list(pool.map(_misfit_by_place, *zip(*runs, strict=True)))
    print(
        f"inlet, shipped regime, SYNTHETIC (seeds {seeds.start}-{seeds.stop - 1}): chi2(c_seat 1e4) - chi2(1e6), "
        "k_seat refitted; by the sample's place in its window"
    )
    print(f"  {'window start':22s}{'seed':>6s}{'total':>9s}{'sample 0':>10s}{'1-10':>8s}{'rest':>8s}")
    for k, label in enumerate(priors):
        totals = []
        for i, seed in enumerate(seeds):
            r = results[k * len(seeds) + i]
            d = r[DAMPINGS[0]] - r[DAMPINGS[1]]
            totals.append(d.sum())
            cells = "".join(f"{x:>{w}.2f}" for x, w in zip(d, (10, 8, 8), strict=True))
            print(f"  {label:22s}{seed:6d}{d.sum():9.2f}{cells}")
        print(f"  {label:22s}  mean {np.mean(totals):+.2f}, sd {np.std(totals, ddof=1):.2f} over {len(totals)} seeds")
    print(f"  {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
