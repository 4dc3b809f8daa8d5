"""The result of a flow-bench design (:func:`checkvalve.design.cd.design_cd`): what ``cd_design.json`` keeps,
the plan's table (``plan.csv``) and the files of ``calibrate design cd``."""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from checkvalve.design.cd_range import RANGE_QUANTILES
from checkvalve.display import figure_method
from checkvalve.estimation.cd import CD_PARAMETER_NAMES, cd_standard_deviation
from checkvalve.schemas import Record, Recorded

if TYPE_CHECKING:
    from checkvalve.design.cd import PumpReynolds
    from checkvalve.design.optimal import ApproximateDesign, ExactDesign
    from checkvalve.estimation.cd_bench import BenchData

__all__ = [
    "ValveReynolds",
    "PumpRange",
    "BenchSummary",
    "CandidateGrid",
    "DesignPoint",
    "PlanPoint",
    "Prediction",
    "CdDesignRecord",
    "CdDesign",
    "PLAN_COLUMNS",
    "design_files",
]

_LPM = 60_000.0  # m^3/s -> L/min
#: approximate-design weights above this are listed
SHOWN_WEIGHT = 1e-3
#: the columns of plan.csv (``calibrate cd`` reads opening and flow_rate; the predictions it ignores)
PLAN_COLUMNS = ("run", "opening [mm]", "flow_rate [L/min]", "predicted_pressure_drop [kPa]", "predicted_reynolds [1]")


@dataclass(frozen=True)
class ValveReynolds(Record):
    """One valve at one condition while open: highest Re [-], open fraction of the revolution [-], and the
    fractions of its open time [-] below the current bench's lowest Re and above its highest (extrapolated)."""

    condition: str
    valve: str
    re_max: float
    open_fraction: float
    fraction_below_bench: float
    fraction_above_bench: float


@dataclass(frozen=True)
class PumpRange(Record):
    """The Reynolds range [-] the design serves: simulated (0.5 and 99.5 % points of the pooled, time-weighted
    open-valve distribution) or given (``--re-range``), its evaluation points, and the extrapolation today
    (per condition: fractions of the valves' open time below the bench's lowest Re and above its highest)."""

    source: str
    conditions: tuple[str, ...]
    low: float
    high: float
    quantiles: tuple[float, float] | None
    evaluation_points: int
    valves: tuple[ValveReynolds, ...]
    extrapolation_below: dict[str, float]
    extrapolation_above: dict[str, float]


@dataclass(frozen=True)
class BenchSummary(Record):
    """The current bench: its table, runs, openings [mm], flow range [L/min], Re range [-], highest dP [kPa]."""

    source: str
    sha256: str
    n_runs: int
    openings_mm: tuple[float, ...]
    flow_range_lpm: tuple[float, float]
    reynolds_range: tuple[float, float]
    max_pressure_drop_kpa: float


@dataclass(frozen=True)
class CandidateGrid(Record):
    """The candidates: opening levels [mm] times flow levels [L/min], those kept, those left out for a
    predicted pressure drop above the limit [kPa] (the bench's highest plus 10 %), and those dominated (at
    the same flow, an opening of smaller sigma: same gradient, less information)."""

    openings_mm: tuple[float, ...]
    flows_lpm: tuple[float, ...]
    n_candidates: int
    n_dropped_pressure_drop: int
    n_dominated: int
    pressure_drop_limit_kpa: float


@dataclass(frozen=True)
class DesignPoint(Record):
    """A candidate of the approximate design: opening [mm], flow [L/min], Re [-], dP [kPa], weight [-]."""

    opening_mm: float
    flow_lpm: float
    reynolds: float
    pressure_drop_kpa: float
    weight: float


@dataclass(frozen=True)
class PlanPoint(Record):
    """A setting of the exact plan: opening [mm], flow [L/min], Re [-], predicted dP [kPa], runs there."""

    opening_mm: float
    flow_lpm: float
    reynolds: float
    pressure_drop_kpa: float
    runs: int


@dataclass(frozen=True)
class Prediction(Record):
    """Predicted precision of a bench (absolute sigma): standard errors of Cd_inf, A, B, C [-] (B's and C's by
    the delta method from ln B, ln C), mean and max sd of the predicted Cd over the range [-], criterion."""

    n_runs: int
    stderr: dict[str, float]
    cd_sd_mean: float
    cd_sd_max: float
    criterion_value: float


