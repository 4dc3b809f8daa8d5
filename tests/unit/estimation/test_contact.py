"""The contact fit on synthetic traces with known parameters."""

import dataclasses

import numpy as np
import pytest

from checkvalve.errors import DatasetError, EstimationError, ParameterError
from checkvalve.estimation.contact import ContactSettings, fit_contact, prepare_experiment, prepare_experiments
from checkvalve.estimation.contact.experiment import with_seating_errors
from checkvalve.io import Traces, read_traces
from checkvalve.parameters import load_condition, load_parameters
from checkvalve.simulation import PumpSimulator

from ...conftest import REPO


def synthetic(sim, condition="baseline", revolutions=1, start=0.0, noise_x=0.0, noise_p=0.0, seed=0):
    """Traces of the pump at cyclic steady state from crank fraction ``start``, with white noise."""
    cond = load_condition(condition)
    ss = sim.steady_state(cond)
    tr = sim.traces(cond, ss.periodic.z0, revolutions + 1, vo_area=ss.periodic.vo_area)
    n0 = int(round(start * cond.period / 1e-4))
    n = int(round(revolutions * cond.period / 1e-4))
    rng = np.random.default_rng(seed)
    ch = {k: v[n0 : n0 + n].copy() for k, v in tr.channels.items()}
    ch["time"] = ch["time"] - ch["time"][0] + 0.123  # the record does not start at t = 0 or at TDC
    for k in ("cylinder_pressure", "load_pressure", "tank_pressure"):
        ch[k] += rng.normal(0, noise_p, n) if noise_p else 0.0
    for k in ("inlet_position", "delivery_position"):
        ch[k] += rng.normal(0, noise_x, n) if noise_x else 0.0
    return Traces(channels=ch, pump_speed_rpm=tr.pump_speed_rpm, source="simulated")


def fit(sim_or_traces, valve, settings=None, profiles=False, free=("k_seat", "c_seat", "k_stop", "c_stop"), pset=None):
    settings = settings or ContactSettings()
    traces = sim_or_traces if isinstance(sim_or_traces, list) else [sim_or_traces]
    pset = pset or load_parameters()
    exps = [prepare_experiment(t, valve, pset, settings, f"trace{i}") for i, t in enumerate(traces)]
    return fit_contact(exps, pset, valve, free, settings, profiles=profiles)


#: noise-free synthetic discs seat identically every time: no seating term
PERFECT = ContactSettings(seating_sigma=0.0)


@pytest.fixture(scope="module")
def clean_delivery(simulator):
    return synthetic(simulator)


def test_noise_free_traces_recover_the_identifiable_parameters(clean_delivery, pset):
    r = fit(clean_delivery, "delivery", PERFECT)
    # 1e-3: the limit the linear interpolation of the 10 kHz pressures sets
    assert r.estimate("k_seat").value == pytest.approx(pset.delivery.k_seat, rel=1e-3)
    assert r.estimate("c_seat").value == pytest.approx(pset.delivery.c_seat, rel=1e-3)
    assert r.rms_residual < 0.1e-6


def test_the_first_states_prior_leaves_noise_free_fits_and_their_uncertainty_alone(clean_delivery, pset):
    # the prior's width is the parameter set's, not the unknowns': a width that moved with the stiffness
    # would inform the weakly determined preload beyond what the data hold
    free = ("k_seat", "c_seat", "x_preload")
    with_prior = fit(clean_delivery, "delivery", PERFECT, free=free)
    without = fit(clean_delivery, "delivery", dataclasses.replace(PERFECT, velocity_sigma=np.inf), free=free)
    for name in free:
        a, b = with_prior.estimate(name), without.estimate(name)
        assert a.value == pytest.approx(b.value, rel=1e-3)
        assert a.stderr == pytest.approx(b.stderr, rel=0.05)


def test_the_fit_does_not_depend_on_its_numerical_choices(clean_delivery):
    base = fit(clean_delivery, "delivery", PERFECT)
    # the force margin that defines firm contact (3 vs 5 noise forces) and the substeps (2 vs 4)
    for settings in (dataclasses.replace(PERFECT, margin_sigmas=5.0), dataclasses.replace(PERFECT, substeps=4)):
        other = fit(clean_delivery, "delivery", settings)
        for name in ("k_seat", "c_seat"):
            assert other.estimate(name).value == pytest.approx(base.estimate(name).value, rel=1e-3)


