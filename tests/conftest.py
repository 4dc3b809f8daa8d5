"""Shared fixtures: the packaged parameter set and the cyclic steady states of the paper's conditions.

The steady states are solved once per test session (about half a second each) and shared.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from checkvalve.parameters import load_condition, load_parameters
from checkvalve.simulation import PumpSimulator

#: the checkout
REPO = Path(__file__).resolve().parents[1]
#: the recipes shipped in calibration/
SHIPPED_RECIPES = {
    "refractive",
    "lts",
    "cd",
    "contact_inlet",
    "contact_delivery",
    "pump",
    "rig_import",
    "contact_rig",
    "design_cd",
    "design_contact_delivery",
    "design_contact_inlet",
}
#: the paper and reference data beside the checkout (tests may read it in place, never copy it)
SHARED = REPO.parent / "shared"

CONDITIONS = ("baseline", "high_pressure", "high_speed")


@pytest.fixture(scope="session")
def pset():
    return load_parameters()


@pytest.fixture(scope="session")
def simulator(pset):
    return PumpSimulator(pset)


@pytest.fixture(scope="session")
def steady_states(simulator):
    return {name: simulator.steady_state(load_condition(name)) for name in CONDITIONS}


@pytest.fixture(scope="session")
def baseline(steady_states):
    return steady_states["baseline"]
