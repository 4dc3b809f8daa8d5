"""The contact fit on the shipped synthetic LTS traces (Table 1 values behind them, 3 um / 3 kPa noise)."""

import pytest

from checkvalve.workflow.stages import calibrate_contact

from ..conftest import REPO

FILES = [REPO / "datasets" / f"lts_{c}.h5" for c in ("baseline", "high_pressure", "high_speed")]
GEOMETRY = REPO / "datasets" / "lts_geometry.toml"


@pytest.mark.slow
def test_delivery_seat_recovered_within_10_percent_and_its_intervals(tmp_path):
    fit = calibrate_contact(FILES, "delivery", lts=GEOMETRY, out_dir=tmp_path / "d").result
    for name, true in (("k_seat", 1.5e6), ("c_seat", 1e3)):
        p = fit.estimate(name)
        assert p.identifiability == "identifiable"
        assert p.value == pytest.approx(true, rel=0.10)
        assert p.ci95_profile[0] < true < p.ci95_profile[1]
    # the disc barely touches its stop (pushed by about the noise force): flat profiles, or no window at all
    for name in ("k_stop", "c_stop"):
        p = fit.estimate(name)
        assert p.identifiability == "not_identifiable"
        assert "no window" in p.note or max(d for _, d in p.profile) < 3.84
    assert fit.chi2_reduced == pytest.approx(1.0, abs=0.15)


@pytest.mark.slow
def test_inlet_seat_of_1e9_is_not_a_confident_number(tmp_path):
    fit = calibrate_contact(FILES, "inlet", lts=GEOMETRY, out_dir=tmp_path / "i").result
    k = fit.estimate("k_seat")
    assert k.identifiability in ("lower_bound_only", "not_identifiable")
    assert k.bound is None or 1e7 < k.bound < 1e9  # a bound that the 1e9 N/m seat satisfies
