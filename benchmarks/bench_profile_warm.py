"""Profile likelihoods of the contact fit: IPOPT's warm starts with a small barrier parameter and a low
iteration limit (the default) against the earlier warm starts (IPOPT's cold-start barrier parameter, the
fit's own iteration limit).

For each valve, in the same run and process, :func:`checkvalve.workflow.stages.calibrate_contact` on the
shipped SYNTHETIC traces (``datasets/lts_*.h5``, made by ``datasets/generate_lts_traces.py``, seed in its
header) as the ``calibrate report`` recipes fit them (all four contact parameters free, profiles, the
shipped LTS geometry), twice:

- **before**: ``ContactSettings(warm_mu_init=1e-2, warm_max_iter=500)``: every profile point started from
  its neighbour with IPOPT's barrier parameter at 1e-2, as the fit's cold starts are; a start that leaves
  its basin runs to the 500-iteration limit before the cold start takes over;
- **after**: ``ContactSettings()``: ``warm_mu_init`` 1e-6, ``warm_max_iter`` 50.

Printed per valve: wall time of each and their ratio, the profile points (IPOPT solves of the profiles),
and the largest change of an estimate or interval end between the two, in units of its standard error.

Run: ``python benchmarks/bench_profile_warm.py [--valves delivery inlet]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from checkvalve.estimation.contact import ContactSettings
from checkvalve.workflow.stages import calibrate_contact

REPO = Path(__file__).resolve().parents[1]
TRACES = [REPO / "datasets" / f"lts_{c}.h5" for c in ("baseline", "high_pressure", "high_speed")]
FREE = ("k_seat", "c_seat", "k_stop", "c_stop")


def run(valve: str, settings: ContactSettings, out: Path):
    """The fit, its wall time [s] and its number of profile points."""
    points = []
    t = time.perf_counter()
    fit = calibrate_contact(
        TRACES,
        valve,
        free=FREE,
        lts=REPO / "datasets" / "lts_geometry.toml",
        settings=settings,
        out_dir=out,
        progress=lambda m: points.append(m) if m.startswith("profile ") else None,
    ).result
    return fit, time.perf_counter() - t, len(points)


def largest_change(a, b) -> float:
    """The largest |a - b| of an estimate or a profile interval end, over the standard error [-]."""
    worst = 0.0
    for n in FREE:
        p, q = a.estimate(n), b.estimate(n)
        pairs = [(p.value, q.value), *zip(p.ci95_profile, q.ci95_profile, strict=True)]
        for x, y in pairs:
            if (x is None) != (y is None):
                return float("inf")
            if x is not None and p.stderr > 0:
                worst = max(worst, abs(x - y) / p.stderr)
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--valves", nargs="+", default=["delivery", "inlet"], choices=["delivery", "inlet"])
    args = ap.parse_args()
    before = ContactSettings(warm_mu_init=1e-2, warm_max_iter=ContactSettings().max_iter)
    print(f"{'valve':10s}{'before [s]':>11s}{'after [s]':>10s}{'ratio':>7s}{'points':>12s}   largest change / stderr")
    with tempfile.TemporaryDirectory() as tmp:
        for valve in args.valves:
            old, t_old, n_old = run(valve, before, Path(tmp) / f"{valve}_before")
            new, t_new, n_new = run(valve, ContactSettings(), Path(tmp) / f"{valve}_after")
            verdicts = all(old.estimate(n).identifiability == new.estimate(n).identifiability for n in FREE)
            print(
                f"{valve:10s}{t_old:11.1f}{t_new:10.1f}{t_new / t_old:7.2f}{f'{n_old} / {n_new}':>12s}"
                f"   {largest_change(old, new):.2g}{'' if verdicts else '  (a verdict changed)'}"
            )


if __name__ == "__main__":
    main()