@dataclass(frozen=True)
class CdDesignRecord(Record):
    """A flow-bench design as ``cd_design.json`` keeps it: criterion, solver, the estimate it was made at, the
    range, the candidates, the approximate and exact designs, the predicted precision of the plan and of the
    current bench (absolute sigma; ``calibrate cd`` scales by the reduced chi-square, expected 1)."""

    criterion: str
    solver: str
    status: str
    estimate: dict[str, float]
    estimate_source: str
    fluid: dict[str, float]
    bench: BenchSummary
    pump: PumpRange
    candidates: CandidateGrid
    approximate: tuple[DesignPoint, ...]
    plan: tuple[PlanPoint, ...]
    n_runs: int
    exchanges: int
    efficiency: float
    plan_prediction: Prediction
    current_prediction: Prediction
    sd_factor: float
    absolute_sigma: bool


@dataclass(frozen=True)
class CdDesign(Recorded):
    """A flow-bench design with its arrays (for the figure); ``to_record()`` is ``cd_design.json``.

    Information matrices are in the fit's coordinates (Cd_inf, A, ln B, ln C) [-], absolute sigma;
    ``candidate_*`` are the candidates kept (SI), ``exact.counts`` the runs at each.
    """

    record_type = CdDesignRecord

    criterion: str
    approximate: ApproximateDesign
    exact: ExactDesign
    estimate: np.ndarray
    estimate_source: str
    fluid: dict[str, float]
    bench: BenchData
    reynolds: PumpReynolds
    candidate_opening: np.ndarray
    candidate_flow: np.ndarray
    candidate_reynolds: np.ndarray
    candidate_pressure_drop: np.ndarray
    grid_openings: np.ndarray
    grid_flows: np.ndarray
    dropped: int
    dominated: int
    pressure_drop_limit: float
    information_plan: np.ndarray
    information_bench: np.ndarray
    bench_reynolds: np.ndarray
    values: dict[str, float]

    @property
    def n_runs(self) -> int:
        return int(self.exact.counts.sum())

    def covariance(self, which: str = "plan", natural: bool = True) -> np.ndarray:
        """Predicted covariance of the coefficients, the inverse information (absolute sigma).

        Parameters
        ----------
        which : {"plan", "current"}, optional
            The planned runs or the current bench.
        natural : bool, optional
            In (Cd_inf, A, B, C) by the delta method (default), else in (Cd_inf, A, ln B, ln C).

        Returns
        -------
        numpy.ndarray
            Shape (4, 4) [-].
        """
        M = self.information_plan if which == "plan" else self.information_bench
        C = np.linalg.inv(M)
        if not natural:
            return C
        D = np.diag([1.0, 1.0, self.estimate[2], self.estimate[3]])  # d(B, C)/d(ln B, ln C)
        return D @ C @ D

    def cd_sd(self, re, which: str = "plan") -> np.ndarray:
        """Predicted standard deviation of the fitted Cd [-] at Reynolds numbers ``re``.

        Parameters
        ----------
        re : array_like
            Reynolds numbers [-].
        which : {"plan", "current"}, optional
            The planned runs or the current bench.

        Returns
        -------
        numpy.ndarray
            ``sqrt(g^T M^-1 g)`` [-], shape of ``re``.
        """
        return cd_standard_deviation(re, self.estimate, self.covariance(which))

    def _prediction(self, which: str) -> Prediction:
        C = self.covariance(which)
        on_points = self.cd_sd(self.reynolds.points, which)
        dense = self.cd_sd(np.geomspace(self.reynolds.low, self.reynolds.high, 200), which)
        n = self.n_runs if which == "plan" else len(self.bench)
        se = np.sqrt(np.diag(C))
        return Prediction(
            n,
            {k: float(v) for k, v in zip(CD_PARAMETER_NAMES, se, strict=True)},
            float(np.mean(on_points)),
            float(max(np.max(on_points), np.max(dense))),
            float(self.values[which]),
        )

    @property
    def efficiency(self) -> float:
        """The exact plan against the approximate optimum at the same runs [-] (1: as good; below 1: worse).

        For I and A the ratio of the variances (approximate / exact); for D the ratio of the determinants
        to the power 1/p.
        """
        a, e = self.approximate.value, self.exact.value  # both at the plan's number of runs
        if self.criterion == "D":
            return float(np.exp((e - a) / len(self.estimate)))
        return float(a / e)

    @property
    def sd_factor(self) -> float:
        """Mean sd of Cd over the range, current bench / plan [-] (above 1: the plan is better)."""
        return float(np.mean(self.cd_sd(self.reynolds.points, "current")) / np.mean(self.cd_sd(self.reynolds.points)))

    def plan_runs(self) -> list[tuple[str, float, float, float, float]]:
        """The plan, one row per run, by opening then increasing flow.

        One disc setting at a time: changing the opening means re-shimming the disc, the slow step, so
        all runs at one opening are made together; within it the flow only rises, so the flow control
        is swept one way (no hysteresis) and the pressure drop approaches the transducer's range from
        below.

        Returns
        -------
        list of tuple
            ``(run, opening [mm], flow [L/min], predicted dP [kPa], predicted Re [-])``.
        """
        order = np.lexsort((self.candidate_flow, self.candidate_opening))
        rows, k = [], 0
        for i in order:
            for _ in range(int(self.exact.counts[i])):
                k += 1
                x_mm = self.candidate_opening[i] * 1e3
                rows.append(
                    (
                        f"p{k:03d}-x{x_mm:.3f}",
                        float(x_mm),
                        float(self.candidate_flow[i] * _LPM),
                        float(self.candidate_pressure_drop[i] / 1e3),
                        float(self.candidate_reynolds[i]),
                    )
                )
        return rows

    def plan_csv(self) -> str:
        """``plan.csv``: comment lines, then :data:`PLAN_COLUMNS`, one row per run."""
        out = io.StringIO()
        out.write(f"# flow-bench plan: {self.n_runs} runs, {self.criterion}-optimal for the Cd correlation (Eq. 27)\n")
        out.write("# add the measured pressure_drop [kPa] column (and measured flows) and run `calibrate cd`;\n")
        out.write("# the predicted_* columns (at the current estimate) are ignored by it\n")
        out.write(",".join(PLAN_COLUMNS) + "\n")
        for run, x, q, dp, re in self.plan_runs():
            out.write(f"{run},{x:.4f},{q:.5f},{dp:.4f},{re:.3f}\n")
        return out.getvalue()

    def to_record(self) -> CdDesignRecord:
        """``cd_design.json``'s content (see :class:`CdDesignRecord`)."""
        b, rng = self.bench, self.reynolds
        re_b = self.bench_reynolds
        bench_range = (float(np.min(re_b)), float(np.max(re_b)))
        outside = rng.fraction_outside(*bench_range)
        valves = tuple(
            ValveReynolds(
                c,
                v,
                float(np.max(s)) if s.size else 0.0,
                rng.open_fraction[(c, v)],
                *rng.fraction_outside(*bench_range, valve=v)[c],
            )
            for (c, v), s in rng.samples.items()
        )
        w = self.approximate.weights
        keep = np.flatnonzero(w > SHOWN_WEIGHT)
        approx = tuple(self._point(i, weight=float(w[i])) for i in keep)
        plan = tuple(self._point(i, runs=int(self.exact.counts[i])) for i in np.flatnonzero(self.exact.counts))
        a = self.approximate
        return CdDesignRecord(
            criterion=self.criterion,
            solver=a.solver,
            status=a.status,
            estimate={k: float(v) for k, v in zip(CD_PARAMETER_NAMES, self.estimate, strict=True)},
            estimate_source=self.estimate_source,
            fluid=dict(self.fluid),
            bench=BenchSummary(
                b.source,
                b.sha256,
                len(b),
                tuple(sorted({round(float(x) * 1e3, 6) for x in b.opening})),
                (float(np.min(b.flow_rate) * _LPM), float(np.max(b.flow_rate) * _LPM)),
                (float(np.min(re_b)), float(np.max(re_b))),
                float(np.max(b.pressure_drop) / 1e3),
            ),
            pump=PumpRange(
                rng.source,
                rng.conditions,
                rng.low,
                rng.high,
                RANGE_QUANTILES if rng.source == "simulated" else None,
                int(rng.points.size),
                valves,
                {c: lo for c, (lo, _) in outside.items()},
                {c: hi for c, (_, hi) in outside.items()},
            ),
            candidates=CandidateGrid(
                tuple(float(x * 1e3) for x in self.grid_openings),
                tuple(float(q * _LPM) for q in self.grid_flows),
                int(self.candidate_flow.size),
                self.dropped,
                self.dominated,
                self.pressure_drop_limit / 1e3,
            ),
            approximate=approx,
            plan=plan,
            n_runs=self.n_runs,
            exchanges=int(self.exact.exchanges),
            efficiency=self.efficiency,
            plan_prediction=self._prediction("plan"),
            current_prediction=self._prediction("current"),
            sd_factor=self.sd_factor,
            absolute_sigma=True,
        )

    def _point(self, i: int, *, weight: float | None = None, runs: int | None = None):
        args = (
            float(self.candidate_opening[i] * 1e3),
            float(self.candidate_flow[i] * _LPM),
            float(self.candidate_reynolds[i]),
            float(self.candidate_pressure_drop[i] / 1e3),
        )
        return DesignPoint(*args, weight) if weight is not None else PlanPoint(*args, runs)

    def summary(self) -> str:
        """The printed report: range, candidates, the plan, predicted precision now and with the plan."""
        d = self.to_record()
        r, c, b = d.pump, d.candidates, d.bench
        a = d.approximate
        lines = [
            f"Flow-bench design for the Cd correlation (Eq. 27): {d.criterion}-optimal, {d.n_runs} runs "
            f"({d.solver}, {d.status}; {d.exchanges} exchanges)",
            f"  at the estimate of {d.estimate_source}: " + ", ".join(f"{k} {v:.4g}" for k, v in d.estimate.items()),
            f"  current bench {b.source or '(data)'}: {b.n_runs} runs, Re {b.reynolds_range[0]:.3g} to "
            f"{b.reynolds_range[1]:.3g}, highest dP {b.max_pressure_drop_kpa:.4g} kPa",
        ]
        if r.source == "simulated":
            lines.append(
                f"  pump range Re {r.low:.3g} to {r.high:.3g} (0.5 and 99.5 % of the open-valve time of "
                f"{', '.join(r.conditions)}; {r.evaluation_points} evaluation points)"
            )
            for v in r.valves:
                lines.append(
                    f"    {v.condition:14s} {v.valve:9s} Re max {v.re_max:7.1f}, open {100 * v.open_fraction:5.1f} % "
                    f"of the revolution, of that {100 * v.fraction_below_bench:5.2f} % below the bench's Re min "
                    f"and {100 * v.fraction_above_bench:5.2f} % above its Re max"
                )
            lines.append(
                "  extrapolation today (open-valve time below the bench's Re min / above its Re max): "
                + ", ".join(
                    f"{k} {100 * r.extrapolation_below[k]:.1f} % / {100 * r.extrapolation_above[k]:.2f} %"
                    for k in r.conditions
                )
            )
        else:
            lines.append(
                f"  range Re {r.low:.3g} to {r.high:.3g} (--re-range, {r.evaluation_points} log-uniform points)"
            )
        lines += [
            f"  candidates: {len(c.openings_mm)} openings {c.openings_mm[0]:.3g}-{c.openings_mm[-1]:.3g} mm x "
            f"{len(c.flows_lpm)} flows {c.flows_lpm[0]:.3g}-{c.flows_lpm[-1]:.3g} L/min; "
            f"{c.n_dropped_pressure_drop} left out above the dP limit {c.pressure_drop_limit_kpa:.4g} kPa, "
            f"{c.n_dominated} dominated (same flow, larger sigma), {c.n_candidates} designed over",
            f"  approximate design ({len(a)} points of weight > {SHOWN_WEIGHT:g}):",
        ]
        lines += [
            f"    x {p.opening_mm:6.3f} mm  Q {p.flow_lpm:8.4f} L/min  Re {p.reynolds:7.2f}  "
            f"dP {p.pressure_drop_kpa:8.2f} kPa  weight {p.weight:.3f}"
            for p in a
        ]
        lines.append(
            f"  exact plan ({d.n_runs} runs, efficiency {d.efficiency:.4f} of the approximate optimum; plan.csv "
            "lists them by opening, then rising flow):"
        )
        lines += [
            f"    x {p.opening_mm:6.3f} mm  Q {p.flow_lpm:8.4f} L/min  Re {p.reynolds:7.2f}  "
            f"dP {p.pressure_drop_kpa:8.2f} kPa  x {p.runs} runs"
            for p in d.plan
        ]
        lines.append("  predicted precision (absolute sigma; the fit scales by the reduced chi-square, expected 1):")
        lines.append(f"    {'':22s}{'current':>12s}{'plan':>12s}")
        cur, new = d.current_prediction, d.plan_prediction
        for k in CD_PARAMETER_NAMES:
            lines.append(f"    std. error {k:11s}{cur.stderr[k]:12.4g}{new.stderr[k]:12.4g}   [-]")
        lines.append(f"    mean sd of Cd        {cur.cd_sd_mean:12.4g}{new.cd_sd_mean:12.4g}   [-] over the range")
        lines.append(f"    max sd of Cd         {cur.cd_sd_max:12.4g}{new.cd_sd_max:12.4g}   [-] over the range")
        lines.append(f"  the plan lowers the mean sd of Cd over the range by a factor {d.sd_factor:.3g}")
        return "\n".join(lines)

    plot = figure_method("checkvalve.report.design_cd", {"design": "design_cd_figure"})


def design_files(result: CdDesign) -> dict[str, Callable[[Path], None]]:
    """The files of ``calibrate design cd``: name -> writer, for :func:`checkvalve.io.output.write_files`.

    Parameters
    ----------
    result : CdDesign
        The design.

    Returns
    -------
    dict of str to callable
        ``"cd_design.json"``, ``"plan.csv"`` and ``"design_cd.png"``, each ``writer(path)``.
    """
    from checkvalve.report.figures import save_figure

    text, table = result.to_json(), result.plan_csv()
    return {
        "cd_design.json": lambda p: Path(p).write_text(text),
        "plan.csv": lambda p: Path(p).write_text(table),
        "design_cd.png": lambda p: save_figure(result.plot(), p),
    }
