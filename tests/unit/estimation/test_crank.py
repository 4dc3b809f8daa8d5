import math

import numpy as np
import pytest

from checkvalve.errors import DatasetError
from checkvalve.estimation.crank import fit_crank
from checkvalve.physics.kinematics import piston_displacement


def test_speed_and_phase_from_a_noisy_lvdt_record(pset):
    r, l = pset.pump.crank_radius, pset.pump.rod_length
    rng = np.random.default_rng(2)
    t = np.arange(3000) * 1e-4
    omega, phase = 640.0 * 2 * math.pi / 60, 2.1
    s = 0.4e-3 + piston_displacement(omega * t + phase, r, l) + rng.normal(0, 1e-6, t.size)
    fit = fit_crank(t, s, r, l, 600.0, "synthetic")  # the hint is 7 % off
    assert fit.rpm == pytest.approx(640.0, rel=1e-5)
    assert fit.phase == pytest.approx(phase, abs=1e-4)
    assert fit.residual_rms == pytest.approx(1e-6, rel=0.1)
    tdc = fit.tdc_times(t[0], t[-1])
    assert np.allclose(np.mod(fit.angle(tdc), 2 * math.pi) % (2 * math.pi - 1e-9), 0, atol=1e-9)


def test_not_a_stroke(pset):
    t = np.arange(100) * 1e-4
    with pytest.raises(DatasetError, match="not a piston stroke"):
        fit_crank(t, np.full(t.size, 1e-3), pset.pump.crank_radius, pset.pump.rod_length, 600.0, "f.h5")
