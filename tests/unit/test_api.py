"""The Python API (``checkvalve.api``, importable from ``checkvalve``) on the shipped files, and the
notebook display (``_repr_html_``, ``plot()``) of its results."""

from __future__ import annotations

import doctest
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

import checkvalve
from checkvalve import api
from checkvalve.errors import DatasetError, ParameterError
from tests.conftest import REPO

CD_CSV = REPO / "datasets" / "cd_runs.csv"
LTS_GEOMETRY = REPO / "datasets" / "lts_geometry.toml"
TRACE = REPO / "datasets" / "lts_baseline.h5"


@pytest.fixture(scope="module")
def cd_fit():
    return checkvalve.fit_cd(CD_CSV)


@pytest.fixture(scope="module")
def contact_fit():
    return checkvalve.fit_contact(TRACE, "delivery", free=("k_seat", "c_seat"), lts=LTS_GEOMETRY, profiles=False)


def _is_figure(fig) -> bool:
    return isinstance(fig, Figure) and len(fig.axes) > 0


def test_import_checkvalve_loads_neither_the_api_nor_numpy():
    code = "import sys, checkvalve; assert 'checkvalve.api' not in sys.modules and 'numpy' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)
    assert checkvalve.fit_cd is api.fit_cd and "simulate" in dir(checkvalve)
    with pytest.raises(AttributeError, match="no attribute 'fit_cdd'"):
        checkvalve.fit_cdd  # noqa: B018


def test_the_package_docstring_example_runs(monkeypatch):
    monkeypatch.chdir(REPO)
    result = doctest.testmod(checkvalve)
    assert result.attempted >= 5 and result.failed == 0


def test_reexports_are_the_library_functions():
    from checkvalve.io.rig import import_recording
    from checkvalve.io.traces import read_traces
    from checkvalve.parameters import load_condition, load_parameters

    assert (api.load_parameters, api.load_condition) == (load_parameters, load_condition)
    assert (api.read_traces, api.import_recording) == (read_traces, import_recording)


def test_fit_cd_from_a_dataframe_equals_the_file(cd_fit):
    frame = pd.read_csv(CD_CSV, comment="#")
    assert "opening [mm]" in frame.columns
    from_frame = checkvalve.fit_cd(frame)
    np.testing.assert_allclose(from_frame.coefficients, cd_fit.coefficients, rtol=1e-12, atol=0)
    np.testing.assert_allclose(from_frame.fit.covariance, cd_fit.fit.covariance, rtol=1e-12, atol=0)
    assert from_frame.data.source == "DataFrame" and len(from_frame.data) == len(cd_fit.data)


def test_fit_cd_maps_dataframe_columns_named_otherwise(cd_fit):
    frame = pd.read_csv(CD_CSV, comment="#").rename(columns={"flow_rate [L/min]": "Volumenstrom (L/min)"})
    mapped = checkvalve.fit_cd(frame, columns={"flow_rate": "Volumenstrom"})
    np.testing.assert_allclose(mapped.coefficients, cd_fit.coefficients, rtol=1e-12, atol=0)


@pytest.mark.parametrize(
    ("columns", "message"),
    [
        ({"opening": [1.0], "flow_rate [L/min]": [2.0], "pressure_drop [kPa]": [3.0]}, "column 'opening' has no unit"),
        ({"opening [mm]": [1.0], "pressure_drop [kPa]": [3.0]}, "missing column(s) flow_rate"),
        (
            {"opening [mm]": [1.0], "flow_rate [kPa]": [2.0], "pressure_drop [kPa]": [3.0]},
            "column 'flow_rate' is in 'kPa', which is not convertible",
        ),
        ({"opening [mm]": [1.0], "flow_rate [L/min]": [2.0], "pressure_drop [blorp]": [3.0]}, "unknown unit"),
    ],
)
def test_bad_dataframe_columns_give_the_errors_of_a_file(tmp_path, columns, message):
    frame = pd.DataFrame(columns)
    path = tmp_path / "bench.csv"
    frame.to_csv(path, index=False)
    with pytest.raises(DatasetError) as from_file:
        checkvalve.fit_cd(path)
    with pytest.raises(DatasetError) as from_frame:
        checkvalve.fit_cd(frame)
    assert str(from_file.value) == f"{path}: {str(from_frame.value).removeprefix('DataFrame: ')}"
    assert str(from_frame.value).startswith("DataFrame: ") and message in str(from_frame.value)
    assert "\n" not in str(from_frame.value)


def test_bad_dataframe_cells_name_the_row_and_the_column():
    frame = pd.DataFrame({"opening [mm]": [1.0, 1.0], "flow_rate [L/min]": [2.0, 3.0], "pressure_drop [kPa]": [3, "x"]})
    with pytest.raises(DatasetError, match=r"^DataFrame: row 1, column 'pressure_drop': 'x' is not a number$"):
        checkvalve.fit_cd(frame)
    frame.loc[1, "pressure_drop [kPa]"] = -3.0
    with pytest.raises(DatasetError, match=r"row 1, column 'pressure_drop': -3 must be positive"):
        checkvalve.fit_cd(frame)


