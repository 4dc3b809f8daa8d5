"""Every reader on random input: it returns, or raises a one-line user error (exit code 2) naming the file;
never another exception (a traceback on the command line)."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import h5py
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from checkvalve.estimation.cd import load_bench_data
from checkvalve.estimation.lts_positions import load_lts_manifolds
from checkvalve.estimation.optics import load_lts_geometry, load_refractive_experiment
from checkvalve.estimation.optics_result import LtsFile, RefractiveIndices
from checkvalve.io import read_traces
from checkvalve.io.delimited import read_delimited_text
from checkvalve.parameters import load_parameters
from checkvalve.schemas import read_record
from checkvalve.tomlfile import read_toml

from .strategies import DATA, KEYS, NUMBERS, VALUES, WORDS, assert_user_error, mutated, shipped_toml, toml_text

REFRACTIVE, GEOMETRY = shipped_toml("refractive_index.toml"), shipped_toml("lts_geometry.toml")
BENCH = (DATA / "cd_runs.csv").read_text().splitlines()
TRACE = DATA / "lts_baseline.h5"
#: what the text readers are given: random bytes, a shipped file cut short or with bytes changed
BYTES = st.one_of(
    st.binary(max_size=200),
    st.builds(
        lambda n, tail: (DATA / "refractive_index.toml").read_bytes()[:n] + tail,
        st.integers(0, 1400),
        st.binary(max_size=8),
    ),
    st.builds(
        lambda n, tail: (DATA / "cd_runs.csv").read_bytes()[:n] + tail, st.integers(0, 2400), st.binary(max_size=8)
    ),
)


def written(data: bytes | str, name: str, folder: Path | None = None) -> Path:
    """``data`` as the file ``name`` in ``folder`` (default: a new temporary folder, removed by the caller)."""
    folder = folder or Path(tempfile.mkdtemp(prefix="property-"))
    path = folder / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
    return path


@settings(max_examples=300)
@given(BYTES)
def test_toml_readers_on_random_bytes(data):
    path = written(data, "file.toml")
    assert_user_error(lambda: read_toml(path))
    assert_user_error(lambda: load_parameters(overlays=[path]))
    assert_user_error(lambda: load_refractive_experiment(path))
    shutil.rmtree(path.parent)


@settings(max_examples=150)
@given(
    st.dictionaries(KEYS, VALUES, max_size=4), st.sampled_from(["fluid", "valve", "valve.delivery", "model", "meta"])
)
def test_parameter_overlays_of_random_structure(doc, table):
    path = written(toml_text({table: doc}) if "." not in table else toml_text({"valve": {"delivery": doc}}), "o.toml")
    assert_user_error(lambda: load_parameters(overlays=[path]))
    shutil.rmtree(path.parent)


@settings(max_examples=300)
@given(
    st.one_of(
        mutated(REFRACTIVE).map(lambda doc: (doc, load_refractive_experiment)),
        mutated(GEOMETRY).map(lambda doc: (doc, load_lts_geometry)),
    )
)
def test_optics_files_with_parts_changed(case):
    doc, load = case
    path = written(toml_text(doc), "optics.toml")
    assert_user_error(lambda: load(path))
    shutil.rmtree(path.parent)


#: a calibrate refractive result and a calibrate lts result, as the records they are read into hold them
INDICES = {
    "materials": {
        m: {"n": n, "u_eq31": 0.016, "u_gum": 0.009} for m, n in (("hydraulic_oil", 1.476), ("acrylic", 1.509))
    }
}
_NOMINAL = {
    "C1": 8.35e-3,
    "C2": 44.06e-3,
    "L_s": 0.12,
    "n_a": 1.0,
    "n_o": 1.476,
    "n_p": 1.509,
    "t_a": 0.084,
    "t_p": 0.0118,
}
LTS = {
    "manifolds": {
        "delivery": {
            "inputs": {
                k: {"value": v, "tolerance": None, "std": 0.0} for k, v in {**_NOMINAL, "C_app": 2.5e-3}.items()
            },
            "monte_carlo": {"std_percent": 1.1},
        }
    }
}


@settings(max_examples=200)
@given(st.one_of(mutated(INDICES), mutated(LTS), VALUES), st.booleans())
def test_json_inputs_of_random_shape(doc, bare_nan):
    text = json.dumps(doc, allow_nan=bare_nan) if bare_nan else json.dumps(doc, default=str, allow_nan=True)
    path = written(text, "result.json")
    assert_user_error(lambda: read_record(path, RefractiveIndices, "calibrate refractive result"))
    assert_user_error(lambda: read_record(path, LtsFile, "calibrate lts result"))
    assert_user_error(lambda: load_lts_manifolds(path))
    geometry = DATA / "lts_geometry.toml"
    assert_user_error(lambda: load_lts_geometry(geometry, indices=path))
    shutil.rmtree(path.parent)


#: a bench cell: the numbers a lab writes, and what it should not
CELLS = st.one_of(NUMBERS.map(str), WORDS, st.sampled_from(["0,25", "1e400", "-0.1", "NaN", " ", '"', "0.25;1"]))


@st.composite
def bench_tables(draw) -> str:
    lines = list(BENCH)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(4, len(lines) - 1))
        cells = lines[i].split(",")
        action = draw(st.sampled_from(["cell", "drop", "repeat", "cut"]))
        if action == "cell":
            cells[draw(st.integers(0, len(cells) - 1))] = draw(CELLS)
            lines[i] = ",".join(cells)
        elif action == "drop":
            del lines[i]
        elif action == "repeat":
            lines.insert(i, lines[i])
        else:
            lines[i] = ",".join(cells[: draw(st.integers(0, len(cells)))])
    return "\n".join(lines) + "\n"


@settings(max_examples=200)
@given(st.one_of(bench_tables(), BYTES))
def test_bench_tables_with_cells_changed(table):
    path = written(table, "bench.csv")
    assert_user_error(lambda: read_delimited_text(path))
    assert_user_error(lambda: load_bench_data(path))
    assert_user_error(lambda: load_bench_data(path, drop_invalid=True))
    shutil.rmtree(path.parent)


#: what a trace dataset is replaced by: dtype and shape
DTYPES = st.sampled_from(["f8", "f4", "i2", "u1", "c16", "?", "S3", [("a", "f8"), ("b", "f8")]])
FLOATS = st.floats(allow_nan=True, allow_infinity=True)
#: an attribute's value: what HDF5 stores (a number, text, bytes that may not be UTF-8, an array)
ATTRS = st.one_of(
    FLOATS,
    st.integers(-(2**63), 2**63 - 1),
    WORDS,
    st.binary(max_size=4).filter(lambda b: b"\0" not in b),  # HDF5 keeps no NUL in a string
    st.lists(FLOATS, max_size=3).map(np.array),
)
CHANNELS = st.sampled_from(["time", "cylinder_pressure", "piston_position", "delivery_lts_voltage", "crank_angle"])


@st.composite
def trace_changes(draw):
    """A list of changes to the shipped trace file: a dataset replaced, removed, linked; an attribute set; the
    bytes of a chunk changed (last: HDF5 cannot write into a chunk it cannot read)."""
    changes = draw(
        st.lists(
            st.one_of(
                st.tuples(st.just("dataset"), CHANNELS, DTYPES, st.sampled_from([(), (0,), (5055,), (5055, 2), (7,)])),
                st.tuples(st.just("values"), CHANNELS, st.lists(FLOATS, min_size=1, max_size=3)),
                st.tuples(st.just("remove"), CHANNELS),
                st.tuples(st.just("group"), CHANNELS),
                st.tuples(st.just("link"), CHANNELS, st.sampled_from(["soft", "external"])),
                st.tuples(st.just("units"), CHANNELS, ATTRS),
                st.tuples(
                    st.just("root"),
                    st.sampled_from(["pump_speed_rpm", "source", "parameters"]),
                    st.one_of(ATTRS, st.sampled_from(["measured", "simulated"])),
                ),
                st.tuples(st.just("sample"), CHANNELS, st.integers(0, 5054), FLOATS),
                st.tuples(st.just("chunk"), st.integers(0, 3), st.binary(min_size=1, max_size=64)),
            ),
            min_size=1,
            max_size=3,
        )
    )
    return sorted(changes, key=lambda c: c[0] == "chunk")


def _change(f: h5py.File, path: Path, change) -> None:
    kind, name, *rest = change
    if kind == "chunk":  # bytes changed inside a chunk's compressed samples (never the file's structure)
        time = f["time"] if isinstance(f.get("time", getlink=True), h5py.HardLink) else None
        if not isinstance(time, h5py.Dataset) or time.chunks is None or name >= time.id.get_num_chunks():
            return
        info = time.id.get_chunk_info(name)
        with path.open("r+b") as raw:
            raw.seek(info.byte_offset + min(8, info.size - 1))
            raw.write(rest[0][: max(info.size - 8, 1)])
        return
    if kind == "root":
        f.attrs[name] = rest[0]
        return
    if kind == "sample":  # one sample of a channel set (NaN: an invalid sample of a measured file)
        if (
            isinstance(f.get(name, getlink=True), h5py.HardLink)
            and isinstance(f[name], h5py.Dataset)
            and f[name].shape == (5055,)
            and f[name].dtype.kind == "f"
        ):
            f[name][rest[0]] = rest[1]
        return
    if kind == "units":
        if isinstance(f.get(name, getlink=True), h5py.HardLink) and isinstance(f[name], h5py.Dataset):
            f[name].attrs["units"] = rest[0]
        return
    if name in f:
        del f[name]
    if kind == "dataset":
        dtype, shape = rest
        f.create_dataset(name, shape=shape, dtype=np.dtype(dtype)).attrs["units"] = "s" if name == "time" else "Pa"
    elif kind == "values":
        f.create_dataset(name, data=np.resize(np.array(rest[0]), 5055)).attrs["units"] = "1"
    elif kind == "group":
        f.create_group(name)
    elif kind == "link":
        f[name] = h5py.SoftLink("/tank_pressure") if rest[0] == "soft" else h5py.ExternalLink(str(TRACE), name)


@settings(max_examples=120)
@given(trace_changes())
def test_trace_files_with_parts_changed(changes):
    path = written(b"", "trace.h5")
    shutil.copy(TRACE, path)
    for change in changes:
        if change[0] == "chunk":
            with h5py.File(path, "r") as f:
                _change(f, path, change)
        else:
            with h5py.File(path, "r+") as f:
                _change(f, path, change)
    assert_user_error(lambda: read_traces(path))
    shutil.rmtree(path.parent)


@settings(max_examples=100)
@given(st.one_of(st.binary(max_size=300), st.integers(0, TRACE.stat().st_size).map(lambda n: TRACE.read_bytes()[:n])))
def test_trace_readers_on_random_or_truncated_bytes(data):
    path = written(data, "trace.h5")
    assert_user_error(lambda: read_traces(path))
    shutil.rmtree(path.parent)