@pytest.fixture(scope="module")
def unseen():
    """Other true values than the parameter set the fit starts from, a crank phase of 137 degrees
    at the first sample, and the shipped data's noise levels."""
    truth = load_parameters(sets=["valve.delivery.k_seat=2.6e6", "valve.delivery.c_seat=600"])
    return truth, synthetic(PumpSimulator(truth), revolutions=2, start=137 / 360, noise_x=3e-6, noise_p=3e3, seed=11)


def test_unseen_traces_other_values_arbitrary_phase(unseen):
    truth, traces = unseen
    r = fit(traces, "delivery", profiles=True, free=("k_seat", "c_seat"))
    for name in ("k_seat", "c_seat"):
        est, true = r.estimate(name), getattr(truth.delivery, name)
        assert est.identifiability == "identifiable"
        assert est.value == pytest.approx(true, rel=0.10)
        lo, hi = est.ci95_profile
        assert lo < true < hi
    assert r.experiments[0].crank.rpm == pytest.approx(593.5, rel=1e-6)


def test_a_stiff_seat_is_only_a_lower_bound_against_an_assumed_seating_repeatability(simulator):
    traces = synthetic(simulator, noise_x=3e-6, noise_p=3e3, seed=3)
    assumed = ContactSettings(seating_estimate=False)  # 2 um per window, not measured from the windows
    r = fit(traces, "inlet", assumed, profiles=True, free=("k_seat", "c_seat"))
    k = r.estimate("k_seat")
    assert k.identifiability in ("lower_bound_only", "not_identifiable")
    assert k.bound is None or k.bound < 1e9
    assert [(t.contact, t.sigma_um, t.estimated) for t in r.record.seating] == [("seat", 2.0, False)]


def test_noise_free_recovery_to_1e_3_with_the_seating_term_measured(simulator, pset):
    """Two delivery seat windows (three revolutions recorded), default settings: the windows show no scatter,
    so the seating term is off and nothing moves the optimum along the k-c ridge."""
    r = fit(synthetic(simulator, revolutions=3), "delivery", free=("k_seat", "c_seat"))
    seat = next(t for t in r.record.seating if t.contact == "seat")
    assert (seat.seatings, seat.estimated, seat.sigma_um) == (2, True, 0.0)
    for name in ("k_seat", "c_seat"):
        assert r.estimate(name).value == pytest.approx(getattr(pset.delivery, name), rel=1e-3)
        assert r.estimate(name).dof is None  # no estimated seating share: a known variance


def test_a_window_split_by_a_spike_is_still_one_seating(simulator, pset):
    """A 60 um spike left out of the fit splits the delivery's one seat window of one revolution in two; the
    two pieces are one seating, whose scatter no data can show: the assumed repeatability, not an estimate
    from two halves of the same seating."""
    traces = synthetic(simulator, noise_x=3e-6, noise_p=3e3, seed=4)
    x = traces.channels["delivery_position"].copy()
    x[350] += 60e-6
    spiked = Traces({**traces.channels, "delivery_position": x}, traces.pump_speed_rpm, "simulated")
    e = prepare_experiment(spiked, "delivery", pset, ContactSettings(), "spiked")
    seat = [w for w in e.windows if w.contact == "seat"]
    assert len(seat) == 2 and seat[0].seating == seat[1].seating
    r = fit_contact([e], pset, "delivery", ("k_seat", "c_seat"), profiles=False)
    assert [(t.seatings, t.sigma_um, t.estimated) for t in r.record.seating if t.contact == "seat"] == [(1, 2.0, False)]


