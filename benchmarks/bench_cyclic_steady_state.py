"""Cyclic steady state: our CVODES solver against scipy's Radau and against brute-force integration.

For each operating condition, in the same run:

- **checkvalve**: :meth:`PumpSimulator.steady_state` after the CasADi Functions are built (CVODES
  with exact Jacobians, Newton-Picard shooting with exact slow-direction sensitivities);
- **scipy Radau**: the *same* equations (the model's CasADi Functions evaluated from Python, with
  their exact Jacobian) integrated by ``scipy.integrate.solve_ivp(method="Radau")`` at the same
  tolerances, and the *same* periodic method: :func:`cyclic_steady_state` is handed a Radau-based
  revolution integrator whose sensitivities come from the variational equations;
- **brute force (estimated)**: revolutions needed for plain transient integration from the same
  initial guess to reach the same slow tolerance, ``ln(slow_tol / e0) / ln(m)`` with ``m`` the measured
  one-revolution multiplier of the load pressure and ``e0`` the guess's load-pressure error, times the
  measured wall time of one transient revolution.

Run: ``python benchmarks/bench_cyclic_steady_state.py [--conditions baseline ...] [--no-scipy]``.
The Radau run takes tens of seconds per condition.
"""

from __future__ import annotations

import argparse
import math
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from checkvalve.model import STATE_SCALE
from checkvalve.parameters import condition_names, load_condition, load_parameters
from checkvalve.simulation import PumpSimulator, cyclic_steady_state, initial_guess


class RadauRevolutionIntegrator:
    """The revolution map of the same model with scipy's Radau (the interface cyclic_steady_state uses)."""

    def __init__(self, reference):
        self.model = reference.model
        self.settings = reference.settings
        dae = reference.dae  # the same scaled equations in revolution fraction, tau as 7th state
        x, p = dae["x"], dae["p"]
        rhs = ca.vertcat(dae["ode"], dae["quad"])  # quadratures integrated as extra states
        self._n = 7
        self._vo_index = reference.vo_index
        xq = ca.SX.sym("xq", 7 + 6)
        f = ca.substitute(rhs, x, xq[:7])
        self._f = ca.Function("f", [xq, p], [f])
        self._jac = ca.Function("J", [xq, p], [ca.jacobian(f, xq)])
        # variational equations along the slow directions: S' = (df/dx) S + df/dseed
        seeds = ca.SX.sym("S", 7 + 6, 2)
        vo = p[self._vo_index]
        df_dvo = ca.jacobian(f, vo) * vo  # d/d ln vo
        aug = ca.vertcat(f, ca.vec(ca.jacobian(f, xq) @ seeds + ca.horzcat(ca.DM.zeros(13, 1), df_dvo)))
        y = ca.vertcat(xq, ca.vec(seeds))
        self._faug = ca.Function("faug", [y, p], [aug])
        self._jaug = ca.Function("Jaug", [y, p], [ca.jacobian(aug, y)])

    def _solve(self, f, jac, y0, p):
        sol = solve_ivp(
            lambda t, y: np.asarray(f(y, p)).ravel(),
            (0.0, 1.0),
            y0,
            method="Radau",
            jac=lambda t, y: np.asarray(jac(y, p)),
            rtol=self.settings.reltol,
            atol=self.settings.abstol,
        )
        if not sol.success:
            raise RuntimeError(sol.message)
        return sol.y[:, -1]

    def end_state(self, z0, p):
        y = self._solve(self._f, self._jac, np.concatenate([z0 / STATE_SCALE, [0.0], np.zeros(6)]), p)
        return y[:6] * STATE_SCALE, y[7:13]

    def sensitivity(self, z0, p, states, with_vo):
        S0 = np.zeros((13, 2))
        S0[states[0], 0] = 1.0
        y0 = np.concatenate([z0 / STATE_SCALE, [0.0], np.zeros(6), S0.ravel(order="F")])
        y = self._solve(self._faug, self._jaug, y0, p)
        S = y[13:].reshape((13, 2), order="F")
        J = np.vstack([S[:6], S[7:13]])
        return J if with_vo else J[:, :1]


