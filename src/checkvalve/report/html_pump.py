"""The report page's pump sections: predictions with their intervals, the force budget, the budgets."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from checkvalve.report.html_coverage import coverage_note, coverage_of
from checkvalve.report.markup import esc, figures, num, status, table
from checkvalve.workflow.prediction import RETRY_TIGHTENING

__all__ = ["predictions_section", "force_budget_section", "budgets_section"]


def predictions_section(results: dict, stages: Mapping, root: Path) -> str:
    """The pump predictions with their GUM and Monte Carlo intervals, against the paper's Table 6.

    Parameters
    ----------
    results : dict
        The content of ``results.json``, for the figures' paths.
    stages : Mapping of str to StageResult
        The stages by name; only the ``pump`` ones are shown.
    root : Path
        The folder the figure paths are under.

    Returns
    -------
    str
        The HTML section (a heading only when there is no pump stage).
    """
    out = ["<h2 id='pump'>Pump predictions with intervals</h2>"]
    pumps = [(n, s) for n, s in stages.items() if s.kind == "pump"]
    for name, st in pumps:
        out.append(f"<p>{esc(name)} — {status(st.to_dict())}</p>")
        d = st.data
        if not st.ok or d is None:
            continue
        pred = d.predictions
        out.append(
            f"<p>{pred.samples} Monte Carlo samples per condition (seed {pred.seed}), each a cyclic steady state "
            f"warm-started from the nominal one; first order (GUM) from {pred.gum_points} central-difference "
            "solves along the principal axes of each calibrated group. Calibrated groups: "
            + "; ".join(f"<b>{esc(g.name)}</b> ({esc(g.label)})" for g in d.groups)
            + ".</p>"
        )
        if d.held_fixed:
            out.append(
                "<p class='note'>Held at the parameter set's value (the data bound them on one side or not at all): "
                + "; ".join(
                    f"{esc(h.recipe)} {esc(h.parameter)} ({esc(h.identifiability)}"
                    + (f", bound {num(h.bound, 3)}" if h.bound else "")
                    + f"; used {num(h.used, 4)} {esc(h.unit)})"
                    for h in d.held_fixed
                )
                + ".</p>"
            )
        out.append("<h3>Delivery against the paper's Table 6</h3>")
        rows = []
        for c, entry in pred.conditions.items():
            p = entry.predictions["delivery"]
            t6 = d.nominal[c].paper_table6_cc_per_rev
            mc_ci = p.monte_carlo.ci95 if p.monte_carlo else (None, None)
            rows.append(
                [
                    esc(c),
                    num(p.nominal, 5),
                    f"[{num(mc_ci[0], 5)}, {num(mc_ci[1], 5)}]",
                    f"[{num(p.gum.ci95[0], 5)}, {num(p.gum.ci95[1], 5)}]",
                    num(t6.modelled, 4),
                    num(t6.measured, 4),
                    num(d.nominal[c].displaced_volume_cc, 4),
                ]
            )
        out.append(
            table(
                [
                    "condition",
                    "delivery [cc/rev]",
                    "Monte Carlo 95 %",
                    "GUM 95 %",
                    "paper modelled",
                    "paper measured",
                    "displaced [cc]",
                ],
                rows,
            )
        )
        out.append("<h3>Every prediction</h3>")
        rows = []
        for c, entry in pred.conditions.items():
            for p in entry.predictions.values():
                mc, chk = p.monte_carlo, p.jcgm101_section8
                verdict = "-"
                if chk:
                    noise = "within" if chk.within_sampling_noise else "beyond"
                    verdict = (
                        "<span class='ok'>agree</span>"
                        if chk.validated
                        else f"<span class='failed'>do not agree</span>: endpoint differences {num(chk.d_low, 2)}, "
                        f"{num(chk.d_high, 2)} &gt; tolerance {num(chk.tolerance, 2)}; {noise} 2 standard "
                        f"errors of the MC endpoints; second-order term {num(p.gum.nonlinearity, 2)} u"
                    )
                rows.append(
                    [
                        esc(c),
                        esc(p.label),
                        esc(p.unit),
                        num(p.nominal, 6),
                        f"[{num(mc.ci95[0], 6)}, {num(mc.ci95[1], 6)}]" if mc else "-",
                        num(mc.std, 2) if mc else "-",
                        f"[{num(p.gum.ci95[0], 6)}, {num(p.gum.ci95[1], 6)}]",
                        num(p.gum.u, 2),
                        num(mc.contains_nominal) if mc else "-",
                        verdict,
                    ]
                )
            if entry.failed_points or entry.retried_points:
                rows.append(
                    [
                        esc(c),
                        f"{entry.retried_points} solves failed once and were repeated with {RETRY_TIGHTENING:g}x "
                        f"tighter integrator tolerances; {entry.failed_points} failed or were invalid (left out "
                        "of the distributions)"
                        + (": " + esc("; ".join(entry.failure_reasons)) if entry.failure_reasons else ""),
                        "",
                        "",
                        "",
                        "",
                        "",
                        "",
                        "",
                        "",
                    ]
                )
        out.append(
            table(
                [
                    "condition",
                    "prediction",
                    "unit",
                    "nominal",
                    "Monte Carlo 95 %",
                    "MC u",
                    "GUM 95 %",
                    "GUM u",
                    "MC interval holds nominal",
                    "MC and GUM (JCGM 101 §8, 2 digits)",
                ],
                rows,
                left=3,
            )
            + "<p class='note'>JCGM 101 §8: the GUM interval is validated when both its endpoints lie within the "
            "numerical tolerance (half a unit in the second significant digit of u) of the Monte Carlo ones. With a "
            "few hundred samples the Monte Carlo endpoints are themselves uncertain by more than that (bootstrap "
            "standard errors, <code>ci95_endpoint_se</code> in results.json): where the differences are within two of "
            "them, the disagreement may be sampling noise; raise <code>--samples</code> to settle it. The second-order "
            "term is the largest (y(+σ) + y(−σ) − 2y)/2 over one standard deviation σ along a principal axis of a "
            "calibrated group, in units of the GUM u. Which interval to use: for the flow-bench fit's share (the Cd "
            "group) the GUM one, because its coefficients are correlated almost to 1 and Eq. 27 bends along that "
            "ridge, so Gaussian draws of them spread a prediction wider than repeated benches spread the fit (the "
            "parametric bootstrap and coverage studies of <code>benchmarks/bench_coverage.py</code>, "
            "<code>--only routes</code> and <code>--only prediction</code>); for the other groups, the Monte Carlo "
            "one where the second-order term is a sizeable fraction of u.</p>"
        )
        out.append(coverage_note(coverage_of(results), "prediction"))
        out.append(figures(results, root, name))
    return "".join(out)


def force_budget_section(results: dict) -> str:
    """The flow forces by the paper's method and the model's, and the paper's Figure 16, against Section 5.

    Parameters
    ----------
    results : dict
        The content of ``results.json``; its ``"force_budget"`` entry (forces [N]) is shown.

    Returns
    -------
    str
        The HTML section, with a "not available" note when the pump predictions did not run.
    """
    fb = results.get("force_budget")
    out = ["<h2 id='forces'>Force budget: the paper's Section 5 claims</h2>"]
    if not fb:
        return "".join(out) + "<p>Not available (the pump predictions did not run).</p>"
    paper = fb["paper"]
    out.append(
        "<p>The paper neglects the flow forces and stiction. The flow forces it estimates from the measured "
        "position, assuming that the flow is the volume the disc sweeps (Q = A<sub>valve</sub> v and dQ/dt = "
        "A<sub>valve</sub> dv/dt in Eqs. 18-19, L = d<sub>port</sub>): "
        f"{num(paper['steady_flow_n'])} and {num(paper['transient_flow_n'])} N at the {esc(paper['valve'])} "
        f"valve's opening ({esc(paper['condition'])}) against a pressure force above "
        f"{num(paper['pressure_n_above'])} N. Below, that estimate from the traces (the positions the contact "
        f"fits use; {esc(fb.get('smoothing') or '-')}) beside the model's own (its valve flow, Eqs. 23-24, "
        "over the main opening of the nominal revolution: lift-off to the stop). A flow force below "
        f"{num(100 * fb['threshold'])} % of the largest pressure force in the same phase counts as negligible.</p>"
    )
    out.append(_reproduced(fb))
    rows = []
    for c, valves in fb["conditions"].items():
        for v, t in valves.items():
            m, tr = t["model"], t["traces"]
            if tr:
                transient = (
                    f"{num(tr['transient_flow_n'], 3)} <span class='note'>({num(tr['window_ms'], 2)} ms; "
                    f"{num(tr['doubled_window_transient_flow_n'], 3)} over twice that)</span>"
                )
                traces = [num(tr["steady_flow_n"], 3), transient, _verdict(t["traces_verdict"], tr["pressure_n"])]
            else:
                traces = ["-", f"<span class='note'>{esc(t['traces_note'])}</span>", "-"]
            rows.append(
                [
                    esc(c),
                    esc(v),
                    *traces,
                    num(m.get("steady_flow_n"), 3),
                    num(m.get("transient_flow_n"), 3),
                    num(m.get("disc_motion_transient_flow_n"), 3),
                    num(m.get("transient_peak_after_lift_off_deg"), 2),
                    num(m.get("beyond_lift_off_transient_flow_n"), 3),
                    num(m.get("sampled_transient_flow_n"), 3),
                    _verdict(t["model_verdict"], m.get("pressure_n")),
                ]
            )
    excluded = next(
        (t["model"].get("lift_off_excluded_deg") for vs in fb["conditions"].values() for t in vs.values()), None
    )
    head = [
        "condition",
        "valve",
        "traces: steady [N]",
        "transient [N] (window)",
        "flow forces / pressure",
        "model: steady [N]",
        "transient [N]",
        "the disc's motion alone [N]",
        "peak [deg after lift-off]",
        f"beyond the first {num(excluded)} deg [N]",
        "sampled like the traces [N]",
        "flow forces / pressure",
    ]
    out.append(table(head, rows, left=2))
    out.append(_why(fb))
    out.append(_figure16(fb))
    return "".join(out)


def _verdict(verdict: dict, pressure: float | None) -> str:
    if verdict["negligible"] is None:
        return "-"
    share = f" ({num(100 * verdict['flow_ratio'], 2)} % of {num(pressure, 3)} N)"
    if verdict["negligible"]:
        return f"<span class='ok'>negligible</span>{share}"
    return f"<span class='failed'>not negligible</span>{share}"


def _reproduced(fb: dict) -> str:
    """The paper's numbers against the traces' at its condition and valve, with the tolerance we accept."""
    paper, rep = fb["paper"], fb.get("reproduced")
    row = fb["conditions"].get(paper["condition"], {}).get(paper["valve"])
    if not rep or not row:
        why = row["traces_note"] if row else f"no {paper['condition']} condition in the pump recipe"
        return f"<p class='note'>The paper's estimate could not be reproduced here: {esc(why)}.</p>"
    tr, f = row["traces"], paper["tolerance_factor"]
    verdict = "<span class='ok'>within</span>" if rep["within_tolerance"] else "<span class='failed'>outside</span>"
    synthetic = (
        " The traces are <b>SYNTHETIC</b> (generated by this model with its Table 1 parameters, 3 µm position "
        "noise, at 10 kHz), not the paper's measurements: they test the method and cannot confirm the paper's "
        "numbers."
        if tr.get("synthetic")
        else ""
    )
    return (
        f"<p><b>The paper's estimate reproduced</b> ({esc(paper['condition'])}, {esc(paper['valve'])} valve, "
        f"{tr['openings']} openings of {esc(Path(tr['source']).name)}): {num(tr['steady_flow_n'], 3)} N steady and "
        f"{num(tr['transient_flow_n'], 3)} N transient against the paper's {num(paper['steady_flow_n'])} and "
        f"{num(paper['transient_flow_n'])} N (ratios {rep['ratios']['steady_flow_n']:.2f} and "
        f"{rep['ratios']['transient_flow_n']:.2f}), with a largest pressure force of {num(tr['pressure_n'], 3)} N "
        f"over the same samples: {verdict} the factor of {num(f)} we accept, because the transient force moves "
        f"by more than that with the differentiation's window (which the paper does not give): "
        f"{num(tr['transient_flow_n'], 3)} N over {num(tr['window_ms'], 2)} ms, "
        f"{num(tr['doubled_window_transient_flow_n'], 3)} N over twice that.{synthetic}</p>"
    )


def _why(fb: dict) -> str:
    """Why the model's numbers differ from the paper's method, measured at the paper's condition and valve."""
    paper = fb["paper"]
    valves = fb["conditions"].get(paper["condition"]) or next(iter(fb["conditions"].values()), {})
    row = valves.get(paper["valve"])
    if not row or "disc_motion_transient_flow_n" not in row["model"]:
        return ""
    m, tr = row["model"], row["traces"]
    orifice = 100 * (m["transient_flow_n"] - m["disc_motion_transient_flow_n"]) / m["transient_flow_n"]
    out = (
        f"<p><b>Why the model's numbers differ</b> ({esc(paper['valve'])} valve): not the flow relation. The "
        f"disc's motion alone gives {num(m['disc_motion_transient_flow_n'], 3)} of the model's "
        f"{num(m['transient_flow_n'], 3)} N (the orifice flow changes it by {num(orifice, 2)} %). The peak is "
        f"{num(m['transient_peak_after_lift_off_deg'], 2)} deg after lift-off: the disc, pressed into the soft "
        f"seat by the load pressure (Eq. 15 as printed), leaves it at up to {num(m['max_speed_m_s'], 2)} m/s and "
        f"rings on it at up to {m['max_acceleration_m_s2']:.0f} m/s²; beyond the first "
        f"{num(m['lift_off_excluded_deg'])} deg of the opening the model's transient force is "
        f"{num(m['beyond_lift_off_transient_flow_n'], 3)} N."
    )
    if tr and m.get("sampled_transient_flow_n") is not None:
        out += (
            f" A position record at {num(tr['sample_rate_hz'] / 1e3, 3)} kHz differentiated over "
            f"{num(tr['window_ms'], 2)} ms does not resolve that burst: the model's own position sampled and "
            f"smoothed the same way gives {num(m['sampled_transient_flow_n'], 3)} N, like the traces' "
            f"{num(tr['transient_flow_n'], 3)} N. The paper's method therefore measures the record's resolution "
            "where the disc leaves the seat, not the force the model has."
        )
    inlet = valves.get("inlet", {})
    if inlet.get("model_verdict", {}).get("negligible") is False:
        ratio = inlet["model_verdict"]["flow_ratio"]
        out += (
            f" At the inlet valve the pressure force while it opens is only {num(inlet['model']['pressure_n'], 2)} N, "
            f"so its flow forces are {num(100 * ratio, 2)} % of it (the paper discusses the delivery valve only)."
        )
    return out + "</p>"


