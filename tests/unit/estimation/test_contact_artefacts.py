"""The contact fit on traces with a rig's artefacts: invalid samples, a sensor at its rail, spikes, wobble.

Each artefact is put into noise-free synthetic traces whose clean fit recovers the generating seat to
1e-3 (test_contact.py); the fit with the artefact handled must land on the clean fit's values.
"""

import dataclasses

import numpy as np
import pytest

from checkvalve.errors import DatasetError, EstimationError
from checkvalve.parameters import load_parameters
from tests.unit.estimation.test_contact import PERFECT, fit, synthetic

MASKED = dataclasses.replace(PERFECT, mask_invalid=True)


@pytest.fixture(scope="module")
def clean(simulator):
    traces = synthetic(simulator, revolutions=2)
    return traces, fit(traces, "delivery", PERFECT, free=("k_seat", "c_seat"))


def with_channels(traces, **changes):
    ch = {k: v.copy() for k, v in traces.channels.items()}
    for name, change in changes.items():
        change(ch[name])
    return dataclasses.replace(traces, channels=ch, source="measured")


def seated_stretch(traces, length):
    """Samples ``length`` long in the middle of the first seated run of the delivery disc."""
    seated = np.nonzero(traces.channels["delivery_position"] < 0)[0]
    start = seated[len(seated) // 3]
    return slice(start, start + length)


def assert_same_seat(result, reference, rel):
    for name in ("k_seat", "c_seat"):
        assert result.estimate(name).value == pytest.approx(reference.estimate(name).value, rel=rel), name


def test_an_invalid_sample_is_an_error_naming_channel_index_and_flag(clean):
    traces, _ = clean
    gap = seated_stretch(traces, 40)
    bad = with_channels(traces, load_pressure=lambda y: y.__setitem__(gap, np.nan))
    with pytest.raises(DatasetError) as info:
        fit(bad, "delivery", PERFECT, free=("k_seat", "c_seat"))
    msg = str(info.value)
    assert f"'load_pressure' has an invalid (NaN) sample at index {gap.start} (40 such" in msg
    assert "--mask-invalid" in msg and "\n" not in msg


def test_a_gap_in_a_driving_pressure_splits_a_window_and_leaves_the_seat_unmoved(clean):
    traces, reference = clean
    gap = seated_stretch(traces, 40)
    bad = with_channels(traces, load_pressure=lambda y: y.__setitem__(gap, np.nan))
    r = fit(bad, "delivery", MASKED, free=("k_seat", "c_seat"))
    e = r.experiments[0]
    fitted = np.concatenate([np.arange(w.start, w.stop + 1) for w in e.windows])
    assert not np.isin(np.arange(gap.start, gap.stop), fitted).any()  # nothing interpolated across the gap
    assert any(w.stop == gap.start - 1 for w in e.windows) and any(w.start == gap.stop for w in e.windows)
    assert [(x.channel, x.reason, x.runs) for x in e.rejected] == [
        ("load_pressure", "invalid", [[gap.start, gap.stop - 1]])
    ]
    assert_same_seat(r, reference, 1e-3)


def test_an_lts_at_its_rail_while_seated_is_not_a_position(clean):
    traces, reference = clean
    rail = seated_stretch(traces, 30)
    bad = with_channels(traces, delivery_position=lambda y: y.__setitem__(rail, 37.5e-3))  # +10 V at 3.75 mm/V
    with pytest.raises(DatasetError, match=r"'delivery_position' has a position of 37.5 mm, beyond the valve's travel"):
        fit(bad, "delivery", PERFECT, free=("k_seat", "c_seat"))
    r = fit(bad, "delivery", MASKED, free=("k_seat", "c_seat"))
    assert [(x.reason, x.runs) for x in r.experiments[0].rejected] == [("beyond travel", [[rail.start, rail.stop - 1]])]
    assert_same_seat(r, reference, 1e-3)


def test_pressure_spikes_are_found_left_out_and_listed(clean):
    traces, reference = clean
    rng = np.random.default_rng(5)
    where = np.sort(rng.choice(np.arange(50, len(traces) - 50), 10, replace=False))
    height = rng.choice([-1, 1], 10) * rng.uniform(2e6, 6e6, 10)  # 20-60 bar of EMI

    def spikes(y):
        y[where] += height

    bad = with_channels(traces, cylinder_pressure=spikes)
    r = fit(bad, "delivery", PERFECT, free=("k_seat", "c_seat"))
    found = [x for x in r.experiments[0].rejected if x.reason == "outlier"]
    assert [(x.channel, x.indices.tolist()) for x in found] == [("cylinder_pressure", where.tolist())]
    assert_same_seat(r, reference, 2e-3)  # a few samples fewer: the windows are split at the spikes
    # why it matters: kept, the spikes leave residuals the model cannot describe (reduced chi-square in the
    # thousands on these noise-free traces), and that fit is a failure, not a result
    with pytest.raises(EstimationError, match=r"cannot describe the delivery valve's data: reduced chi-square"):
        fit(bad, "delivery", dataclasses.replace(PERFECT, reject_outliers=False), free=("k_seat", "c_seat"))
    assert "cylinder_pressure 10 outlier sample(s)" in r.summary()


def test_clean_traces_have_nothing_left_out(clean):
    assert clean[1].experiments[0].rejected == ()


def test_the_wobble_of_an_open_disc_does_not_move_the_seat(clean):
    traces, reference = clean
    t = traces.channels["time"]

    x_stop = load_parameters().delivery.x_stop

    def wobble(y):
        # in flight only: it grows in over the first 0.1 mm of lift and out over the last 0.1 mm before the
        # stop (a disc pressed onto its seat or stop does not wobble; there the model is what is fitted)
        lift = np.clip(y / 1e-4, 0.0, 1.0) * np.clip((x_stop - y) / 1e-4, 0.0, 1.0)
        y += lift * 1e-4 * np.sin(2 * np.pi * 800.0 * t)

    r = fit(with_channels(traces, delivery_position=wobble), "delivery", PERFECT, free=("k_seat", "c_seat"))
    assert_same_seat(r, reference, 1e-3)
    assert r.experiments[0].rejected == ()  # an oscillation is not a spike
