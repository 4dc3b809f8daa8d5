"""The shipped rig recording (SYNTHETIC, datasets/generate_rig_recording.py) from its raw files to the seat.

The truth is the generator's (datasets/rig/truth.toml): hidden delivery seat values, a 120 us LTS lag,
dropouts at the ADC rail, EMI spikes, a DAQ gap and an open disc's wobble.
"""

import filecmp
import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from checkvalve.cli import main
from checkvalve.io import read_traces
from tests.conftest import REPO

RIG = REPO / "datasets" / "rig"
TRUTH = tomllib.loads((RIG / "truth.toml").read_text())
LTS = str(REPO / "datasets" / "lts_geometry.toml")


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    root = tmp_path_factory.mktemp("rig")
    out = {}
    for fmt in ("tdms", "csv"):
        path = root / f"{fmt}.h5"
        assert (
            main(["import", str(RIG / f"rig_run.{fmt}"), "--map", str(RIG / f"rig_map_{fmt}.toml"), "--out", str(path)])
            == 0
        )
        out[fmt] = path
    nodelay = root / "nodelay.toml"
    nodelay.write_text("".join(line for line in (RIG / "rig_map_tdms.toml").open() if not line.startswith("delay")))
    out["nodelay"] = root / "nodelay.h5"
    assert main(["import", str(RIG / "rig_run.tdms"), "--map", str(nodelay), "--out", str(out["nodelay"])]) == 0
    return root, out


def test_tdms_and_csv_give_the_same_trace_to_the_csvs_printed_digits(imported):
    _, out = imported
    a, b = read_traces(out["tdms"]), read_traces(out["csv"])
    assert a.pump_speed_rpm == 612.0  # from the TDMS map
    assert b.pump_speed_rpm == pytest.approx(612.0, rel=1e-3)  # the CSV map leaves it to the piston's estimate
    # the CSV prints volts with 6 decimals (half a unit: 5e-7 V), times each channel's gain, in SI
    half = 5e-7 * 1.01  # 1 %: the floating-point error of gain * raw + offset
    tol = {"time": 1e-9, "piston_position": 1.25e-3 * half, "inlet_lts_voltage": half, "delivery_lts_voltage": half}
    pressure = 10.0 * 1e5 * half  # 10 bar/V
    for name, x in a.channels.items():
        y = b.channels[name]
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        ok = ~np.isnan(x)
        np.testing.assert_allclose(y[ok], x[ok], rtol=0, atol=tol.get(name, pressure), err_msg=name)


def fit(root, trace, name, *extra):
    out = root / name
    code = main(
        [
            "contact",
            str(trace),
            "--valve",
            "delivery",
            "--lts",
            LTS,
            "--free",
            "k_seat,c_seat",
            "--out",
            str(out),
            *extra,
        ]
    )
    assert code == 0
    return json.loads((out / "contact_fit.json").read_text())


def test_the_delivery_seat_is_recovered_within_its_95_percent_intervals(imported):
    root, out = imported
    d = fit(root, out["tdms"], "fit", "--mask-invalid")
    for name in ("k_seat", "c_seat"):
        p, true = d["parameters"][name], TRUTH["seats"]["delivery"][name]["value"]
        lo, hi = p["ci95_profile"]
        assert p["identifiability"] == "identifiable" and lo < true < hi, (name, p["value"], lo, hi, true)
        assert abs(p["value"] - true) < 1.96 * p["stderr"], name
    rejected = {(r["channel"], r["reason"]): r for r in d["experiments"][0]["rejected_samples"]}
    found = [i for a, b in rejected["cylinder_pressure", "outlier"]["runs"] for i in range(a, b + 1)]
    assert found == TRUTH["artefacts"]["emi"]["samples"]  # the ten EMI spikes, nothing else
    assert not any(reason == "outlier" and ch != "cylinder_pressure" for ch, reason in rejected)


def test_without_the_lts_delay_the_seat_damping_is_biased(imported):
    root, out = imported
    d = fit(root, out["nodelay"], "nodelay", "--mask-invalid", "--no-profiles")
    c = d["parameters"]["c_seat"]
    true = TRUTH["seats"]["delivery"]["c_seat"]["value"]
    assert (c["value"] - true) / c["stderr"] > 10  # a 120 us lag against c/k ~ 0.3 ms: a confident, wrong damping


def test_without_mask_invalid_the_gaps_are_an_error_that_names_the_flag(imported, capsys):
    root, out = imported
    code = main(["contact", str(out["tdms"]), "--valve", "delivery", "--lts", LTS, "--out", str(root / "x")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "invalid (NaN) sample at index 5200" in err and "--mask-invalid" in err
    assert not (root / "x").exists()


def test_the_generator_reproduces_the_shipped_files(tmp_path):
    subprocess.run(
        [sys.executable, str(REPO / "datasets" / "generate_rig_recording.py"), "--out-dir", str(tmp_path)], check=True
    )
    for name in ("rig_run.tdms", "rig_run.csv", "flow_bench.xlsx", "truth.toml"):
        assert filecmp.cmp(tmp_path / name, RIG / name, shallow=False), name
