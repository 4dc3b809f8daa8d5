"""Recipes: parsing, the one-line errors that name the recipe and the key, order, content hash."""

from __future__ import annotations

import shutil

import pytest

from checkvalve.errors import ParameterError
from checkvalve.workflow.recipes import contact_bounds, content_hash, dependency_order, load_recipe, load_recipes
from tests.conftest import REPO, SHIPPED_RECIPES

SHIPPED = REPO / "calibration"


@pytest.fixture
def recipes(tmp_path):
    """A copy of the shipped recipes, with their dataset paths pointing at the checkout."""
    folder = tmp_path / "calibration"
    folder.mkdir()
    for p in SHIPPED.glob("*.toml"):
        text = p.read_text().replace('"../datasets/', f'"{REPO}/datasets/')
        (folder / p.name).write_text(text.replace("[inputs]", "[inputs]\nallow_outside = true  # the shipped datasets"))
    return folder


def edit(folder, name, old, new):
    path = folder / f"{name}.toml"
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new))
    return path


def test_a_contact_recipe_needs_traces_or_an_import(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[recipe]\nkind = "contact"\n[fit]\nvalve = "delivery"\n')
    with pytest.raises(ParameterError, match=r"c\.toml: inputs\.traces: missing: give trace files, or import recipes"):
        load_recipe(path)


def test_the_shipped_recipes_load_in_dependency_order():
    recipes = load_recipes(SHIPPED)
    assert set(recipes) == SHIPPED_RECIPES
    order = dependency_order(recipes)
    assert order.index("rig_import") < order.index("contact_rig") and order.index("lts") < order.index("contact_rig")
    assert order.index("refractive") < order.index("lts") < order.index("contact_delivery") < order.index("pump")
    assert order.index("cd") < order.index("pump")
    assert dependency_order(recipes, ["lts"]) == ["refractive", "lts"]
    bounds = dict((n, (lo, hi)) for n, lo, hi in contact_bounds(recipes["contact_delivery"]))
    assert bounds["k_seat"] == (1e3, 1e12)


@pytest.mark.parametrize(
    "name, old, new, message",
    [
        ("cd", "cd_runs.csv", "cd_run.csv", r"cd\.toml: inputs\.data: no such file '.*cd_run\.csv'"),
        (
            "contact_delivery",
            '"k_stop", "c_stop"]',
            '"k_stop", "c_stp"]',
            r"fit\.free: unknown value 'c_stp'; valid: k_seat",
        ),
        ("contact_delivery", 'valve = "delivery"', 'valve = "outlet"', r"fit\.valve: unknown value 'outlet'"),
        ("contact_delivery", 'lts_from = "lts"', 'lts_from = "optics"', r"inputs\.lts_from: no recipe 'optics'"),
        (
            "contact_delivery",
            'lts_from = "lts"',
            'lts_from = "cd"',
            r"inputs\.lts_from: 'cd' is a 'cd' recipe; expected lts",
        ),
        ("pump", '"high_speed"]', '"high_sped"]', r"predictions\.conditions: unknown value 'high_sped'"),
        ("pump", "samples = 100", "samples = 1", r"predictions\.samples: at least 2"),
        ("pump", "samples = 100", 'samples = "many"', r"predictions\.samples: expected an integer"),
        ("cd", 'loss = "linear"', 'los = "linear"', r"fit\.los: not a key of a 'cd' recipe; did you mean 'fit\.loss'"),
        ("cd", 'kind = "cd"', 'kind = "bench"', r"recipe\.kind: unknown kind 'bench'"),
        ("cd", '"Cd_inf", "A", "B", "C"', '"Cd_inf", "A", "B"', r"fit\.free: Eq\. 27 is fitted with all four"),
        (
            "contact_inlet",
            'k_seat = ["1e3 N/m"',
            'k_seat = ["1e3 mm"',
            r"fit\.bounds\.k_seat: expected a number in N/m",
        ),
        ("contact_inlet", 'k_seat = ["1e3 N/m", "1e12 N/m"]', 'k_seat = ["1e12 N/m", "1e3 N/m"]', r"0 < lower < upper"),
        (
            "contact_inlet",
            "profiles = true",
            "profiles = true\nseating_sigma_um = -2",
            r"options\.seating_sigma_um: expected a repeatability >= 0 \[um\], not -2",
        ),
    ],
)
def test_a_bad_recipe_is_one_error_naming_the_recipe_and_the_key(recipes, name, old, new, message):
    edit(recipes, name, old, new)
    with pytest.raises(ParameterError, match=message) as exc:
        load_recipes(recipes)
    assert f"{name}.toml" in str(exc.value) and "\n" not in str(exc.value)


def test_an_earlier_result_of_the_wrong_kind_is_refused(recipes):
    # kinds take results only of kinds before them (refractive -> lts -> contact -> pump), so no loop
    edit(recipes, "pump", '"contact_delivery"]', '"contact_delivery", "pump"]')
    with pytest.raises(ParameterError, match=r"pump\.toml: inputs\.calibrations: 'pump' is a 'pump' recipe"):
        load_recipes(recipes)


def test_the_content_hash_follows_the_inputs_and_nothing_else(recipes, tmp_path):
    r = load_recipe(recipes / "cd.toml")
    h = content_hash(r, {})
    assert content_hash(load_recipe(recipes / "cd.toml"), {}) == h  # deterministic
    assert content_hash(r, {"x": "1"}) != h  # an upstream result changed
    assert content_hash(r, {}, {"samples": 10}) != h  # an option that changes numbers
    edit(recipes, "cd", "starts = 8", "starts = 9")
    assert content_hash(load_recipe(recipes / "cd.toml"), {}) != h  # the recipe changed
    data = tmp_path / "bench.csv"
    shutil.copy(REPO / "datasets" / "cd_runs.csv", data)
    edit(recipes, "cd", f'"{REPO}/datasets/cd_runs.csv"', f'"{data}"')
    h2 = content_hash(load_recipe(recipes / "cd.toml"), {})
    data.write_text(data.read_text() + "\n")
    assert content_hash(load_recipe(recipes / "cd.toml"), {}) != h2  # the data file's bytes changed


def test_a_missing_folder_or_an_empty_one_is_an_error(tmp_path):
    with pytest.raises(ParameterError, match="no such recipe folder"):
        load_recipes(tmp_path / "nowhere")
    with pytest.raises(ParameterError, match=r"no recipes \(\*\.toml\)"):
        load_recipes(tmp_path)


@pytest.mark.parametrize("stem", ["..", "...", "a b", "cd.v2", "ü"])
def test_a_recipe_name_is_a_plain_identifier(tmp_path, stem):
    """The name is the result folder: '..toml' would write into --out itself and '...toml' above it. The
    recipe is otherwise valid (its dataset is where it says), so only the name can be refused."""
    (tmp_path / "datasets").mkdir()
    shutil.copy(REPO / "datasets" / "refractive_index.toml", tmp_path / "datasets")
    (tmp_path / "calibration").mkdir()
    plain = tmp_path / "calibration" / "refractive.toml"
    shutil.copy(SHIPPED / "refractive.toml", plain)
    assert load_recipe(plain).name == "refractive"  # the same recipe under a plain name loads
    path = plain.with_name(f"{stem}.toml")
    shutil.copy(plain, path)
    with pytest.raises(ParameterError, match="letters, digits, '_' and '-' only"):
        load_recipe(path)


def test_dataset_paths_stay_in_the_project_unless_the_recipe_allows_more(tmp_path):
    project = tmp_path / "project"
    (project / "calibration").mkdir(parents=True)
    (project / "datasets").mkdir()
    shutil.copy(REPO / "datasets" / "cd_runs.csv", project / "datasets" / "cd_runs.csv")
    secret = tmp_path / "secret.csv"
    secret.write_text("opening [mm],flow_rate [L/min],pressure_drop [kPa]\nTOP-SECRET,1,1\n")
    path = project / "calibration" / "cd.toml"
    path.write_text('[recipe]\nkind = "cd"\n[inputs]\ndata = "../datasets/cd_runs.csv"\n')
    assert load_recipe(path).file("inputs.data") == (project / "datasets" / "cd_runs.csv").resolve()
    path.write_text('[recipe]\nkind = "cd"\n[inputs]\ndata = "../../secret.csv"\n')
    with pytest.raises(ParameterError, match=r"inputs\.data: '\.\./\.\./secret\.csv' lies outside") as err:
        load_recipe(path)
    assert "TOP-SECRET" not in str(err.value) and "allow_outside = true" in str(err.value)
    path.write_text('[recipe]\nkind = "cd"\n[inputs]\ndata = "../../secret.csv"\nallow_outside = true\n')
    recipe = load_recipe(path)
    assert recipe.input_files["inputs.data"][0]["path"] == str(secret.resolve())  # recorded in the provenance
