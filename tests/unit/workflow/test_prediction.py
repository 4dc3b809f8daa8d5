"""Propagation to the pump's predictions: the draws, the mapping to parameters, GUM and Monte Carlo,
and that the executor (one thread, local processes, a Dask cluster) does not change a number."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from checkvalve.parameters import load_condition
from checkvalve.workflow.executors import open_executor
from checkvalve.workflow.prediction import PREDICTIONS, CalibratedGroup, _draws, _moved, propagate_to_predictions

KEYS = ("valve.delivery.k_seat", "valve.delivery.c_seat")


def contact_group(rel=0.05):
    return CalibratedGroup(
        "contact", "delivery seat", ("ln k_seat", "ln c_seat"), np.diag([rel, rel]) ** 2, KEYS, (True, True), np.eye(2)
    )


def scale_group(rel=0.01):
    return CalibratedGroup(
        "scale", "LTS scale factor", ("ln s",), np.array([[rel**2]]), KEYS, (True, True), np.array([[-1.0], [-1.0]])
    )


def test_groups_move_parameters_in_log_space_and_add_up(pset):
    moved = _moved(pset, [contact_group(), scale_group()], [np.array([0.1, 0.0]), np.array([0.05])])
    # ln k moves by 0.1 (contact) - 0.05 (scale); ln c by -0.05
    assert moved["valve.delivery.k_seat"] == pytest.approx(pset.delivery.k_seat * math.exp(0.05), rel=1e-12)
    assert moved["valve.delivery.c_seat"] == pytest.approx(pset.delivery.c_seat * math.exp(-0.05), rel=1e-12)


def test_the_draws_follow_the_seed_and_the_covariance():
    groups = [contact_group(0.1)]
    a, b = _draws(groups, 4000, seed=7), _draws(groups, 4000, seed=7)
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(a, b, strict=True))
    u = np.array([d[0] for d in a])
    assert np.cov(u, rowvar=False) == pytest.approx(np.diag([0.01, 0.01]), abs=1.5e-3)  # 4000 draws: ~2e-4


def test_gum_scales_with_the_input_uncertainty_and_the_budget_adds_up(pset):
    # first order: doubling every standard deviation doubles u(y), as long as the model is locally linear
    cond = [load_condition("baseline")]
    with ThreadPoolExecutor(1) as ex:
        small, _ = propagate_to_predictions(pset, [contact_group(0.02), scale_group(0.01)], cond, 2, 0, ex)
        large, _ = propagate_to_predictions(pset, [contact_group(0.04), scale_group(0.02)], cond, 2, 0, ex)
    ps, pl = (r.conditions["baseline"].predictions for r in (small, large))
    assert set(ps) == set(PREDICTIONS)
    for name in ("delivery", "backflow_delivery", "volumetric_efficiency"):
        assert pl[name].gum.u / ps[name].gum.u == pytest.approx(2.0, rel=0.05)
        assert sum(ps[name].gum.budget_share.values()) == pytest.approx(1.0, abs=1e-12)
        lo, hi = ps[name].gum.ci95
        assert lo < ps[name].nominal < hi


def test_local_processes_and_a_dask_cluster_give_identical_numbers(pset):
    distributed = pytest.importorskip("distributed")
    groups = [contact_group(0.05)]
    cond = [load_condition("baseline")]
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as cluster,
        open_executor(cluster.scheduler_address) as ex,
    ):
        on_dask, _ = propagate_to_predictions(pset, groups, cond, 6, 11, ex)
    with open_executor(workers=2) as ex:
        local, _ = propagate_to_predictions(pset, groups, cond, 6, 11, ex)
    assert on_dask.to_json() == local.to_json()
    assert on_dask.conditions["baseline"].predictions["delivery"].monte_carlo.samples == 6


def test_an_unreachable_scheduler_is_an_input_error():
    from checkvalve.errors import ParameterError

    with pytest.raises(ParameterError, match=r"--scheduler tcp://127\.0\.0\.1:9: cannot connect"):
        with open_executor("tcp://127.0.0.1:9"):
            pass


def test_the_cd_group_is_carried_in_the_coordinates_the_fit_is_gaussian_in(pset):
    """The bench fit estimates (Cd_inf, A, ln B, ln C): the group's covariance must be that fit's own
    covariance (refitted here in those coordinates), and its draws keep B and C positive."""
    from types import SimpleNamespace

    import checkvalve.estimation.cd as cd_module
    from checkvalve.workflow.calibrated import calibrated_model

    from ...conftest import REPO

    fit = cd_module.fit_discharge_coefficient(cd_module.load_bench_data(REPO / "datasets" / "cd_runs.csv"), pset)
    stage = SimpleNamespace(kind="cd", name="cd", data=SimpleNamespace(fit=fit.to_record()))
    _, (group,), _ = calibrated_model(pset, [stage])
    assert group.coordinates == ("Cd_inf", "A", "ln B", "ln C") and group.log == (False, False, True, True)
    in_log, _ = cd_module._fit(fit.reynolds, fit.cd, fit.cd_sigma, fit.coefficients, "linear", 1, False)
    np.testing.assert_allclose(group.covariance, in_log.covariance, rtol=1e-4, atol=1e-12)
    draws = [_moved(pset, [group], d) for d in _draws([group], 2000, seed=3)]
    assert min(min(d["discharge.wu_B"], d["discharge.wu_C"]) for d in draws) > 0


def test_a_failed_solve_is_repeated_tighter_then_reported_never_dropped_silently(pset, baseline, monkeypatch):
    """A solver failure at the default tolerances is repeated with tighter ones; a point that fails again is
    counted and its reason kept; an invalid parameter set is not retried."""
    from checkvalve.errors import SolverError
    from checkvalve.simulation import PumpSimulator, SolverSettings
    from checkvalve.workflow.prediction import RETRY_TIGHTENING, solve_points

    real = PumpSimulator.steady_metrics
    default_reltol = SolverSettings().reltol

    def flaky(self, condition, **kwargs):
        k = self.parameters.delivery.k_seat
        if k > 2 * pset.delivery.k_seat or self.settings.reltol == default_reltol:
            raise SolverError(f"CVODES failed at k_seat {k:g}")
        return real(self, condition, **kwargs)

    monkeypatch.setattr(PumpSimulator, "steady_metrics", flaky)
    c, z0, vo = baseline.condition, baseline.periodic.z0, baseline.periodic.vo_area
    key = "valve.delivery.k_seat"
    points = [{key: pset.delivery.k_seat * 1.01}, {key: pset.delivery.k_seat * 3}, {key: -1.0}]
    (ok, ok_retried), (bad, bad_retried), (invalid, invalid_retried) = solve_points((pset, c, points, z0, vo))
    assert (
        isinstance(ok, dict)
        and ok_retried
        and ok["delivery"] == pytest.approx(baseline.metrics["delivery_m3"] * 1e6, rel=1e-3)
    )
    assert bad.startswith("CVODES failed at k_seat") and bad_retried
    assert "monte carlo sample" in invalid and not invalid_retried
    assert SolverSettings().tightened(RETRY_TIGHTENING).reltol == pytest.approx(default_reltol / RETRY_TIGHTENING)
