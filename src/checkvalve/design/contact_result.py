"""The records of a contact design (:func:`checkvalve.design.contact.design_contact`): ``contact_design.json``.

Every field is in SI unless its name carries the unit (``_rpm``, ``_mpa``, ``_um``, ``_n``); standard
errors are in the fit's coordinates (decades for the log-scale parameters,
:mod:`checkvalve.estimation.contact.settings`) and as a relative error [%] (``ln 10`` times the decades,
the fit's own conversion).
"""

from __future__ import annotations

from dataclasses import dataclass

from checkvalve.display import DisplayTable, HtmlDisplay, figure_method
from checkvalve.schemas import Record, entry

__all__ = ["DesignCandidate", "ParameterPrediction", "ContactAnswer", "ContactDesign"]


@dataclass(frozen=True)
class DesignCandidate(Record):
    """One operating condition, simulated at cyclic steady state, and the information of one revolution there.

    ``windows`` and ``samples_per_revolution`` count the firm-contact windows (per contact) the contact fit
    finds in a noise-free record of two revolutions; ``margin_n`` is the largest push onto the seat (stop)
    while the disc is there minus the noise threshold (``margin_sigmas`` times the pressure noise times
    the valve area) [N], null where the disc never gets there; ``information`` is the Fisher information
    of one revolution for the free parameters [decades^-2], the seating nuisance eliminated, no prior.
    """

    name: str
    speed_rpm: float
    charge_pressure_mpa: float
    load_pressure_target_mpa: float | None
    load_pressure_mean_mpa: float | None
    vo_area_m2: float | None
    vo_area_plausible: bool | None
    status: str  # "ok", or why the candidate has no information (failed simulation, ...)
    windows: dict[str, int]
    samples_per_revolution: dict[str, float]
    margin_n: dict[str, float | None]
    max_lift_mm: float | None
    information_diagonal: tuple[float, ...]
    information: tuple[tuple[float, ...], ...]
    planned_revolutions: int = 0
    seconds: float = 0.0


@dataclass(frozen=True)
class ParameterPrediction(Record):
    """A free parameter's predicted standard error and verdict under the plan and under the paper's conditions.

    ``se_*_decades`` is the Laplace standard error (every prior included, as the fit reports it); the
    verdict uses ``profile_se_*_decades``, the same with the parameter's own prior left out (the profile
    likelihood leaves it out): the Gaussian interval ``theta +- z se`` inside the search bounds
    (``bounds``, SI) is ``identifiable``, its lower (upper) end only ``lower_bound_only``
    (``upper_bound_only``), neither ``not_identifiable``. Null: infinite (no information).
    """

    name: str = entry(name=True)
    unit: str
    value: float
    bounds: tuple[float, float]
    se_plan_decades: float | None
    se_plan_percent: float | None
    profile_se_plan_decades: float | None
    verdict_plan: str
    se_paper_decades: float | None
    se_paper_percent: float | None
    profile_se_paper_decades: float | None
    verdict_paper: str


@dataclass(frozen=True)
class ContactAnswer(Record):
    """The answer for one contact (seat or stop): the conditions and revolutions that make its free
    parameters identifiable (``answer = "plan"``, ``plan`` candidate name -> revolutions, the fewest
    revolutions found), or ``"none"`` with the reason and what would change it (``explanation``)."""

    contact: str = entry(name=True)
    parameters: tuple[str, ...]
    answer: str
    revolutions: int | None
    plan: dict[str, int]
    explanation: str


