"""``calibrate refractive`` and ``calibrate lts`` end to end."""

import json

import numpy as np
import pytest

from checkvalve.estimation.optics import load_lts_geometry, lts_voltages
from checkvalve.io import Traces, read_traces, write_traces

from ..conftest import REPO
from ._cli import run

REFRACTIVE = REPO / "datasets" / "refractive_index.toml"
GEOMETRY = REPO / "datasets" / "lts_geometry.toml"


def test_refractive_then_lts_with_the_measured_indices(capsys, tmp_path):
    code, out, err = run(capsys, "refractive", REFRACTIVE, "--out", tmp_path / "ri", "--trials", "20000")
    assert code == 0, err
    assert "hydraulic_oil" in out and "Table 3" in out
    d = json.loads((tmp_path / "ri" / "refractive.json").read_text())["materials"]["water"]
    for key in ("n", "u_eq31", "u_gum", "monte_carlo", "budget"):
        assert key in d
    assert {"std", "ci95"} <= set(d["monte_carlo"])
    code, out, err = run(
        capsys,
        "lts",
        GEOMETRY,
        "--indices",
        tmp_path / "ri" / "refractive.json",
        "--out",
        tmp_path / "lts",
        "--seed",
        "3",
    )
    assert code == 0, err
    lts = json.loads((tmp_path / "lts" / "lts.json").read_text())["manifolds"]
    for key in (
        "scale_factor_mm_per_v",
        "u_eq31_percent",
        "u_gum_percent",
        "monte_carlo",
        "linearity_um",
        "oil_gap_mm",
    ):
        assert key in lts["inlet"]
    assert lts["inlet"]["scale_factor_mm_per_v"] == pytest.approx(3.751, rel=5e-4)
    assert sorted(p.name for p in (tmp_path / "lts").iterdir()) == [
        ".checkvalve.json",
        "lts.json",
        "lts_budget.png",
        "lts_calibration.png",
    ]


def test_convert_voltages_to_positions(capsys, tmp_path):
    manifolds, _ = load_lts_geometry(GEOMETRY)
    t = np.arange(2000) * 1e-4
    x = {"inlet": 0.6e-3 * (1 - np.cos(2 * np.pi * 10 * t)), "delivery": 0.5e-3 * (1 + np.sin(2 * np.pi * 10 * t))}
    channels = {
        "time": t,
        "piston_position": np.zeros_like(t),
        "cylinder_pressure": np.full_like(t, 2e6),
        "load_pressure": np.full_like(t, 2.7e6),
        "tank_pressure": np.full_like(t, 1e5),
    }
    for m in manifolds:
        channels[f"{m.name}_lts_voltage"] = lts_voltages(x[m.name], **m.nominal())
    src = tmp_path / "measured.h5"
    write_traces(src, Traces(channels=channels, pump_speed_rpm=600.0, source="measured"))
    code, _, err = run(capsys, "lts", GEOMETRY, "--convert", src, "--out", tmp_path / "lts", "--trials", "5000")
    assert code == 0, err
    conv = read_traces(tmp_path / "lts" / "measured_positions.h5")
    for name in ("inlet", "delivery"):
        np.testing.assert_allclose(conv.channels[f"{name}_position"], x[name], atol=1e-15)
        assert np.all(conv.channels[f"{name}_position_sigma"] >= 0)
    assert conv.source == "measured" and conv.parameters is None


def test_convert_without_voltages_is_an_input_error(capsys, tmp_path):
    t = np.arange(20) * 1e-4
    ch = {
        k: np.ones_like(t)
        for k in (
            "piston_position",
            "cylinder_pressure",
            "load_pressure",
            "tank_pressure",
            "inlet_position",
            "delivery_position",
        )
    }
    src = tmp_path / "sim.h5"
    write_traces(src, Traces(channels={"time": t, **ch}, pump_speed_rpm=600.0, source="simulated"))
    out = tmp_path / "o"
    code, _, err = run(capsys, "lts", GEOMETRY, "--convert", src, "--out", out)
    assert code == 2 and "no voltage channel to convert" in err and str(src) in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[sensor]\n", "missing key 'sensor.C1'"),
        (
            '[sensor]\nC1 = { value = 8.35, tolerance = 0.1, unit = "furlongz" }\n',
            "sensor.C1 has unknown unit 'furlongz'",
        ),
        ("not toml [", "not valid TOML"),
    ],
)
def test_bad_files_exit_2_and_write_nothing(capsys, tmp_path, text, message):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    for command in ("refractive", "lts"):
        code, _, err = run(capsys, command, bad, "--out", tmp_path / command)
        assert code == 2 and message in err and str(bad) in err and err.count("\n") == 1
        assert not (tmp_path / command).exists()
