"""Bad channel maps and bad recordings: one-line errors naming the map file (or the recording) and the
key, and no output file afterwards."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from checkvalve.errors import DatasetError, ParameterError
from checkvalve.io.rig import import_recording
from checkvalve.tomlfile import did_you_mean

from .test_rig_import import (
    N,
    csv_channels,
    mat_channels,
    mat_struct,
    rig_signals,
    tdms_map,
    write_csv,
    write_map,
    write_tdms,
)

SPEED = {"pump_speed_rpm": 600.0}


def fails(tmp_path, recording, channels, attributes=SPEED, error=ParameterError, extra=""):
    """Import with the map; return the one-line message, having checked that no output was written."""
    cmap = write_map(tmp_path / "rig.toml", channels, attributes, extra)
    out = tmp_path / "out.h5"
    with pytest.raises(error) as info:
        import_recording(recording, cmap, out)
    assert not out.exists() and not list(tmp_path.glob(".out.*"))  # no output, no temporary left
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.fixture
def tdms(tmp_path):
    return write_tdms(tmp_path / "run.tdms")


def test_did_you_mean_wording():
    assert did_you_mean("gian", ["gain", "offset"]) == "; did you mean 'gain'?"
    assert did_you_mean("zzz", ["gain", "offset"]) == "; valid: gain, offset"
    assert did_you_mean("gian", ["gain", "offset"], show_valid=True) == "; did you mean 'gain'? valid: gain, offset"
    assert did_you_mean("q", [f"c{i}" for i in range(40)], limit=3) == "; valid: c0, c1, c2, ... (40 in all)"


def test_channel_missing_from_file_lists_close_match_and_channels(tmp_path, tdms):
    msg = fails(tmp_path, tdms, tdms_map(cylinder_pressure={"source": "DAQ/PT_cy"}))
    assert msg.startswith(
        f"{tmp_path / 'rig.toml'}: channels.cylinder_pressure.source: no channel 'DAQ/PT_cy' in run.tdms"
    )
    assert "did you mean 'DAQ/PT_cyl'?" in msg and "valid: DAQ/PT_cyl, DAQ/P_load" in msg


def test_unknown_trace_channel(tmp_path, tdms):
    msg = fails(tmp_path, tdms, tdms_map(cylinder_presure={"source": "DAQ/PT_cyl"}))
    assert "rig.toml: channels.cylinder_presure: not a trace channel; did you mean 'cylinder_pressure'?" in msg


def test_misspelt_channel_key(tmp_path, tdms):
    msg = fails(tmp_path, tdms, tdms_map(cylinder_pressure={"gian": 2.0}))
    assert "rig.toml: channels.cylinder_pressure.gian: not a channel key; did you mean 'gain'?" in msg


def test_misspelt_section(tmp_path, tdms):
    msg = fails(tmp_path, tdms, tdms_map(), extra="[atributes]\nrig = 'x'\n")
    assert "rig.toml: atributes: not a section of a channel map; did you mean 'attributes'?" in msg


@pytest.mark.parametrize(
    ("unit", "expected"),
    [("barr", "unknown unit 'barr'"), ("V", "'V' is not convertible to 'Pa', the unit of cylinder_pressure")],
)
def test_bad_map_unit(tmp_path, tdms, unit, expected):
    msg = fails(tmp_path, tdms, tdms_map(cylinder_pressure={"unit": unit}))
    assert f"rig.toml: channels.cylinder_pressure.unit: {expected}" in msg


def test_file_unit_of_wrong_dimension(tmp_path):
    rec = write_tdms(tmp_path / "run.tdms", units={"P_load": "mm"})
    msg = fails(tmp_path, rec, tdms_map())
    assert (
        "rig.toml: channels.load_pressure.unit: the unit in run.tdms for 'DAQ/P_load': 'mm' is not convertible" in msg
    )


def test_no_unit_in_file_nor_map(tmp_path):
    rec = write_tdms(tmp_path / "run.tdms", units={"LVDT": None})
    msg = fails(tmp_path, rec, tdms_map())
    assert "rig.toml: channels.piston_position.unit: run.tdms gives no unit for 'DAQ/LVDT': add unit = ..." in msg


@pytest.mark.parametrize(("key", "value"), [("gain", "ten"), ("offset", True), ("gain", float("inf"))])
def test_non_numeric_gain_offset(tmp_path, tdms, key, value):
    msg = fails(tmp_path, tdms, tdms_map(cylinder_pressure={key: value}))
    assert f"rig.toml: channels.cylinder_pressure.{key}: expected a finite number" in msg


@pytest.mark.parametrize("value", [[5.0, 1.0], [1.0], ["a", 2.0], 3.0])
def test_bad_range(tmp_path, tdms, value):
    msg = fails(tmp_path, tdms, tdms_map(inlet_lts_voltage={"range": value}))
    assert "rig.toml: channels.inlet_lts_voltage.range: expected [low, high] raw limits with low < high" in msg


@pytest.mark.parametrize("value", ["120", "120 bar", 1.0e-4, "fast"])
def test_bad_delay(tmp_path, tdms, value):
    msg = fails(tmp_path, tdms, tdms_map(delivery_lts_voltage={"delay": value}))
    assert "rig.toml: channels.delivery_lts_voltage.delay: expected a time with its unit, e.g. '120 us'" in msg


def test_delay_longer_than_record(tmp_path, tdms):
    msg = fails(tmp_path, tdms, tdms_map(delivery_lts_voltage={"delay": "0.5 s"}))
    assert "rig.toml: channels.delivery_lts_voltage.delay: 500 ms is not shorter than the record (349.9 ms)" in msg


def test_delay_not_allowed_on_time(tmp_path, tdms):
    msg = fails(tmp_path, tdms, {"time": {"source": "DAQ/PT_cyl", "delay": "1 ms"}, **tdms_map()})
    assert "rig.toml: channels.time.delay: not allowed on the time channel" in msg


def test_missing_required_channel(tmp_path, tdms):
    msg = fails(tmp_path, tdms, tdms_map(load_pressure=None))
    assert "rig.toml: channels.load_pressure: missing: a trace file needs it" in msg


def test_missing_valve_channel(tmp_path, tdms):
    msg = fails(tmp_path, tdms, tdms_map(inlet_lts_voltage=None))
    assert (
        "rig.toml: channels.inlet_position: missing: the inlet valve needs inlet_position or inlet_lts_voltage" in msg
    )


@pytest.mark.parametrize(
    ("attributes", "key", "expected"),
    [
        ({"pump_speed_rpm": -5.0}, "pump_speed_rpm", "expected a positive number [rpm]"),
        ({"pump_speed_rpm": "600"}, "pump_speed_rpm", "expected a positive number [rpm]"),
        ({"source_sha256": "x", **SPEED}, "source_sha256", "reserved"),
        ({"rig": [1, 2], **SPEED}, "rig", "expected a string or a number"),
    ],
)
def test_bad_attributes(tmp_path, tdms, attributes, key, expected):
    msg = fails(tmp_path, tdms, tdms_map(), attributes)
    assert f"rig.toml: attributes.{key}: {expected}" in msg


def test_pump_speed_not_estimable(tmp_path):
    sig = rig_signals(n=600)  # 0.06 s: less than one revolution at 600 rpm
    rec = write_tdms(tmp_path / "run.tdms", sig)
    msg = fails(tmp_path, rec, tdms_map(), None)
    assert "rig.toml: attributes.pump_speed_rpm: not given, and not estimable: " in msg
    assert "less than one full crank revolution" in msg


def test_csv_needs_time_mapping(tmp_path):
    rec = write_csv(tmp_path / "run.csv", rig_signals())
    channels = csv_channels()
    del channels["time"]
    msg = fails(tmp_path, rec, channels)
    assert "rig.toml: channels.time: missing: run.csv (CSV) has no timing of its own for 'p_zyl [bar]'" in msg


def test_mat_needs_time_mapping(tmp_path):
    scipy.io.savemat(tmp_path / "run.mat", {"run": mat_struct(rig_signals())})
    channels = mat_channels("run.t_ms")
    del channels["time"]
    msg = fails(tmp_path, tmp_path / "run.mat", channels)
    assert "rig.toml: channels.time: missing: run.mat (MAT) has no timing of its own for 'run.daq.p_cyl'" in msg


def test_mat_missing_field_lists_dotted_paths(tmp_path):
    scipy.io.savemat(tmp_path / "run.mat", {"run": mat_struct(rig_signals())})
    msg = fails(
        tmp_path, tmp_path / "run.mat", mat_channels("run.t_ms") | {"load_pressure": {"source": "run.daq.p_lod"}}
    )
    assert (
        "rig.toml: channels.load_pressure.source: no channel 'run.daq.p_lod' in run.mat; did you mean 'run.daq.p_load'?"
        in msg
    )


def test_time_not_increasing(tmp_path):
    sig = rig_signals()
    sig["t"][100] = sig["t"][99]
    rec = write_csv(tmp_path / "run.csv", sig, sep=",", decimal=".")
    msg = fails(tmp_path, rec, csv_channels())
    assert "rig.toml: channels.time: the time 'Zeit [ms]' in run.csv is not strictly increasing at sample 100" in msg


def test_channel_length_differs_from_time(tmp_path):
    struct = mat_struct(rig_signals())
    struct["lvdt"] = struct["lvdt"][:-5]
    scipy.io.savemat(tmp_path / "run.mat", {"run": struct})
    msg = fails(tmp_path, tmp_path / "run.mat", mat_channels("run.t_ms"))
    assert "rig.toml: channels.piston_position.source: 'run.lvdt' has 3495 samples, the time channel 3500" in msg


def test_unsupported_extension(tmp_path):
    (tmp_path / "run.xlsx").write_bytes(b"PK")
    msg = fails(tmp_path, tmp_path / "run.xlsx", tdms_map(), error=DatasetError)
    assert msg.startswith(f"{tmp_path / 'run.xlsx'}: unsupported file type '.xlsx' (supported: .tdms, .mf4")


@pytest.mark.parametrize(("name", "kind"), [("run.tdms", "TDMS"), ("run.mf4", "MDF"), ("run.mat", "MAT")])
def test_file_that_does_not_open_as_its_format(tmp_path, name, kind):
    (tmp_path / name).write_bytes(b"this is a text file, not a recording\n" * 20)
    msg = fails(tmp_path, tmp_path / name, tdms_map(), error=DatasetError)
    assert msg.startswith(f"{tmp_path / name}: not a valid {kind} file (")


def test_missing_recording(tmp_path):
    msg = fails(tmp_path, tmp_path / "nothere.tdms", tdms_map(), error=DatasetError)
    assert msg == f"{tmp_path / 'nothere.tdms'}: no such file"


@pytest.mark.parametrize(("sep", "decimal"), [(";", ","), (",", ".")])
def test_non_numeric_csv_cell_names_its_line(tmp_path, sep, decimal):
    rec = write_csv(tmp_path / "run.csv", rig_signals(), sep=sep, decimal=decimal)
    lines = rec.read_text().splitlines()
    cells = lines[5].split(sep)
    cells[4] = "n/a"  # an LVDT cell, line 6 of the file
    lines[5] = sep.join(cells)
    rec.write_text("\n".join(lines) + "\n")
    msg = fails(tmp_path, rec, csv_channels(), error=DatasetError)
    assert msg == f"{rec}: line 6: column 'LVDT [mm]': 'n/a' is not a number"


def test_non_numeric_mat_field(tmp_path):
    struct = mat_struct(rig_signals())
    struct["lvdt"] = np.array([f"x{i}" for i in range(N)], dtype=object)
    scipy.io.savemat(tmp_path / "run.mat", {"run": struct})
    msg = fails(tmp_path, tmp_path / "run.mat", mat_channels("run.t_ms"))
    assert (
        "rig.toml: channels.piston_position.source: no channel 'run.lvdt' in run.mat" in msg
    )  # not numeric: not listed


def test_missing_map(tmp_path, tdms):
    with pytest.raises(ParameterError, match="rig.toml: no such channel map"):
        import_recording(tdms, tmp_path / "rig.toml", tmp_path / "out.h5")
    assert not (tmp_path / "out.h5").exists()


def test_2d_field_is_not_a_vector(tmp_path):
    struct = mat_struct(rig_signals())
    struct["lvdt"] = np.zeros((N2 := 50, 70))
    scipy.io.savemat(tmp_path / "run.mat", {"run": struct})
    msg = fails(tmp_path, tmp_path / "run.mat", mat_channels("run.t_ms"), error=DatasetError)
    assert msg == f"{tmp_path / 'run.mat'}: channel 'run.lvdt' is not a vector (shape ({N2}, 70))"
