"""The main result file of each stage, typed: a calibration's record plus what the stage adds (provenance,
the scale-factor sensitivity, the pump's calibrated groups ...).

One :class:`checkvalve.schemas.Record` per file; :data:`STAGE_RESULTS` names the class of each stage kind,
which :mod:`checkvalve.workflow.runner` loads a stage's result with and ``python -m checkvalve.schemas``
writes the schemas of.
"""

from __future__ import annotations

from dataclasses import dataclass

from checkvalve.design.cd_result import CdDesignRecord
from checkvalve.design.contact_result import ContactDesign
from checkvalve.estimation.cd_result import CdFitRecord
from checkvalve.estimation.contact.result import ContactFitRecord
from checkvalve.estimation.optics_result import LtsRecord, RefractiveRecord
from checkvalve.io.rig.summary import ImportSummary
from checkvalve.schemas import Record, entry
from checkvalve.workflow.calibrated import HeldParameter
from checkvalve.workflow.prediction_records import Propagation

__all__ = [
    "FileRef",
    "ImportProvenance",
    "ImportStageResult",
    "OpticsProvenance",
    "RefractiveStageResult",
    "LtsStageResult",
    "CdProvenance",
    "CdStageResult",
    "ScaleFactorSensitivity",
    "ContactProvenance",
    "ContactStageResult",
    "PumpGroup",
    "ForceTerms",
    "ValveTiming",
    "Table6",
    "NominalRun",
    "TraceFlowForces",
    "ModelFlowForces",
    "FlowForceEstimate",
    "StictionRun",
    "Figure16",
    "ForceEstimates",
    "PumpStageResult",
    "STAGE_RESULTS",
]


@dataclass(frozen=True)
class FileRef(Record):
    """An input file and the SHA-256 of its bytes."""

    path: str
    sha256: str


# ----------------------------------------------------------------------------------------------
# import
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ImportProvenance(Record):
    """Who imported what: checkvalve's version, when, the recording and the channel map."""

    checkvalve: str
    created: str
    recording: FileRef
    map: FileRef


@dataclass(frozen=True)
class ImportStageResult(Record):
    """``import.json``: what became of each channel of a rig recording, and the provenance."""

    summary: ImportSummary = entry(inline=True)
    provenance: ImportProvenance


# ----------------------------------------------------------------------------------------------
# optics
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class OpticsProvenance(Record):
    """An optics calibration's input file (and its hash), Monte Carlo trials and seed; for the scale factors,
    the ``refractive.json`` whose indices were used."""

    checkvalve: str
    created: str
    input: str
    sha256: str
    monte_carlo_trials: int | str
    seed: int
    indices: str | None = entry(optional=True, default=None)


def _g4(x) -> str:
    return "-" if x is None else f"{x:.4g}"


@dataclass(frozen=True)
class RefractiveStageResult(Record):
    """``refractive.json``: the refractive index of each material (Eq. 30) with its uncertainties."""

    materials: dict[str, RefractiveRecord]
    provenance: OpticsProvenance

    def summary(self) -> str:
        """The indices as a table, with the paper's Table 3 beside them."""
        out = [
            f"Refractive indices from {self.provenance.input} (Eq. 30); "
            "uncertainties: Eq. 31 bound, GUM and Monte Carlo std",
            f"  {'material':16s}{'n':>9s}{'Eq.31 [%]':>11s}{'GUM [%]':>9s}{'MC [%]':>8s}{'MC 95% interval':>20s}"
            f"{'GUM ok':>8s}{'err [%]':>9s}   {'Table 3: n':>10s}{'Eq.31 [%]':>11s}{'err [%]':>9s}",
        ]
        for name, m in self.materials.items():
            mc, p = m.monte_carlo, m.paper
            lo, hi = mc.ci95
            out.append(
                f"  {name:16s}{m.n:9.4f}{m.u_eq31_percent:11.4f}{m.u_gum_percent:9.4f}"
                f"{mc.std_percent:8.4f}   [{lo:.4f}, {hi:.4f}]{'yes' if mc.gum_validated else 'no':>8s}"
                f"{_g4(m.error_percent):>9s}"
                f"   {_g4(p.get('paper_n')):>10s}{_g4(p.get('paper_u_eq31_percent')):>11s}"
                f"{_g4(p.get('paper_error_percent')):>9s}"
            )
        out.append(
            "  largest share of the GUM variance: "
            + "; ".join(f"{name} {m.dominant()}" for name, m in self.materials.items())
        )
        out.append(
            "  GUM ok: the GUM interval agrees with the Monte Carlo one within the JCGM 101 8 tolerance (2 digits)"
        )
        return "\n".join(out)


