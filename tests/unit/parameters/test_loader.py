import pytest

from checkvalve.errors import ParameterError
from checkvalve.parameters import load_parameters, overlay_toml, parameter_keys, to_toml


def test_table1_loads_in_si(pset):
    assert pset.inlet.x_stop == pytest.approx(1.19e-3)
    assert pset.delivery.k_seat == 1.5e6
    assert pset.fluid.beta == 1.84e9
    assert pset.disc.mass == pytest.approx(2.5e-3)
    assert pset.circuit.V_charge == pytest.approx(0.946e-3)
    assert pset.fluid.air_fraction == 0.01
    assert pset.source("valve.inlet.k_seat") == "paper Table 1"
    assert pset.model.contact_law == "kelvin_voigt" and not pset.model.stiction


def test_shared_stop_and_per_valve_override():
    p = load_parameters(sets=["valve.stop.k_stop=5e8"])
    assert p.inlet.k_stop == p.delivery.k_stop == 5e8
    p = load_parameters(sets=["valve.stop.k_stop=5e8", "valve.inlet.k_stop=2e8"])
    assert (p.inlet.k_stop, p.delivery.k_stop) == (2e8, 5e8)


def test_overlay_file_and_units(tmp_path):
    f = tmp_path / "o.toml"
    f.write_text('[valve.delivery]\nk_seat = { value = 2.0, unit = "MN/m", source = "fit" }\nx_stop = 0.001\n')
    p = load_parameters(overlays=[f])
    assert p.delivery.k_seat == pytest.approx(2e6)
    assert p.delivery.x_stop == 0.001  # bare numbers are SI
    assert p.source("valve.delivery.k_seat") == "fit"
    assert p.source("valve.delivery.x_stop") == str(f)


def test_set_with_unit_and_option():
    p = load_parameters(sets=["valve.delivery.x_stop=1.0 mm", "model.contact_law=unilateral", "model.stiction=true"])
    assert p.delivery.x_stop == pytest.approx(1e-3)
    assert p.model.contact_law == "unilateral" and p.model.stiction


def test_round_trip_through_toml(tmp_path, pset):
    f = tmp_path / "full.toml"
    f.write_text(to_toml(pset))
    again = load_parameters(base=f)
    for key, value in pset.flat().items():
        if isinstance(value, float):
            assert again.flat()[key] == pytest.approx(value, rel=1e-11), key
        else:
            assert again.flat()[key] == value, key


def test_overlay_writer_is_loadable(tmp_path):
    f = tmp_path / "cd.toml"
    f.write_text(overlay_toml({"discharge.Cd_inf": 0.8, "valve.delivery.k_seat": 2e6}, source="test fit"))
    p = load_parameters(overlays=[f])
    assert p.discharge.Cd_inf == 0.8 and p.delivery.k_seat == 2e6


@pytest.mark.parametrize(
    ("assignment", "message"),
    [
        ("valve.delivery.k_sea=2e6", r"unknown key 'valve.delivery.k_sea'; did you mean 'valve.delivery.k_seat'"),
        ("fluid.air_fraction=1.5", r"fluid.air_fraction = 1.5 is outside the allowed range 0 <= value < 1"),
        ("valve.mass=-1", r"valve.mass = -1 kg is outside the allowed range 0 < value"),
        ("valve.inlet.x_stop=0", r"valve.inlet.x_stop = 0 m is outside the allowed range 0 < value"),
        ("valve.delivery.x_stop=1 kg", r"given in 'kg', which is not convertible to 'm'"),
        ("valve.delivery.x_stop=1 furlongz", r"unknown unit 'furlongz'"),
        ("model.contact_law=hertz", r"is not one of kelvin_voigt, unilateral"),
        ("model.stiction=maybe", r"must be true or false"),
        ("fluid.rho=dense", r"must be a number"),
        ("fluid.rho", r"expected KEY=VALUE"),
        ("pump.rod_length=1 mm", r"must exceed pump.crank_radius"),
    ],
)
def test_bad_values_name_the_key_and_the_expectation(assignment, message):
    with pytest.raises(ParameterError, match=message):
        load_parameters(sets=[assignment])


def test_discharge_coefficients_must_rise_from_zero():
    with pytest.raises(ParameterError, match=r"dCd/dsqrt\(Re\) = -0.07\d+ <= 0 at Re = 0"):
        load_parameters(sets=["discharge.wu_A=2.0", "discharge.wu_C=0.05"])


def test_file_errors(tmp_path):
    with pytest.raises(ParameterError, match="no such parameter file"):
        load_parameters(overlays=[tmp_path / "missing.toml"])
    bad = tmp_path / "bad.toml"
    bad.write_text("[valve\n")
    with pytest.raises(ParameterError, match="bad.toml: not valid TOML"):
        load_parameters(overlays=[bad])
    partial = tmp_path / "partial.toml"
    partial.write_text("[fluid]\nrho = 870\n")
    with pytest.raises(ParameterError, match="missing key 'fluid.mu'"):
        load_parameters(base=partial)


def test_keys_cover_every_field(pset):
    assert set(pset.flat()) <= set(parameter_keys())
    assert "valve.stop.k_stop" in parameter_keys()


def test_toml_integers_beyond_64_bits_are_refused_at_the_boundary(tmp_path):
    # TOML 1.0: integers are 64-bit signed and a reader must refuse others; tomllib reads any length
    path = tmp_path / "overlay.toml"
    path.write_text(f"[valve.delivery]\nk_seat = {2**63 - 1}\n")
    assert load_parameters(overlays=[path]).delivery.k_seat == float(2**63 - 1)
    path.write_text(f"[valve.delivery]\nk_seat = {2**63}\n")
    with pytest.raises(ParameterError, match=r"overlay.toml: valve.delivery.k_seat is an integer of 19 digits"):
        load_parameters(overlays=[path])


def test_an_entry_unit_that_is_not_text_names_the_key(tmp_path):
    path = tmp_path / "overlay.toml"
    path.write_text("[valve.delivery]\nx_stop = { value = 1.0, unit = 3 }\n")
    with pytest.raises(ParameterError, match=r"overlay.toml: valve.delivery.x_stop.unit must be a string such as 'mm'"):
        load_parameters(overlays=[path])