def test_fit_cd_writes_only_from_a_file(tmp_path, cd_fit):
    with pytest.raises(ParameterError, match="out needs the table as a file"):
        checkvalve.fit_cd(pd.read_csv(CD_CSV, comment="#"), out=tmp_path)
    written = checkvalve.fit_cd(CD_CSV, out=tmp_path)
    np.testing.assert_array_equal(written.coefficients, cd_fit.coefficients)
    assert (tmp_path / "cd_fit.json").is_file() and (tmp_path / "cd_overlay.toml").is_file()


def test_cd_fit_shows_its_coefficients_and_plots(cd_fit):
    page = cd_fit._repr_html_()
    assert page.startswith("<div><table>") and "<th>std. error</th>" in page
    for value, stderr in zip(cd_fit.coefficients, cd_fit.fit.stderr, strict=True):
        assert f"<td>{value:.6g}</td><td>{stderr:.6g}</td>" in page
    assert f"<td>{cd_fit.reynolds_range[1]:.6g}</td>" in page
    assert _is_figure(cd_fit.plot()) and _is_figure(cd_fit.plot("residuals"))
    with pytest.raises(ParameterError, match="kind must be one of 'fit', 'residuals', not 'x'"):
        cd_fit.plot("x")


def test_simulate_is_the_simulator_s_steady_state(baseline):
    result = checkvalve.simulate("baseline")
    assert result.to_dict()["delivery_cc_per_rev"] == baseline.to_dict()["delivery_cc_per_rev"]
    assert f"{result.to_dict()['delivery_cc_per_rev']:10.4f}" in result._repr_html_()
    fig = result.plot()
    assert _is_figure(fig) and len(fig.axes) == 2
    with pytest.raises(ParameterError, match="sets apply to loaded parameters"):
        checkvalve.simulate("baseline", checkvalve.load_parameters(), sets=["pump.crank_radius=5 mm"])


def test_traces_as_a_dataframe_a_table_and_a_figure():
    traces = checkvalve.read_traces(TRACE)
    frame = traces.to_dataframe()
    assert frame.index.name == "time [s]" and "cylinder_pressure [Pa]" in frame.columns
    np.testing.assert_array_equal(frame.index.to_numpy(), traces.time)
    np.testing.assert_array_equal(frame["cylinder_pressure [Pa]"].to_numpy(), traces.channels["cylinder_pressure"])
    assert "time" not in frame.columns and len(frame.columns) == len(traces.channels) - 1
    page = traces._repr_html_()
    low = float(np.min(traces.channels["cylinder_pressure"]))
    assert f"{len(traces)} samples" in page and f"<td>cylinder_pressure</td><td>{low:.6g}</td>" in page
    fig = traces.plot()
    assert _is_figure(fig) and fig.axes[0].get_ylabel() == "pressure [MPa]"


def test_fit_contact_on_one_trace_file(contact_fit):
    assert contact_fit.valve == "delivery" and [p.name for p in contact_fit.parameters] == ["k_seat", "c_seat"]
    page = contact_fit._repr_html_()
    for p in contact_fit.parameters:
        assert f"<td>{p.name}</td><td>{p.value:.6g}</td>" in page and p.unit in page
    assert _is_figure(contact_fit.plot()) and _is_figure(contact_fit.plot("residuals"))


def test_fit_contact_takes_traces_read_and_checks_the_lts_manifold(contact_fit):
    again = checkvalve.fit_contact(
        [checkvalve.read_traces(TRACE)], "delivery", free=("k_seat", "c_seat"), lts=LTS_GEOMETRY, profiles=False
    )
    assert [p.value for p in again.parameters] == pytest.approx([p.value for p in contact_fit.parameters], rel=1e-9)
    with pytest.raises(ParameterError, match="out needs the traces as files"):
        checkvalve.fit_contact(checkvalve.read_traces(TRACE), "delivery", out="unused")


def test_import_recording(tmp_path):
    rig = REPO / "datasets" / "rig"
    summary = checkvalve.import_recording(rig / "rig_run.tdms", rig / "rig_map_tdms.toml", tmp_path / "trace.h5")
    assert (tmp_path / "trace.h5").is_file() and summary.summary()


def test_propagate_from_a_result_folder(tmp_path):
    checkvalve.fit_cd(CD_CSV, out=tmp_path / "cd")
    result = checkvalve.propagate([tmp_path / "cd"], samples=2, workers=1, out=tmp_path / "pump")
    assert (tmp_path / "pump" / "pump.json").is_file() and result is not None
    with pytest.raises(ParameterError, match="not a calibration result"):
        checkvalve.propagate([tmp_path], samples=2)


def test_run_report_on_a_one_recipe_folder(tmp_path):
    recipes = tmp_path / "recipes"
    recipes.mkdir()
    (recipes / "cd.toml").write_text(
        f'[recipe]\nkind = "cd"\n\n[inputs]\ndata = "{CD_CSV.as_posix()}"\nallow_outside = true\n'
    )
    index = checkvalve.run_report(recipes, tmp_path / "out")
    assert index == tmp_path / "out" / "index.html" and index.is_file()
    assert (tmp_path / "out" / "cd" / "cd_fit.json").is_file()