def brute_force_estimate(sim, cond, result):
    """Estimated revolutions and wall time of plain transient integration to the same slow tolerance."""
    p = sim.parameter_vector(cond, result.periodic.vo_area)
    z_star = result.periodic.z0
    m = sim.integrator.sensitivity(z_star, p, (1,), False)[1, 0]
    guess_cond = load_condition(cond.name, [f"condition.vo_area={result.periodic.vo_area!r}"])
    z_guess, _ = initial_guess(sim.parameters, guess_cond)
    e0 = abs(z_guess[1] - z_star[1])
    tol = sim.settings.slow_tol * 1e6  # Pa
    revolutions = math.log(tol / e0) / math.log(m)
    t0 = time.perf_counter()
    z = z_star
    for _ in range(5):  # the cheapest revolution: end state only, no output grid, no sensitivities
        z, _ = sim.integrator.end_state(z, p)
    per_rev = (time.perf_counter() - t0) / 5
    return revolutions, per_rev, m, e0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--conditions", nargs="*", default=condition_names())
    ap.add_argument("--no-scipy", action="store_true", help="skip the (slow) Radau comparison")
    args = ap.parse_args(argv)

    pset = load_parameters()
    t0 = time.perf_counter()
    sim = PumpSimulator(pset)
    build = time.perf_counter() - t0
    radau = None if args.no_scipy else RadauRevolutionIntegrator(sim.integrator)
    print(f"build of the CasADi Functions and integrators: {build:.3f} s (not counted below)")
    print(f"tolerances: reltol {sim.settings.reltol:g}, abstol {sim.settings.abstol:g} (scaled states)\n")
    header = (
        f"{'condition':14s}{'ours [s]':>10s}{'Radau [s]':>11s}{'ratio':>8s}{'brute force [s]':>17s}"
        f"{'revs':>7s}{'ratio':>9s}{'delivery ours/Radau [cc]':>27s}"
    )
    print(header)
    for name in args.conditions:
        cond = load_condition(name)
        res = sim.steady_state(cond)  # warm-up: first-call costs of the sensitivity integrator
        res = sim.steady_state(cond)
        ours = res.periodic.wall_time
        revs, per_rev, m, e0 = brute_force_estimate(sim, cond, res)
        brute = revs * per_rev
        rad_time = rad_delivery = None
        if radau is not None:
            p = sim.parameter_vector(cond)
            t0 = time.perf_counter()
            sol = cyclic_steady_state(radau, pset, cond, p)
            rad_time = time.perf_counter() - t0
            _, q = radau.end_state(sol.z0, sim.parameter_vector(cond, sol.vo_area))
            rad_delivery = q[1] * 1e6
        rad = f"{rad_time:11.2f}{rad_time / ours:8.0f}x" if rad_time else f"{'-':>11s}{'-':>9s}"
        dl = (
            f"{res.metrics['delivery_m3'] * 1e6:.5f} / {rad_delivery:.5f}"
            if rad_delivery
            else f"{res.metrics['delivery_m3'] * 1e6:.5f}"
        )
        print(f"{name:14s}{ours:10.3f}{rad}{brute:17.1f}{revs:7.0f}{brute / ours:8.0f}x{dl:>27s}")
        print(
            f"{'':14s}(converged {res.periodic.converged}, {res.periodic.iterations} revolutions, "
            f"{res.periodic.sensitivity_evaluations} sensitivity run; multiplier m = {m:.5f}, "
            f"time constant {-cond.period / math.log(m):.0f} s, guess error {e0 / 1e3:.1f} kPa, "
            f"{per_rev * 1e3:.0f} ms per transient revolution)"
        )


if __name__ == "__main__":
    main()
