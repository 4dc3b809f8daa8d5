"""``calibrate design cd`` and ``calibrate design contact`` end to end: files, a plan the bench can run, errors."""

import csv
import json

import numpy as np
import pytest

from checkvalve.cli import main
from checkvalve.design.cd import simulate_bench

from ..conftest import REPO
from ._cli import run

SHIPPED = REPO / "datasets" / "cd_runs.csv"
LPM = 60_000.0


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    out = tmp_path_factory.mktemp("design") / "cd"
    code = main(["design", "cd", str(SHIPPED), "--points", "30", "--out", str(out)])
    return code, out


def test_design_cd_writes_the_design_the_plan_and_the_figure(planned):
    code, out = planned
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == [".checkvalve.json", "cd_design.json", "design_cd.png", "plan.csv"]
    d = json.loads((out / "cd_design.json").read_text())
    assert d["criterion"] == "I" and d["n_runs"] == 30 and d["status"] == "optimal"
    assert sum(p["runs"] for p in d["plan"]) == 30
    # 30 planned runs beat the 56 of today's bench over the pump's range (the factor is what cd_design.json says)
    assert d["plan_prediction"]["cd_sd_mean"] < d["current_prediction"]["cd_sd_mean"]
    assert d["sd_factor"] == pytest.approx(d["current_prediction"]["cd_sd_mean"] / d["plan_prediction"]["cd_sd_mean"])


def test_the_plan_is_a_bench_table_calibrate_cd_reads(planned, capsys, tmp_path):
    """Run the plan on a SYNTHETIC bench (simulate_bench, seed 5, Eq. 28) and fit what it measured."""
    _, out = planned
    rows = [r for r in csv.reader(line for line in (out / "plan.csv").open() if not line.startswith("#"))]
    head, body = rows[0], rows[1:]
    assert head[:3] == ["run", "opening [mm]", "flow_rate [L/min]"] and len(body) == 30
    x = np.array([float(r[1]) for r in body]) * 1e-3
    q = np.array([float(r[2]) for r in body]) / LPM
    assert np.all(np.diff(x) >= 0)  # one disc setting at a time
    bench = simulate_bench(x, q, seed=5)
    table = tmp_path / "measured.csv"
    with table.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*head, "pressure_drop [kPa]"])
        for r, dp in zip(body, bench.pressure_drop, strict=True):
            w.writerow([*r, f"{dp / 1e3:.4f}"])
    code, text, err = run(capsys, "cd", table, "--out", tmp_path / "fit")
    assert code == 0, err
    fit = json.loads((tmp_path / "fit" / "cd_fit.json").read_text())
    assert fit["n_points"] == 30 and fit["success"] is True


def test_design_cd_from_a_fit_file(planned, capsys, tmp_path):
    assert run(capsys, "cd", SHIPPED, "--out", tmp_path / "fit")[0] == 0
    code, text, err = run(
        capsys, "design", "cd", SHIPPED, "--fit", tmp_path / "fit" / "cd_fit.json", "--criterion", "D",
        "--out", tmp_path / "d",
    )  # fmt: skip
    assert code == 0, err
    assert "D-optimal" in text and "cd_fit.json" in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "give the current bench table"),
        ([SHIPPED, "--re-range", "5:1"], "--re-range"),
        ([SHIPPED, "--re-range", "a:b"], "--re-range"),
        ([SHIPPED, "--openings", "0.2:1.0"], "--openings"),
        ([SHIPPED, "--points", "3"], "--points"),
        ([SHIPPED, "--flow-max", "0.01"], "--flow-max"),
        ([SHIPPED, "--fit", REPO / "datasets" / "refractive_index.toml"], "not a Cd fit"),
        ([SHIPPED, "--fit", REPO / "no_such_fit.json"], "no such Cd fit"),
        ([SHIPPED, "--set", "condition.speed=600 rpm"], "parameter keys only"),
    ],
)
def test_design_cd_bad_input_is_one_line_exit_2_and_writes_nothing(argv, message, capsys, tmp_path):
    code, _, err = run(capsys, "design", "cd", *argv, "--out", tmp_path / "d")
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "d").exists()


def test_design_cd_keeps_an_existing_result_unless_forced(planned, capsys):
    _, out = planned
    before = (out / "cd_design.json").read_bytes()
    code, _, err = run(capsys, "design", "cd", SHIPPED, "--points", "30", "--out", out)
    assert code == 2 and "already exist" in err
    assert (out / "cd_design.json").read_bytes() == before


def test_design_contact_answers_seat_and_stop(capsys, tmp_path):
    grid = tmp_path / "grid.toml"
    grid.write_text('speed = ["900 rpm"]\nload_pressure_mean = ["4.655 MPa"]\n')
    out = tmp_path / "d"
    code, text, err = run(
        capsys, "design", "contact", "--valve", "delivery", "--candidates", grid, "--revolutions", "4",
        "--out", out,
    )  # fmt: skip
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == [".checkvalve.json", "contact_design.json", "design_contact.png"]
    d = json.loads((out / "contact_design.json").read_text())
    assert d["plan"] == {"900 rpm, 4.655 MPa": 4}
    answers = {name: c["answer"] for name, c in d["contacts"].items()}
    assert answers == {"seat": "plan", "stop": "none"}
    assert "none in range" in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--valve", "delivery", "--revolutions", "0"], "revolutions"),
        (["--valve", "delivery", "--free", "k_seat,k_sat"], "k_sat"),
        (["--valve", "delivery", "--free", "k_seat,c_seat", "--target", "k_stop"], "k_stop"),
        (["--valve", "delivery", "--fit", REPO / "no_such_fit.json"], "no such contact fit"),
        (["--valve", "delivery", "--candidates", REPO / "datasets" / "refractive_index.toml"], "unknown key"),
    ],
)
def test_design_contact_bad_input_is_one_line_exit_2(argv, message, capsys, tmp_path):
    code, _, err = run(capsys, "design", "contact", *argv, "--out", tmp_path / "d")
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "d").exists()
