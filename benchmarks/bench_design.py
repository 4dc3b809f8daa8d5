"""Optimal experiment design, confirmed by simulation: named sections, run all or one with ``--only``.

- ``cd``: the flow-bench plan for the Cd correlation (``calibrate design cd``) on the shipped bench
  ``datasets/cd_runs.csv`` (SYNTHETIC). Benches are simulated at the plan's runs and at the current bench's
  runs from Eq. 28 with the bench noise model of ``datasets/generate_cd_runs.py``
  (:func:`checkvalve.design.cd.simulate_bench`, SYNTHETIC, seeds printed) and fitted with
  ``fit_discharge_coefficient`` (what ``calibrate cd`` runs). Printed: fitted / predicted standard errors
  averaged over the seeds, the factor by which the plan lowers the mean sd of Cd over the pump's range,
  predicted and measured (from each fit's own covariance, and from the spread of the fitted curves over the
  seeds), a plan made for the wrong range (Re 1-8) as the control, and the time.
- ``contact``: the rig conditions for the contact fit (``calibrate design contact``). First the design of
  each valve on the shipped parameters (default grid, the four contact parameters, ``--revolutions``
  revolutions): the plan or "none in range, because", and the time per candidate and in all. Then the proof
  for the delivery seat (k_seat, c_seat free): its plan of ``--fit-revolutions`` revolutions and the same
  revolutions on the paper's three conditions are simulated (SYNTHETIC,
  :func:`checkvalve.design.contact_candidates.planned_traces`: Table 1's values, 3 um noise on positions,
  3 kPa on each pressure, seeds printed) and fitted with ``fit_contact`` (``profiles=False``); printed:
  fitted / predicted standard errors and the seeds' spread / predicted, per parameter, and the D-ratio plan
  / paper predicted and from the fits' covariances.

Run: ``python benchmarks/bench_design.py [--only cd|contact] [section options]``; ``cd`` takes
``--seeds N`` (default 100) and ``--first-seed S`` (default 1000); ``contact`` takes ``--seeds N`` (default
5), ``--first-seed S`` (default 2000), ``--revolutions N`` (default 10) and ``--fit-revolutions N`` (default 6).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _cd_fits(opening, flow, seeds, pset):
    from checkvalve.design.cd import simulate_bench
    from checkvalve.estimation.cd import fit_discharge_coefficient

    return [fit_discharge_coefficient(simulate_bench(opening, flow, s, pset=pset), pset) for s in seeds]


def _cd_measured(fits, re):
    """(mean over seeds of the fitted sd of Cd over ``re``, mean over ``re`` of the seeds' spread of Cd)."""
    from checkvalve.estimation.cd import cd_standard_deviation, wu_model

    own = [np.mean(cd_standard_deviation(re, f.fit.values, f.fit.covariance)) for f in fits]
    curves = np.array([wu_model(re, f.fit.values) for f in fits])
    return float(np.mean(own)), float(np.mean(np.std(curves, axis=0, ddof=1)))


def _cd_layout(design):
    i = np.repeat(np.arange(design.exact.counts.size), design.exact.counts)
    return design.candidate_opening[i], design.candidate_flow[i]


def cd(argv=None) -> None:
    """The ``cd`` section: design on the shipped bench, then confirm by simulation (module docstring)."""
    from pathlib import Path

    from checkvalve.design.cd import design_cd, pump_reynolds
    from checkvalve.estimation.cd import CD_PARAMETER_NAMES, load_bench_data
    from checkvalve.parameters import load_parameters

    ap = argparse.ArgumentParser(prog="bench_design.py --only cd")
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--first-seed", type=int, default=1000)
    args = ap.parse_args(argv)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    t0 = time.perf_counter()
    pset = load_parameters()
    bench = load_bench_data(Path(__file__).resolve().parents[1] / "datasets" / "cd_runs.csv")
    pump = pump_reynolds(pset)
    t_range = time.perf_counter() - t0
    design = design_cd(bench, pset=pset, reynolds=pump)
    t_design = time.perf_counter() - t0 - t_range
    rec = design.to_record()
    print(design.summary())
    print(
        f"\n[cd] pump range {t_range:.2f} s, design {t_design:.2f} s; SYNTHETIC benches (Eq. 28, the bench noise "
        f"model), seeds {seeds.start}-{seeds.stop - 1} ({len(seeds)} per layout)"
    )
    measured = {}
    t1 = time.perf_counter()
    for name, (x, q) in {"plan": _cd_layout(design), "current": (bench.opening, bench.flow_rate)}.items():
        fits = _cd_fits(x, q, seeds, pset)
        predicted = getattr(rec, f"{name}_prediction")
        ratio = np.mean([f.fit.stderr for f in fits], axis=0) / np.array(list(predicted.stderr.values()))
        spread = np.std([f.fit.values for f in fits], axis=0, ddof=1) / np.array(list(predicted.stderr.values()))
        converged = sum(f.fit.success for f in fits)
        measured[name] = _cd_measured(fits, pump.points)
        print(
            f"  {name:8s} {len(x)} runs, {converged}/{len(fits)} fits converged; fitted / predicted std. error: "
            + ", ".join(f"{n} {r:.3f}" for n, r in zip(CD_PARAMETER_NAMES, ratio, strict=True))
            + "; seeds' spread / predicted: "
            + ", ".join(f"{n} {r:.3f}" for n, r in zip(CD_PARAMETER_NAMES, spread, strict=True))
        )
        print(
            f"  {'':8s} mean sd of Cd over the pump range [-]: predicted {predicted.cd_sd_mean:.4g}, fitted "
            f"{measured[name][0]:.4g}, seeds' spread {measured[name][1]:.4g}"
        )
    wrong = design_cd(bench, pset=pset, re_range=(1.0, 8.0))
    measured["wrong"] = _cd_measured(_cd_fits(*_cd_layout(wrong), seeds, pset), pump.points)
    t_sim = time.perf_counter() - t1
    own = measured["current"][0] / measured["plan"][0]
    spread = measured["current"][1] / measured["plan"][1]
    print(
        f"  factor (current / plan mean sd of Cd over the pump range): predicted {design.sd_factor:.3f}, measured "
        f"{own:.3f} (fits' own covariance), {spread:.3f} (seeds' spread)"
    )
    cur, bad = measured["current"], measured["wrong"]
    print(
        f"  control, a plan for Re 1-8 judged over the pump range: factor {cur[0] / bad[0]:.3f} (fits' own), "
        f"{cur[1] / bad[1]:.3f} (seeds' spread)"
    )
    print(f"  simulation {t_sim:.1f} s ({3 * len(seeds)} fits); total {time.perf_counter() - t0:.1f} s")


def _contact_fits(design, seeds, pset, settings, paper):
    """Per seed: the fitted (value, se [decades]) of each free parameter and the det of the fitted covariance."""
    import math

    from checkvalve.design.contact_candidates import planned_traces
    from checkvalve.estimation.contact import fit_contact, prepare_experiments

    out = []
    for seed in seeds:
        exps = prepare_experiments(planned_traces(design, seed, pset, paper=paper), design.valve, pset, settings)
        fit = fit_contact(exps, pset, design.valve, design.free, settings, profiles=False)
        est = [fit.estimate(n) for n in design.free]
        se = np.array([e.stderr / (e.value * math.log(10)) for e in est])
        theta = np.array([math.log10(e.value) for e in est])
        out.append((theta, se, float(np.linalg.det(np.asarray(fit.correlation) * np.outer(se, se)))))
    return out


def contact(argv=None) -> None:
    """The ``contact`` section: designs on the shipped parameters, then the proof by simulation (module docstring)."""
    from checkvalve.design.contact import design_contact
    from checkvalve.design.contact_candidates import DP_SIGMA
    from checkvalve.estimation.contact import ContactSettings
    from checkvalve.parameters import load_parameters

    ap = argparse.ArgumentParser(prog="bench_design.py --only contact")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=2000)
    ap.add_argument("--revolutions", type=int, default=10)
    ap.add_argument("--fit-revolutions", type=int, default=6)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    for valve in ("inlet", "delivery"):
        design = design_contact(valve, revolutions=args.revolutions)
        print(design.summary() + "\n")
        times = [c.seconds for c in (*design.candidates, *design.paper_conditions)]
        print(
            f"[contact] {valve}: {len(times)} candidates (the paper's three included), {np.mean(times):.2f} s per "
            f"candidate (min {min(times):.2f}, max {max(times):.2f}), design in all {design.wall_time_s:.1f} s\n"
        )
    pset = load_parameters()
    settings = ContactSettings(position_sigma=3e-6, pressure_sigma=DP_SIGMA)  # 3 kPa on each pressure channel
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    design = design_contact("delivery", revolutions=args.fit_revolutions, free=("k_seat", "c_seat"), settings=settings)
    print(design.summary())
    print(
        f"\n[contact] delivery seat, {args.fit_revolutions} revolutions: SYNTHETIC records (planned_traces, Table 1, "
        f"3 um, 3 kPa per pressure channel), seeds {seeds.start}-{seeds.stop - 1}; plan {design.plan}, "
        f"paper {design.paper_plan}"
    )
    t1 = time.perf_counter()
    dets = {}
    for name, paper in (("plan", False), ("paper", True)):
        runs = _contact_fits(design, seeds, pset, settings, paper)
        dets[name] = np.mean([d for *_, d in runs])
        for j, n in enumerate(design.free):
            p = design.prediction(n)
            predicted = p.se_paper_decades if paper else p.se_plan_decades
            fitted = np.mean([se[j] for _, se, _ in runs])
            spread = np.std([th[j] for th, _, _ in runs], ddof=1) if len(runs) > 1 else float("nan")
            print(
                f"  {name:6s}{n:8s} predicted se {predicted:.4g} dec, fitted {fitted:.4g} "
                f"(ratio {fitted / predicted:.3f}), seeds' spread {spread:.4g} (ratio {spread / predicted:.3f})"
            )
    fitted_ratio = (dets["paper"] / dets["plan"]) ** (1 / len(design.free))
    print(
        f"  D-ratio plan / paper (det^(1/p) of the information): predicted {design.d_ratio:.3f}, from the fits "
        f"{fitted_ratio:.3f}"
    )
    t_sim, total = time.perf_counter() - t1, time.perf_counter() - t0
    print(f"  simulation {t_sim:.1f} s ({2 * len(seeds)} fits); total {total:.1f} s")


#: section name -> its function (called with the options left after ``--only``)
SECTIONS = {"cd": cd, "contact": contact}


def main(argv=None) -> None:
    """Run every section, or the one named by ``--only``; the other options go to the section."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=tuple(SECTIONS), help="run one section")
    args, rest = ap.parse_known_args(argv)
    for name, run in SECTIONS.items():
        if args.only in (None, name):
            print(f"=== {name} ===")
            run(rest if args.only else [])


if __name__ == "__main__":
    main()
