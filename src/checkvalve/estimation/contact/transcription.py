"""The contact fit's NLP: Radau IIA multiple shooting over the windows, its start, covariance and solve.

The transcription is described in the package docstring of :mod:`checkvalve.estimation.contact`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from checkvalve.errors import EstimationError, ParameterError
from checkvalve.estimation.contact.experiment import Experiment, load_shape
from checkvalve.estimation.contact.settings import FREE_PARAMETERS, LINEAR_UNIT, ContactSettings, theta_of
from checkvalve.model import parameter_names, valve_only_model
from checkvalve.parameters import ParameterSet

__all__ = ["Problem", "build_problem", "covariance", "scale_sensitivity", "seating_key"]

_X_SCALE, _V_SCALE = 1e-3, 0.1  # states scaled to mm and 0.1 m/s
_RADAU_A = np.array([[5.0 / 12.0, -1.0 / 12.0], [3.0 / 4.0, 1.0 / 4.0]])
_RADAU_C = np.array([1.0 / 3.0, 1.0])


@dataclass
class Problem:
    """The transcribed NLP of one fit: IPOPT solvers, bounds, priors, and the functions the fit evaluates.

    The unknowns ``w`` are the ``n_theta`` free parameters in NLP coordinates (decades, or um / us; see
    :func:`~checkvalve.estimation.contact.settings.theta_of`) first, then per window the scaled states
    ``(x [mm], v [0.1 m/s])`` at every sample, the Radau stages and (with a seating term) the window's
    seating error [um]. The NLP's parameters ``p`` (:meth:`configured`) are the scale of the measured
    positions (1: as measured) and the inverse seating sigma [1/um] of each contact with seating errors;
    one build serves every configuration.

    Parameters
    ----------
    solver : callable
        ``solver() -> casadi.Function``: IPOPT on ``min f(w; p)`` subject to ``g(w) = 0`` (collocation and
        continuity) and the bounds, built at its first call (a design that only needs :func:`covariance`
        never builds it).
    warm_solver : callable
        ``warm_solver() -> casadi.Function``: IPOPT for warm starts (:meth:`solve` with multipliers), the
        barrier parameter and the iteration limit of ``ContactSettings.warm_mu_init`` and ``warm_max_iter``,
        built at its first call.
    start : callable
        ``start(theta, scale) -> numpy.ndarray``: a start for every unknown from a forward simulation of
        the windows with the same discretisation at parameters ``theta``, from the measured first sample
        times ``scale``; raises :class:`~checkvalve.errors.EstimationError` if a window cannot be simulated.
    n_theta : int
        Number of free parameters.
    lbx, ubx : numpy.ndarray
        Bounds of ``w``, shape ``(len(w),)``: the search bounds on the parameters, 0 on the seating errors
        of a contact configured without a seating term, infinite elsewhere.
    theta_prior : numpy.ndarray
        Centres of the Gaussian priors [NLP coordinates], shape ``(n_theta,)``: the parameter set's values
        (0 for offset and delay).
    prior_sigma : numpy.ndarray
        Their widths, shape ``(n_theta,)``: ``prior_decades`` for log parameters, 100 um / us for linear.
    parts : casadi.Function
        ``(w, p) -> (data misfit, prior term per parameter)``; the objective is their sum.
    jac_g : casadi.Function
        ``w ->`` the (sparse) Jacobian of the equality constraints, shape ``(n_g, len(w))``.
    hessian_fn : casadi.Function
        ``(w, p) ->`` the Hessian of the objective in ``w`` (the same at every ``w``: the objective is
        quadratic in the unknowns).
    residual_fn : casadi.Function
        ``w ->`` the model's positions [m] at every fitted sample, windows in order.
    n_g : int
        Number of equality constraints.
    free_states : numpy.ndarray
        Indices of the unknowns the constraints leave free (the parameters, each window's first state, the
        seating errors); the others follow from them.
    seating_index : dict
        :func:`seating_key` of each seating with a seating error -> the index of its error [um] in ``w``.
    p : numpy.ndarray
        The NLP's parameters as configured: ``(scale, 1 / sigma [1/um] per contact in seating_contacts)``.
    seating_contacts : tuple of str
        The contacts with seating errors, in the order of ``p[1:]``.
    lagrangian_hessian : callable
        ``lagrangian_hessian() -> casadi.Function``: ``(w, p, lam_f, lam_g) ->`` the upper triangle of the
        Hessian of ``lam_f f + lam_g' g`` in ``w`` (the one IPOPT evaluates), built at its first call.
    scale_gradient : callable
        ``scale_gradient() -> casadi.Function``: ``(w, p) ->`` the derivative of the objective's gradient in
        ``w`` with respect to the positions' scale ``p[0]``, built at its first call.
    hessian : scipy.sparse.csc_matrix or None
        ``hessian_fn`` at ``p`` (set by :func:`build_problem` and :meth:`configured`).
    """

    solver: Callable[[], ca.Function]
    warm_solver: Callable[[], ca.Function]
    start: Callable
    n_theta: int
    lbx: np.ndarray
    ubx: np.ndarray
    theta_prior: np.ndarray
    prior_sigma: np.ndarray
    parts: ca.Function
    jac_g: ca.Function
    hessian_fn: ca.Function
    residual_fn: ca.Function  # w -> model positions at the fitted samples
    n_g: int
    free_states: np.ndarray
    seating_index: dict = field(default_factory=dict)  # seating_key -> index of its seating error in w
    p: np.ndarray = field(default_factory=lambda: np.ones(1))
    seating_contacts: tuple[str, ...] = ()
    lagrangian_hessian: Callable[[], ca.Function] | None = None
    scale_gradient: Callable[[], ca.Function] | None = None
    hessian: sp.csc_matrix | None = None

    def configured(self, seating: Mapping[str, float] | None = None, scale: float | None = None) -> Problem:
        """The same NLP with other parameters: the same solvers, no new build.

        Parameters
        ----------
        seating : mapping of str to float or None, optional
            Seating sigma [m] by contact (of ``seating_contacts``); 0: that contact's seating errors are
            held at zero (no seating term). Contacts not given keep theirs.
        scale : float or None, optional
            Every measured position (and its noise, and the seating sigmas) times ``scale``: the fit of a
            scale factor changed by that ratio (Eq. 41); the seating errors' load shapes stay those of the
            measured positions (seated, the spring force barely changes). None: unchanged.

        Returns
        -------
        Problem
            A copy with ``p``, the seating errors' bounds and ``hessian`` set.

        Raises
        ------
        ValueError
            If a contact with a positive sigma has no seating errors in this NLP.
        """
        p = self.p.copy()
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        if scale is not None:
            p[0] = scale
        for contact, sigma in (seating or {}).items():
            if contact not in self.seating_contacts:
                if sigma > 0:
                    raise ValueError(f"the NLP has no seating errors for the {contact} contact")
                continue
            p[1 + self.seating_contacts.index(contact)] = LINEAR_UNIT / sigma if sigma > 0 else 0.0
            held = [j for k, j in self.seating_index.items() if k[1] == contact]
            lbx[held], ubx[held] = (-np.inf, np.inf) if sigma > 0 else (0.0, 0.0)
        return replace(self, p=p, lbx=lbx, ubx=ubx, hessian=_sparse(self.hessian_fn(np.zeros(lbx.size), p)))

    def objective_parts(self, w: np.ndarray):
        """The objective's parts at ``w`` (the objective is their sum), as configured.

        Parameters
        ----------
        w : numpy.ndarray
            The unknowns, shape ``(len(lbx),)``.

        Returns
        -------
        misfit : casadi.DM
            The data misfit (1 x 1).
        prior : casadi.DM
            The prior term of each free parameter, ``(n_theta, 1)``.
        """
        return self.parts(w, self.p)

    def w0_builder(self, theta: np.ndarray) -> np.ndarray:
        """A start for every unknown: the windows simulated forward at ``theta`` (``start``, at this scale).

        Parameters
        ----------
        theta : numpy.ndarray
            The free parameters [NLP coordinates], shape ``(n_theta,)``.

        Returns
        -------
        numpy.ndarray
            The unknowns, shape ``(len(lbx),)``; seating errors at zero.

        Raises
        ------
        checkvalve.errors.EstimationError
            If a window cannot be simulated from ``theta``.
        """
        return self.start(theta, float(self.p[0]))

    def solve(self, w0, lbx=None, ubx=None, lam_x0=None, lam_g0=None):
        """IPOPT from ``w0`` (bounds default to the problem's; multipliers warm-start it): (sol, w, status, iters).

        Parameters
        ----------
        w0 : numpy.ndarray
            Start of the unknowns, shape ``(len(lbx),)``.
        lbx, ubx : numpy.ndarray, optional
            Bounds of the unknowns (default the problem's); equal entries fix an unknown (a profile).
        lam_x0, lam_g0 : numpy.ndarray, optional
            Multipliers of the bounds and the constraints from an earlier solution, to warm-start IPOPT
            (used only when ``lam_x0`` is given, and then by ``warm_solver``: a start that does not converge
            within ``ContactSettings.warm_max_iter`` iterations returns ``Maximum_Iterations_Exceeded``).

        Returns
        -------
        sol : dict
            CasADi's solution (``x``, ``f``, ``g``, ``lam_x``, ``lam_g``).
        w : numpy.ndarray
            The unknowns at the solution, 1-D.
        status : str
            IPOPT's return status (``"Solve_Succeeded"``, ``"Solved_To_Acceptable_Level"``, or a failure).
        iterations : int
            IPOPT iterations.

        Raises
        ------
        checkvalve.errors.ParameterError
            At the first solve (when IPOPT is built), if IPOPT refuses a name or value of
            ``ContactSettings.ipopt_options``.

        References
        ----------
        A. Wächter, L. T. Biegler, "On the implementation of an interior-point filter line-search algorithm
        for large-scale nonlinear programming", Math. Program. 106 (2006) 25-57.
        """
        args = {
            "x0": w0,
            "p": self.p,
            "lbg": 0.0,
            "ubg": 0.0,
            "lbx": self.lbx if lbx is None else lbx,
            "ubx": self.ubx if ubx is None else ubx,
        }
        solver = self.solver()
        if lam_x0 is not None:
            args.update(lam_x0=lam_x0, lam_g0=lam_g0)
            solver = self.warm_solver()
        sol = solver(**args)
        st = solver.stats()
        return sol, np.asarray(sol["x"]).ravel(), st["return_status"], int(st["iter_count"])


def _sparse(M) -> sp.csc_matrix:
    """A CasADi matrix as a scipy CSC matrix."""
    return sp.csc_matrix(M.sparse()) if hasattr(M, "sparse") else sp.csc_matrix(np.asarray(M))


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


def _rest_function(f_model, p, x_ref: float) -> ca.Function:
    """``rest(dP) -> (x_rest, omega)`` of a contact at the parameter vector ``p``: where the pressure difference
    ``dP`` and the spring hold the disc at rest [m] (the root of the contact branch's acceleration at zero speed,
    linear in the position; ``x_ref`` the contact's undeformed position, 0 at the seat and ``x_stop`` at the
    stop) and the contact's undamped angular frequency [rad/s] (that acceleration's slope, ``-omega^2``)."""
    d, x = ca.SX.sym("d"), ca.SX.sym("x")
    acc = f_model(ca.vertcat(x, 0.0), ca.vertcat(d, 0.0), p)[0][1]
    at_ref = ca.substitute(ca.vertcat(acc, ca.jacobian(acc, x)), x, x_ref)
    return ca.Function("rest", [d], [x_ref - at_ref[0] / at_ref[1], ca.sqrt(-at_ref[1])])


def build_problem(
    experiments: Sequence[Experiment],
    pset: ParameterSet,
    valve: str,
    free: Sequence[str],
    settings: ContactSettings,
    seating: Mapping[str, float] | None = None,
):
    """Transcribe the contact fit over every window of ``experiments`` into an NLP (package docstring).

    Each window is a multiple-shooting segment of the valve-only disc model in that window's contact
    (the seat or stop branch of Eq. (15), or the smoothed switches for ``phases="all"``), each sample
    interval integrated by two-stage Radau IIA collocation with ``settings.substeps`` substeps and the
    pressure difference interpolated linearly (shifted to first order by the ``delay`` parameter). The
    objective is the position misfit over ``sigma_x`` (measured positions minus ``offset``, plus the
    load-proportional seating term with its prior) and a Gaussian prior per free parameter.

    Parameters
    ----------
    experiments : sequence of Experiment
        The prepared files (fitted jointly).
    pset : checkvalve.parameters.ParameterSet
        The parameter set: every fixed parameter, and the starting values and prior centres of the free.
    valve : str
        ``"inlet"`` or ``"delivery"``.
    free : sequence of str
        Free parameters, keys of :data:`~checkvalve.estimation.contact.settings.FREE_PARAMETERS`, in the
        order of the unknowns.
    settings : ContactSettings
        Substeps, prior width, IPOPT limits, search bounds, ``contact_width``.
    seating : mapping of str to float or None, optional
        Standard deviation of the seating term [m] by window contact (``"seat"``, ``"stop"``,
        ``"switched"``); 0 or missing: no seating term in those windows. None: ``settings.seating_sigma``
        in every window.

    Returns
    -------
    Problem
        The NLP with its IPOPT solvers (exact Hessian of the Lagrangian; built at the first solve, which
        raises :class:`~checkvalve.errors.ParameterError` for ``ipopt_options`` IPOPT refuses), bounds,
        priors, start builder and the functions the fit and its covariance evaluate.

    Raises
    ------
    KeyError
        If a name in ``free`` is not a free parameter (:func:`~checkvalve.estimation.contact.fit.fit_contact`
        checks this first).

    References
    ----------
    Eq. (15) of the seed paper for the contact branches; E. Hairer, G. Wanner,
    "Solving Ordinary Differential Equations II", 2nd ed., Springer (1996), Section IV.5 (Radau IIA);
    H. G. Bock, K. J. Plitt, "A multiple shooting algorithm for direct solution of optimal control
    problems", IFAC Proc. 17 (1984) 1603-1608.
    """
    names = parameter_names(pset)
    flat = pset.flat()
    if seating is None:
        seating = {c: settings.seating_sigma for c in ("seat", "stop", "switched")}
    p_base = np.array([flat[k] for k in names[:-3]] + [0.0, 0.0, 0.0])  # condition entries: unused here
    n_theta = len(free)
    keys = {n: (FREE_PARAMETERS[n].key or "").format(v=valve) for n in free}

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
    # the contacts at the parameter set's values (the prior's centre): the first states' priors (none at inf)
    refs = {"seat": 0.0, "stop": flat[f"valve.{valve}.x_stop"]} if np.isfinite(settings.velocity_sigma) else {}
    rest = {c: _rest_function(models[c], ca.DM(p_base), r) for c, r in refs.items()}
    theta = ca.MX.sym("theta", n_theta)
    contacts = tuple(c for c in ("seat", "stop", "switched") if seating.get(c, 0.0) > 0)
    params = ca.MX.sym("p", 1 + len(contacts))  # the positions' scale, 1 / seating sigma [1/um] per contact
    scale = params[0]
    j_delay = free.index("delay") if "delay" in free else None
    j_offset = free.index("offset") if "offset" in free else None
    blocks, cons, misfit, model_pos, inits, seatings, seating_index = [], [], 0, [], [], {}, {}
    free_states = list(range(n_theta))
    for i, e in enumerate(experiments):
        h = round(float(np.median(np.diff(e.time))), 12)
        for win in e.windows:
            a, b = win.start, win.stop
            N = win.intervals
            X = ca.MX.sym("X", 2, N + 1)
            Zv = ca.MX.sym("Z", 4 * nsub, N)
            dP = ca.DM(np.vstack([e.dP[a:b], e.dP[a + 1 : b + 1]]))
            if j_delay is not None:  # dP(t - delay) to first order in the delay
                rate = ca.DM(np.vstack([e.dP_rate[a:b], e.dP_rate[a + 1 : b + 1]]))
                dP = dP - theta[j_delay] * LINEAR_UNIT * rate
            g = interval[(win.contact, h)].map(N)(X[:, :-1], X[:, 1:], Zv, dP, ca.repmat(theta, 1, N))
            at = n_theta + sum(blk.numel() for blk in blocks)
            free_states += [at, at + 1]  # the window's first state; collocation and continuity give the rest
            blocks += [ca.vec(X), ca.vec(Zv)]
            cons.append(ca.vec(g))
            offset = theta[j_offset] * LINEAR_UNIT if j_offset is not None else 0.0
            measured = scale * ca.DM(e.position[a : b + 1]).T - offset
            predicted = X[0, :] * _X_SCALE
            new_seating = False
            if win.contact in contacts:  # um, times the window's normalised load; one unknown per seating
                key = seating_key(i, win)
                new_seating = key not in seatings
                if new_seating:
                    seatings[key] = ca.MX.sym("seating")
                    seating_index[key] = n_theta + sum(blk.numel() for blk in blocks)
                    free_states.append(seating_index[key])
                    blocks.append(seatings[key])
                    misfit = misfit + (seatings[key] * params[1 + contacts.index(win.contact)] / scale) ** 2
                predicted = predicted + seatings[key] * LINEAR_UNIT * ca.DM(load_shape(e, win, pset, valve)).T
            misfit = misfit + ca.sumsqr((predicted - measured) / (scale * e.sigma_x))
            x_rest = None  # the first state's start: the first measured sample, or the prior's centre
            if win.contact in rest:  # the first state's priors (package docstring, "The window's first state")
                x_rest, omega = (float(v) for v in rest[win.contact](e.dP[a]))
                speeds = ca.vertcat(X[1, 0] * _V_SCALE, (X[0, 0] * _X_SCALE - x_rest) * omega)
                misfit = misfit + ca.sumsqr(speeds / settings.velocity_sigma)
            model_pos.append(predicted.T + offset)
            inits.append((e, win, h, new_seating, x_rest))
    theta_prior = np.array([theta_of(n, flat[keys[n]]) if keys[n] else 0.0 for n in free])
    prior_sigma = np.array([settings.prior_decades if FREE_PARAMETERS[n].scale == "log" else 100.0 for n in free])
    prior_terms = ((theta - ca.DM(theta_prior)) / ca.DM(prior_sigma)) ** 2
    f = misfit + ca.sum1(prior_terms)
    w = ca.vertcat(theta, *blocks)
    G = ca.vertcat(*cons)
    nlp = {"x": w, "p": params, "f": f, "g": G}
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
    } | {f"ipopt.{name}": value for name, value in settings.ipopt_options}

    # the derivatives IPOPT evaluates, built once for both solvers (building them is most of an nlpsol's
    # cost); the Hessian of the Lagrangian f + lam_g' g, upper triangle, as nlpsol's hess_lag expects
    @functools.cache
    def derivatives() -> dict[str, ca.Function]:
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", G.size1())
        hess = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, G), w)[0])
        return {
            "grad_f": ca.Function("grad_f", [w, params], [f, ca.gradient(f, w)], ["x", "p"], ["f", "grad_f_x"]),
            "jac_g": ca.Function("jac_g", [w, params], [G, ca.jacobian(G, w)], ["x", "p"], ["g", "jac_g_x"]),
            "hess_lag": ca.Function(
                "hess_lag", [w, params, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]
            ),
        }

    # both built at their first use (a design never solves; a fit without profiles never warm-starts)
    @functools.cache
    def solver() -> ca.Function:
        try:
            return ca.nlpsol("contact", "ipopt", nlp, opts | derivatives())
        except RuntimeError as exc:  # an option IPOPT does not know or a value it refuses (ipopt_options)
            if not any(m in str(exc) for m in ("No such IPOPT option", "Invalid options were detected by Ipopt")):
                raise
            names = ", ".join(str(n) for n, _ in settings.ipopt_options)
            raise ParameterError(
                f"ContactSettings.ipopt_options ({names}): IPOPT refuses them: "
                + str(exc).strip().splitlines()[-1].split(".cpp:")[-1].split(": ", 1)[-1]
            ) from None

    # a warm start is near its solution or in another basin: a barrier parameter started small saves the
    # iterations that bring 1e-2 down, and a low iteration limit hands a lost start back to a cold one
    @functools.cache
    def warm_solver() -> ca.Function:
        solver()  # the options checked first
        warm = {"ipopt.max_iter": settings.warm_max_iter, "ipopt.mu_init": settings.warm_mu_init}
        return ca.nlpsol("contact_warm", "ipopt", nlp, opts | warm | derivatives())

    lo = np.array([theta_of(n, settings.bounds_of(n)[0]) for n in free])
    hi = np.array([theta_of(n, settings.bounds_of(n)[1]) for n in free])
    n_w = w.size1()
    lbx = np.full(n_w, -np.inf)
    ubx = np.full(n_w, np.inf)
    lbx[:n_theta], ubx[:n_theta] = lo, hi
    hessian_fn = ca.Function("H", [w, params], [ca.hessian(f, w)[0]])
    problem = Problem(
        solver=solver,
        warm_solver=warm_solver,
        start=_initialiser(inits, interval, nsub, n_theta),
        n_theta=n_theta,
        lbx=lbx,
        ubx=ubx,
        theta_prior=theta_prior,
        prior_sigma=prior_sigma,
        parts=ca.Function("parts", [w, params], [misfit, prior_terms]),
        jac_g=ca.Function("jac_g", [w], [ca.jacobian(G, w)]),
        hessian_fn=hessian_fn,
        residual_fn=ca.Function("model_positions", [w], [ca.vertcat(*model_pos)]),
        n_g=G.size1(),
        free_states=np.array(free_states),
        seating_index=seating_index,
        p=np.ones(1 + len(contacts)),
        seating_contacts=contacts,
        lagrangian_hessian=lambda: derivatives()["hess_lag"],
        scale_gradient=functools.cache(
            lambda: ca.Function("scale_gradient", [w, params], [ca.jacobian(ca.gradient(f, w), params)[:, 0]])
        ),
    )
    return problem.configured({c: seating[c] for c in contacts}, scale=1.0)


def seating_key(experiment: int, win) -> tuple:
    """The seating a window belongs to: the pieces of one seating share the key.

    Parameters
    ----------
    experiment : int
        The window's experiment, its index in the fit's sequence.
    win : Window
        The window.

    Returns
    -------
    tuple
        ``(experiment, contact, seating id)``; a window without an id is a seating of its own.
    """
    return (experiment, win.contact, win.seating if win.seating is not None else ("window", win.start))


def _initialiser(inits, interval, nsub, n_theta):
    """``w0(theta, scale)``: the windows simulated forward with the same discretisation (a feasible start)
    from their first measured sample (positions times ``scale``), or where the first state has a prior from its
    centre, at rest (a start far from it led IPOPT to a local minimum: the delivery's stop at 1.6e6 N/m)."""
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

    def build(theta: np.ndarray, scale: float = 1.0) -> np.ndarray:
        parts = [theta]
        for e, win, h, seating, x_rest in inits:
            a, N = win.start, win.intervals
            rf = solvers[(win.contact, h)]
            X = np.zeros((2, N + 1))
            Z = np.zeros((4 * nsub, N))
            if x_rest is None:
                v0 = (e.position[a + 1] - e.position[a]) / (e.time[a + 1] - e.time[a])
                X[:, 0] = [scale * e.position[a] / _X_SCALE, scale * v0 / _V_SCALE]
            else:
                X[:, 0] = [x_rest / _X_SCALE, 0.0]
            for k in range(N):
                guess = np.tile(X[:, k], 1 + 2 * nsub)
                sol = np.asarray(rf(guess, np.concatenate([X[:, k], e.dP[a + k : a + k + 2], theta]))).ravel()
                X[:, k + 1], Z[:, k] = sol[:2], sol[2:]
            if not np.all(np.isfinite(X)):
                raise EstimationError(
                    f"{e.source}: the window at samples {win.start}-{win.stop} cannot be simulated from the "
                    "start values"
                )
            parts += [X.ravel(order="F"), Z.ravel(order="F"), [0.0] if seating else []]  # a new seating: at zero
        return np.concatenate(parts)

    return build


def covariance(problem: Problem, w: np.ndarray, fixed: Sequence[int] = ()) -> np.ndarray:
    """Covariance of the free parameters of the Gauss-Newton problem at ``w`` (f = sum r^2, so J^T J = H/2).

    The null-space form of the parameter block of the inverse KKT matrix: the constraints determine every
    unknown but :attr:`Problem.free_states` (parameters, first states, seating errors), so ``w`` moves as
    ``Z du`` with ``Z = [I; -A_y^-1 A_u]`` (``A`` the constraint Jacobian, ``y`` the determined unknowns)
    and the covariance of ``u`` is the inverse of the reduced Hessian ``Z^T (H / 2) Z``. Unknowns that the
    bounds fix (``lbx == ubx``: seating errors held at zero) and those in ``fixed`` are held: their
    uncertainty is left out (``fixed``: the seating errors, for the position noise's share alone).

    Parameters
    ----------
    problem : Problem
        The transcribed NLP.
    w : numpy.ndarray
        The unknowns at the optimum, shape ``(len(problem.lbx),)``.
    fixed : sequence of int, optional
        Indices of further unknowns held fixed (entries of ``problem.free_states`` past the parameters).

    Returns
    -------
    numpy.ndarray
        Covariance of the free parameters [NLP coordinates: decades^2, or um^2 / us^2], shape
        ``(n_theta, n_theta)``, the prior included (the Laplace approximation); all ``inf`` if the reduced
        Hessian is singular.

    Raises
    ------
    ValueError
        If ``fixed`` names a parameter or an unknown the constraints determine.

    References
    ----------
    J. Nocedal, S. J. Wright, "Numerical Optimization", 2nd ed., Springer (2006), Section 16.2 (the
    null-space method for equality-constrained quadratic programs).
    """
    if not set(fixed) <= set(problem.free_states[problem.n_theta :].tolist()):
        raise ValueError("covariance: fixed must index unknowns that the constraints leave free, not parameters")
    try:
        Z = _null_space(problem, w, fixed)
        cov = np.linalg.inv(Z.T @ (problem.hessian @ Z) / 2.0)
    except (RuntimeError, np.linalg.LinAlgError):  # a singular reduced problem: no covariance
        return np.full((problem.n_theta, problem.n_theta), np.inf)
    return cov[: problem.n_theta, : problem.n_theta]


def scale_sensitivity(problem: Problem, w: np.ndarray, lam_g: np.ndarray, held: Sequence[int] = ()) -> np.ndarray:
    """How the optimum's parameters move with the scale of the measured positions: ``d theta / d ln s``.

    Every measured position, its noise and the seating sigmas times ``s`` is the fit of a scale factor
    changed by that ratio (Eq. 41; :meth:`Problem.configured` with ``scale``). At an optimum the gradient of
    the Lagrangian ``f + lam_g' g`` vanishes and the constraints hold; differentiating both in ``s`` (the
    implicit function theorem; the constraints do not involve ``s``) gives, on the unknowns the constraints
    leave free (``w`` moving as ``Z du``, :func:`covariance`), ``Z' H Z du = -Z' d(grad f)/ds`` with ``H``
    the Hessian of the Lagrangian. Unknowns that the bounds fix (seating errors held at zero) and ``held``
    (parameters at a search bound, which stay there) do not move.

    Parameters
    ----------
    problem : Problem
        The transcribed NLP as configured for the fit (``p[0]`` the scale it was solved at, 1).
    w : numpy.ndarray
        The unknowns at the optimum, shape ``(len(problem.lbx),)``.
    lam_g : numpy.ndarray
        The constraints' multipliers there (IPOPT's ``lam_g``), shape ``(problem.n_g,)``.
    held : sequence of int, optional
        Indices of parameters (``< problem.n_theta``) that do not move.

    Returns
    -------
    numpy.ndarray
        ``d theta / d ln s`` per parameter [NLP coordinates: decades, or um / us], shape ``(n_theta,)``; all
        NaN if the reduced Hessian is singular (no optimum to move).

    References
    ----------
    A. V. Fiacco, "Sensitivity analysis for nonlinear programming using penalty methods", Math. Program. 10
    (1976) 287-311; H. Pirnay, R. Lopez-Negrete, L. T. Biegler, "Optimal sensitivity based on IPOPT", Math.
    Program. Comput. 4 (2012) 307-331.
    """
    upper = _sparse(problem.lagrangian_hessian()(w, problem.p, 1.0, lam_g))
    H = upper + sp.triu(upper, 1).T
    h = np.asarray(problem.scale_gradient()(w, problem.p)).ravel()
    try:
        Z = _null_space(problem, w, held)
        du = -np.linalg.solve(Z.T @ (H @ Z), Z.T @ h)
    except (RuntimeError, np.linalg.LinAlgError):
        return np.full(problem.n_theta, np.nan)
    return (Z @ du)[: problem.n_theta] * float(problem.p[0])  # d / d ln s = s d / ds


def _null_space(problem: Problem, w: np.ndarray, held: Sequence[int]) -> np.ndarray:
    """``Z = [I; -A_y^-1 A_u]`` (rows in ``w``'s order): how every unknown moves with the free ones ``u``.

    ``u`` are :attr:`Problem.free_states` without ``held`` and the seating errors the bounds fix
    (``lbx == ubx`` past the parameters: a parameter whose search bounds are equal stays in, the covariance
    being the data's whatever the search allows); ``A`` is the constraint Jacobian at ``w`` and ``y`` the
    unknowns it determines. Raises RuntimeError if ``A_y`` is singular.
    """
    A = _sparse(problem.jac_g(w))
    fixed = {k for k in np.flatnonzero(problem.lbx == problem.ubx) if k >= problem.n_theta} | set(held)
    u = np.array([k for k in problem.free_states if k not in fixed])
    y = np.setdiff1d(np.arange(w.size), problem.free_states)
    Z = np.zeros((w.size, u.size))
    Z[u, np.arange(u.size)] = 1.0
    Z[y] = -spla.splu(A[:, y].tocsc()).solve(A[:, u].toarray())
    return Z
