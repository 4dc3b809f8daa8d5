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


#: what the tests read in place and must never change (a test once replaced a shipped trace file through
#: an HDF5 external link): every file under these folders, by content
_SHIPPED = ("datasets", "calibration", "src/checkvalve/parameters/data")
_DIGESTS = pytest.StashKey[dict]()


def _shipped_digests() -> dict[str, str]:
    import hashlib

    return {
        str(p.relative_to(REPO)): hashlib.sha256(p.read_bytes()).hexdigest()
        for folder in _SHIPPED
        for p in sorted((REPO / folder).rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts
    }


def pytest_sessionstart(session):
    session.config.stash[_DIGESTS] = _shipped_digests()


def pytest_sessionfinish(session, exitstatus):
    before = session.config.stash.get(_DIGESTS, None)
    if before is None:
        return
    after = _shipped_digests()
    changed = sorted(n for n in before.keys() | after.keys() if before.get(n) != after.get(n))
    if changed:
        session.config.get_terminal_writer().line()
        session.config.get_terminal_writer().line(
            f"the test run changed shipped files (restore them with git checkout): {', '.join(changed)}", red=True
        )
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


#: the copied recipes read the shipped datasets from the checkout, outside their project
_OUTSIDE = "[inputs]\nallow_outside = true"


def reduced_recipes(folder: Path) -> Path:
    """The shipped recipes copied into ``folder``, reduced: one trace file per contact fit, no profiles, 6 Monte
    Carlo samples, one condition, one rig condition for the design stages."""
    folder.mkdir(parents=True)
    for p in (REPO / "calibration").glob("*.toml"):
        text = p.read_text().replace('"../datasets/', f'"{REPO}/datasets/').replace("[inputs]", _OUTSIDE)
        text = text.replace(
            f'traces = ["{REPO}/datasets/lts_baseline.h5", "{REPO}/datasets/lts_high_pressure.h5", '
            f'"{REPO}/datasets/lts_high_speed.h5"]',
            f'traces = ["{REPO}/datasets/lts_baseline.h5"]',
        )
        text = text.replace("profiles = true", "profiles = false")
        text = text.replace('conditions = ["baseline", "high_pressure", "high_speed"]', 'conditions = ["baseline"]')
        text = text.replace("samples = 100", "samples = 6")
        grid = folder.parent / "grid.toml"  # one rig condition for the design stages
        text = text.replace('# candidates = "../datasets/conditions_grid.toml"', f'candidates = "{grid}"')
        (folder / p.name).write_text(text)
    (folder.parent / "grid.toml").write_text('speed = ["900 rpm"]\nload_pressure_mean = ["4.655 MPa"]\n')
    return folder


@pytest.fixture(scope="session")
def reduced_report(tmp_path_factory):
    """``calibrate report`` of the reduced recipes, run once per session (the report tests and the schema tests
    read it): (exit code, recipes folder, output folder)."""
    from checkvalve.cli import main

    root = tmp_path_factory.mktemp("report")
    recipes = reduced_recipes(root / "calibration")
    out = root / "reports"
    code = main(["report", "--recipes", str(recipes), "--out", str(out), "--workers", "2"])
    return code, recipes, out
