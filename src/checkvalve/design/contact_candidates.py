"""The candidates of a contact design and the contact fit's information of one revolution at each.

See :mod:`checkvalve.design.contact` for the method: each condition is simulated at its cyclic steady
state, sampled noise-free, prepared as the contact fit prepares a trace file and transcribed by the fit's
own :func:`~checkvalve.estimation.contact.transcription.build_problem`; the information is read off the
fit's Laplace covariance with the prior taken off.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from checkvalve.design.contact_result import DesignCandidate
from checkvalve.errors import CheckvalveError, DatasetError, ParameterError
from checkvalve.estimation.contact.experiment import prepare_experiment
from checkvalve.estimation.contact.settings import FREE_PARAMETERS, ContactSettings, theta_of
from checkvalve.estimation.contact.transcription import build_problem, covariance
from checkvalve.parameters import OperatingCondition, ParameterSet, load_condition, vo_area_plausible_range
from checkvalve.parameters.loader import convert_entry, parse_assignment
from checkvalve.parameters.schema import spec_of
from checkvalve.physics.kinematics import circle_area
from checkvalve.physics.valve import spring_force
from checkvalve.simulation import PumpSimulator
from checkvalve.tomlfile import did_you_mean, read_toml

__all__ = [
    "DEFAULT_SPEEDS_RPM",
    "DEFAULT_LOAD_PRESSURES_MPA",
    "POSITION_SIGMA",
    "PRESSURE_SIGMA",
    "DP_SIGMA",
    "SAMPLE_RATE",
    "CONTACTS",
    "default_candidates",
    "read_candidates",
    "true_theta",
    "candidate_information",
    "planned_traces",
]

#: default speeds [rpm]: Table 5 spans 592-744 rpm; the grid reaches a fifth above it (below 590 rpm
#: Table 5's load pressures need a VO smaller than Table 1's plausible (Cd A)_vo range)
DEFAULT_SPEEDS_RPM = (600.0, 750.0, 900.0)
#: default mean load pressures [MPa]: Table 5's baseline and high-pressure levels and one step beyond
#: (at 900 rpm only that one keeps (Cd A)_vo in Table 1's plausible range)
DEFAULT_LOAD_PRESSURES_MPA = (2.775, 3.715, 4.655)
POSITION_SIGMA = 3e-6  # m, the synthetic traces' position noise (datasets/generate_lts_traces.py)
PRESSURE_SIGMA = 3e3  # Pa, their noise on each pressure channel
#: Pa, the noise of the pressure difference across a valve: two channels of 3 kPa each (the contact fit
#: estimates 4.2-4.4 kPa on the shipped traces)
DP_SIGMA = math.sqrt(2.0) * PRESSURE_SIGMA
SAMPLE_RATE = 1e4  # Hz, the paper's
_CANDIDATE_KEYS = ("speed", "load_pressure_mean", "vo_area", "charge_pressure")
CONTACTS = ("seat", "stop")


def _quantity(key: str, value, origin: str) -> float:
    """One entry of a candidate file in SI: a number (SI), ``"300 rpm"`` or ``{value, unit}``."""
    field = next(f for f in OperatingCondition.__dataclass_fields__.values() if f.name == key)
    spec = spec_of(field)
    node = parse_assignment(f"{key}={value}")[1] if isinstance(value, str) else value
    if isinstance(node, str):
        raise ParameterError(f"{origin}: {key} = {value!r} is not a number with a unit (e.g. '600 rpm')")
    out = convert_entry(key, node, spec, float, origin)
    if not spec.admits(out):
        raise ParameterError(f"{origin}: {spec.describe_violation(key, out)}")
    return out


def _grid(values: dict[str, list[float]]) -> list[OperatingCondition]:
    """The product grid of speeds x (load pressures or VO areas) x charge pressures."""
    out = []
    side = "vo_area" if "vo_area" in values else "load_pressure_mean"
    for speed, level, charge in itertools.product(values["speed"], values[side], values["charge_pressure"]):
        rpm = speed * 60.0 / (2.0 * math.pi)
        label = f"{rpm:.0f} rpm, " + (f"{level / 1e6:.4g} MPa" if side == "load_pressure_mean" else f"{level:.3g} m^2")
        label += f", charge {charge / 1e6:.3g} MPa" if len(values["charge_pressure"]) > 1 else ""
        label += f" #{len(out) + 1}" if any(c.name == label for c in out) else ""  # names key the plan
        kw = {side: level}
        out.append(OperatingCondition(name=label, description=label, speed=speed, charge_pressure=charge, **kw))
    return out


def default_candidates() -> list[OperatingCondition]:
    """The default grid: :data:`DEFAULT_SPEEDS_RPM` x :data:`DEFAULT_LOAD_PRESSURES_MPA`, Table 5's charge pressure.

    Returns
    -------
    list of OperatingCondition
        Nine conditions, named ``"<rpm> rpm, <MPa> MPa"``, in SI.

    References
    ----------
    Tables 1 and 5 of the seed paper.
    """
    charge = load_condition("baseline").charge_pressure
    return _grid(
        {
            "speed": [r * 2.0 * math.pi / 60.0 for r in DEFAULT_SPEEDS_RPM],
            "load_pressure_mean": [p * 1e6 for p in DEFAULT_LOAD_PRESSURES_MPA],
            "charge_pressure": [charge],
        }
    )


def read_candidates(path: str | Path) -> list[OperatingCondition]:
    """The candidate grid of a TOML file: ``speed``, ``load_pressure_mean`` or ``vo_area``, ``charge_pressure``.

    Each key holds a list (or one value) of numbers in SI or strings with a unit (``speed = ["450 rpm",
    "900 rpm"]``, ``load_pressure_mean = ["2.8 MPa"]``); the candidates are their product. ``speed`` is
    required; without ``load_pressure_mean`` and ``vo_area`` the default load pressures are used; the
    charge pressure defaults to Table 5's.

    Parameters
    ----------
    path : str or pathlib.Path
        The candidate file.

    Returns
    -------
    list of OperatingCondition
        The conditions of the grid, in SI.

    Raises
    ------
    checkvalve.errors.ParameterError
        If the file is missing or not TOML, a key is unknown (with close matches), a list is empty, a value
        has no valid unit or is out of range, ``speed`` is missing, or both ``load_pressure_mean`` and
        ``vo_area`` are given.
    """
    doc = read_toml(path, ParameterError, "candidate file")
    for key in doc:
        if key not in _CANDIDATE_KEYS:
            raise ParameterError(f"{path}: unknown key {key!r}" + did_you_mean(key, _CANDIDATE_KEYS, show_valid=True))
    if "speed" not in doc:
        raise ParameterError(f'{path}: no \'speed\' (a list such as speed = ["450 rpm", "900 rpm"])')
    if "load_pressure_mean" in doc and "vo_area" in doc:
        raise ParameterError(f"{path}: give load_pressure_mean or vo_area, not both (a condition fixes one)")
    values = {}
    for key, raw in doc.items():
        items = raw if isinstance(raw, list) else [raw]
        if not items:
            raise ParameterError(f"{path}: {key} is an empty list; expected at least one value")
        values[key] = [_quantity(key, v, str(path)) for v in items]
    if "load_pressure_mean" not in values and "vo_area" not in values:
        values["load_pressure_mean"] = [p * 1e6 for p in DEFAULT_LOAD_PRESSURES_MPA]
    values.setdefault("charge_pressure", [load_condition("baseline").charge_pressure])
    return _grid(values)


def true_theta(pset: ParameterSet, valve: str, free: Sequence[str]) -> np.ndarray:
    """The free parameters of ``pset`` in the contact fit's coordinates (decades; 0 for offset and delay).

    Parameters
    ----------
    pset : ParameterSet
        The parameter set.
    valve : str
        ``"inlet"`` or ``"delivery"``.
    free : sequence of str
        Keys of :data:`~checkvalve.estimation.contact.settings.FREE_PARAMETERS`.

    Returns
    -------
    numpy.ndarray
        Shape ``(len(free),)`` [decades, or um / us].
    """
    flat = pset.flat()
    return np.array([theta_of(n, flat[k.format(v=valve)]) if (k := FREE_PARAMETERS[n].key) else 0.0 for n in free])


def _push(x, dP, pset: ParameterSet) -> np.ndarray:
    d = pset.disc
    return dP * circle_area(d.d_valve) + spring_force(x, d.k_spring, d.x_preload)  # Eqs. (13)-(14)


def _record(sim: PumpSimulator, cond: OperatingCondition, valve: str):
    """Cyclic steady state and three noise-free revolutions at 10 kHz (two complete ones for the fit)."""
    periodic, metrics = sim.steady_metrics(cond)
    tr = sim.traces(cond, periodic.z0, 3, vo_area=periodic.vo_area, sample_rate=SAMPLE_RATE)
    return periodic, metrics, tr


def _margins(tr, valve: str, pset: ParameterSet, settings: ContactSettings, threshold: float):
    ch = tr.channels
    high, low = ("tank_pressure", "cylinder_pressure") if valve == "inlet" else ("cylinder_pressure", "load_pressure")
    x, push = ch[f"{valve}_position"], _push(ch[f"{valve}_position"], ch[high] - ch[low], pset)
    band = 3.0 * settings.position_sigma
    seat, stop = x < band, x > pset.valve(valve).x_stop - band
    return {
        "seat": float(np.max(-push[seat]) - threshold) if seat.any() else None,
        "stop": float(np.max(push[stop]) - threshold) if stop.any() else None,
    }, float(np.max(x))


def _psd(M: np.ndarray) -> np.ndarray:
    M = 0.5 * (M + M.T)
    lam, V = np.linalg.eigh(M)
    return (V * np.clip(lam, 0.0, None)) @ V.T


def _experiment(tr, valve, pset, settings, revolutions):
    """The record's ``revolutions`` prepared as the fit prepares them, and its windows and samples per contact."""
    e = prepare_experiment(tr, valve, pset, replace(settings, revolutions=revolutions), "candidate")
    count = {c: sum(w.contact == c for w in e.windows) for c in CONTACTS}
    samples = {c: sum(w.intervals + 1 for w in e.windows if w.contact == c) for c in CONTACTS}
    return e, count, samples


