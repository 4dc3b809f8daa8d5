"""Rig recordings (TDMS, MDF, MAT v5 / v7.3, CSV) to trace files through a channel map.

The files are made here, small (0.35 s at 10 kHz: 3.5 revolutions at 600 rpm); invalid samples are
written as NaN, which measured trace files allow.
"""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest

from checkvalve.errors import OutputExistsError
from checkvalve.io import read_traces
from checkvalve.io.output import file_sha256
from checkvalve.io.rig import import_recording
from checkvalve.physics.kinematics import piston_displacement

FS = 10_000.0  # Hz
N = 3500
RPM = 600.0
R, L = 8e-3, 40e-3  # crank radius, rod length [m]


def rig_signals(n=N, rpm=RPM, phase=0.7, lvdt_zero_mm=-3.0):
    """Raw rig signals: pressure transducer volts, bar, LVDT mm (zero not at TDC), LTS volts."""
    t = np.arange(n) / FS
    theta = rpm * 2 * math.pi / 60 * t + phase
    return {
        "t": t,
        "pt_cyl_v": 2.0 + 1.5 * np.sin(theta),  # V; 10 bar/V
        "p_load_bar": 27.0 + 0.1 * np.cos(theta),
        "p_tank_bar": np.full(n, 1.2),
        "lvdt_mm": piston_displacement(theta, R, L) * 1e3 + lvdt_zero_mm,
        "lts_in_v": 0.5 * np.sin(theta),
        "lts_del_v": np.linspace(-1.0, 1.0, n),  # a ramp: linear interpolation is exact on it
    }


def _toml_value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v)


