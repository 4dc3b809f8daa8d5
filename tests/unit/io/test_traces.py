import h5py
import numpy as np
import pytest

from checkvalve.errors import DatasetError, OutputExistsError
from checkvalve.io import Traces, read_traces, write_traces


def make_traces(n=50, **extra):
    t = np.arange(n) * 1e-4
    ch = {
        "time": t,
        "piston_position": 1e-3 * np.sin(t),
        "cylinder_pressure": np.full(n, 2e6),
        "load_pressure": np.full(n, 2.7e6),
        "tank_pressure": np.full(n, 101325.0),
        "inlet_position": np.zeros(n),
        "delivery_position": np.linspace(0, 1e-3, n),
    }
    ch.update(extra)
    return Traces(
        channels=ch, pump_speed_rpm=593.5, source="simulated", parameters="[fluid]\n", attributes={"condition": "x"}
    )


def test_round_trip(tmp_path):
    path = write_traces(tmp_path / "a.h5", make_traces())
    back = read_traces(path)
    assert back.source == "simulated" and back.pump_speed_rpm == 593.5
    assert back.parameters == "[fluid]\n" and back.attributes["condition"] == "x"
    np.testing.assert_array_equal(back.channels["delivery_position"], make_traces().channels["delivery_position"])
    with h5py.File(path) as f:
        assert f["cylinder_pressure"].attrs["units"] == "Pa"


def write_raw(path, channels, units, **attrs):
    with h5py.File(path, "w") as f:
        for name, data in channels.items():
            ds = f.create_dataset(name, data=data)
            if name in units:
                ds.attrs["units"] = units[name]
        for k, v in attrs.items():
            f.attrs[k] = v


def measured_channels(n=20):
    """Raw channels of a measured file in the units of :func:`base_units` (ms, mm, bar, ...)."""
    return {
        "time": np.arange(n) * 0.1,
        "piston_position": np.ones(n),
        "cylinder_pressure": np.full(n, 20.0),
        "load_pressure": np.full(n, 2.7),
        "tank_pressure": np.full(n, 101.325),
        "inlet_lts_voltage": np.zeros(n),
        "delivery_position": np.full(n, 300.0),
    }


def base_units():
    return {
        "time": "ms",
        "piston_position": "mm",
        "cylinder_pressure": "bar",
        "load_pressure": "MPa",
        "tank_pressure": "kPa",
        "inlet_lts_voltage": "V",
        "delivery_position": "um",
    }


def test_measured_file_in_other_units_without_parameters(tmp_path):
    ch = measured_channels()
    write_raw(tmp_path / "m.h5", ch, base_units(), source="measured", pump_speed_rpm=600.0)
    tr = read_traces(tmp_path / "m.h5")
    assert tr.parameters is None and tr.source == "measured"
    assert tr.time[1] == pytest.approx(1e-4)
    assert tr.channels["cylinder_pressure"][0] == pytest.approx(2e6)
    assert tr.channels["delivery_position"][0] == pytest.approx(3e-4)


def test_a_measured_file_marks_invalid_samples_with_nan(tmp_path):
    ch = measured_channels()
    ch["cylinder_pressure"][[3, 4]] = np.nan
    write_raw(tmp_path / "m.h5", ch, base_units(), source="measured", pump_speed_rpm=600.0)
    p = read_traces(tmp_path / "m.h5").channels["cylinder_pressure"]
    assert np.flatnonzero(np.isnan(p)).tolist() == [3, 4] and np.isfinite(np.delete(p, [3, 4])).all()


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda ch, u, a: ch.pop("load_pressure"), "missing dataset\\(s\\) load_pressure"),
        (lambda ch, u, a: u.pop("time"), "dataset 'time' has no 'units' attribute"),
        (lambda ch, u, a: u.update(time="parsec"), "dataset 'time' is in 'parsec', which is not convertible to 's'"),
        (lambda ch, u, a: u.update(time="blorp"), "unknown unit 'blorp'"),
        (lambda ch, u, a: ch["time"].__setitem__(5, ch["time"][4]), "'time' is not strictly increasing at sample 5"),
        (
            lambda ch, u, a: ch["cylinder_pressure"].__setitem__(3, np.inf),
            "'cylinder_pressure' has a non-finite value at sample 3 \\(NaN marks an invalid sample",
        ),
        (lambda ch, u, a: ch["time"].__setitem__(4, np.nan), "dataset 'time' has a non-finite value at sample 4$"),
        (
            lambda ch, u, a: (ch["cylinder_pressure"].__setitem__(3, np.nan), a.update(source="simulated")),
            "'cylinder_pressure' has a non-finite value at sample 3$",
        ),
        (lambda ch, u, a: ch.update(inlet_lts_voltage=np.zeros(7)), "'inlet_lts_voltage' has 7 samples, 'time' has 20"),
        (
            lambda ch, u, a: ch.pop("inlet_lts_voltage"),
            "the inlet valve needs dataset 'inlet_position' or 'inlet_lts_voltage'",
        ),
        (lambda ch, u, a: a.update(source="guessed"), "'source' is 'guessed', expected one of simulated, measured"),
        (lambda ch, u, a: a.pop("pump_speed_rpm"), "'pump_speed_rpm' must be a positive number"),
    ],
)
def test_bad_files_are_one_line_errors(tmp_path, mutate, message):
    ch = measured_channels()
    units, attrs = base_units(), {"source": "measured", "pump_speed_rpm": 600.0}
    mutate(ch, units, attrs)
    path = tmp_path / "bad.h5"
    write_raw(path, ch, units, **attrs)
    with pytest.raises(DatasetError, match=message) as info:
        read_traces(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_too_few_samples_and_not_hdf5(tmp_path):
    with pytest.raises(DatasetError, match="5 samples, at least 10"):
        write_traces(tmp_path / "s.h5", make_traces(n=5))
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    with pytest.raises(DatasetError, match="not an HDF5 file"):
        read_traces(junk)
    with pytest.raises(DatasetError, match="no such file"):
        read_traces(tmp_path / "none.h5")


def test_no_overwrite_and_no_partial_file(tmp_path):
    path = write_traces(tmp_path / "a.h5", make_traces())
    with pytest.raises(OutputExistsError, match="already exist"):
        write_traces(path, make_traces())
    bad = make_traces(delivery_flow=np.full(50, np.nan))
    with pytest.raises(DatasetError):
        write_traces(tmp_path / "b.h5", bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.h5"]


def test_a_trace_file_compressed_near_deflates_limit_still_reads(tmp_path):
    # the size check before reading admits what a filter can pack (deflate: at most 1032:1): constant
    # channels written by write_traces compress about that much and must not be taken for a lie
    n = 400_000
    flat = {"piston_position": np.zeros(n), "delivery_position": np.zeros(n)}
    path = write_traces(tmp_path / "flat.h5", make_traces(n, **flat))
    assert 8 * n > 2 * path.stat().st_size  # each channel declares more bytes than the whole file has
    assert len(read_traces(path)) == n


def test_a_trace_dataset_declared_larger_than_its_file_is_refused_before_it_is_read(tmp_path):
    path = write_traces(tmp_path / "a.h5", make_traces())
    with h5py.File(path, "r+") as f:  # no filter: 8 bytes a sample must be in the file
        del f["tank_pressure"]
        f.create_dataset("tank_pressure", shape=(10**9,), dtype=float, chunks=(1024,)).attrs["units"] = "Pa"
    with pytest.raises(DatasetError, match=r"dataset 'tank_pressure' declares 1000000000 samples \(8e\+09 bytes\)"):
        read_traces(path)