@dataclass(frozen=True)
class LtsStageResult(Record):
    """``lts.json``: the actual LTS scale factor of each manifold (Eqs. 32-41) with its uncertainties."""

    manifolds: dict[str, LtsRecord]
    provenance: OpticsProvenance

    def summary(self) -> str:
        """The scale factors as a table, with the paper's values beside them."""
        prov = self.provenance
        source = f"indices from {prov.indices}" if prov.indices else "indices from the geometry file"
        out = [
            f"LTS actual scale factors from {prov.input} (Eqs. 32-41; {source})",
            f"  {'manifold':10s}{'C_act [mm/V]':>13s}{'Eq.31 [%]':>11s}{'GUM [%]':>9s}{'MC [%]':>8s}{'GUM ok':>8s}"
            f"{'linearity [um]':>16s}{'oil gap [mm]':>14s}   {'paper [mm/V]':>12s}{'Eq.31 [%]':>11s}",
        ]
        for name, m in self.manifolds.items():
            mc, p = m.monte_carlo, m.paper
            out.append(
                f"  {name:10s}{m.scale_factor_mm_per_v:13.4f}{m.u_eq31_percent:11.4f}"
                f"{m.u_gum_percent:9.4f}{mc.std_percent:8.4f}{'yes' if mc.gum_validated else 'no':>8s}"
                f"{m.linearity_um:16.4f}"
                f"{m.oil_gap_mm:14.3f}   {_g4(p.get('paper_scale_factor')):>12s}"
                f"{_g4(p.get('paper_u_eq31_percent')):>11s}"
            )
        out.append(
            "  largest share of the GUM variance: "
            + "; ".join(f"{name} {m.dominant()}" for name, m in self.manifolds.items())
        )
        return "\n".join(out)


# ----------------------------------------------------------------------------------------------
# Cd and contact
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CdProvenance(Record):
    """checkvalve's version, when, and the fit's loss and number of starts."""

    checkvalve: str
    created: str
    loss: str
    starts: int


@dataclass(frozen=True)
class CdStageResult(Record):
    """``cd_fit.json``: the Cd calibration (Eq. 27) and its provenance."""

    fit: CdFitRecord = entry(inline=True)
    provenance: CdProvenance


@dataclass(frozen=True)
class ScaleFactorSensitivity(Record):
    """How the contact parameters move with the LTS scale factor ``s``: its relative standard uncertainty,
    ``d ln p / d ln s`` per parameter (offset, delay: ``d p / d ln s`` [SI]) and the standard errors with it."""

    u_relative: float
    sensitivity: dict[str, float]
    sensitivity_note: str
    stderr_with_scale: dict[str, float]


@dataclass(frozen=True)
class ContactProvenance(Record):
    """checkvalve's version, when, the trace files, the LTS result or scale factor [mm/V], the fit's settings."""

    checkvalve: str
    created: str
    traces: tuple[str, ...]
    lts: str | None
    scale_factor_mm_per_v: float | None
    settings: dict


@dataclass(frozen=True)
class ContactStageResult(Record):
    """``contact_fit.json``: a valve's contact fit, its scale-factor sensitivity (with an LTS result) and provenance."""

    fit: ContactFitRecord = entry(inline=True)
    scale_factor: ScaleFactorSensitivity | None = entry(optional=True)
    provenance: ContactProvenance


# ----------------------------------------------------------------------------------------------
# pump
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PumpGroup(Record):
    """A calibrated group carried into the predictions: its coordinates, their standard deviations, the
    parameter-set entries they move."""

    name: str
    label: str
    coordinates: tuple[str, ...]
    std: tuple[float, ...]
    keys: tuple[str, ...]


@dataclass(frozen=True)
class ForceTerms(Record):
    """The largest ``|F|`` of each force term on a valve disc [N]."""

    pressure: float
    spring: float
    contact: float
    stiction: float
    steady_flow: float
    transient_flow: float


@dataclass(frozen=True)
class ValveTiming(Record):
    """When a valve opens, reaches and leaves its stop, and closes [deg after TDC; None: not in the
    revolution], and how often it opens."""

    opens: float | None
    reaches_stop: float | None
    leaves_stop: float | None
    closes: float | None
    openings: int


@dataclass(frozen=True)
class Table6(Record):
    """The paper's Table 6 delivery [cc/rev] (modelled, measured) and the difference from the modelled [%]."""

    modelled: float | None
    measured: float | None
    error_vs_modelled_percent: float | None


@dataclass(frozen=True)
class NominalRun(Record):
    """The nominal cyclic steady state at one condition (the layout of
    :meth:`checkvalve.simulation.SimulationResult.to_dict`; units in the key names)."""

    condition: str
    speed_rpm: float
    delivery_cc_per_rev: float
    intake_cc_per_rev: float
    displaced_volume_cc: float
    volumetric_efficiency: float
    backflow_cc_per_rev: dict[str, float]
    valve_timing_deg: dict[str, ValveTiming]
    max_reynolds: dict[str, float]
    max_pressure_force_n: dict[str, float]
    force_budget_n: dict[str, ForceTerms]
    force_budget_open_n: dict[str, ForceTerms]
    load_pressure_mpa: dict[str, float]
    cylinder_pressure_mpa: dict[str, float]
    vo_area_m2: float
    vo_area_solved: bool
    vo_area_plausible_m2: tuple[float, float]
    paper_table6_cc_per_rev: Table6
    converged: bool
    newton_iterations: int
    periodic_mismatch: float
    periodic_slow_correction: float
    wall_time_s: float
    warnings: tuple[str, ...]


