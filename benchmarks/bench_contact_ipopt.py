"""IPOPT in the contact fit: the warm starts of the profile likelihoods and MUMPS's ordering, each against
what it replaced, on the fits ``calibrate report`` makes.

For each valve, in the same run and process, :func:`checkvalve.workflow.stages.calibrate_contact` on the
shipped SYNTHETIC traces (``datasets/lts_*.h5``, made by ``datasets/generate_lts_traces.py``, seed in its
header) as the report's recipes fit them (all four contact parameters free, profiles, the shipped LTS
geometry), three times:

- **before**: ``warm_mu_init=1e-2, warm_max_iter=500, ipopt_options=()``: every profile point started from
  its neighbour with IPOPT's barrier parameter at 1e-2, as the cold starts are, and a start that leaves its
  basin runs to the fit's 500-iteration limit before the cold start takes over; MUMPS's automatic ordering;
- **warm**: ``ipopt_options=()``: warm starts at 1e-6 and at most 50 iterations (the defaults), MUMPS's
  automatic ordering;
- **now**: ``ContactSettings()``: those warm starts and MUMPS's QAMD ordering.

Printed per valve: the wall time of each and the ratios to *before*, the profile points of each (points
solved; a warm start that falls back to a cold one is one point, two solves), and the largest change of an
estimate or interval end from *before*, in units of its standard error.

Run: ``python benchmarks/bench_contact_ipopt.py [--valves delivery inlet]``.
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
    configs = {
        "before": ContactSettings(warm_mu_init=1e-2, warm_max_iter=ContactSettings().max_iter, ipopt_options=()),
        "warm": ContactSettings(ipopt_options=()),
        "now": ContactSettings(),
    }
    print(
        f"{'valve':10s}" + "".join(f"{n + ' [s]':>12s}" for n in configs) + f"{'ratios':>13s}{'points':>15s}"
        "   largest change from before / stderr"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for valve in args.valves:
            runs = {n: run(valve, c, Path(tmp) / f"{valve}_{n}") for n, c in configs.items()}
            (old, t_old, _), others = runs["before"], [runs["warm"], runs["now"]]
            verdicts = all(
                old.estimate(n).identifiability == fit.estimate(n).identifiability for fit, _, _ in others for n in FREE
            )
            print(
                f"{valve:10s}"
                + "".join(f"{t:12.1f}" for _, t, _ in runs.values())
                + f"{' / '.join(f'{t / t_old:.2f}' for _, t, _ in others):>13s}"
                + f"{' / '.join(str(k) for _, _, k in runs.values()):>15s}"
                + f"   {max(largest_change(old, fit) for fit, _, _ in others):.2g}"
                + ("" if verdicts else "  (a verdict changed)")
            )


if __name__ == "__main__":
    main()