def _information(e, valve, pset, free, settings, theta) -> np.ndarray:
    """Data information of a prepared record (seating eliminated)."""
    wanted = {n.rsplit("_", 1)[-1] for n in free}
    shared = any(n.rsplit("_", 1)[-1] not in CONTACTS for n in free)
    windows = tuple(w for w in e.windows if shared or w.contact in wanted)
    if not windows:
        return np.zeros((len(free), len(free)))
    prob = build_problem([replace(e, windows=windows)], pset, valve, free, settings)
    cov = covariance(prob, prob.w0_builder(theta))
    if not np.all(np.isfinite(cov)):
        raise DatasetError("the contact fit's KKT matrix is singular at this condition")
    return np.linalg.inv(0.5 * (cov + cov.T)) - np.diag(1.0 / prob.prior_sigma**2)


def candidate_information(
    cond: OperatingCondition,
    valve: str,
    pset: ParameterSet,
    free: Sequence[str],
    settings: ContactSettings,
    sim: PumpSimulator | None = None,
    information: bool = True,
) -> DesignCandidate:
    """Simulate one condition and compute the contact fit's information of one revolution there.

    Parameters
    ----------
    cond : OperatingCondition
        The candidate condition.
    valve : str
        ``"inlet"`` or ``"delivery"``.
    pset : ParameterSet
        The parameter set (the true parameters of the simulation and the prior centres of the fit).
    free : sequence of str
        Free parameters of the contact fit.
    settings : ContactSettings
        The fit's settings; ``position_sigma`` and ``pressure_sigma`` must be given [m, Pa].
    sim : PumpSimulator or None, optional
        A simulator of ``pset`` to reuse.
    information : bool, optional
        False: only the windows, margins and lift (the information left at zero), e.g. to search for a
        condition with windows of some contact.

    Returns
    -------
    DesignCandidate
        Windows, margins, the information of one revolution [decades^-2] (module docstring) and the time
        taken; a condition that cannot be simulated has ``status`` saying why and zero information.
    """
    t0 = time.perf_counter()
    sim = sim or PumpSimulator(pset)
    p = len(free)
    threshold = settings.margin_sigmas * settings.pressure_sigma * circle_area(pset.disc.d_valve)
    args = (valve, pset, free, settings, true_theta(pset, valve, free))
    lo, hi = vo_area_plausible_range()
    target = None if cond.load_pressure_mean is None else cond.load_pressure_mean / 1e6
    fields = dict(name=cond.name, speed_rpm=cond.speed_rpm, charge_pressure_mpa=cond.charge_pressure / 1e6)
    info, windows, samples, margins, lift, status = np.zeros((p, p)), {}, {}, {}, None, "ok"
    vo = load = None
    try:
        periodic, metrics, tr = _record(sim, cond, valve)
        vo, load = periodic.vo_area, metrics["load_pressure_pa"]["mean"] / 1e6
        margins, lift = _margins(tr, valve, pset, settings, threshold)
        if not periodic.converged:
            status = f"the cyclic steady state did not converge (mismatch {periodic.mismatch:.2g})"
        else:
            e2, windows, n2 = _experiment(tr, valve, pset, settings, (0, 1))
            samples = {c: n2[c] / 2.0 for c in n2}
            if information:
                e1 = _experiment(tr, valve, pset, settings, (1,))[0]
                info = _psd(_information(e2, *args) - _information(e1, *args))
    except DatasetError as exc:
        status = "no window of firm contact" if "never in firm contact" in str(exc) else f"{exc}"
    except CheckvalveError as exc:
        status = f"{type(exc).__name__}: {exc}"
    return DesignCandidate(
        **fields,
        load_pressure_target_mpa=target,
        load_pressure_mean_mpa=load,
        vo_area_m2=vo,
        vo_area_plausible=None if vo is None else bool(lo <= vo <= hi),
        status=status,
        windows={c: int(windows.get(c, 0)) for c in CONTACTS},
        samples_per_revolution={c: float(samples.get(c, 0.0)) for c in CONTACTS},
        margin_n={c: margins.get(c) for c in CONTACTS},
        max_lift_mm=None if lift is None else lift * 1e3,
        information_diagonal=tuple(float(v) for v in np.diag(info)),
        information=tuple(tuple(float(v) for v in row) for row in info),
        seconds=time.perf_counter() - t0,
    )


