"""The paper's Table 3 (refractive indices) and Table 4 / section 4.2 (LTS scale factors)."""

import pytest

from checkvalve.estimation.optics import (
    calibrate_lts,
    calibrate_refractive_indices,
    load_lts_geometry,
    load_refractive_experiment,
)

from ..conftest import REPO

TABLE3 = {  # n, Eq. 31 [%], error against literature [%]
    "water": (1.318, 0.9932, 0.997),
    "isopropanol_70": (1.387, 1.024, 0.927),
    "hydraulic_oil": (1.476, 1.062, None),
    "acrylic": (1.509, 1.668, 1.334),
}
SCALE = {"inlet": (3.751, 1.120), "delivery": (3.740, 1.111)}


@pytest.fixture(scope="module")
def refractive():
    samples = load_refractive_experiment(REPO / "datasets" / "refractive_index.toml")
    return {r.sample.name: r for r in calibrate_refractive_indices(samples, trials=20_000)}


@pytest.mark.parametrize("name", TABLE3)
def test_table3(refractive, name):
    n, u31, err = TABLE3[name]
    r = refractive[name]
    assert r.n == pytest.approx(n, abs=0.001)  # Table 3 rounds n to 3 decimals
    assert 100 * float(r.eq31.relative) == pytest.approx(u31, abs=0.03)  # the band
    if err is not None:
        # the same definition as Table 3; the paper's unrounded n differ from ours by up to 7e-4,
        # which moves the error by up to 100 * 7e-4 / n_lit = 0.055 percentage points
        assert r.error_percent == pytest.approx(err, abs=0.06)


@pytest.mark.parametrize("manifold", SCALE)
def test_table4_scale_factors(manifold):
    manifolds, x = load_lts_geometry(REPO / "datasets" / "lts_geometry.toml")
    r = {m.manifold.name: m for m in calibrate_lts(manifolds, x, trials=20_000)}[manifold]
    c, u31 = SCALE[manifold]
    # Table 4's indices are rounded (1.476, 1.509): the result sits a few hundredths of a percent above
    assert r.scale_factor * 1e3 == pytest.approx(c, rel=5e-4)
    assert 100 * float(r.eq31.relative) == pytest.approx(u31, abs=0.05)
    assert r.linearity < 1e-7  # "highly linear": below 0.1 um over 1.2 mm


def test_measured_indices_reproduce_the_paper_more_closely(tmp_path):
    from checkvalve.workflow.optics_stages import calibrate_refractive

    run = calibrate_refractive(REPO / "datasets" / "refractive_index.toml", tmp_path / "ri", trials=20_000)
    manifolds, x = load_lts_geometry(
        REPO / "datasets" / "lts_geometry.toml", indices=tmp_path / "ri" / "refractive.json"
    )
    results = {m.manifold.name: m for m in calibrate_lts(manifolds, x, trials=20_000)}
    assert run.files
    for name, (c, u31) in SCALE.items():
        assert results[name].scale_factor * 1e3 == pytest.approx(c, rel=2.5e-4)
        assert 100 * float(results[name].eq31.relative) == pytest.approx(u31, abs=0.005)
