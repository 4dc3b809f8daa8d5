"""Pump speed from the piston position (LVDT), for traces that do not state it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from checkvalve.io.rig.speed import estimate_pump_speed
from checkvalve.physics.kinematics import piston_displacement

FS = 10_000.0  # Hz


def lvdt(rpm, seconds=0.4, phase=1.0, zero=-2e-3, sign=1.0, noise=0.0, seed=0):
    """Piston position [m] read by an LVDT whose zero is ``zero`` off top dead centre."""
    t = np.arange(int(seconds * FS)) / FS
    s = sign * piston_displacement(rpm * 2 * math.pi / 60 * t + phase, 8e-3, 40e-3) + zero
    return t, s + noise * np.random.default_rng(seed).standard_normal(t.size)


@pytest.mark.parametrize("rpm", [350.0, 593.5, 1200.0])
def test_speed_of_clean_record(rpm):
    t, s = lvdt(rpm)
    assert estimate_pump_speed(t, s) == pytest.approx(rpm, rel=5e-4)


def test_offset_inverted_and_noisy_lvdt():
    t, s = lvdt(610.0, zero=5e-3, sign=-1.0, noise=0.1e-3)  # noise: 0.6 % of the stroke
    assert estimate_pump_speed(t, s) == pytest.approx(610.0, rel=2e-3)


def test_nan_gaps_do_not_bias_the_period():
    t, s = lvdt(600.0, seconds=0.5)
    s[1900:2200] = np.nan  # swallows the rising crossing at 0.2075 s: the intervals are 0.1, 0.2, 0.1 s
    s[3500:3510] = np.nan
    assert estimate_pump_speed(t, s) == pytest.approx(600.0, rel=5e-4)


def test_less_than_one_revolution():
    t, s = lvdt(600.0, seconds=0.08)
    with pytest.raises(ValueError, match="less than one full crank revolution"):
        estimate_pump_speed(t, s)


def test_flat_or_empty_position():
    t = np.arange(100) / FS
    with pytest.raises(ValueError, match="does not move"):
        estimate_pump_speed(t, np.full(100, 3e-3))
    with pytest.raises(ValueError, match="no valid samples"):
        estimate_pump_speed(t, np.full(100, np.nan))