def write_map(path, channels, attributes=None, extra=""):
    """Write a channel map: ``channels`` {trace channel: {key: value}}, then ``attributes``."""
    lines = []
    for name, table in channels.items():
        lines.append(f"[channels.{name}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    if attributes:
        lines.append("[attributes]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in attributes.items()]
    path.write_text("\n".join(lines) + "\n" + extra)
    return path


def tdms_map(**changes):
    """The map of :func:`write_tdms`'s file; ``changes`` replace or add per-channel keys."""
    channels = {
        "cylinder_pressure": {"source": "DAQ/PT_cyl", "gain": 10.0, "offset": 1.01325, "unit": "bar"},
        "load_pressure": {"source": "DAQ/P_load"},
        "tank_pressure": {"source": "DAQ/P_tank", "unit": "kPa", "gain": 100.0},
        "piston_position": {"source": "DAQ/LVDT"},
        "inlet_lts_voltage": {"source": "Laser/LTS1"},
        "delivery_lts_voltage": {"source": "Laser/LTS2", "offset": 1.9325},
    }
    for name, table in changes.items():
        channels[name] = table if table is None else {**channels.get(name, {}), **table}
    return {k: v for k, v in channels.items() if v is not None}


def write_tdms(path, sig=None, start=0.5, units=None):
    from nptdms import ChannelObject, TdmsWriter

    sig = rig_signals() if sig is None else sig
    units = {"PT_cyl": "V", "P_load": "bar", "P_tank": "bar", "LVDT": "mm", "LTS1": "V", "LTS2": "V"} | (units or {})
    data = {
        ("DAQ", "PT_cyl"): sig["pt_cyl_v"],
        ("DAQ", "P_load"): sig["p_load_bar"],
        ("DAQ", "P_tank"): sig["p_tank_bar"],
        ("DAQ", "LVDT"): sig["lvdt_mm"],
        ("Laser", "LTS1"): sig["lts_in_v"],
        ("Laser", "LTS2"): sig["lts_del_v"],
    }
    objects = []
    for (group, name), values in data.items():
        props = {"wf_increment": 1.0 / FS, "wf_start_offset": start}
        if units[name] is not None:
            props["unit_string"] = units[name]
        objects.append(ChannelObject(group, name, values, properties=props))
    with TdmsWriter(path) as writer:
        writer.write_segment(objects)
    return path


def read_h5(path):
    with h5py.File(path) as f:
        return {k: f[k][()] for k in f}, {k: f[k].attrs["units"] for k in f}, dict(f.attrs)


def test_tdms_gain_offset_units_attributes_and_provenance(tmp_path):
    sig = rig_signals()
    rec = write_tdms(tmp_path / "run.tdms", sig)
    cmap = write_map(tmp_path / "rig.toml", tdms_map(), {"pump_speed_rpm": 600.0, "rig": "bench 2", "run": 7})
    summary = import_recording(rec, cmap, tmp_path / "out.h5")
    back = read_traces(tmp_path / "out.h5")
    ch = back.channels
    np.testing.assert_allclose(ch["time"], 0.5 + np.arange(N) / FS, rtol=0, atol=1e-12)  # wf_start_offset, wf_increment
    np.testing.assert_allclose(ch["cylinder_pressure"], (10.0 * sig["pt_cyl_v"] + 1.01325) * 1e5)  # gain, offset, bar
    np.testing.assert_allclose(ch["load_pressure"], sig["p_load_bar"] * 1e5)  # the file's unit, bar -> Pa
    np.testing.assert_allclose(ch["tank_pressure"], 100.0 * sig["p_tank_bar"] * 1e3)  # map unit kPa over file's bar
    np.testing.assert_allclose(ch["piston_position"], sig["lvdt_mm"] * 1e-3)  # mm -> m
    np.testing.assert_allclose(ch["delivery_lts_voltage"], sig["lts_del_v"] + 1.9325)
    assert back.source == "measured" and back.pump_speed_rpm == 600.0
    assert back.attributes["rig"] == "bench 2" and back.attributes["run"] == 7
    assert back.attributes["source_file"] == "run.tdms" and back.attributes["invalid_samples"] == "nan"
    assert back.attributes["source_sha256"] == file_sha256(rec)
    assert back.attributes["channel_map"] == cmap.read_text()
    assert "import_resampled" not in back.attributes and summary.resampling is None
    assert not summary.pump_speed_estimated and summary.pump_speed_rpm == 600.0
    assert summary.samples == N and summary.sample_rate == pytest.approx(FS)
    assert summary.duration == pytest.approx((N - 1) / FS)
    report = {c.name: c for c in summary.channels}
    assert report["cylinder_pressure"].source == "DAQ/PT_cyl" and report["cylinder_pressure"].unit == "bar"
    assert report["load_pressure"].unit == "bar"  # default: the file's unit_string
    text = summary.summary()
    assert "10000 Hz" in text and "600 rpm (from the map)" in text and "0.3499 s" in text
    assert "DAQ/PT_cyl" in text and "delivery_lts_voltage" in text


def test_existing_output_needs_overwrite(tmp_path):
    rec = write_tdms(tmp_path / "run.tdms")
    cmap = write_map(tmp_path / "rig.toml", tdms_map(), {"pump_speed_rpm": 600.0})
    out = tmp_path / "out.h5"
    out.write_bytes(b"old")
    with pytest.raises(OutputExistsError):
        import_recording(rec, cmap, out)
    assert out.read_bytes() == b"old"
    import_recording(rec, cmap, out, overwrite=True)
    assert read_traces(out).source == "measured"


def test_delay_shifts_back_exactly(tmp_path):
    sig = rig_signals()
    rec = write_tdms(tmp_path / "run.tdms", sig)
    cmap = write_map(
        tmp_path / "rig.toml", tdms_map(delivery_lts_voltage={"delay": "250 us"}), {"pump_speed_rpm": 600.0}
    )
    summary = import_recording(rec, cmap, tmp_path / "out.h5")
    ch, _, _ = read_h5(tmp_path / "out.h5")
    t = np.arange(N) / FS
    expected = np.interp(t + 250e-6, t, sig["lts_del_v"]) + 1.9325  # the ramp at t + delay
    out = ch["delivery_lts_voltage"]
    np.testing.assert_allclose(out[:-3], expected[:-3], rtol=0, atol=1e-12)
    step = sig["lts_del_v"][1] - sig["lts_del_v"][0]
    assert out[-4] == pytest.approx(sig["lts_del_v"][-1] - 0.5 * step + 1.9325, abs=1e-12)  # half a step before the end
    assert np.isnan(out[-3:]).all()  # t + 2.5 samples lies beyond the record
    report = {c.name: c for c in summary.channels}
    assert report["delivery_lts_voltage"].outside == 3 and report["delivery_lts_voltage"].delay == pytest.approx(250e-6)
    assert report["inlet_lts_voltage"].outside == 0
    np.testing.assert_array_equal(ch["inlet_lts_voltage"], sig["lts_in_v"])  # undelayed channels untouched
    assert "250 us" in summary.summary()


def test_range_saturation_and_nonfinite_become_nan(tmp_path):
    sig = rig_signals()
    lts = sig["lts_in_v"].copy()
    lts[[10, 11]] = 9.99969  # at the high limit
    lts[20] = 12.0  # beyond
    lts[30] = -10.0  # at the low limit
    lts[40] = np.nan  # non-finite in the file
    sig["lts_in_v"] = lts
    rec = write_tdms(tmp_path / "run.tdms", sig)
    cmap = write_map(
        tmp_path / "rig.toml", tdms_map(inlet_lts_voltage={"range": [-10.0, 9.99969]}), {"pump_speed_rpm": 600.0}
    )
    summary = import_recording(rec, cmap, tmp_path / "out.h5")
    ch, _, _ = read_h5(tmp_path / "out.h5")
    assert np.flatnonzero(np.isnan(ch["inlet_lts_voltage"])).tolist() == [10, 11, 20, 30, 40]
    report = {c.name: c for c in summary.channels}["inlet_lts_voltage"]
    assert (report.nonfinite, report.saturated, report.outside) == (1, 4, 0)
    assert not np.isnan(ch["delivery_lts_voltage"]).any()  # no range there


def test_pump_speed_estimated_from_offset_lvdt(tmp_path):
    sig = rig_signals(rpm=587.0, phase=2.1, lvdt_zero_mm=-6.5)
    sig["lvdt_mm"][1200:1400] = np.nan  # a gap over a crossing
    rec = write_tdms(tmp_path / "run.tdms", sig)
    cmap = write_map(tmp_path / "rig.toml", tdms_map())
    summary = import_recording(rec, cmap, tmp_path / "out.h5")
    assert summary.pump_speed_estimated
    assert summary.pump_speed_rpm == pytest.approx(587.0, rel=1e-3)
    _, _, attrs = read_h5(tmp_path / "out.h5")
    assert attrs["pump_speed_rpm"] == pytest.approx(587.0, rel=1e-3)
    assert "(estimated from piston_position)" in summary.summary()


def write_mdf(path, sig, lts_start=0.05, lts_rate=2000.0):
    """Pressures and LVDT at 10 kHz; the LTS on a 2 kHz raster that starts late."""
    from asammdf import MDF, Signal

    t = sig["t"]
    t2 = np.arange(lts_start, t[-1] + 1e-9, 1.0 / lts_rate)
    lts2 = 0.1 + 2.0 * t2  # linear in time: interpolation is exact
    mdf = MDF(version="4.10")
    mdf.append(
        [
            Signal(sig["pt_cyl_v"] * 10.0, t, name="P_cyl", unit="bar"),
            Signal(sig["p_load_bar"], t, name="P_load", unit="bar"),
            Signal(sig["p_tank_bar"] * 1e5, t, name="P_tank", unit="Pa"),
            Signal(sig["lvdt_mm"], t, name="LVDT", unit="mm"),
            Signal(sig["lts_in_v"], t, name="LTS1", unit="V"),
        ]
    )
    mdf.append([Signal(lts2, t2, name="LTS2", unit="V")])
    mdf.save(path, overwrite=True)
    mdf.close()
    return t2, lts2


def test_mdf_resamples_other_raster_onto_first_channel(tmp_path):
    sig = rig_signals()
    t2, _ = write_mdf(tmp_path / "run.mf4", sig)
    channels = {
        "cylinder_pressure": {"source": "P_cyl"},
        "load_pressure": {"source": "P_load"},
        "tank_pressure": {"source": "P_tank"},
        "piston_position": {"source": "LVDT"},
        "inlet_lts_voltage": {"source": "LTS1"},
        "delivery_lts_voltage": {"source": "LTS2"},
    }
    cmap = write_map(tmp_path / "rig.toml", channels, {"pump_speed_rpm": 600.0})
    summary = import_recording(tmp_path / "run.mf4", cmap, tmp_path / "out.h5")
    ch, units, attrs = read_h5(tmp_path / "out.h5")
    t = sig["t"]
    np.testing.assert_allclose(ch["time"], t, atol=1e-12)  # the first mapped channel's time base
    out = ch["delivery_lts_voltage"]
    inside = (t >= t2[0]) & (t <= t2[-1])
    np.testing.assert_allclose(out[inside], 0.1 + 2.0 * t[inside], rtol=1e-12)
    assert np.isnan(out[~inside]).all() and (~inside).sum() == 500 + 4  # before its start at 0.05 s, after 0.3495 s
    np.testing.assert_allclose(ch["tank_pressure"], sig["p_tank_bar"] * 1e5)
    assert units["tank_pressure"] == "Pa"
    assert attrs["import_resampled"].startswith("delivery_lts_voltage onto the time base of cylinder_pressure")
    assert summary.resampling == attrs["import_resampled"]
    report = {c.name: c for c in summary.channels}
    assert report["delivery_lts_voltage"].resampled and not report["inlet_lts_voltage"].resampled
    assert report["delivery_lts_voltage"].samples == t2.size and report["delivery_lts_voltage"].outside == 504
    assert "resampled: delivery_lts_voltage" in summary.summary()


def mat_channels(time_source, prefix="run."):
    return {
        "time": {"source": f"{time_source}", "unit": "ms"},
        "cylinder_pressure": {"source": f"{prefix}daq.p_cyl", "unit": "bar"},
        "load_pressure": {"source": f"{prefix}daq.p_load", "unit": "bar"},
        "tank_pressure": {"source": f"{prefix}daq.p_tank", "unit": "bar"},
        "piston_position": {"source": f"{prefix}lvdt", "unit": "mm"},
        "inlet_lts_voltage": {"source": f"{prefix}laser.lts1", "unit": "V"},
        "delivery_lts_voltage": {"source": f"{prefix}laser.lts2", "unit": "V", "gain": -1.0},
    }


def mat_struct(sig):
    return {
        "daq": {"p_cyl": sig["pt_cyl_v"] * 10, "p_load": sig["p_load_bar"], "p_tank": sig["p_tank_bar"]},
        "lvdt": sig["lvdt_mm"],
        "laser": {"lts1": sig["lts_in_v"], "lts2": sig["lts_del_v"]},
        "t_ms": sig["t"] * 1e3,
    }


def test_mat_v5_nested_struct(tmp_path):
    import scipy.io

    sig = rig_signals()
    struct = mat_struct(sig)
    struct["lvdt"] = struct["lvdt"][:, None]  # a column vector
    scipy.io.savemat(tmp_path / "run.mat", {"run": struct, "note": "bench"})
    cmap = write_map(tmp_path / "rig.toml", mat_channels("run.t_ms"), {"pump_speed_rpm": 600.0})
    summary = import_recording(tmp_path / "run.mat", cmap, tmp_path / "out.h5")
    ch = read_traces(tmp_path / "out.h5").channels
    np.testing.assert_allclose(ch["time"], sig["t"])  # ms -> s
    np.testing.assert_allclose(ch["cylinder_pressure"], sig["pt_cyl_v"] * 1e6)
    np.testing.assert_allclose(ch["piston_position"], sig["lvdt_mm"] * 1e-3)
    np.testing.assert_allclose(ch["delivery_lts_voltage"], -sig["lts_del_v"])
    assert {c.name: c.source for c in summary.channels}["cylinder_pressure"] == "run.daq.p_cyl"


def write_mat73(path, struct):
    """A MATLAB v7.3 file: 512-byte MATLAB header, a group per struct, a dataset per field, transposed."""

    def fill(group, node):
        group.attrs["MATLAB_class"] = np.bytes_("struct")
        for key, value in node.items():
            if isinstance(value, dict):
                fill(group.create_group(key), value)
            else:
                arr = np.atleast_2d(value)  # MATLAB's 1 x n row vector ...
                ds = group.create_dataset(key, data=arr.T)  # ... stored as n x 1
                ds.attrs["MATLAB_class"] = np.bytes_("double")

    with h5py.File(path, "w", userblock_size=512) as f:
        fill(f.create_group("run"), struct)
        f.create_group("#refs#")
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 HDF5 schema 1.00 ."
    with open(path, "r+b") as fh:
        fh.write(header.ljust(116) + b"\x00" * 8 + b"\x00\x02IM")


def test_mat_v73_hdf5_layout(tmp_path):
    sig = rig_signals()
    write_mat73(tmp_path / "run.mat", mat_struct(sig))
    with h5py.File(tmp_path / "run.mat") as f:
        assert f["run/daq/p_cyl"].shape == (N, 1)  # the layout under test: transposed row vectors
    cmap = write_map(tmp_path / "rig.toml", mat_channels("run.t_ms"), {"pump_speed_rpm": 600.0})
    import_recording(tmp_path / "run.mat", cmap, tmp_path / "out.h5")
    ch = read_traces(tmp_path / "out.h5").channels
    np.testing.assert_allclose(ch["time"], sig["t"])
    np.testing.assert_allclose(ch["load_pressure"], sig["p_load_bar"] * 1e5)
    np.testing.assert_allclose(ch["inlet_lts_voltage"], sig["lts_in_v"])


CSV_COLUMNS = ("Zeit [ms]", "p_zyl [bar]", "p_last (bar)", "p_tank [bar]", "LVDT [mm]", "LTS1 [V]", "LTS2 [V]")


def csv_channels(columns=CSV_COLUMNS):
    names = ("time", "cylinder_pressure", "load_pressure", "tank_pressure", "piston_position")
    names += ("inlet_lts_voltage", "delivery_lts_voltage")
    return {n: {"source": c} for n, c in zip(names, columns, strict=True)}


def write_csv(path, sig, columns=CSV_COLUMNS, sep=";", decimal=","):
    cols = [sig["t"] * 1e3, sig["pt_cyl_v"] * 10, sig["p_load_bar"], sig["p_tank_bar"], sig["lvdt_mm"]]
    cols += [sig["lts_in_v"], sig["lts_del_v"]]
    lines = [sep.join(columns)]
    for row in zip(*cols, strict=True):
        lines.append(sep.join(f"{v:.10g}".replace(".", decimal) for v in row))
    path.write_text("# exported by the rig PC\n" + "\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("name", "sep", "decimal"), [("run.csv", ";", ","), ("run.csv", ",", "."), ("run.txt", "\t", ".")]
)
def test_csv_styles_units_from_headers(tmp_path, name, sep, decimal):
    sig = rig_signals()
    write_csv(tmp_path / name, sig, sep=sep, decimal=decimal)
    if decimal == ",":
        assert "0,1" in (tmp_path / name).read_text()  # the style under test
    cmap = write_map(tmp_path / "rig.toml", csv_channels(), {"pump_speed_rpm": 600.0})
    summary = import_recording(tmp_path / name, cmap, tmp_path / "out.h5")
    ch = read_traces(tmp_path / "out.h5").channels
    np.testing.assert_allclose(ch["time"], sig["t"], atol=1e-12)  # "Zeit [ms]"
    np.testing.assert_allclose(ch["load_pressure"], sig["p_load_bar"] * 1e5, rtol=1e-9)  # "(bar)"
    np.testing.assert_allclose(ch["piston_position"], sig["lvdt_mm"] * 1e-3, rtol=1e-9)
    report = {c.name: c for c in summary.channels}
    assert report["load_pressure"].source == "p_last (bar)" and report["load_pressure"].unit == "bar"
    assert report["time"].unit == "ms"


@pytest.mark.parametrize(("sep", "decimal"), [(";", ","), (",", ".")])
def test_csv_nan_and_empty_cells_are_invalid_samples(tmp_path, sep, decimal):
    sig = rig_signals()
    rec = write_csv(tmp_path / "run.csv", sig, sep=sep, decimal=decimal)
    lines = rec.read_text().splitlines()  # line 0 a comment, line 1 the header, sample k on line k + 2
    for k, token in ((100, "NaN"), (101, ""), (102, "nan")):
        cells = lines[k + 2].split(sep)
        cells[1] = token  # p_zyl
        lines[k + 2] = sep.join(cells)
    rec.write_text("\n".join(lines) + "\n")
    cmap = write_map(tmp_path / "rig.toml", csv_channels(), {"pump_speed_rpm": 600.0})
    summary = import_recording(rec, cmap, tmp_path / "out.h5")
    ch, _, _ = read_h5(tmp_path / "out.h5")
    assert np.flatnonzero(np.isnan(ch["cylinder_pressure"])).tolist() == [100, 101, 102]
    np.testing.assert_allclose(ch["cylinder_pressure"][99], sig["pt_cyl_v"][99] * 1e6, rtol=1e-9)  # decimal kept
    assert {c.name: c for c in summary.channels}["cylinder_pressure"].nonfinite == 3