@dataclass(frozen=True)
class TraceFlowForces(Record):
    """The paper's Section 5 estimate from a position record (``synthetic``: its file says so): the largest
    steady and transient flow force [N] during the valve's openings with ``Q = A_valve v`` (Eqs. 18-19),
    the largest pressure force [N] from the record's pressures over the same samples, and how the position
    was differentiated (a cubic Savitzky-Golay window of ``window_samples``; ``noise_floor_n`` is three
    standard deviations of the transient force that the position noise ``sigma_x_m`` alone gives through
    it; ``doubled_window_transient_flow_n`` the transient force with the window doubled)."""

    source: str
    synthetic: bool
    sample_rate_hz: float
    openings: int
    sigma_x_m: float
    window_samples: int
    window_ms: float
    noise_floor_n: float
    pressure_n: float
    steady_flow_n: float
    transient_flow_n: float
    doubled_window_transient_flow_n: float


@dataclass(frozen=True)
class ModelFlowForces(Record):
    """The model's flow forces [N] over the main opening (lift-off to the stop) of the nominal revolution:
    with its valve flow (Eqs. 23-24, orifice plus disc), with the disc's part alone (Section 5's
    assumption on the model's own motion), beyond the first ``lift_off_excluded_deg`` of the opening, and
    from the model's position sampled and differentiated as the traces are (None without traces); where the
    transient peak is [deg after lift-off], and the largest disc speed [m/s] and acceleration [m/s^2]."""

    opens_deg: float
    pressure_n: float
    steady_flow_n: float
    transient_flow_n: float
    disc_motion_steady_flow_n: float
    disc_motion_transient_flow_n: float
    transient_peak_after_lift_off_deg: float
    lift_off_excluded_deg: float
    beyond_lift_off_transient_flow_n: float
    sampled_steady_flow_n: float | None
    sampled_transient_flow_n: float | None
    max_speed_m_s: float
    max_acceleration_m_s2: float


@dataclass(frozen=True)
class FlowForceEstimate(Record):
    """One valve at one condition: the paper's estimate from the traces (None, with ``traces_note``, where
    there is no trace of the condition) beside the model's."""

    model: ModelFlowForces
    traces: TraceFlowForces | None
    traces_note: str = ""


@dataclass(frozen=True)
class StictionRun(Record):
    """One run of Figure 16: the stiction film ``film_m`` [m] (None: stiction off), whether its cyclic
    steady state converged, when the inlet lift first reaches half the stop [deg after TDC], that against
    the stiction-free run [deg], the RMS difference from the measured positions over the figure's window
    [mm], and the largest stiction force (Eq. 16) while the disc is off seat and stop [N]."""

    film_m: float | None
    converged: bool
    half_lift_deg: float | None
    delay_deg: float | None
    rms_vs_traces_mm: float | None
    max_stiction_n: float | None
    message: str = ""


@dataclass(frozen=True)
class Figure16(Record):
    """The paper's Figure 16: the inlet valve's opening at one condition with stiction for a range of film
    thicknesses, against the stiction-free model and the measured trace (``traces``; None without one),
    over the crank angles ``window_deg`` [deg after TDC]."""

    condition: str
    window_deg: tuple[float, float]
    stiction_free: StictionRun
    runs: tuple[StictionRun, ...]
    traces: str | None
    traces_synthetic: bool
    traces_half_lift_deg: float | None
    wall_time_s: float


@dataclass(frozen=True)
class ForceEstimates(Record):
    """The flow forces during the valves' openings by the paper's method and the model's, by condition and
    valve, how the traces were differentiated, and Figure 16 (None without the condition it is drawn at);
    ``wall_time_s`` is what they add to the pump stage."""

    conditions: dict[str, dict[str, FlowForceEstimate]]
    smoothing: str
    figure16: Figure16 | None
    wall_time_s: float


@dataclass(frozen=True)
class PumpStageResult(Record):
    """``pump.json``: the predictions with their calibrated uncertainty, the groups carried, the parameters
    held at the parameter set's value, the nominal runs, the calibrated values used and the force estimates
    (the paper's Section 5 and Figure 16; absent from a file of an earlier version)."""

    json_indent = 1

    predictions: Propagation = entry(inline=True)
    groups: tuple[PumpGroup, ...]
    held_fixed: tuple[HeldParameter, ...]
    stiction_film_h_m: float
    nominal: dict[str, NominalRun]
    calibrated_values: dict[str, float]
    wall_time_s: float
    force_estimates: ForceEstimates | None = entry(optional=True, default=None)


#: the class of each stage kind's main result file
STAGE_RESULTS: dict[str, type[Record]] = {
    "import": ImportStageResult,
    "refractive": RefractiveStageResult,
    "lts": LtsStageResult,
    "cd": CdStageResult,
    "contact": ContactStageResult,
    "design_cd": CdDesignRecord,
    "design_contact": ContactDesign,
    "pump": PumpStageResult,
}
