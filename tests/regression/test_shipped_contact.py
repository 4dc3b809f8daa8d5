"""The contact fit on the shipped synthetic LTS traces (Table 1 values behind them, 3 um / 3 kPa noise)."""

import re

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
    # the disc barely touches its stop (pushed by about the noise force, at high speed only): its damping is
    # not identified; its stiffness at most bounded from below, by a bound the 1e9 N/m stop satisfies
    c_stop, k_stop = fit.estimate("c_stop"), fit.estimate("k_stop")
    assert c_stop.identifiability == "not_identifiable"
    assert k_stop.identifiability in ("not_identifiable", "lower_bound_only")
    assert (k_stop.bound or 0.0) < 1e9
    assert fit.chi2_reduced == pytest.approx(1.0, abs=0.15)
    # the table shows the narrow seat interval (+-0.03 %) with the digits that tell its ends apart
    lo, hi = re.search(r"^  k_seat +\S+ +\S+ +\[([^,\]\n]+), ([^\]\n]+)\]", fit.summary(), re.MULTILINE).groups()
    k = fit.estimate("k_seat")
    assert float(lo) < k.value < float(hi)
    assert float(lo) == pytest.approx(k.ci95_profile[0], abs=0.2 * k.stderr)
    assert float(hi) == pytest.approx(k.ci95_profile[1], abs=0.2 * k.stderr)


@pytest.mark.slow
def test_inlet_seat_of_1e9_is_resolved_from_seatings_that_repeat(tmp_path):
    """The SYNTHETIC discs seat the same way every time: the 15 inlet seatings show no scatter beyond their
    noise, so the sub-micrometre deflection of the stiff seat is resolved and its interval holds 1e9 N/m (with
    2 um of seating repeatability assumed instead, it is only a lower bound: test_contact.py)."""
    fit = calibrate_contact(FILES, "inlet", lts=GEOMETRY, out_dir=tmp_path / "i").result
    (seat,) = [t for t in fit.record.seating if t.contact == "seat"]
    assert seat.estimated and seat.seatings == 15 and seat.sigma_um < 0.3
    k = fit.estimate("k_seat")
    assert k.identifiability == "identifiable"
    assert k.ci95_profile[0] < 1e9 < k.ci95_profile[1]