def planned_traces(design, seed: int, pset: ParameterSet | None = None, paper: bool = False) -> list:
    """SYNTHETIC trace records of a design's plan, to check it by fitting (the sensor model of the shipped traces).

    For each planned condition: the cyclic steady state with ``pset``, ``n + 1/2`` revolutions sampled at
    the design's rate from top dead centre (so ``n`` complete ones), normal noise of the design's position level
    on both disc positions, of its pressure-difference level over sqrt(2) on each of the three pressures
    (a difference of two of them then has the design's level), and 1 um on the piston position (as
    ``datasets/generate_lts_traces.py``, without its LTS voltages and quantisation).

    Parameters
    ----------
    design : ContactDesign
        The design whose ``plan`` (or ``paper_plan``) is simulated.
    seed : int
        Seed of :func:`numpy.random.default_rng`; recorded in each record's attributes.
    pset : ParameterSet or None, optional
        The generating parameter set (default the packaged Table 1; use the design's own set).
    paper : bool, optional
        Simulate ``paper_plan`` on the paper's conditions instead of the plan.

    Returns
    -------
    list of (Traces, str)
        One record per planned condition and what to call it, as
        :func:`~checkvalve.estimation.contact.experiment.prepare_experiments` takes them.

    Raises
    ------
    checkvalve.errors.SolverError
        If a planned condition cannot be simulated.
    """
    from checkvalve.io.traces import Traces
    from checkvalve.parameters import load_parameters

    pset = pset or load_parameters()
    sim = PumpSimulator(pset)
    rng = np.random.default_rng(seed)
    plan, cands = (design.paper_plan, design.paper_conditions) if paper else (design.plan, design.candidates)
    out = []
    for c in cands:
        n = plan.get(c.name, 0)
        if not n:
            continue
        level = c.load_pressure_target_mpa
        fixed = {"load_pressure_mean": level * 1e6} if level else {"vo_area": c.vo_area_m2}
        speed, charge = c.speed_rpm * math.pi / 30.0, c.charge_pressure_mpa * 1e6
        cond = OperatingCondition(c.name, c.name, speed=speed, charge_pressure=charge, **fixed)
        periodic, _ = sim.steady_metrics(cond)
        tr = sim.traces(cond, periodic.z0, n + 1, vo_area=periodic.vo_area, sample_rate=design.sample_rate_hz)
        keep = tr.channels["time"] <= (n + 0.5) * cond.period  # exactly n complete revolutions
        ch = {k: v[keep] for k, v in tr.channels.items()}
        size = ch["time"].size
        noise = {"piston_position": 1e-6, "inlet_position": design.position_sigma_um * 1e-6}
        noise |= {"delivery_position": design.position_sigma_um * 1e-6}
        noise |= {
            k: design.pressure_sigma_kpa * 1e3 / math.sqrt(2.0)
            for k in ("cylinder_pressure", "load_pressure", "tank_pressure")
        }
        for k, sd in noise.items():
            ch[k] = ch[k] + rng.normal(0.0, sd, size)
        attrs = dict(tr.attributes, generator="checkvalve.design.contact_candidates.planned_traces", seed=seed)
        attrs["synthetic"] = "SYNTHETIC: simulated pump at cyclic steady state plus normal noise"
        out.append((Traces(ch, tr.pump_speed_rpm, "simulated", tr.parameters, attrs), f"{c.name} (seed {seed})"))
    return out
