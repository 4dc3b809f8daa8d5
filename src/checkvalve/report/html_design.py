"""The report page's "What to measure next" section: the flow-bench plan and the rig plans of the design stages."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from checkvalve.report.markup import esc, figures, num, status, table

__all__ = ["design_section"]


def _cd_design(d) -> str:
    """One flow-bench design (:class:`checkvalve.design.cd_result.CdDesignRecord`) as a paragraph and two tables."""
    pump, bench = d.pump, d.bench
    outside = ", ".join(
        f"{esc(c)} {num(100 * pump.extrapolation_below[c], 3)} % / {num(100 * pump.extrapolation_above[c], 3)} %"
        for c in pump.conditions
    )
    where = (
        f"the Reynolds range the pump visits at {esc(', '.join(pump.conditions))} (Re {num(pump.low, 3)} to "
        f"{num(pump.high, 3)}, the 0.5 and 99.5 % points of the open-valve time)"
        if pump.source == "simulated"
        else f"the given Reynolds range Re {num(pump.low, 3)} to {num(pump.high, 3)}"
    )
    out = [
        f"<p>{esc(d.criterion)}-optimal plan of {d.n_runs} bench runs for {where}, at {esc(d.estimate_source)}; "
        f"the current bench ({esc(bench.source)}, {bench.n_runs} runs) covers Re {num(bench.reynolds_range[0], 3)} "
        f"to {num(bench.reynolds_range[1], 3)}."
        + (
            f" Extrapolated today (open-valve time below / above the bench's range): {outside}."
            if pump.source == "simulated"
            else ""
        )
        + f" The plan lowers the mean standard deviation of the predicted Cd over the range by a factor "
        f"<b>{num(d.sd_factor, 3)}</b> ({esc(d.solver)} {esc(d.status)}; the exact plan reaches "
        f"{num(100 * d.efficiency, 4)} % of the approximate optimum).</p>"
    ]
    out.append(
        table(
            ["opening [mm]", "flow [L/min]", "Re [-]", "predicted dP [kPa]", "runs"],
            [
                [num(p.opening_mm), num(p.flow_lpm), num(p.reynolds, 3), num(p.pressure_drop_kpa), p.runs]
                for p in d.plan
            ],
            left=0,
        )
    )
    now, plan = d.current_prediction, d.plan_prediction
    rows = [[f"std. error of {esc(n)} [-]", num(now.stderr[n], 3), num(plan.stderr[n], 3)] for n in now.stderr]
    rows += [
        ["mean sd of Cd over the range [-]", num(now.cd_sd_mean, 3), num(plan.cd_sd_mean, 3)],
        ["max sd of Cd over the range [-]", num(now.cd_sd_max, 3), num(plan.cd_sd_max, 3)],
    ]
    out.append(table(["predicted (absolute sigma)", "current bench", "plan"], rows))
    return "".join(out)


def _contact_design(d) -> str:
    """One rig design (:class:`checkvalve.design.contact_result.ContactDesign`): the answers and the errors."""
    plan = ", ".join(f"{esc(n)}: {k}" for n, k in d.plan.items() if k)
    out = [
        f"<p>{esc(d.valve)} valve, {d.revolutions} revolutions, "
        f"{esc('A-optimal for ' + d.target if d.target else d.criterion + '-optimal')} over {len(d.candidates)} "
        f"conditions: <b>{plan}</b>; by the D-criterion {num(d.d_ratio, 3)} times the information per parameter of "
        f"the same revolutions spent on the paper's three conditions.</p><ul>"
        + "".join(f"<li><b>{esc(c.contact)}</b>: {esc(c.explanation)}</li>" for c in d.contacts)
        + "</ul>"
    ]
    rows = [
        [
            esc(p.name),
            num(p.value),
            num(p.se_plan_percent, 3),
            esc(p.verdict_plan),
            num(p.se_paper_percent, 3),
            esc(p.verdict_paper),
            esc(p.unit),
        ]
        for p in d.parameters
    ]
    out.append(
        table(["parameter", "value", "se, plan [%]", "verdict, plan", "se, paper [%]", "verdict, paper", "unit"], rows)
    )
    return "".join(out)


_RENDER = {"design_cd": _cd_design, "design_contact": _contact_design}


def design_section(results: dict, stages: Mapping, root: Path) -> str:
    """What to measure next: each design stage's plan, its predicted precision against today's, its figure.

    Parameters
    ----------
    results, stages, root
        As in :func:`~checkvalve.report.html_pump.predictions_section`; only the ``design_cd`` and
        ``design_contact`` stages are shown.

    Returns
    -------
    str
        The HTML section; empty when there is no design stage.
    """
    shown = [(n, s) for n, s in stages.items() if s.kind in _RENDER]
    if not shown:
        return ""
    out = [
        "<h2 id='design'>What to measure next</h2><p>Optimal experiment designs on the Fisher information of "
        "each fit (cvxpy): the runs that shrink the uncertainty most where it matters, predicted for the plan "
        "and for today's data at the current estimate.</p>"
    ]
    for name, st in shown:
        out.append(f"<h3>{esc(name)} — {status(st.to_dict())}</h3>")
        if st.data is not None:
            out.append(_RENDER[st.kind](st.data))
        out.append(figures(results, root, name))
    return "".join(out)
