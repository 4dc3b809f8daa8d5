"""Spike detection and noise levels against signals whose spikes are known."""

import numpy as np
import pytest

from checkvalve.estimation.screening import isolated_spikes, noise_std

N = 4000
T = np.arange(N) * 1e-4  # 10 kHz


def smooth(seed=0, noise=1.0):
    rng = np.random.default_rng(seed)
    return 300.0 * np.sin(2 * np.pi * 10 * T) + rng.normal(0, noise, N)


def test_noise_std_is_the_white_noise_level_and_ignores_invalid_samples():
    y = smooth(noise=2.0)
    assert noise_std(y) == pytest.approx(2.0, rel=0.05)  # 4000 samples: ~2 % sampling error
    y[100:150] = np.nan
    assert noise_std(y) == pytest.approx(2.0, rel=0.05)


def test_injected_spikes_are_found_exactly():
    y = smooth()
    where = np.array([250, 777, 1900, 3333])
    y[where] += np.array([60.0, -45.0, 80.0, -30.0])  # 30-80 noise sd
    found = isolated_spikes({"p": (y, 0.1)})["p"]
    assert np.array_equal(np.nonzero(found)[0], where)


def test_no_spike_in_clean_noise():
    assert not isolated_spikes({"p": (smooth(seed=3), 0.1)})["p"].any()


def test_a_corner_ringing_and_an_oscillation_are_not_spikes():
    y = np.zeros(N)
    y[2000:] = 50.0 * np.arange(N - 2000)  # a corner: the slope changes at once (a valve opening)
    y[1000:1010] += 400.0 * (-1.0) ** np.arange(10)  # ringing at the Nyquist frequency
    y += 100.0 * np.sin(2 * np.pi * 800 * T)  # a wobbling disc: 800 Hz at 10 kHz
    assert not isolated_spikes({"p": (y, 1.0)})["p"].any()


def test_a_spike_that_another_channel_sees_too_is_an_event_not_a_sensor_glitch():
    p, x = smooth(seed=1), smooth(seed=2)
    p[1200] += 80.0
    x[1201] += 60.0  # the disc moves in the next sample: the pressure pulse is hydraulic
    p[3000] += 80.0  # this one the pressure line has alone
    found = isolated_spikes({"p": (p, 0.1), "x": (x, 0.1)})
    assert np.nonzero(found["p"])[0].tolist() == [3000]


def test_invalid_samples_are_never_spikes_and_do_not_hide_others():
    y = smooth()
    y[500:540] = np.nan
    y[541] += 70.0  # right after the gap: its left neighbour is unknown, so it cannot be told
    y[2000] += 70.0
    found = isolated_spikes({"p": (y, 0.1)})["p"]
    assert np.nonzero(found)[0].tolist() == [2000]
