"""Seat and stop parameters from valve-position traces: windowed multiple shooting, IPOPT, profiles.

Modules: :mod:`.settings` (free parameters, settings), :mod:`.experiment` (a trace file prepared: windows,
noise), :mod:`.selection` (which samples: screening, windows of firm contact), :mod:`.transcription` (the
NLP), :mod:`.fit` (IPOPT, covariance, profiles, restarts), :mod:`.result`; the profile likelihood itself is
generic (:mod:`checkvalve.estimation.profile`).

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
  seating (a window, or the pieces of one that invalid samples split) can therefore carry one unknown
  position error proportional to its load (the push of pressure and spring, scaled to 1 at its
  largest), drawn with a standard deviation sigma, the seating repeatability. What all seatings share
  is indistinguishable from deflection, and is what the fitted stiffness means (how the seated disc
  yields under load); what varies from one seating to the next shows as scatter between them. Where a
  contact has two or more seatings, the fit measures that scatter: a first fit without the term, each
  seating's residual projected on its load shape, and the DerSimonian-Laird estimate of the variance
  beyond what the position noise explains; where it is above zero the fit is repeated with the term
  and that sigma (one NLP serves both: the seating errors held at zero in the first, their inverse
  sigma an NLP parameter), and each parameter's standard error gets the Welch-Satterthwaite degrees of freedom
  of the scatter's share (its contact's ``seatings - 1``; the noise's share from the first fit's
  covariance at the same optimum), its profile threshold Student's t quantile squared. Repeatable
  seatings (the synthetic data) therefore cost nothing, and noise-free data are fitted to 1e-3 (the
  test's tolerance). One seating cannot show its scatter: there ``seating_sigma`` (2 um) is assumed.
  Without any seating term, white noise would let thousands of samples average a 0.6 um deflection of
  a 1e9 N/m seat into a confident stiffness whether the seat is repeatable or not;
- the window's first state has a prior (below);
- IPOPT uses the exact Hessian of the Lagrangian from CasADi. Without the contact switch the window
  dynamics are only bilinear in the parameters and the states, and Newton converges in 10-20
  iterations; with the switch (or its smoothed form) the Hessian carries the contact's enormous
  curvature (k over the smoothing width) and IPOPT regularises its steps to nothing, which is what
  a fit over the whole revolution runs into. (A Gauss-Newton Hessian, the constraint curvature
  dropped, also converges but linearly: hundreds of iterations on the stiff inlet seat.);
- the unknowns start from a forward simulation of the same discretisation with the starting
  parameters (a feasible start; in contact it stays close to the data).

The window's first state
------------------------
Each window's first state ``(x0, v0)`` is unknown (the disc has just arrived, or the record starts in
contact). Left free, it lets the model start a transient that decays at the contact's slow rate ``k / c``:
at the inlet's 1e9 N/m seat and 1e4 N s/m that is 10 us, under one sample, but at 1e6 N s/m it is a
millisecond, ten samples. So the larger the damping, the more of each window's first samples the free start
fits to noise: on noisy inlet records (3 um, 15 windows) the misfit at c_seat 1e6 and at 1e4 differed by
-15 to +21 between noise seeds (sd 10.6 over 10), samples 1-10 of the windows alone -14 to +18
(``benchmarks/bench_contact_start.py``), and the
profile over the flat damping crossed its threshold on that noise: intervals above the truth in 38 % of
the shipped regime's fits. The start therefore has a Gaussian prior in the units of a disc's arrival: its
speed ``v0`` and its distance from rest times the contact's angular frequency, ``(x0 - x_rest) omega``,
each with standard deviation ``velocity_sigma`` (0.1 m/s);
``x_rest`` and ``omega`` are the contact's at the parameter set's values, not the unknowns' (a width that
moved with the stiffness would inform it). A disc that arrives no faster than that starts within
``velocity_sigma / omega`` of rest: 0.16 um on the inlet's seat, far below the noise, so the start can no
longer fit noise at any damping; 4 um on the delivery's soft seat, which leaves its impact transient free.
Noise-free fits are unchanged (the tests' 1e-3).

Uncertainty and identifiability
-------------------------------
The covariance is the parameter block of the inverse KKT matrix of the Gauss-Newton problem at the
optimum (the Laplace approximation, prior included), computed in null-space form: the constraints fix every
unknown but the parameters, each window's first state and the seating errors, so the reduced Hessian on
those is small (one sparse LU of the constraint Jacobian's determined columns). For each free parameter a
profile likelihood re-optimises the others (warm-started) on a grid stepping out from the optimum; the profile's
objective leaves out that parameter's own prior. Where it rises by the chi-square threshold (95 %, one
degree of freedom, or t squared at a finite dof, scaled by the reduced chi-square if above one) on both
sides the parameter is
``identifiable`` with that interval; on one side only, ``lower_bound_only`` or ``upper_bound_only``
with the bound; on neither, within the parameter's bounds, ``not_identifiable`` (a side that ends
because IPOPT solves no point there, warm or cold, before it crosses says so in the note). A rise that happens
only where another free parameter sits at its search bound is no interval end: it is the search
bound's doing (seen on the inlet valve: a stiffer seat fits as well with a proportionally larger
damping, until the damping reaches its bound). A profile point whose objective (every prior
included) lies below the optimum's by more than a tenth of the threshold shows that IPOPT stopped
in a local minimum (seen on the inlet valve, whose damping barely enters the data): the fit is
restarted from that point and the profiles are recomputed (at most twice).
"""

from checkvalve.estimation.contact.experiment import Experiment, prepare_experiment, prepare_experiments
from checkvalve.estimation.contact.fit import fit_contact
from checkvalve.estimation.contact.result import ContactFit, ParameterEstimate
from checkvalve.estimation.contact.selection import Rejected, Window
from checkvalve.estimation.contact.settings import (
    DEFAULT_FREE,
    FREE_PARAMETERS,
    PHASES,
    ContactSettings,
    FreeParameter,
)
from checkvalve.estimation.screening import noise_std

__all__ = [
    "FreeParameter",
    "FREE_PARAMETERS",
    "DEFAULT_FREE",
    "PHASES",
    "ContactSettings",
    "Window",
    "Experiment",
    "Rejected",
    "ParameterEstimate",
    "ContactFit",
    "prepare_experiment",
    "prepare_experiments",
    "fit_contact",
    "noise_std",
]
