import pytest

from checkvalve.errors import ParameterError
from checkvalve.parameters import condition_names, load_condition, vo_area_plausible_range


def test_table5_conditions():
    assert condition_names() == ["baseline", "high_pressure", "high_speed"]
    expected = {"baseline": (593.5, 2.775e6), "high_pressure": (591.5, 3.715e6), "high_speed": (743.5, 2.770e6)}
    for name, (rpm, p_mean) in expected.items():
        c = load_condition(name)
        assert c.speed_rpm == pytest.approx(rpm, rel=1e-12)
        assert c.load_pressure_mean == pytest.approx(p_mean)
        assert c.charge_pressure == pytest.approx(2.71e6)
        assert c.vo_area is None
        assert c.period == pytest.approx(60 / rpm)


def test_vo_area_range_is_table1():
    assert vo_area_plausible_range() == pytest.approx((1.83e-7, 2.77e-7))


def test_overrides_and_exclusive_choice():
    c = load_condition("baseline", ["condition.vo_area=2.2e-7"])
    assert c.vo_area == 2.2e-7 and c.load_pressure_mean is None
    c = load_condition("baseline", ["condition.speed=600 rpm", "condition.load_pressure_mean=3 MPa"])
    assert c.speed_rpm == pytest.approx(600) and c.load_pressure_mean == 3e6


def test_errors():
    with pytest.raises(
        ParameterError,
        match=r"unknown condition 'basline' \(did you mean 'baseline'\?\); valid conditions: "
        r"baseline, high_pressure, high_speed",
    ):
        load_condition("basline")
    with pytest.raises(ParameterError, match="unknown key 'condition.sped'; did you mean 'condition.speed'"):
        load_condition("baseline", ["condition.sped=600"])
    with pytest.raises(ParameterError, match="condition.speed = -1 rad/s is outside"):
        load_condition("baseline", ["condition.speed=-1"])
