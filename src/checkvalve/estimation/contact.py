"""Seat and stop parameters from valve-position traces: windowed multiple shooting, IPOPT, profiles.

Why windows of firm contact
---------------------------
Driven by a *measured* pressure difference, a disc that floats between seat and stop is balanced
only by its spring (213 N/m): a pressure error ``dP`` moves it by ``dP A_valve / k_spring``, about
0.8 mm per kPa. The few kPa of transducer noise, and even the linear interpolation of noise-free
10 kHz pressures near the valve events, therefore throw a simulated free disc off by up to a
millimetre, and a fit over the whole revolution is biased or does not converge (the benchmark
``bench_contact.py`` shows it). The free flight carries no information about the seat and stop
anyway. In contact the dynamics are contractive: the same error moves the disc by only
``dP A_valve / k_seat`` (0.35 um per 3 kPa on the soft delivery seat). So the fit uses **windows of
firm contact**: runs of samples where the disc is measured at the seat (or stop) *and* the pressure
and spring push it in by more than ``margin_sigmas`` times the noise force. The open phase and the
transitions (the disc leaving or arriving, where the push falls within the noise) get zero weight.

The NLP
-------
Inside a window the disc stays in that contact, so the contact's branch of Eq. (15) acts
throughout (:func:`checkvalve.model.valve.disc_dynamics` with ``active_contact``): no switch, smooth
dynamics, which Newton-based IPOPT needs. Each window is a multiple-shooting segment:

- shooting nodes on the sample grid, states ``(x, v)`` at every sample, the first free;
- each sample interval integrated by the two-stage Radau IIA collocation (order 3, L-stable, so the
  microsecond contact modes of a 1e9 N/m seat inside a 100 us interval are damped correctly rather
  than resolved) with ``substeps`` substeps, whose stage equations and the continuity to the next
  node are the equality constraints; the pressure difference is interpolated linearly between samples;
- residuals: measured minus model position over the position standard uncertainty, plus a weak
  Gaussian prior on each free parameter (log10 scale, ``prior_decades`` wide, centred on the
  parameter set) that keeps directions the data cannot see regular;
- the seating is not perfectly repeatable: a disc that is not constrained in rotation seats a little
  differently each time, and a load-dependent change of seating (tilt, O-ring) of a few micrometres
  looks exactly like elastic deflection (the paper's "varying seating distance", Section 5). Each
  window therefore carries one unknown position error proportional to its load (the push of pressure
  and spring, scaled to 1 at its largest), with a Gaussian prior of ``seating_sigma`` (2 um). White
  noise alone would let thousands of samples average a 0.6 um deflection of a 1e9 N/m seat into a
  confident stiffness; with the seating term, deflections below the seating repeatability are, as
  they are in practice, not resolved, while the 0.3 mm of the soft delivery seat is hardly affected;
- IPOPT uses the exact Hessian of the Lagrangian from CasADi. Without the contact switch the window
  dynamics are only bilinear in the parameters and the states, and Newton converges in 10-20
  iterations; with the switch (or its smoothed form) the Hessian carries the contact's enormous
  curvature (k over the smoothing width) and IPOPT regularises its steps to nothing, which is what
  a fit over the whole revolution runs into. (A Gauss-Newton Hessian, the constraint curvature
  dropped, also converges but linearly: hundreds of iterations on the stiff inlet seat.);
- the unknowns start from a forward simulation of the same discretisation with the starting
  parameters (a feasible start; in contact it stays close to the data).

Uncertainty and identifiability
-------------------------------
The covariance is the parameter block of the inverse KKT matrix of the Gauss-Newton problem at the
optimum (the Laplace approximation, prior included). For each free parameter a profile likelihood
re-optimises the others (warm-started) on a grid stepping out from the optimum; the profile's
objective leaves out that parameter's own prior. Where it rises by the chi-square threshold (95 %, one
degree of freedom, scaled by the reduced chi-square if above one) on both sides the parameter is
``identifiable`` with that interval; on one side only, ``lower_bound_only`` or ``upper_bound_only``
with the bound; on neither, within the parameter's bounds, ``not_identifiable``. A rise that happens
only where another free parameter sits at its search bound is no interval end: it is the search
bound's doing (seen on the inlet valve: a stiffer seat fits as well with a proportionally larger
damping, until the damping reaches its bound). A profile point whose objective (every prior
included) lies below the optimum's by more than a tenth of the threshold shows that IPOPT stopped
in a local minimum (seen on the inlet valve, whose damping barely enters the data): the fit is
restarted from that point and the profiles are recomputed (at most twice).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy import stats

from checkvalve.errors import DatasetError, EstimationError, ParameterError
from checkvalve.estimation.crank import CrankFit, fit_crank
from checkvalve.io.traces import Traces
from checkvalve.model import parameter_names, valve_only_model
from checkvalve.parameters import ParameterSet
from checkvalve.physics.kinematics import circle_area
from checkvalve.physics.valve import spring_force

__all__ = [
    "FREE_PARAMETERS",
    "DEFAULT_FREE",
    "ContactSettings",
    "Window",
    "Experiment",
    "ParameterEstimate",
    "ContactFit",
    "prepare_experiment",
    "fit_contact",
    "noise_std",
]

log = logging.getLogger(__name__)

#: free parameters: (scale, parameter-set key ({v}: the valve) or None, SI unit, lower, upper bound)
FREE_PARAMETERS: dict[str, tuple[str, str | None, str, float, float]] = {
    "k_seat": ("log", "valve.{v}.k_seat", "N/m", 1e3, 1e12),
    "c_seat": ("log", "valve.{v}.c_seat", "N*s/m", 1e-1, 1e6),
    "k_stop": ("log", "valve.{v}.k_stop", "N/m", 1e3, 1e12),
    "c_stop": ("log", "valve.{v}.c_stop", "N*s/m", 1e-1, 1e6),
    "x_preload": ("log", "valve.x_preload", "m", 1e-4, 5e-2),
    "mass": ("log", "valve.mass", "kg", 1e-4, 1e-1),
    "offset": ("linear", None, "m", -2e-4, 2e-4),
    "delay": ("linear", None, "s", -2e-4, 2e-4),
}
DEFAULT_FREE = ("k_seat", "c_seat", "k_stop", "c_stop")
_LINEAR_UNIT = 1e-6  # offset in um, delay in us inside the NLP
_X_SCALE, _V_SCALE = 1e-3, 0.1  # states scaled to mm and 0.1 m/s
_RADAU_A = np.array([[5.0 / 12.0, -1.0 / 12.0], [3.0 / 4.0, 1.0 / 4.0]])
_RADAU_C = np.array([1.0 / 3.0, 1.0])
_PRESSURE_SIGMA_FLOOR = 300.0  # Pa: the interpolation error of 10 kHz pressures near valve events
_POSITION_SIGMA_FLOOR = 1e-7  # m
_MAX_GAP = 3  # samples: shorter gaps between windows of the same contact are closed
#: a profile point below the optimum's objective by more than this fraction of the interval threshold
#: restarts the fit from it (less moves the interval ends by a few per cent of their half width)
_RESTART_FRACTION = 0.1
_MAX_RESTARTS = 2
_AT_BOUND = 0.01  # theta units (decades, um, us): this close to its search bound a parameter is pinned there


@dataclass(frozen=True)
class ContactSettings:
    """Settings of the contact fit (see the module docstring)."""

    #: which samples are fitted: ``"firm"`` (default) windows of firm contact; ``"position"`` windows
    #: where the disc is measured at the seat or stop, whatever pushes it (transitions included);
    #: ``"all"`` the whole record with Eq. (15)'s switches smoothed over ``contact_width`` (the plain fit)
    phases: str = "firm"
    contact_width: float = 1e-7  # m, the C1 blend of the contact switch for phases="all"
    substeps: int = 2
    margin_sigmas: float = 3.0
    position_sigma: float | None = None  # m; default estimated from the data
    seating_sigma: float = 2e-6  # m: repeatability of the seated position under load (docstring); 0: none
    pressure_sigma: float | None = None  # Pa, of the pressure difference; default estimated
    prior_decades: float = 3.0
    max_iter: int = 500
    tol: float = 1e-8
    revolutions: tuple[int, ...] | None = None  # 0-based complete revolutions; default all
    phase_average: bool = False
    min_window: int = 4
    profile_step: float = 0.25  # decades (log parameters) or um / us (linear ones)
    profile_max_steps: int = 24
    level: float = 0.95
    #: (name, lower, upper) in SI: bounds that replace the defaults of :data:`FREE_PARAMETERS`
    bounds: tuple[tuple[str, float, float], ...] = ()

    def bounds_of(self, name: str) -> tuple[float, float]:
        """The search bounds of free parameter ``name`` [SI]."""
        given = {n: (lo, hi) for n, lo, hi in self.bounds}
        return given.get(name, FREE_PARAMETERS[name][3:5])


PHASES = ("firm", "position", "all")


@dataclass(frozen=True)
class Window:
    """Samples ``start..stop`` (inclusive) in contact with the ``contact``: ``"seat"``, ``"stop"``, or
    ``"switched"`` (Eq. 15 with its switches: the whole record, ``phases="all"``)."""

    start: int
    stop: int
    contact: str

    @property
    def intervals(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True)
class Experiment:
    """One trace file, prepared for the fit: the samples, the windows, the noise levels."""

    source: str
    time: np.ndarray
    position: np.ndarray
    dP: np.ndarray
    dP_rate: np.ndarray
    angle_deg: np.ndarray
    windows: tuple[Window, ...]
    sigma_x: float
    sigma_dP: float
    crank: CrankFit
    revolutions: int
    averaged: bool

    @property
    def n_fitted(self) -> int:
        return sum(w.intervals + 1 for w in self.windows)


def noise_std(y: np.ndarray) -> float:
    """Robust white-noise standard deviation from second differences: 1.4826 MAD / sqrt(6)."""
    d2 = np.diff(np.asarray(y, dtype=float), 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def _positions(traces: Traces, valve: str, where: str, lts, scale_factor) -> np.ndarray:
    ch = traces.channels
    if f"{valve}_position" in ch:
        return ch[f"{valve}_position"]
    voltage = f"{valve}_lts_voltage"
    if voltage not in ch:
        raise DatasetError(f"{where}: missing channel '{valve}_position' (or '{voltage}')")
    if lts is not None:
        from checkvalve.estimation.optics import positions_from_voltages

        return positions_from_voltages(ch[voltage], lts)[0]
    if scale_factor is not None:
        return scale_factor * ch[voltage]  # Eq. (41)
    raise DatasetError(
        f"{where}: channel '{voltage}' needs a scale factor: give --lts lts.json (the exact relation of "
        "calibrate lts) or --scale-factor MM_PER_V"
    )


def _revolution_slices(t: np.ndarray, crank: CrankFit, wanted) -> list[slice]:
    half = 0.5 * float(np.median(np.diff(t)))  # a TDC within half a sample of either end counts
    tdc = crank.tdc_times(t[0] - half, t[-1] + half)
    revs = [
        slice(int(np.searchsorted(t, a)), int(np.searchsorted(t, b))) for a, b in zip(tdc[:-1], tdc[1:], strict=True)
    ]
    if wanted is None:
        return revs or [slice(0, t.size)]
    bad = [k for k in wanted if not 0 <= k < len(revs)]
    if bad:
        raise ParameterError(
            f"revolution(s) {bad} do not exist: the record has {len(revs)} complete revolution(s) (0-based)"
        )
    return [revs[k] for k in wanted]


def _firm_windows(
    x, dP, pset: ParameterSet, valve: str, sigma_x, sigma_dP, settings: ContactSettings
) -> tuple[Window, ...]:
    d = pset.disc
    x_stop = pset.valve(valve).x_stop
    if settings.phases == "all":
        return (Window(0, int(x.size) - 1, "switched"),)
    push = dP * circle_area(d.d_valve) + spring_force(x, d.k_spring, d.x_preload)  # Eqs. (13)-(14)
    margin = settings.margin_sigmas * sigma_dP * circle_area(d.d_valve)
    if settings.phases == "position":
        margin = -np.inf  # whatever pushes the disc
    band = 3.0 * sigma_x
    seat = (x < band) & (push < -margin)
    stop = (x > x_stop - band) & (push > margin)
    out = []
    for contact, mask in (("seat", seat), ("stop", stop)):
        mask = _close_gaps(mask, _MAX_GAP)
        edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
        for a, b in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1, strict=True):
            if b - a + 1 >= settings.min_window:
                out.append(Window(int(a), int(b), contact))
    return tuple(sorted(out, key=lambda w: w.start))


def _close_gaps(mask: np.ndarray, gap: int) -> np.ndarray:
    """Fill runs of at most ``gap`` False samples between True ones (a noisy sample must not split a window)."""
    out = mask.copy()
    idx = np.nonzero(mask)[0]
    for a, b in zip(idx[:-1], idx[1:], strict=True):
        if 1 < b - a <= gap + 1:
            out[a:b] = True
    return out


def prepare_experiment(
    traces: Traces,
    valve: str,
    pset: ParameterSet,
    settings: ContactSettings,
    where: str,
    lts=None,
    scale_factor: float | None = None,
) -> Experiment:
    """Positions, pressure difference, crank angle, revolutions, noise levels and windows of one file."""
    if valve not in ("inlet", "delivery"):
        raise ParameterError(f"valve must be 'inlet' or 'delivery', not {valve!r}")
    if settings.phases not in PHASES:
        raise ParameterError(f"phases must be one of {', '.join(PHASES)}, not {settings.phases!r}")
    ch = traces.channels
    x = _positions(traces, valve, where, lts, scale_factor)
    dP = (
        ch["tank_pressure"] - ch["cylinder_pressure"]
        if valve == "inlet"
        else ch["cylinder_pressure"] - ch["load_pressure"]
    )
    t = ch["time"]
    crank = fit_crank(
        t, ch["piston_position"], pset.pump.crank_radius, pset.pump.rod_length, traces.pump_speed_rpm, where
    )
    slices = _revolution_slices(t, crank, settings.revolutions)
    if settings.phase_average and len(slices) > 1:
        # every revolution resampled at the crank angles of the first one, then averaged
        ref = slices[0]
        t_used = t[ref]
        phase = crank.angle(t_used)
        xs, ps = [], []
        for s in slices:
            th = crank.angle(t[s])
            shift = 2 * math.pi * round((th[0] - phase[0]) / (2 * math.pi))
            xs.append(np.interp(phase + shift, th, x[s]))
            ps.append(np.interp(phase + shift, th, dP[s]))
        x_used, dP_used = np.mean(xs, axis=0), np.mean(ps, axis=0)
        reduction = math.sqrt(len(slices))
    else:
        idx = np.concatenate([np.arange(s.start, s.stop) for s in slices])
        t_used, x_used, dP_used, reduction = t[idx], x[idx], dP[idx], 1.0
    sigma_x = settings.position_sigma or max(noise_std(x_used), _POSITION_SIGMA_FLOOR)
    sigma_dP = (
        settings.pressure_sigma / reduction
        if settings.pressure_sigma
        else max(noise_std(dP_used), _PRESSURE_SIGMA_FLOOR)
    )
    opening = 10.0 * sigma_x + 5e-6
    if np.max(x_used) < opening:
        raise DatasetError(
            f"{where}: the {valve} valve never opens in the data (largest position "
            f"{np.max(x_used) * 1e6:.3g} um, below {opening * 1e6:.3g} um)"
        )
    windows = _firm_windows(x_used, dP_used, pset, valve, sigma_x, sigma_dP, settings)
    if not windows:
        raise DatasetError(
            f"{where}: the {valve} disc is never in firm contact with its seat or stop (no window to fit)"
        )
    gaps = np.diff(t_used)
    if np.any(gaps > 1.5 * np.median(gaps)):  # windows must not span a cut between revolutions
        cuts = np.nonzero(gaps > 1.5 * np.median(gaps))[0]
        windows = tuple(w2 for w in windows for w2 in _split(w, cuts) if w2.intervals + 1 >= settings.min_window)
    angle = np.degrees(np.mod(crank.angle(t_used), 2 * math.pi))
    return Experiment(
        source=where,
        time=t_used,
        position=x_used,
        dP=dP_used,
        dP_rate=np.gradient(dP_used, t_used),
        angle_deg=angle,
        windows=windows,
        sigma_x=float(sigma_x),
        sigma_dP=float(sigma_dP),
        crank=crank,
        revolutions=len(slices),
        averaged=bool(settings.phase_average and len(slices) > 1),
    )


def _split(w: Window, cuts: np.ndarray) -> list[Window]:
    inside = [c for c in cuts if w.start <= c < w.stop]
    bounds = [w.start, *[c + 1 for c in inside]]
    ends = [*inside, w.stop]
    return [Window(a, b, w.contact) for a, b in zip(bounds, ends, strict=True)]


# ----------------------------------------------------------------------------------------------
# the NLP
# ----------------------------------------------------------------------------------------------


@dataclass
class _Problem:
    solver: ca.Function
    w0_builder: Callable
    n_theta: int
    lbx: np.ndarray
    ubx: np.ndarray
    theta_prior: np.ndarray
    prior_sigma: np.ndarray
    objective_parts: ca.Function  # w -> (data misfit, prior per parameter)
    jac_g: ca.Function
    hessian: np.ndarray | sp.spmatrix
    residual_fn: ca.Function  # w -> model positions at the fitted samples
    n_g: int


def _theta_of(name: str, value: float) -> float:
    scale = FREE_PARAMETERS[name][0]
    return math.log10(value) if scale == "log" else value / _LINEAR_UNIT


def _value_of(name: str, theta):
    scale = FREE_PARAMETERS[name][0]
    return 10.0**theta if scale == "log" else theta * _LINEAR_UNIT


def _interval_function(f_model, nsub: int, h: float, n_theta: int, psym_of) -> ca.Function:
    """Residuals of one sample interval: Radau IIA stages of ``nsub`` substeps and continuity."""
    X0, X1 = ca.SX.sym("X0", 2), ca.SX.sym("X1", 2)
    Z = ca.SX.sym("Z", 2, 2 * nsub)
    d = ca.SX.sym("d", 2)  # pressure difference at both ends
    th = ca.SX.sym("th", n_theta)
    p = psym_of(th)
    scale = ca.DM([_X_SCALE, _V_SCALE])
    hs = h / nsub

    def rhs(zs, dp):
        return f_model(zs * scale, ca.vertcat(dp, 0.0), p)[0] / scale

    res, Xs = [], X0
    for s in range(nsub):
        stages = [Z[:, 2 * s], Z[:, 2 * s + 1]]
        taus = [(s + _RADAU_C[i]) / nsub for i in range(2)]
        F = [rhs(stages[i], d[0] + (d[1] - d[0]) * taus[i]) for i in range(2)]
        for i in range(2):
            res.append(stages[i] - Xs - hs * (_RADAU_A[i, 0] * F[0] + _RADAU_A[i, 1] * F[1]))
        Xs = stages[1]
    res.append(X1 - Xs)
    return ca.Function("interval", [X0, X1, ca.vec(Z), d, th], [ca.vertcat(*res)])


def _build(
    experiments: Sequence[Experiment], pset: ParameterSet, valve: str, free: Sequence[str], settings: ContactSettings
):
    names = parameter_names(pset)
    flat = pset.flat()
    p_base = np.array([flat[k] for k in names[:-3]] + [0.0, 0.0, 0.0])  # condition entries: unused here
    n_theta = len(free)
    keys = {n: (FREE_PARAMETERS[n][1] or "").format(v=valve) for n in free}

    def psym_of(th):
        """The model's parameter vector with the free entries (not offset and delay, which act on the
        data) taken from ``th``."""
        p = ca.SX(p_base)
        for j, n in enumerate(free):
            if keys[n]:
                p[names.index(keys[n])] = 10.0 ** th[j]
        return p

    h_values = {round(float(np.median(np.diff(e.time))), 12) for e in experiments}
    switched = replace(pset.model, contact_width=settings.contact_width)
    models = {c: valve_only_model(names, pset.model, valve, active_contact=c) for c in ("seat", "stop")}
    models["switched"] = valve_only_model(names, switched, valve)
    nsub = settings.substeps
    interval = {(c, h): _interval_function(models[c], nsub, h, n_theta, psym_of) for c in models for h in h_values}
    theta = ca.MX.sym("theta", n_theta)
    j_delay = free.index("delay") if "delay" in free else None
    j_offset = free.index("offset") if "offset" in free else None
    blocks, cons, misfit, model_pos, inits = [], [], 0, [], []
    for e in experiments:
        h = round(float(np.median(np.diff(e.time))), 12)
        for win in e.windows:
            a, b = win.start, win.stop
            N = win.intervals
            X = ca.MX.sym("X", 2, N + 1)
            Zv = ca.MX.sym("Z", 4 * nsub, N)
            dP = ca.DM(np.vstack([e.dP[a:b], e.dP[a + 1 : b + 1]]))
            if j_delay is not None:  # dP(t - delay) to first order in the delay
                rate = ca.DM(np.vstack([e.dP_rate[a:b], e.dP_rate[a + 1 : b + 1]]))
                dP = dP - theta[j_delay] * _LINEAR_UNIT * rate
            g = interval[(win.contact, h)].map(N)(X[:, :-1], X[:, 1:], Zv, dP, ca.repmat(theta, 1, N))
            blocks += [ca.vec(X), ca.vec(Zv)]
            cons.append(ca.vec(g))
            offset = theta[j_offset] * _LINEAR_UNIT if j_offset is not None else 0.0
            measured = ca.DM(e.position[a : b + 1]).T - offset
            predicted = X[0, :] * _X_SCALE
            if settings.seating_sigma > 0:  # um, times the window's normalised load
                seating = ca.MX.sym("seating")
                blocks.append(seating)
                predicted = predicted + seating * _LINEAR_UNIT * ca.DM(_load_shape(e, win, pset, valve)).T
                misfit = misfit + (seating * _LINEAR_UNIT / settings.seating_sigma) ** 2
            misfit = misfit + ca.sumsqr((predicted - measured) / e.sigma_x)
            model_pos.append(predicted.T + offset)
            inits.append((e, win, h))
    theta_prior = np.array([_theta_of(n, flat[keys[n]]) if keys[n] else 0.0 for n in free])
    prior_sigma = np.array([settings.prior_decades if FREE_PARAMETERS[n][0] == "log" else 100.0 for n in free])
    prior_terms = ((theta - ca.DM(theta_prior)) / ca.DM(prior_sigma)) ** 2
    f = misfit + ca.sum1(prior_terms)
    w = ca.vertcat(theta, *blocks)
    G = ca.vertcat(*cons)
    H = ca.hessian(f, w)[0]  # constant: the objective is quadratic in the unknowns (Gauss-Newton)
    opts = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": settings.max_iter,
        "ipopt.tol": settings.tol,
        "ipopt.warm_start_init_point": "yes",
        "ipopt.warm_start_bound_push": 1e-9,
        "ipopt.warm_start_mult_bound_push": 1e-9,
        "ipopt.mu_init": 1e-2,
    }
    solver = ca.nlpsol("contact", "ipopt", {"x": w, "f": f, "g": G}, opts)
    lo = np.array([_theta_of(n, settings.bounds_of(n)[0]) for n in free])
    hi = np.array([_theta_of(n, settings.bounds_of(n)[1]) for n in free])
    n_w = w.size1()
    lbx = np.full(n_w, -np.inf)
    ubx = np.full(n_w, np.inf)
    lbx[:n_theta], ubx[:n_theta] = lo, hi
    H_num = ca.Function("H", [w], [H])(np.zeros(n_w))
    return _Problem(
        solver=solver,
        w0_builder=_initialiser(inits, interval, nsub, n_theta, settings.seating_sigma > 0),
        n_theta=n_theta,
        lbx=lbx,
        ubx=ubx,
        theta_prior=theta_prior,
        prior_sigma=prior_sigma,
        objective_parts=ca.Function("parts", [w], [misfit, prior_terms]),
        jac_g=ca.Function("jac_g", [w], [ca.jacobian(G, w)]),
        hessian=sp.csc_matrix(H_num.sparse() if hasattr(H_num, "sparse") else np.asarray(H_num)),
        residual_fn=ca.Function("model_positions", [w], [ca.vertcat(*model_pos)]),
        n_g=G.size1(),
    )


def _load_shape(e: Experiment, win: Window, pset: ParameterSet, valve: str) -> np.ndarray:
    """The measured push into the contact over a window, scaled to 1 at its largest (for the seating term)."""
    d = pset.disc
    sl = slice(win.start, win.stop + 1)
    push = np.abs(e.dP[sl] * circle_area(d.d_valve) + spring_force(e.position[sl], d.k_spring, d.x_preload))
    return push / max(float(np.max(push)), 1e-12)


def _initialiser(inits, interval, nsub, n_theta, seating: bool):
    """``w0(theta)``: the windows simulated forward with the same discretisation (a feasible start)."""
    solvers = {}
    for key, fn in interval.items():
        U = ca.SX.sym("U", 2 + 4 * nsub)
        Xk, d, th = ca.SX.sym("Xk", 2), ca.SX.sym("d", 2), ca.SX.sym("th", n_theta)
        residual = fn(Xk, U[:2], U[2:], d, th)
        solvers[key] = ca.rootfinder(
            f"step_{key[0]}",
            "newton",
            ca.Function("r", [U, ca.vertcat(Xk, d, th)], [residual]),
            {"abstol": 1e-12, "max_iter": 60, "error_on_fail": False},
        )

    def build(theta: np.ndarray) -> np.ndarray:
        parts = [theta]
        for e, win, h in inits:
            a, N = win.start, win.intervals
            rf = solvers[(win.contact, h)]
            X = np.zeros((2, N + 1))
            Z = np.zeros((4 * nsub, N))
            v0 = (e.position[a + 1] - e.position[a]) / (e.time[a + 1] - e.time[a])
            X[:, 0] = [e.position[a] / _X_SCALE, v0 / _V_SCALE]
            for k in range(N):
                guess = np.tile(X[:, k], 1 + 2 * nsub)
                sol = np.asarray(rf(guess, np.concatenate([X[:, k], e.dP[a + k : a + k + 2], theta]))).ravel()
                X[:, k + 1], Z[:, k] = sol[:2], sol[2:]
            if not np.all(np.isfinite(X)):
                raise EstimationError(
                    f"{e.source}: the window at samples {win.start}-{win.stop} cannot be simulated from the "
                    "start values"
                )
            parts += [X.ravel(order="F"), Z.ravel(order="F"), [0.0] if seating else []]  # seating starts at zero
        return np.concatenate(parts)

    return build


# ----------------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------------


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
                }
                for e in self.experiments
            ],
        }


def _covariance(problem: _Problem, w: np.ndarray) -> np.ndarray:
    """Parameter block of the inverse KKT matrix of the Gauss-Newton problem (f = sum r^2, so J^T J = H/2)."""
    A = problem.jac_g(w)
    A = sp.csc_matrix(A.sparse()) if hasattr(A, "sparse") else sp.csc_matrix(np.asarray(A))
    n = w.size
    K = sp.bmat([[problem.hessian / 2.0, A.T], [A, None]], format="csc")
    rhs = np.zeros((n + problem.n_g, problem.n_theta))
    rhs[np.arange(problem.n_theta), np.arange(problem.n_theta)] = 1.0
    try:
        sol = spla.splu(K).solve(rhs)
    except RuntimeError:  # singular KKT: no covariance
        return np.full((problem.n_theta, problem.n_theta), np.inf)
    return sol[: problem.n_theta, :]


def fit_contact(
    experiments: Sequence[Experiment],
    pset: ParameterSet,
    valve: str,
    free: Sequence[str] = DEFAULT_FREE,
    settings: ContactSettings | None = None,
    start: dict[str, float] | None = None,
    profiles: bool = True,
    progress: Callable[[str], None] | None = None,
) -> ContactFit:
    """Fit the free parameters of one valve to one or more prepared experiments (module docstring).

    ``start`` gives starting values by name (SI); the default is the parameter set (0 for offset and
    delay). Raises :class:`ParameterError` for an unknown free parameter and :class:`EstimationError`
    when IPOPT fails at the optimum (its status is in the message).
    """
    settings = settings or ContactSettings()
    free = list(dict.fromkeys(free))
    unknown = [n for n in free if n not in FREE_PARAMETERS]
    if unknown or not free:
        raise ParameterError(
            f"unknown free parameter(s) {', '.join(unknown) or '(none given)'}; valid: {', '.join(FREE_PARAMETERS)}"
        )
    t_start = time.perf_counter()
    problem = _build(experiments, pset, valve, free, settings)
    flat = pset.flat()
    theta0 = np.array(
        [
            _theta_of(
                n, (start or {}).get(n, flat[FREE_PARAMETERS[n][1].format(v=valve)] if FREE_PARAMETERS[n][1] else 0.0)
            )
            for n in free
        ]
    )
    theta0 = np.clip(theta0, problem.lbx[: len(free)], problem.ubx[: len(free)])
    sol, w_opt, status, iters = _solve(problem, problem.w0_builder(theta0))
    n_samples = sum(e.n_fitted for e in experiments)
    for restart in range(_MAX_RESTARTS + 1):
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            raise EstimationError(f"IPOPT did not solve the contact fit: {status} after {iters} iterations")
        misfit, prior = (np.asarray(v).ravel() for v in problem.objective_parts(w_opt))
        f_opt = float(misfit[0] + np.sum(prior))
        chi2_red = float(misfit[0]) / max(n_samples - len(free), 1)
        cov = _covariance(problem, w_opt)
        theta = w_opt[: len(free)]
        threshold = float(stats.chi2.ppf(settings.level, 1)) * max(1.0, chi2_red)
        estimates, better = [], None
        for j, name in enumerate(free):
            contact = name.rsplit("_", 1)[-1]
            unseen = contact in ("seat", "stop") and not any(
                w.contact in (contact, "switched") for e in experiments for w in e.windows
            )
            if unseen:  # the data do not involve this parameter: its profile is flat, no need to compute it
                est = replace(
                    _estimate(name, theta[j], cov[j, j], (), threshold),
                    ci95_profile=(None, None),
                    identifiability="not_identifiable",
                    note=f"no window of firm {contact} contact: the disc is never pressed onto its {contact} by "
                    f"more than the noise force, so the data say nothing about it",
                )
            else:
                sd_j = math.sqrt(cov[j, j]) if np.isfinite(cov[j, j]) and cov[j, j] > 0 else settings.profile_step
                first = float(np.clip(0.5 * sd_j, 1e-6, settings.profile_step))
                prof, best = (
                    _profile(problem, sol, w_opt, j, threshold, settings, progress, name, first)
                    if profiles
                    else ((), None)
                )
                if best is not None and (better is None or best[0] < better[0]):
                    better = best
                est = _estimate(name, theta[j], cov[j, j], prof, threshold, free)
            estimates.append(est)
        # a profile that went below the optimum found a better one: start again from there
        if better is None or better[0] > f_opt - _RESTART_FRACTION * threshold or restart == _MAX_RESTARTS:
            break
        if progress is not None:
            progress(f"a profile point lowers the objective by {f_opt - better[0]:.3g}: refitting from it")
        sol, w_opt, status, more = _solve(problem, better[1])
        iters += more
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    pairs = tuple(
        (free[i], free[k], float(corr[i, k]))
        for i in range(len(free))
        for k in range(i + 1, len(free))
        if abs(corr[i, k]) > 0.95
    )
    model = np.asarray(problem.residual_fn(w_opt)).ravel()
    fitted, offset_pos, measured_all, model_all = [], 0, [], []
    for e in experiments:
        full = np.full(e.position.size, np.nan)
        for win in e.windows:
            n = win.intervals + 1
            full[win.start : win.stop + 1] = model[offset_pos : offset_pos + n]
            measured_all.append(e.position[win.start : win.stop + 1])
            model_all.append(model[offset_pos : offset_pos + n])
            offset_pos += n
        fitted.append(full)
    rms = float(np.sqrt(np.mean((np.concatenate(measured_all) - np.concatenate(model_all)) ** 2)))
    return ContactFit(
        valve=valve,
        parameters=tuple(estimates),
        correlation=corr,
        correlated_pairs=pairs,
        rms_residual=rms,
        chi2_reduced=chi2_red,
        success=True,
        status=status,
        iterations=iters,
        n_samples=n_samples,
        n_windows=sum(len(e.windows) for e in experiments),
        wall_time=time.perf_counter() - t_start,
        experiments=tuple(experiments),
        fitted_positions=tuple(fitted),
        settings=settings,
    )


def _solve(problem: _Problem, w0, lbx=None, ubx=None, lam_x0=None, lam_g0=None):
    args = {
        "x0": w0,
        "lbg": 0.0,
        "ubg": 0.0,
        "lbx": problem.lbx if lbx is None else lbx,
        "ubx": problem.ubx if ubx is None else ubx,
    }
    if lam_x0 is not None:
        args.update(lam_x0=lam_x0, lam_g0=lam_g0)
    sol = problem.solver(**args)
    st = problem.solver.stats()
    return sol, np.asarray(sol["x"]).ravel(), st["return_status"], int(st["iter_count"])


def _profile(problem: _Problem, sol, w_opt, j, threshold, settings, progress, name, first_step):
    """Delta chi-square of the misfit plus the other priors, stepping out from the optimum each way.

    The first step is half the Gauss-Newton standard error (capped at ``profile_step``); it doubles
    while the profile stays flat, up to four times ``profile_step``. Returns the points (theta, delta)
    and the lowest point met, (objective with every prior, w), from which :func:`fit_contact` restarts
    when it lies below the optimum (the optimiser had stopped in a local minimum).
    """
    misfit, prior = (np.asarray(v).ravel() for v in problem.objective_parts(w_opt))
    base = float(misfit[0] + np.sum(prior) - prior[j])
    points = [(float(w_opt[j]), 0.0, ())]
    best = None  # (objective with every prior, w) of the lowest profile point
    for direction in (-1.0, 1.0):
        w_prev, lam_x, lam_g = w_opt.copy(), np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()
        step = first_step * direction
        value, last = float(w_opt[j]), 0.0
        for _ in range(settings.profile_max_steps):
            bound = problem.lbx[j] if direction < 0 else problem.ubx[j]
            if (value - bound) * direction >= 0:
                break
            value = float(np.clip(value + step, problem.lbx[j], problem.ubx[j]))
            lbx, ubx = problem.lbx.copy(), problem.ubx.copy()
            lbx[j] = ubx[j] = value
            w0 = w_prev.copy()
            w0[j] = value
            s, w_new, status, _ = _solve(problem, w0, lbx, ubx, lam_x, lam_g)
            if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
                # a cold start from a forward simulation at this value before giving up on the side
                w0 = problem.w0_builder(np.where(np.arange(problem.n_theta) == j, value, w_prev[: problem.n_theta]))
                s, w_new, status, _ = _solve(problem, w0, lbx, ubx)
                if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
                    log.info("profile of %s: no solution at %g (%s); side ends", name, value, status)
                    break
            mf, pr = (np.asarray(v).ravel() for v in problem.objective_parts(w_new))
            delta = float(mf[0] + np.sum(pr) - pr[j]) - base
            pinned = tuple(
                k
                for k in range(problem.n_theta)
                if k != j and min(w_new[k] - problem.lbx[k], problem.ubx[k] - w_new[k]) < _AT_BOUND
            )
            points.append((value, delta, pinned))
            total = float(mf[0] + np.sum(pr))
            if best is None or total < best[0]:
                best = (total, w_new.copy())
            if progress is not None:
                progress(f"profile {name}: {_value_of(name, value):.4g} -> delta chi2 {delta:.3g}")
            if delta > threshold * 1.5:
                break
            if delta - last < 0.25 * threshold:  # flattish: widen the step
                step = min(abs(step) * 2.0, 4.0 * settings.profile_step) * direction
            w_prev, lam_x, lam_g, last = w_new, np.asarray(s["lam_x"]).ravel(), np.asarray(s["lam_g"]).ravel(), delta
    return tuple(sorted(points)), best


def _crossing(points, threshold, side):
    """Where the profile crosses the threshold on one side (theta scale), or None; and the parameters
    that reached a search bound on the way out to it, which void the crossing: the rise then comes
    from that search bound, not from the data."""
    centre = next(i for i, (_, d, _) in enumerate(points) if d == 0.0)
    seq = points[: centre + 1][::-1] if side < 0 else points[centre:]
    pinned: set[int] = set()
    for (t0, d0, _), (t1, d1, p1) in zip(seq[:-1], seq[1:], strict=True):
        pinned.update(p1)
        if d1 >= threshold > d0:
            if pinned:
                return None, tuple(sorted(pinned))
            # interpolate sqrt(delta), linear in the parameter for a quadratic profile
            r0, r1 = math.sqrt(max(d0, 0.0)), math.sqrt(d1)
            return t0 + (math.sqrt(threshold) - r0) / (r1 - r0) * (t1 - t0), ()
    return None, ()


def _estimate(name, theta_j, var_j, profile, threshold, free=()) -> ParameterEstimate:
    value = float(_value_of(name, theta_j))
    scale, _, unit, _, _ = FREE_PARAMETERS[name]
    sd_theta = math.sqrt(var_j) if var_j >= 0 and math.isfinite(var_j) else math.inf
    stderr = value * math.log(10.0) * sd_theta if scale == "log" else sd_theta * _LINEAR_UNIT
    if not profile:
        return ParameterEstimate(name, unit, value, stderr, (None, None), "not_profiled", None)
    (lo, pinned_lo), (hi, pinned_hi) = _crossing(profile, threshold, -1), _crossing(profile, threshold, +1)
    voided = [
        f"the profile rises {side} only with {', '.join(free[k] for k in pinned)} at its search bound: "
        "that is the bound's doing, not the data's, so it is no interval end"
        for side, pinned in (("below", pinned_lo), ("above", pinned_hi))
        if pinned
    ]
    ci = (None if lo is None else float(_value_of(name, lo)), None if hi is None else float(_value_of(name, hi)))
    if lo is not None and hi is not None:
        verdict, bound = "identifiable", None
    elif lo is not None:
        verdict, bound = "lower_bound_only", ci[0]
    elif hi is not None:
        verdict, bound = "upper_bound_only", ci[1]
    else:
        verdict, bound = "not_identifiable", None
    pts = tuple((float(_value_of(name, t)), float(d)) for t, d, _ in profile)
    return ParameterEstimate(name, unit, value, stderr, ci, verdict, bound, pts, "; ".join(voided))
