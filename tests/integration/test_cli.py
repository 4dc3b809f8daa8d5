"""The ``calibrate`` command line end to end, through ``main([...])``."""

import json

import numpy as np
import pytest

from checkvalve.io import read_traces

from ..conftest import REPO
from ._cli import run


def test_simulate_json_has_the_documented_keys(capsys):
    code, out, err = run(capsys, "simulate", "--condition", "baseline", "--json")
    assert code == 0, err
    d = json.loads(out)
    for key in (
        "delivery_cc_per_rev",
        "intake_cc_per_rev",
        "volumetric_efficiency",
        "vo_area_m2",
        "converged",
        "wall_time_s",
    ):
        assert key in d
    assert set(d["backflow_cc_per_rev"]) == {"inlet", "delivery"}
    assert {"opens", "closes"} <= set(d["valve_timing_deg"]["delivery"])
    assert set(d["max_reynolds"]) == {"inlet", "delivery"}
    assert set(d["load_pressure_mpa"]) == {"min", "mean", "max"}
    assert set(d["force_budget_n"]["inlet"]) == {
        "pressure",
        "spring",
        "contact",
        "stiction",
        "steady_flow",
        "transient_flow",
    }
    assert d["converged"] and d["load_pressure_mpa"]["mean"] == pytest.approx(2.775, abs=1e-6)


def test_simulate_prints_the_table6_comparison(capsys):
    code, out, _ = run(capsys, "simulate")
    assert code == 0
    assert "delivery [cc/rev]" in out and "1.7220" in out and "force budget" in out


def test_simulate_writes_traces_at_10_khz(capsys, tmp_path):
    path = tmp_path / "t.h5"
    code, _, err = run(capsys, "simulate", "--out", str(path), "--revolutions", "2")
    assert code == 0, err
    tr = read_traces(path)
    assert tr.source == "simulated" and tr.pump_speed_rpm == pytest.approx(593.5)
    assert np.diff(tr.time) == pytest.approx(1e-4)
    assert tr.time[-1] == pytest.approx(2 * 60 / 593.5, abs=1e-4)
    assert "[valve.delivery]" in tr.parameters
    # periodic: the second revolution repeats the first
    n = int(round(60 / 593.5 / 1e-4))
    P = tr.channels["load_pressure"]
    assert abs(P[n] - P[0]) < 10.0
    # written again only with --force
    code, _, err = run(capsys, "simulate", "--out", str(path))
    assert code == 2 and "already exist" in err
    assert run(capsys, "simulate", "--out", str(path), "--force")[0] == 0


def test_simulate_from_rest(capsys, tmp_path):
    path = tmp_path / "rest.h5"
    code, _, err = run(capsys, "simulate", "--out", str(path), "--from-rest", "--revolutions", "2")
    assert code == 0, err
    tr = read_traces(path)
    assert tr.channels["load_pressure"][0] == pytest.approx(101325.0)
    assert tr.channels["load_pressure"][-1] > 1e6  # the load line fills before the accumulator charge pressure


@pytest.mark.parametrize(
    ("argv", "code", "message"),
    [
        (
            ["simulate", "--condition", "basline"],
            2,
            "unknown condition 'basline' (did you mean 'baseline'?); valid conditions: "
            "baseline, high_pressure, high_speed",
        ),
        (["simulate", "--set", "valve.delivery.k_sea=2e6"], 2, "did you mean 'valve.delivery.k_seat'"),
        (
            ["simulate", "--set", "fluid.air_fraction=1.5"],
            2,
            "fluid.air_fraction = 1.5 is outside the allowed range 0 <= value < 1",
        ),
        (
            ["simulate", "--set", "solver.reltol=-1"],
            2,
            "solver.reltol = -1 is outside the allowed range 1e-14 <= value",
        ),
        (["simulate", "--set", "solver.reltol=1e400"], 2, "solver.reltol = 1e400 is outside the allowed range"),
        (["simulate", "--set", "solver.abstol=nan"], 2, "solver.abstol = nan is outside the allowed range"),
        (["simulate", "--set", "solver.max_num_steps=2500.5"], 2, "solver.max_num_steps counts, so it must be a whole"),
        (["simulate", "--set", "solver.rtol=1e-9"], 2, "unknown solver setting 'rtol'"),
        (["simulate", "--revolutions", "0"], 2, "--revolutions must be between 1 and"),
        (["simulate", "--params", "missing.toml"], 2, "missing.toml: no such parameter file"),
        (["simulate", "--set", "solver.max_num_steps=2000"], 1, "at crank angle"),
    ],
)
def test_errors_are_one_line_with_exit_codes(capsys, tmp_path, argv, code, message):
    out_file = tmp_path / "never.h5"
    got, out, err = run(capsys, *argv, "--out", str(out_file))
    assert got == code
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out_file.exists() and list(tmp_path.iterdir()) == []  # no partial output


def test_unknown_key_in_an_overlay_file(capsys, tmp_path):
    f = tmp_path / "o.toml"
    f.write_text("[valve.inlet]\nk_seet = 1e9\n")
    code, _, err = run(capsys, "simulate", "--params", str(f))
    assert code == 2 and f"{f}: unknown key 'valve.inlet.k_seet'; did you mean 'valve.inlet.k_seat'" in err


def test_params_and_conditions_commands(capsys):
    code, out, _ = run(capsys, "params", "--set", "valve.delivery.k_seat=2e6")
    assert code == 0 and 'k_seat = { value = 2000000.0, unit = "N/m", source = "--set" }' in out
    code, out, _ = run(capsys, "conditions")
    assert code == 0 and "high_speed" in out and "743.5 rpm" in out


def test_usage_errors_exit_2(capsys):
    code, _, err = run(capsys, "simulate", "--revolutions", "many")
    assert code == 2 and "invalid int value" in err


def test_report_records_the_argv_main_was_given(capsys, tmp_path, monkeypatch):
    recipes = tmp_path / "calibration"
    recipes.mkdir()
    text = (REPO / "calibration" / "refractive.toml").read_text()
    text = text.replace('"../datasets/', f'"{REPO}/datasets/').replace("[inputs]", "[inputs]\nallow_outside = true")
    (recipes / "refractive.toml").write_text(text)
    argv = ["report", "--recipes", str(recipes), "--out", str(tmp_path / "reports")]
    monkeypatch.setattr("sys.argv", ["calibrate", "something", "else"])  # not what the report ran with
    code, _, err = run(capsys, *argv)
    assert code == 0, err
    results = json.loads((tmp_path / "reports" / "results.json").read_text())
    assert results["command"] == " ".join(["calibrate", *argv])
