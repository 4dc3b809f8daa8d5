"""``calibrate contact`` end to end on a small synthetic file."""

import json
import re

import numpy as np
import pytest

from checkvalve.estimation.contact.transcription import Problem
from checkvalve.io import Traces, read_traces, write_traces

from ..unit.estimation.test_contact import synthetic
from ._cli import run


@pytest.fixture(scope="module")
def trace_file(simulator, tmp_path_factory):
    path = tmp_path_factory.mktemp("traces") / "rig.h5"
    write_traces(path, synthetic(simulator, revolutions=1, noise_x=3e-6, noise_p=3e3, seed=9))
    return path


def test_contact_writes_results_and_an_overlay(capsys, tmp_path, trace_file):
    out = tmp_path / "c"
    code, text, err = run(capsys, "contact", trace_file, "--valve", "delivery", "--free", "k_seat,c_seat", "--out", out)
    assert code == 0, err
    assert "rpm" in text
    assert re.search(r"^  k_seat .*\]  identifiable  \[N/m\]$", text, re.MULTILINE), text  # the verdict column
    assert "profile k_seat" in err  # progress while the profiles run
    # one seat window in one revolution: the seating repeatability is assumed, and the table says so
    assert "seating repeatability, seat (1 seating(s)): 2 um, assumed: one seating cannot show its scatter" in text
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        ".checkvalve.json",
        "contact_fit.json",
        "contact_overlay.toml",
        "contact_positions.png",
        "contact_profiles.png",
        "contact_residuals.png",
    ]
    d = json.loads((out / "contact_fit.json").read_text())
    for key in ("correlation", "rms_residual_um", "success", "n_samples", "wall_time_s"):
        assert key in d
    assert {"value", "stderr", "ci95_profile", "identifiability"} <= set(d["parameters"]["k_seat"])
    code, _, err = run(capsys, "simulate", "--params", out / "contact_overlay.toml")
    assert code == 0, err
    code, _, err = run(capsys, "contact", trace_file, "--valve", "delivery", "--out", out, "--no-profiles")
    assert code == 2 and "already exist" in err


def rewrite(path, src, **changes):
    t = read_traces(src)
    ch = {k: v.copy() for k, v in t.channels.items()}
    for k, v in changes.items():
        if v is None:
            ch.pop(k)
        else:
            ch[k] = v(ch[k])
    write_traces(path, Traces(channels=ch, pump_speed_rpm=t.pump_speed_rpm, source="measured"))
    return path


def test_bad_input(capsys, tmp_path, trace_file):
    out = tmp_path / "never"
    closed = rewrite(tmp_path / "closed.h5", trace_file, delivery_position=lambda x: np.minimum(x, 0.0))
    cases = [
        (["--free", "k_seat,k_sea"], trace_file, "unknown free parameter(s) k_sea; valid: k_seat"),
        ([], closed, "the delivery valve never opens in the data"),
        ([], tmp_path / "missing.h5", "no such file"),
        (["--revolutions", "0-x"], trace_file, "expected indices like 0,1 or 0-2"),
        (["--seating-sigma", "-1"], trace_file, "--seating-sigma must be zero or positive [um], not -1.0"),
    ]
    for extra, path, message in cases:
        code, _, err = run(capsys, "contact", path, "--valve", "delivery", "--out", out, *extra)
        assert code == 2, err
        assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_an_ipopt_failure_exits_1_and_writes_nothing(capsys, tmp_path, trace_file, monkeypatch):
    real = Problem.solve

    def failing(*args, **kwargs):
        sol, w, _, it = real(*args, **kwargs)
        return sol, w, "Restoration_Failed", it

    monkeypatch.setattr(Problem, "solve", failing)
    out = tmp_path / "f"
    code, _, err = run(capsys, "contact", trace_file, "--valve", "delivery", "--out", out, "--no-profiles")
    assert code == 1 and "IPOPT did not solve the contact fit: Restoration_Failed" in err
    assert not out.exists()
