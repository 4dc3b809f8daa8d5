"""Speed of the Monte Carlo propagation, against a per-trial loop, and of the whole ``calibrate lts``.

In the same run:

- the Monte Carlo of one refractive index (water, Table 2) with 10^6 trials, vectorised, next to the
  same function evaluated trial by trial in a Python loop (timed on 10^4 trials and scaled to 10^6);
- the whole ``calibrate lts`` of both manifolds (Eq. 31, GUM, adaptive Monte Carlo with budgets,
  figures and JSON), next to the same run with ``--trials 1000000``.

Run: ``python benchmarks/bench_uncertainty.py``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from checkvalve.estimation.optics import load_refractive_experiment
from checkvalve.physics.optics import refractive_index
from checkvalve.uncertainty import propagate
from checkvalve.workflow.optics_stages import calibrate_lts_geometry

DATA = Path(__file__).resolve().parents[1] / "datasets"


def main():
    water = next(s for s in load_refractive_experiment(DATA / "refractive_index.toml") if s.name == "water")
    t0 = time.perf_counter()
    mc = propagate(refractive_index, water.inputs, "monte_carlo", trials=1_000_000, budget=False)
    vec = time.perf_counter() - t0
    t0 = time.perf_counter()
    propagate(refractive_index, water.inputs, "monte_carlo", trials=10_000, budget=False, vectorized=False)
    loop = (time.perf_counter() - t0) * 100
    print(
        f"refractive index, 10^6 Monte Carlo trials: {vec:.3f} s vectorised; per-trial loop {loop:.1f} s "
        f"(scaled from 10^4); ratio {loop / vec:.0f}x; n = {mc.value:.5f}, u = {mc.uncertainty:.2e}"
    )
    for trials in (None, 1_000_000):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run = calibrate_lts_geometry(DATA / "lts_geometry.toml", Path(tmp) / "lts", trials=trials)
            dt = time.perf_counter() - t0
        label = "adaptive" if trials is None else f"{trials:.0e}"
        n = ", ".join(f"{r.manifold.name} {r.monte_carlo.trials}" for r in run.results)
        print(f"calibrate lts, both manifolds, Monte Carlo {label} ({n} trials): {dt:.2f} s")


if __name__ == "__main__":
    main()