@dataclass(frozen=True)
class ContactDesign(HtmlDisplay, Record):
    """Which rig conditions, and how many revolutions, identify a valve's seat and stop (``contact_design.json``).

    The plan (``plan``: candidate name -> revolutions) is the exact ``criterion``-optimal design of
    ``revolutions`` revolutions over ``candidates`` (``"D"``, or ``"A"`` for one ``target``), the
    prior ``prior_decades`` per log parameter included; ``paper_plan`` spends the same revolutions evenly
    on the paper's three conditions (``paper_conditions``); ``d_ratio`` is ``(det M_plan / det
    M_paper)^(1/p)`` (above 1: the plan is better by the D-criterion).
    """

    valve: str
    free: tuple[str, ...]
    criterion: str
    target: str | None
    revolutions: int
    fit_source: str | None
    position_sigma_um: float
    pressure_sigma_kpa: float
    margin_sigmas: float
    noise_force_n: float
    seating_sigma_um: float
    prior_decades: float
    level: float
    sample_rate_hz: float
    candidates: tuple[DesignCandidate, ...]
    paper_conditions: tuple[DesignCandidate, ...]
    solver: str
    status: str
    exchanges: int
    criterion_value: float
    plan: dict[str, int]
    paper_plan: dict[str, int]
    d_ratio: float
    parameters: tuple[ParameterPrediction, ...]
    contacts: tuple[ContactAnswer, ...]
    wall_time_s: float
    seconds_per_candidate: float
    warnings: tuple[str, ...] = ()

    def prediction(self, name: str) -> ParameterPrediction:
        """The prediction for free parameter ``name``.

        Parameters
        ----------
        name : str
            A free parameter, e.g. ``"k_seat"``.

        Returns
        -------
        ParameterPrediction
            Its standard errors and verdicts under the plan and the paper's conditions.

        Raises
        ------
        StopIteration
            ``name`` is not a free parameter of the design.
        """
        return next(p for p in self.parameters if p.name == name)

    def answer(self, contact: str) -> ContactAnswer:
        """The answer for ``contact`` (``"seat"`` or ``"stop"``).

        Parameters
        ----------
        contact : str
            ``"seat"`` or ``"stop"``.

        Returns
        -------
        ContactAnswer
            The plan that identifies it, or why none in range does.

        Raises
        ------
        StopIteration
            No free parameter of the design belongs to ``contact``.
        """
        return next(c for c in self.contacts if c.contact == contact)

    def summary(self) -> str:
        """The design as text: candidates, the plan, the predicted errors and verdicts, the answers [units given]."""
        what = f"A-optimal for {self.target}" if self.target else f"{self.criterion}-optimal"
        out = [
            f"{self.valve} valve contact design ({what}, {self.revolutions} revolution(s), free "
            f"{', '.join(self.free)}; noise {self.position_sigma_um:.3g} um, dP {self.pressure_sigma_kpa:.3g} kPa; "
            f"firm contact beyond {self.noise_force_n:.3g} N; {self.wall_time_s:.1f} s, "
            f"{self.seconds_per_candidate:.2f} s per candidate)",
            f"  {'candidate':26s}{'rpm':>7s}{'P_load':>8s}{'(CdA)_vo':>10s}{'seat':>6s}{'stop':>6s}"
            f"{'stop margin':>12s}  planned",
            f"  {'':26s}{'':>7s}{'[MPa]':>8s}{'[m^2]':>10s}{'[win]':>6s}{'[win]':>6s}{'[N]':>12s}",
        ]
        for c in (*self.candidates, *self.paper_conditions):
            m = c.margin_n.get("stop")
            vo = "-" if c.vo_area_m2 is None else f"{c.vo_area_m2:.3g}" + ("" if c.vo_area_plausible else "*")
            load = "-" if c.load_pressure_mean_mpa is None else f"{c.load_pressure_mean_mpa:.3f}"
            out.append(
                f"  {c.name:26s}{c.speed_rpm:7.1f}{load:>8s}{vo:>10s}{c.windows.get('seat', 0):6d}"
                f"{c.windows.get('stop', 0):6d}{'-' if m is None else f'{m:+.2f}':>12s}  "
                + (str(c.planned_revolutions) if c in self.candidates else f"(paper: {self.paper_plan.get(c.name, 0)})")
                + ("" if c.status == "ok" else f"  [{c.status}]")
            )
        if any(c.vo_area_plausible is False for c in (*self.candidates, *self.paper_conditions)):
            out.append("  * (Cd A)_vo outside Table 1's plausible range")
        out.append(
            f"\n  plan: {', '.join(f'{n}: {k}' for n, k in self.plan.items())} ({self.solver} {self.status}, "
            f"{self.exchanges} exchange(s)); D-ratio against the paper's conditions {self.d_ratio:.3g}"
        )
        out.append(f"\n  {'parameter':10s}{'value':>11s}{'se plan':>22s}  {'verdict':18s}{'se paper':>22s}  verdict")
        for p in self.parameters:
            out.append(
                f"  {p.name:10s}{p.value:11.4g} {_se(p.se_plan_decades, p.se_plan_percent):>22s}  "
                f"{p.verdict_plan:18s}{_se(p.se_paper_decades, p.se_paper_percent):>22s}  {p.verdict_paper}"
                f"  [{p.unit}]"
            )
        for c in self.contacts:
            out.append(f"\n  {c.contact} ({', '.join(c.parameters)}): {c.explanation}")
        out += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(out)

    def _display_table(self) -> DisplayTable:
        """The notebook's table (:class:`checkvalve.display.HtmlDisplay`): each parameter's errors and verdicts."""
        return DisplayTable(
            self.summary().splitlines()[0],
            ("parameter", "value", "se plan [dec]", "verdict plan", "se paper [dec]", "verdict paper", "unit"),
            tuple(
                (p.name, p.value, p.se_plan_decades, p.verdict_plan, p.se_paper_decades, p.verdict_paper, p.unit)
                for p in self.parameters
            ),
            tuple(f"{c.contact}: {c.explanation}" for c in self.contacts),
        )

    plot = figure_method("checkvalve.report.design_contact", {"design": "design_contact_figure"})


def _se(decades: float | None, percent: float | None) -> str:
    if decades is None:
        return "inf"
    return f"{decades:.3g} dec ({percent:.3g} %)"
