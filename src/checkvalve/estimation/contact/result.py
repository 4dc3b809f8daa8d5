"""The contact fit's result: one estimate per free parameter (value, errors, profile, verdict) and the fit."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from checkvalve.estimation.contact.experiment import Experiment
from checkvalve.estimation.contact.settings import FREE_PARAMETERS, LINEAR_UNIT, ContactSettings, value_of
from checkvalve.estimation.profile import crossing

__all__ = ["ParameterEstimate", "ContactFit", "estimate_from_profile"]


@dataclass(frozen=True)
class ParameterEstimate:
    """One free parameter: value, standard error (Gauss-Newton), profile interval and verdict."""

    name: str
    unit: str
    value: float
    stderr: float
    ci95_profile: tuple[float | None, float | None]
    identifiability: str
    bound: float | None
    profile: tuple[tuple[float, float], ...] = ()  # (value, delta chi-square)
    note: str = ""


@dataclass(frozen=True)
class ContactFit:
    """The result of :func:`fit_contact`."""

    valve: str
    parameters: tuple[ParameterEstimate, ...]
    correlation: np.ndarray
    correlated_pairs: tuple[tuple[str, str, float], ...]
    rms_residual: float  # m
    chi2_reduced: float
    success: bool
    status: str
    iterations: int
    n_samples: int
    n_windows: int
    wall_time: float
    experiments: tuple[Experiment, ...]
    fitted_positions: tuple[np.ndarray, ...]  # per experiment: model position at the fitted samples, NaN elsewhere
    settings: ContactSettings = field(default_factory=ContactSettings)

    def estimate(self, name: str) -> ParameterEstimate:
        return next(p for p in self.parameters if p.name == name)

    def summary(self) -> str:
        """The fit as a short table: files, windows, each parameter with its interval and verdict [SI]."""
        out: list[str] = []
        out.append(
            f"{self.valve} valve contact fit: {len(self.experiments)} file(s), "
            f"{self.n_windows} window(s) of firm contact, "
            f"{self.n_samples} samples, IPOPT {self.status} in {self.iterations} iterations, {self.wall_time:.1f} s"
        )
        for e in self.experiments:
            out.append(
                f"  {e.source}: {e.crank.rpm:.2f} rpm (crank fit residual {e.crank.residual_rms * 1e6:.2f} um), "
                f"{e.revolutions} revolution(s){' averaged' if e.averaged else ''}, noise {e.sigma_x * 1e6:.2f} um / "
                f"{e.sigma_dP / 1e3:.2f} kPa, windows: "
                + ", ".join(f"{w.contact} {w.intervals + 1}" for w in e.windows)
            )
            for r in e.rejected:
                runs = r.runs
                where = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs[:8]) + (
                    " ..." if len(runs) > 8 else ""
                )
                out.append(f"    left out of the fit: {r.channel} {r.indices.size} {r.reason} sample(s) at {where}")
        out.append(f"\n  {'parameter':10s}{'value':>13s}{'std. error':>12s}{'95% profile interval':>31s}  verdict")
        for p in self.parameters:
            lo, hi = p.ci95_profile
            ci = f"[{'-' if lo is None else f'{lo:.4g}'}, {'-' if hi is None else f'{hi:.4g}'}]"
            out.append(
                f"  {p.name:10s}{p.value:13.5g}{p.stderr:12.3g}{ci:>31s}  {p.identifiability}"
                + (f" (bound {p.bound:.4g})" if p.bound is not None else "")
                + f"  [{p.unit}]"
            )
            if p.note:
                out.append(f"  {'':10s}{p.note}")
        out.append(f"\n  rms residual {self.rms_residual * 1e6:.2f} um, reduced chi-square {self.chi2_reduced:.3f}")
        for a, b, r in self.correlated_pairs:
            out.append(f"  strongly correlated: {a} and {b} ({r:+.3f})")
        return "\n".join(out)

    def to_dict(self) -> dict:
        return {
            "valve": self.valve,
            "parameters": {
                p.name: {
                    "value": p.value,
                    "unit": p.unit,
                    "stderr": p.stderr,
                    "ci95_profile": list(p.ci95_profile),
                    "identifiability": p.identifiability,
                    "bound": p.bound,
                    "profile": [list(pt) for pt in p.profile],
                    "note": p.note,
                }
                for p in self.parameters
            },
            "correlation": self.correlation.tolist(),
            "parameter_order": [p.name for p in self.parameters],
            "correlated_pairs": [list(c) for c in self.correlated_pairs],
            "rms_residual_um": self.rms_residual * 1e6,
            "chi2_reduced": self.chi2_reduced,
            "success": self.success,
            "status": self.status,
            "iterations": self.iterations,
            "n_samples": self.n_samples,
            "n_windows": self.n_windows,
            "wall_time_s": self.wall_time,
            "experiments": [
                {
                    "source": e.source,
                    "speed_rpm": e.crank.rpm,
                    "crank_fit_residual_um": e.crank.residual_rms * 1e6,
                    "revolutions": e.revolutions,
                    "phase_averaged": e.averaged,
                    "position_sigma_um": e.sigma_x * 1e6,
                    "pressure_sigma_kpa": e.sigma_dP / 1e3,
                    "windows": [{"start": w.start, "stop": w.stop, "contact": w.contact} for w in e.windows],
                    "rejected_samples": [
                        {"channel": r.channel, "reason": r.reason, "count": int(r.indices.size), "runs": r.runs}
                        for r in e.rejected
                    ],
                }
                for e in self.experiments
            ],
        }


def estimate_from_profile(name, theta_j, var_j, profile, threshold, free=()) -> ParameterEstimate:
    """The estimate of ``name`` from its NLP coordinate, its Gauss-Newton variance and its profile (verdict)."""
    value = float(value_of(name, theta_j))
    scale, _, unit, _, _ = FREE_PARAMETERS[name]
    sd_theta = math.sqrt(var_j) if var_j >= 0 and math.isfinite(var_j) else math.inf
    stderr = value * math.log(10.0) * sd_theta if scale == "log" else sd_theta * LINEAR_UNIT
    if not profile:
        return ParameterEstimate(name, unit, value, stderr, (None, None), "not_profiled", None)
    (lo, pinned_lo), (hi, pinned_hi) = crossing(profile, threshold, -1), crossing(profile, threshold, +1)
    voided = [
        f"the profile rises {side} only with {', '.join(free[k] for k in pinned)} at its search bound: "
        "that is the bound's doing, not the data's, so it is no interval end"
        for side, pinned in (("below", pinned_lo), ("above", pinned_hi))
        if pinned
    ]
    ci = (None if lo is None else float(value_of(name, lo)), None if hi is None else float(value_of(name, hi)))
    if lo is not None and hi is not None:
        verdict, bound = "identifiable", None
    elif lo is not None:
        verdict, bound = "lower_bound_only", ci[0]
    elif hi is not None:
        verdict, bound = "upper_bound_only", ci[1]
    else:
        verdict, bound = "not_identifiable", None
    pts = tuple((float(value_of(name, t)), float(d)) for t, d, _ in profile)
    return ParameterEstimate(name, unit, value, stderr, ci, verdict, bound, pts, "; ".join(voided))