def test_seating_scatter_is_measured_from_the_windows(simulator, pset):
    """Four delivery seat windows (five revolutions, 3 um / 3 kPa noise, seed 21), each seating off by a
    load-proportional error of 2 um sd (seed 22): the repeatability the windows show is estimated and the
    stiffness's error carries it with its few degrees of freedom (how often such intervals hold the truth is
    ``benchmarks/bench_coverage.py --only contact --seating 2``'s to measure, not one seed's)."""
    traces = synthetic(simulator, revolutions=5, noise_x=3e-6, noise_p=3e3, seed=21)
    e = prepare_experiment(traces, "delivery", pset, ContactSettings(), "five revolutions")
    free = ("k_seat", "c_seat")
    plain = fit_contact([e], pset, "delivery", free, profiles=True)
    errors = np.random.default_rng(22).normal(0.0, 2e-6, len(e.windows))  # SYNTHETIC seatings, 2 um sd
    scattered = fit_contact([with_seating_errors(e, pset, "delivery", errors)], pset, "delivery", free, profiles=True)
    seat = next(t for t in scattered.record.seating if t.contact == "seat")
    assert seat.seatings == 4 and seat.estimated and 0.5 < seat.sigma_um < 4.0
    k, k_plain = scattered.estimate("k_seat"), plain.estimate("k_seat")
    assert k.stderr > 3 * k_plain.stderr  # the scatter widens the interval of the stiffness it is confounded with
    assert 3.0 <= k.dof < 10.0  # Welch-Satterthwaite: (4 - 1) (var / its seating share)^2
    assert plain.record.seating[0].sigma_um < 0.25  # without the errors, the windows scatter as their noise makes them
    (lo, hi), (lo_plain, hi_plain) = k.ci95_profile, k_plain.ci95_profile
    # the profile's threshold is Student's t quantile squared: wider than the stderr ratio alone makes it
    assert (hi - lo) / (hi_plain - lo_plain) > 1.1 * k.stderr / k_plain.stderr


def test_phase_averaging(simulator):
    traces = synthetic(simulator, revolutions=3, noise_x=3e-6, noise_p=3e3, seed=5)
    e = prepare_experiment(traces, "delivery", load_parameters(), ContactSettings(phase_average=True), "t")
    assert e.averaged and e.revolutions >= 2
    assert e.time.size < traces.time.size / 2
    assert e.sigma_x < 3e-6 / np.sqrt(e.revolutions) * 1.3


def test_input_errors(clean_delivery, pset):
    s = ContactSettings()
    ch = dict(clean_delivery.channels)
    closed = dataclasses.replace(
        clean_delivery, channels={**ch, "delivery_position": np.minimum(ch["delivery_position"], 0.0)}
    )
    with pytest.raises(DatasetError, match="f.h5: the delivery valve never opens in the data"):
        prepare_experiment(closed, "delivery", pset, s, "f.h5")
    volts = {k: v for k, v in ch.items() if k != "delivery_position"}
    volts["delivery_lts_voltage"] = ch["delivery_position"] / 3.75e-3
    with pytest.raises(DatasetError, match="channel 'delivery_lts_voltage' needs a scale factor"):
        prepare_experiment(dataclasses.replace(clean_delivery, channels=volts), "delivery", pset, s, "f.h5")
    converted = prepare_experiment(
        dataclasses.replace(clean_delivery, channels=volts), "delivery", pset, s, "f.h5", scale_factor=3.75e-3
    )
    np.testing.assert_allclose(converted.position, ch["delivery_position"][: converted.position.size], rtol=1e-12)
    e = prepare_experiment(clean_delivery, "delivery", pset, s, "f.h5")
    with pytest.raises(ParameterError, match="unknown free parameter.*k_sea.*valid: k_seat, c_seat"):
        fit_contact([e], pset, "delivery", ["k_sea"])
    with pytest.raises(ParameterError, match="revolution"):
        prepare_experiment(clean_delivery, "delivery", pset, ContactSettings(revolutions=(7,)), "f.h5")


def test_a_position_offset_is_recovered(clean_delivery, pset):
    ch = dict(clean_delivery.channels)
    shifted = dataclasses.replace(clean_delivery, channels={**ch, "delivery_position": ch["delivery_position"] + 20e-6})
    r = fit(shifted, "delivery", PERFECT, free=("k_seat", "c_seat", "offset"))
    assert r.estimate("offset").value == pytest.approx(20e-6, abs=0.05e-6)
    assert r.estimate("k_seat").value == pytest.approx(pset.delivery.k_seat, rel=1e-3)


def test_preload_as_a_free_parameter(clean_delivery, pset):
    # in firm contact the 1.3 N of preload shifts the seated disc by only 0.9 um: weakly determined,
    # and the reported uncertainty says so
    r = fit(clean_delivery, "delivery", PERFECT, free=("k_seat", "c_seat", "x_preload"))
    p = r.estimate("x_preload")
    assert abs(p.value - pset.disc.x_preload) < 3 * p.stderr
    assert p.stderr > 0.02 * pset.disc.x_preload


