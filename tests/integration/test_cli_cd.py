"""``calibrate cd`` end to end."""

import json

import pytest

import checkvalve.estimation.cd as cd_module
from checkvalve.estimation.least_squares import fit_curve

from ..conftest import REPO
from ._cli import run

SHIPPED = REPO / "datasets" / "cd_runs.csv"


def test_calibrate_cd_writes_the_results(capsys, tmp_path):
    out = tmp_path / "cd"
    code, text, err = run(capsys, "cd", SHIPPED, "--out", out)
    assert code == 0, err
    assert "Cd_inf" in text and "opening dependence" in text and "valid for Re" in text
    assert sorted(p.name for p in out.iterdir()) == [
        ".checkvalve.json",
        "cd_fit.json",
        "cd_fit.png",
        "cd_overlay.toml",
        "cd_residuals.png",
    ]
    d = json.loads((out / "cd_fit.json").read_text())
    assert set(d["parameters"]) == {"Cd_inf", "A", "B", "C"}
    assert {"value", "stderr", "ci95"} == set(d["parameters"]["B"])
    for key in ("covariance", "reynolds_range", "n_points", "residual_std", "opening_dependence_p_value", "success"):
        assert key in d
    assert d["n_points"] == 56 and d["success"] is True
    # the overlay reaches the model: the simulation now knows the validity range
    code, _, err = run(capsys, "simulate", "--params", out / "cd_overlay.toml")
    assert code == 0 and "above the range of the discharge-coefficient data" in err
    # an existing result is kept unless --force
    code, _, err = run(capsys, "cd", SHIPPED, "--out", out)
    assert code == 2 and "already exist" in err
    assert run(capsys, "cd", SHIPPED, "--out", out, "--force")[0] == 0


def test_json_output_and_robust_loss(capsys, tmp_path):
    code, text, _ = run(capsys, "cd", SHIPPED, "--out", tmp_path / "r", "--json", "--loss", "soft_l1")
    assert code == 0 and json.loads(text)["loss"] == "soft_l1"


@pytest.mark.parametrize(
    ("text", "extra", "message"),
    [
        (
            "opening [mm],Q [L/min],pressure_drop [kPa]\n1,2,3\n",
            [],
            "missing column(s) flow_rate (columns found: opening, Q, pressure_drop)",
        ),
        ("opening,flow_rate [L/min],pressure_drop [kPa]\n1,2,3\n", [], "column 'opening' has no unit"),
        (
            "opening [mm],flow_rate [L/min],pressure_drop [kPa]\n1,2,x\n",
            [],
            "line 2, column 'pressure_drop': 'x' is not a number",
        ),
        ("opening [mm],flow_rate [L/min],pressure_drop [kPa]\n1,0,3\n", [], "0 must be positive (use --drop-invalid"),
        ("", [], "the file is empty"),
        (
            "opening [mm],flow_rate [L/min],pressure_drop [kPa]\n" + "1,2,3\n" * 5,
            [],
            "5 points; fitting the 4 coefficients",
        ),
        (
            "opening [mm],flow_rate [L/min],pressure_drop [kPa]\n" + "1,2,3\n" * 8,
            [],
            "all points are at one Reynolds number",
        ),
        ("x [mm],Q [L/min],dP [kPa]\n1,2,3\n", ["--columns", "flow=Q"], "'flow' is not a column of this table"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(capsys, tmp_path, text, extra, message):
    csv = tmp_path / "bench.csv"
    csv.write_text(text)
    out = tmp_path / "out"
    code, _, err = run(capsys, "cd", csv, "--out", out, *extra)
    assert code == 2
    assert message in err and err.count("\n") == 1
    # the error names where it comes from: the file, or the option whose value is wrong
    assert str(csv) in err or err.startswith("calibrate: error: --columns: ")
    assert not out.exists()


def test_drop_invalid_skips_rows_with_a_warning(capsys, tmp_path):
    text = SHIPPED.read_text().replace("x0.25-03,0.25,", "x0.25-03,0.00,")
    csv = tmp_path / "bench.csv"
    csv.write_text(text)
    code, out, err = run(capsys, "cd", csv, "--out", tmp_path / "o", "--drop-invalid")
    assert code == 0 and "dropped" in err and "must be positive" in out


def test_a_fit_that_does_not_converge_exits_1(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(cd_module, "fit_curve", lambda *a, **k: fit_curve(*a, **{**k, "max_nfev": 1}))
    out = tmp_path / "o"
    code, text, err = run(capsys, "cd", SHIPPED, "--out", out, "--json")
    assert code == 1 and "calibrate: error: the Cd fit failed (" in err
    assert json.loads(text)["success"] is False
    assert not (out / "cd_overlay.toml").exists()  # no overlay from a failed fit


def test_a_fit_the_pump_model_cannot_use_is_a_failure_without_overlay(capsys, tmp_path):
    """A SYNTHETIC bench (design.cd.simulate_bench at the shipped bench's runs, true Eq. 28, seed 5013) whose fit
    describes its data but falls from Re = 0 below the bench's range: the parameter set would refuse its overlay
    (calibrate simulate --params failed on it), so the fit fails, names why and what to measure, writes none."""
    from checkvalve.design.cd import simulate_bench
    from checkvalve.estimation.cd import load_bench_data

    shipped = load_bench_data(SHIPPED)
    bench = simulate_bench(shipped.opening, shipped.flow_rate, 5013)
    csv = tmp_path / "bench.csv"
    rows = zip(bench.opening, bench.flow_rate, bench.pressure_drop, strict=True)
    csv.write_text(
        "opening [m],flow_rate [m^3/s],pressure_drop [Pa]\n"
        + "".join(f"{x:.17g},{q:.17g},{p:.17g}\n" for x, q, p in rows)
    )
    out = tmp_path / "o"
    code, _, err = run(capsys, "cd", csv, "--out", out)
    assert code == 1 and "the fitted Eq. 27 cannot be used by the pump model" in err
    assert "dCd/dsqrt(Re) = " in err and "<= 0 at Re = 0" in err and "--flow-min" in err
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "cd_fit.json",
        "cd_fit.png",
        "cd_residuals.png",
    ]