def _figure16(fb: dict) -> str:
    """Stiction: the paper's Figure 16 argument reproduced, as a table beside the figure."""
    out = ["<h3>Stiction: the paper's Figure 16</h3>"]
    f16 = fb.get("figure16")
    if not f16:
        return "".join(out) + "<p>Not available (no baseline condition in the pump recipe).</p>"
    out.append(
        "<p>Eq. 16 grows as 1/(x + h)³ with a minimum film h the paper could not measure, so (its Figure 16) it "
        "ran the model with stiction for a range of h and compared the inlet valve's opening with the measured "
        f"one. Reproduced at {esc(f16['condition'])} (the figure <i>pump_stiction</i> among the pump figures "
        f"above; each run a cyclic steady state, {num(f16['wall_time_s'], 2)} s in all): the crank angle at which "
        "the lift first reaches half the stop, the RMS difference from the trace over "
        f"{num(f16['window_deg'][0])}-{num(f16['window_deg'][1])} deg, and the largest stiction force while the "
        "disc is off seat and stop.</p>"
    )
    free = f16["stiction_free"]
    rows = [
        [
            "no stiction",
            num(free["converged"]),
            num(free["half_lift_deg"], 4),
            "-",
            num(free["rms_vs_traces_mm"], 2),
            "-",
            "-",
        ]
    ]
    for r in f16["runs"]:
        ok = r.get("consistent_with_traces")
        rows.append(
            [
                f"h = {num(r['film_m'] * 1e6)} µm",
                num(r["converged"]),
                num(r["half_lift_deg"], 4),
                num(r["delay_deg"], 3),
                num(r["rms_vs_traces_mm"], 2),
                num(r["max_stiction_n"], 3),
                "-" if ok is None else "<span class='ok'>yes</span>" if ok else "<span class='failed'>no</span>",
            ]
        )
    if f16["traces"]:
        what = "trace (SYNTHETIC)" if f16["traces_synthetic"] else "trace"
        rows.append([f"{what}: {esc(Path(f16['traces']).name)}", "", num(f16["traces_half_lift_deg"], 4),
                     "", "", "", ""])  # fmt: skip
    head = [
        "model",
        "converged",
        "half lift [deg after TDC]",
        "delay [deg]",
        "RMS from the trace [mm]",
        "largest stiction [N]",
        "consistent with the trace",
    ]
    out.append(table(head, rows))
    films = [r for r in f16["runs"] if r["rms_vs_traces_mm"] is not None]
    if films and free["rms_vs_traces_mm"]:
        worst = min(r["rms_vs_traces_mm"] for r in films) / free["rms_vs_traces_mm"]
        ruled = [r for r in films if r.get("consistent_with_traces") is False]
        assumed = [t["stiction_at_assumed_film_n"] for vs in fb["conditions"].values() for t in vs.values()]
        h = fb.get("stiction_film_h_m")
        out.append(
            f"<p>{len(ruled)} of {len(films)} films depart from the trace by more than twice the stiction-free "
            f"model's RMS ({num(free['rms_vs_traces_mm'] * 1e3, 2)} µm, the trace's noise: the model fits it), the "
            f"closest by {num(worst, 2)} times it. As in the paper, the measurement favours the model without "
            "stiction: Eq. 16 with a parallel film this thin does not act (the film is thicker, or the disc tilts "
            "as it opens), and the stiction force is no term of the budget"
            + (
                f". Evaluated on the stiction-free motion at the parameter set's assumed h = {num(h * 1e6, 3)} µm, "
                f"Eq. 16 would give {num(min(assumed), 2)}-{num(max(assumed), 2)} N: a force that, acting, holds "
                "the disc on its seat, as the runs above show."
                if h and assumed and all(a is not None for a in assumed)
                else "."
            )
            + "</p>"
        )
    return "".join(out)


def budgets_section(stages: Mapping) -> str:
    """Each calibrated group's share of the first-order (GUM) variance of every prediction.

    Parameters
    ----------
    stages : Mapping of str to StageResult
        The stages by name; the successful ``pump`` ones are shown.

    Returns
    -------
    str
        The HTML section, one table per pump stage.
    """
    out = ["<h2 id='budgets'>Uncertainty budgets: what drives each prediction's interval</h2>"]
    for st in stages.values():
        if st.kind != "pump" or not st.ok:
            continue
        d = st.data
        groups = [g.name for g in d.groups]
        rows = []
        for c, entry in d.predictions.conditions.items():
            for p in entry.predictions.values():
                share = p.gum.budget_share
                top = max(share, key=share.get) if share else "-"
                percent = [num(100 * share[g], 3) for g in groups]
                rows.append([esc(c), esc(p.label), *percent, f"<b>{esc(top)}</b>"])
        out.append(
            table(["condition", "prediction"] + [f"{g} [%]" for g in groups] + ["dominant"], rows, left=2)
            + "<p class='note'>Share of the first-order variance; the groups are independent, so the shares add up "
            "to 100 %.</p>"
        )
    return "".join(out)
