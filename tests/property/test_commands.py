"""``calibrate`` commands in process on random input files: every outcome is a success or a clean user error
(exit code 2, one ``calibrate: error:`` line), never a traceback or exit code 1 from bad input, and a failed
command leaves no file in ``--out``. Fewer examples than the readers' suite: a success writes figures."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import h5py
from hypothesis import given, settings
from hypothesis import strategies as st

from .strategies import DATA, KEYS, VALUES, assert_clean, mutated, shipped_toml, toml_text
from .test_readers import BYTES, INDICES, bench_tables, trace_changes, written
from .test_readers import _change as change_trace

REFRACTIVE, GEOMETRY = shipped_toml("refractive_index.toml"), shipped_toml("lts_geometry.toml")
#: few Monte Carlo trials: the suite checks what is read, not the uncertainty
TRIALS = ("--trials", 20)


def _folder() -> Path:
    return Path(tempfile.mkdtemp(prefix="property-cli-"))


@settings(max_examples=40)
@given(st.one_of(mutated(REFRACTIVE), BYTES))
def test_calibrate_refractive(experiment):
    path = written(toml_text(experiment) if isinstance(experiment, dict) else experiment, "experiment.toml")
    assert_clean(["refractive", path, "--out", path.parent / "out", *TRIALS], path.parent / "out")
    shutil.rmtree(path.parent)


@settings(max_examples=40)
@given(mutated(GEOMETRY), st.one_of(st.none(), mutated(INDICES), VALUES))
def test_calibrate_lts_with_and_without_indices(geometry, indices):
    folder = _folder()
    path = written(toml_text(geometry), "geometry.toml", folder)
    argv = ["lts", path, "--out", folder / "out", *TRIALS]
    if indices is not None:
        argv += ["--indices", written(json.dumps(indices, allow_nan=True), "refractive.json", folder)]
    assert_clean(argv, folder / "out")
    shutil.rmtree(folder)


@settings(max_examples=25)
@given(trace_changes())
def test_calibrate_lts_convert_of_changed_traces(changes):
    folder = _folder()
    path = folder / "trace.h5"
    shutil.copy(DATA / "lts_baseline.h5", path)
    for c in changes:
        with h5py.File(path, "r" if c[0] == "chunk" else "r+") as f:
            change_trace(f, path, c)
    argv = ["lts", DATA / "lts_geometry.toml", "--convert", path, "--out", folder / "out", *TRIALS]
    assert_clean(argv, folder / "out")
    shutil.rmtree(folder)


@settings(max_examples=25)
@given(st.one_of(bench_tables(), BYTES), st.booleans())
def test_calibrate_cd(table, drop_invalid):
    path = written(table, "bench.csv")
    out = path.parent / "out"
    argv = ["cd", path, "--out", out, "--starts", 1, *(["--drop-invalid"] if drop_invalid else [])]
    if assert_clean(argv, out):  # a converged fit: its overlay loads as a parameter set
        overlay = out / "cd_overlay.toml"
        assert not overlay.exists() or assert_clean(["params", "--params", overlay])
    shutil.rmtree(path.parent)


@settings(max_examples=80)
@given(
    st.dictionaries(KEYS, VALUES, max_size=3),
    st.lists(st.tuples(st.sampled_from(["valve.delivery.k_seat", "fluid.rho", "model.contact_law", "x"]), VALUES)),
)
def test_calibrate_params_with_overlays_and_sets(overlay, sets):
    path = written(toml_text({"valve": {"delivery": overlay}}), "overlay.toml")
    argv = ["params", "--params", path]
    for key, value in sets:
        argv += ["--set", f"{key}={json.dumps(value, default=str) if not isinstance(value, str) else value}"]
    assert_clean(argv)
    shutil.rmtree(path.parent)


@settings(max_examples=20)
@given(st.sampled_from(["refractive", "lts", "cd", "contact", "params"]), st.binary(max_size=64))
def test_commands_on_random_bytes_as_every_input(command, data):
    folder = _folder()
    argv = {
        "refractive": lambda p: ["refractive", p, *TRIALS],
        "lts": lambda p: ["lts", DATA / "lts_geometry.toml", "--indices", p, *TRIALS],
        "cd": lambda p: ["cd", p],
        "contact": lambda p: ["contact", p, "--valve", "delivery", "--scale-factor", 3.75, "--no-profiles"],
        "params": lambda p: ["params", "--params", p],
    }[command](written(data, "input", folder))
    out = ["--out", folder / "out"] if command != "params" else []
    assert_clean([*argv, *out], folder / "out")
    shutil.rmtree(folder)
