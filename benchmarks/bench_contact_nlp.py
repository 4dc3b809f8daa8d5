"""One NLP per contact fit: the null-space covariance and the scale-factor sensitivity, each against what it
replaced, on the shipped fits.

For each valve, in the same run and process, on the shipped SYNTHETIC traces (``datasets/lts_*.h5``, made by
``datasets/generate_lts_traces.py``, seed in its header; positions through the shipped LTS geometry), all four
contact parameters free, no profiles:

- **covariance** at the optimum of the fit's NLP with the seating term at its assumed sigma:
  :func:`checkvalve.estimation.contact.transcription.covariance` (the reduced Hessian on the unknowns the
  constraints leave free) against the parameter block of the inverse of the whole KKT matrix by SuperLU
  (what it replaced); the wall time of each and the largest difference of a covariance entry over the
  product of the two standard deviations;
- **scale-factor sensitivity** at the optimum of that NLP: by the implicit function theorem
  (:func:`~checkvalve.estimation.contact.transcription.scale_sensitivity`, what ``fit_contact(...,
  scale_sensitivity=True)`` gives) against the refit of the same NLP configured with the positions times
  1.01, warm-started from the optimum (what it replaced), and a whole new fit on positions scaled by 1.01,
  started at the estimates (new NLP, seating term estimated again: what ``calibrate contact`` ran first);
  the wall time and the ``d ln p / d ln s`` of the seat parameters from each.

Run: ``python benchmarks/bench_contact_nlp.py [--valves delivery inlet]``.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from checkvalve.estimation.contact import ContactSettings, fit_contact, prepare_experiments
from checkvalve.estimation.contact.settings import theta_of, value_of
from checkvalve.estimation.contact.transcription import build_problem, covariance, scale_sensitivity
from checkvalve.estimation.profile import solve_warm_then_cold
from checkvalve.io.traces import read_traces
from checkvalve.parameters import load_parameters

REPO = Path(__file__).resolve().parents[1]
TRACES = [REPO / "datasets" / f"lts_{c}.h5" for c in ("baseline", "high_pressure", "high_speed")]
FREE = ("k_seat", "c_seat", "k_stop", "c_stop")
STEP = 1.01


def kkt_covariance(problem, w: np.ndarray) -> np.ndarray:
    """The parameter block of the inverse KKT matrix ``[[H/2, A^T], [A, 0]]`` by SuperLU (the replaced way)."""
    A = sp.csc_matrix(problem.jac_g(w).sparse())
    K = sp.bmat([[problem.hessian / 2.0, A.T], [A, None]], format="csc")
    rhs = np.zeros((w.size + problem.n_g, problem.n_theta))
    rhs[np.arange(problem.n_theta), np.arange(problem.n_theta)] = 1.0
    return spla.splu(K).solve(rhs)[: problem.n_theta]


def timed(f, *args, **kwargs):
    """``f(*args, **kwargs)`` and its wall time [s]."""
    t = time.perf_counter()
    out = f(*args, **kwargs)
    return out, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--valves", nargs="+", default=["delivery", "inlet"], choices=["delivery", "inlet"])
    args = ap.parse_args()
    pset, settings = load_parameters(), ContactSettings()
    lts = REPO / "datasets" / "lts_geometry.toml"
    print(
        f"{'valve':9s}{'cov new [s]':>12s}{'KKT [s]':>9s}{'ratio':>7s}{'max diff':>10s}"
        f"{'sens [s]':>10s}{'warm [s]':>10s}{'whole [s]':>11s}   d ln p / d ln s sens | warm | whole (k_seat, c_seat)"
    )
    for valve in args.valves:
        exps = prepare_experiments([(read_traces(p), str(p)) for p in TRACES], valve, pset, settings, lts)
        plain = fit_contact(exps, pset, valve, FREE, settings, profiles=False)
        start = {p.name: p.value for p in plain.parameters}
        # one NLP (the seating term at its assumed sigma) and its optimum: the sensitivity by the implicit
        # function theorem, and the refit it replaced (at scale 1.01, warm-started there; cold if that fails)
        problem = build_problem(exps, pset, valve, FREE, settings)
        sol, w, _, _ = problem.solve(problem.w0_builder(np.array([theta_of(n, start[n]) for n in FREE])))
        d, t_sens = timed(scale_sensitivity, problem, w, np.asarray(sol["lam_g"]).ravel())
        w_start = w * np.where(np.arange(w.size) < len(FREE), 1.0, STEP)  # states and seating errors scaled
        lam = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        moved = problem.configured(scale=STEP)
        (_, w_warm, _), t_warm = timed(solve_warm_then_cold, moved, w_start, w[: len(FREE)], *lam)
        scaled = [replace(e, position=e.position * STEP, sigma_x=e.sigma_x * STEP) for e in exps]
        whole, t_whole = timed(fit_contact, scaled, pset, valve, FREE, settings, start=start, profiles=False)
        sens = {
            n: (
                d[j] * math.log(10.0),
                math.log(value_of(n, w_warm[j]) / value_of(n, w[j])) / math.log(STEP),
                math.log(whole.estimate(n).value / plain.estimate(n).value) / math.log(STEP),
            )
            for j, n in enumerate(("k_seat", "c_seat"))
        }
        # the covariance at that optimum
        new, t_new = timed(covariance, problem, w)
        old, t_old = timed(kkt_covariance, problem, w)
        sd = np.sqrt(np.diag(old))
        diff = float(np.max(np.abs(new - old) / np.outer(sd, sd)))
        print(
            f"{valve:9s}{t_new:12.2f}{t_old:9.2f}{t_new / t_old:7.2f}{diff:10.1e}{t_sens:10.2f}{t_warm:10.1f}"
            f"{t_whole:11.1f}   " + ", ".join(" | ".join(f"{x:.4f}" for x in v) for v in sens.values())
        )


if __name__ == "__main__":
    main()