def test_a_profile_rise_with_another_parameter_at_its_search_bound_is_no_interval_end():
    from checkvalve.estimation.profile import crossing

    # (theta, delta chi-square, parameters pinned at a search bound there)
    points = [(-2.0, 9.0, ()), (-1.0, 1.0, ()), (0.0, 0.0, ()), (1.0, 1.0, (1,)), (2.0, 9.0, ())]
    lo, pinned = crossing(points, 4.0, -1)
    assert pinned == () and lo == pytest.approx(-1.5)  # sqrt(delta) linear: 1 -> 3 over one step, 2 at half
    assert crossing(points, 4.0, +1) == (None, (1,))  # the rise above passed a pinned point: not the data's


def test_a_fit_the_model_cannot_describe_is_a_failure_with_its_numbers(pset):
    # the shipped record's positions scatter by 3 um (datasets/README.md); stated as 0.1 um, the best fit
    # leaves residuals 30 noise levels wide: reduced chi-square about 900, which no overlay may come from
    settings = ContactSettings(position_sigma=1e-7)
    traces = [(read_traces(REPO / "datasets" / "lts_baseline.h5"), "lts_baseline.h5")]
    exps = prepare_experiments(traces, "delivery", pset, settings, REPO / "datasets" / "lts_geometry.toml")
    with pytest.raises(EstimationError, match=r"reduced chi-square [0-9.e+]+ \(above 100\) over \d+ samples"):
        fit_contact(exps, pset, "delivery", settings=settings, profiles=False)


@pytest.mark.parametrize(
    "change, expected",
    [
        ({"warm_max_iter": 0}, "ContactSettings.warm_max_iter: 0; expected a whole number >= 1"),
        ({"warm_mu_init": -1e-6}, "ContactSettings.warm_mu_init: -1e-06; expected a number > 0"),
        ({"velocity_sigma": 0.0}, "ContactSettings.velocity_sigma: 0.0; expected a number > 0 [m/s]"),
        (
            {"ipopt_options": {"mumps_pivot_order": 6}},
            "ContactSettings.ipopt_options: {'mumps_pivot_order': 6}; expected",
        ),
        ({"ipopt_options": (("max_iter", 5),)}, "ContactSettings.ipopt_options: max_iter set by other settings"),
    ],
)
def test_bad_ipopt_settings_are_one_line_errors_before_any_fit(change, expected):
    with pytest.raises(ParameterError) as err:
        ContactSettings(**change)
    assert str(err.value).startswith(expected) and "\n" not in str(err.value)


def test_an_option_or_value_ipopt_refuses_is_one_line_naming_it(simulator, pset):
    e = prepare_experiment(synthetic(simulator, revolutions=1, seed=3), "delivery", pset, ContactSettings(), "s3")
    settings = ContactSettings(ipopt_options=(("mumps_pivot_ordr", 6),))
    with pytest.raises(ParameterError) as err:
        fit_contact([e], pset, "delivery", ("k_seat", "c_seat"), settings, profiles=False)
    assert str(err.value) == (
        "ContactSettings.ipopt_options (mumps_pivot_ordr): IPOPT refuses them: No such IPOPT option: mumps_pivot_ordr"
    )
    settings = ContactSettings(ipopt_options=(("mumps_pivot_order", 99),))  # a value out of IPOPT's range
    with pytest.raises(ParameterError) as err:
        fit_contact([e], pset, "delivery", ("k_seat", "c_seat"), settings, profiles=False)
    assert str(err.value) == (
        "ContactSettings.ipopt_options (mumps_pivot_order): IPOPT refuses them: Invalid options were detected by Ipopt."
    )


def test_warm_starts_that_give_up_at_once_fall_back_to_cold_starts_with_the_same_profile(simulator, pset):
    """warm_max_iter=1: every profile point's warm start stops before converging and is solved from a cold start;
    the profile (points, verdicts, interval ends) is the default's to the solver's tolerance."""
    e = prepare_experiment(synthetic(simulator, revolutions=1, noise_x=3e-6, noise_p=3e3, seed=4), "delivery",
                           pset, ContactSettings(), "SYNTHETIC seed 4")  # fmt: skip
    free = ("k_seat", "c_seat")
    warm = fit_contact([e], pset, "delivery", free, ContactSettings())
    cold = fit_contact([e], pset, "delivery", free, ContactSettings(warm_max_iter=1))
    for n in free:
        a, b = warm.estimate(n), cold.estimate(n)
        assert a.identifiability == b.identifiability == "identifiable"
        assert a.value == pytest.approx(b.value, rel=1e-6)
        for x, y in zip(a.ci95_profile, b.ci95_profile, strict=True):
            assert abs(x - y) < 1e-3 * a.stderr
