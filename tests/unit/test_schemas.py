"""The result files against their JSON Schemas (src/checkvalve/schemas/*.schema.json), and their round trip
through the typed records: every file a (reduced) shipped report writes is valid, and reading it into its
record and writing it again gives the same bytes."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest

from checkvalve.report.coverage import SHIPPED_COVERAGE
from checkvalve.schemas import load_schema
from checkvalve.schemas.__main__ import SCHEMAS
from checkvalve.workflow.runner import RESULT_FILE

KIND_OF = {RESULT_FILE[k].removesuffix(".json"): k for k in RESULT_FILE}


@pytest.fixture(scope="module")
def report(reduced_report):
    """The shipped recipes, reduced (tests/conftest.py), as the report tests run them: its output folder."""
    code, _, out = reduced_report
    assert code == 0
    return out


def written(out, name: str) -> list:
    """The files of schema ``name`` in the report ``out`` (the coverage summary: the package's): (path, text)."""
    if name == "coverage":
        return [(SHIPPED_COVERAGE, SHIPPED_COVERAGE.read_text())]
    files = sorted(out.glob("*/stage.json")) if name == "stage" else sorted(out.glob(f"*/{name}.json"))
    return [(p, p.read_text()) for p in files]


def validator(name: str) -> jsonschema.Draft202012Validator:
    schema = load_schema(name)
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_the_shipped_schema_files_are_the_records_schemas(name):
    # a record changed without `python -m checkvalve.schemas` leaves its file behind
    assert load_schema(name) == SCHEMAS[name].json_schema()


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_every_file_the_report_writes_is_valid_against_its_schema(report, name):
    files = written(report, name)
    assert files, f"the report wrote no {name}.json"
    v = validator(name)
    for path, text in files:
        errors = [f"{list(e.absolute_path)}: {e.message}" for e in v.iter_errors(json.loads(text))]
        assert errors == [], f"{path}: {errors[:3]}"


@pytest.mark.parametrize("name", sorted(KIND_OF))
def test_results_json_holds_each_stage_result_as_its_file_has_it(report, name):
    results = json.loads((report / "results.json").read_text())
    stages = [s for s in results["stages"].values() if s["kind"] == KIND_OF[name]]
    assert stages
    for st in stages:
        assert validator(name).is_valid(st["data"])
        path = report / st["name"] / f"{name}.json"
        assert SCHEMAS[name].from_json(path.read_text()).to_dict() == st["data"]


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_a_file_read_into_its_record_and_written_again_is_the_same_bytes(report, name):
    cls = SCHEMAS[name]
    for path, text in written(report, name):
        loaded = cls.from_json(text)
        assert isinstance(loaded, cls)
        assert loaded.to_json() == text, path
        assert cls.from_json(loaded.to_json()) == loaded, path


def test_a_missing_key_an_unknown_key_and_a_wrong_type_are_invalid(report):
    [(_, text)] = written(report, "cd_fit")
    v = validator("cd_fit")
    good = json.loads(text)
    assert v.is_valid(good)
    missing = {k: x for k, x in good.items() if k != "covariance"}
    unknown = {**good, "covariance_typo": good["covariance"]}
    wrong = {**good, "n_points": "many"}
    nested = json.loads(text)
    nested["parameters"]["Cd_inf"]["ci95"] = [0.1]  # an interval has two ends
    for bad in (missing, unknown, wrong, nested):
        assert not v.is_valid(bad)


def test_a_computed_result_round_trips_through_its_file(report):
    """``from_json(x.to_json())`` of a computed result (here the import summary, which keeps nothing but its
    file) equals ``x``; of a fit that keeps more (arrays, the data), its record equals ``x.to_record()``."""
    from checkvalve.estimation.cd import CdFit, fit_discharge_coefficient, load_bench_data
    from checkvalve.io.rig.summary import ImportSummary
    from checkvalve.parameters import load_parameters
    from tests.conftest import REPO

    [(_, text)] = written(report, "import")
    summary = ImportSummary.from_json(text)
    assert ImportSummary.from_json(summary.to_json()) == summary
    assert summary.channels and summary.channels[0].name in json.loads(text)["channels"]

    fit = fit_discharge_coefficient(load_bench_data(REPO / "datasets" / "cd_runs.csv"), load_parameters())
    assert CdFit.from_json(fit.to_json()) == fit.to_record()
    assert CdFit.from_json(fit.to_json()).parameters["Cd_inf"].value == fit.fit.values[0]


def test_a_file_the_schema_refuses_is_refused_when_read_naming_the_key(report):
    """The records check what they read as the JSON Schema does (the independent truth here): a wrong type,
    a missing key, an array of the wrong length are DatasetErrors naming the key, not a record holding them."""
    from checkvalve.errors import DatasetError

    [(_, text)] = written(report, "cd_fit")
    good = json.loads(text)
    cls = SCHEMAS["cd_fit"]
    nested = json.loads(text)
    nested["parameters"]["Cd_inf"]["ci95"] = [0.1]
    listed = json.loads(text)
    listed["parameters"] = [listed["parameters"]]
    for bad, key in (
        ({**good, "n_points": "many"}, "n_points: expected an integer, not a string"),
        ({k: x for k, x in good.items() if k != "covariance"}, "no 'covariance'"),
        (nested, "parameters.Cd_inf.ci95: expected an array of 2, not an array"),
        (listed, "parameters: expected an object, not an array"),
    ):
        assert not validator("cd_fit").is_valid(bad)
        with pytest.raises(DatasetError, match=key.replace("(", r"\(").replace(")", r"\)")):
            cls.from_dict(bad)


def test_every_record_writes_strict_json_and_reads_no_bare_nan():
    """A record holding NaN or infinity writes null (RFC 8259 has neither; Python's json writes ``NaN``), and a
    file with a bare ``NaN`` (as ``refractive.json`` had with ``n_air = 0``) is not read."""
    from checkvalve.errors import DatasetError
    from checkvalve.estimation.optics_result import MeasuredIndex

    def strict(text):
        return json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the file"))

    record = MeasuredIndex(n=float("nan"), u_eq31=float("inf"), u_gum=0.01)
    assert strict(record.to_json()) == {"n": None, "u_eq31": None, "u_gum": 0.01}
    assert MeasuredIndex.from_json(record.to_json()) == MeasuredIndex(None, None, 0.01)
    with pytest.raises(DatasetError, match="NaN is not a JSON number"):
        MeasuredIndex.from_json('{"n": NaN, "u_eq31": 0.01, "u_gum": 0.01}')


def test_the_other_results_write_strict_json_too():
    """The results that are not records (a propagated value, a fit) also write an undefined number as null."""
    from checkvalve.estimation import fit_curve
    from checkvalve.uncertainty.result import UncertainValue

    def strict(text):
        return json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the text"))

    value = UncertainValue(value=np.array([1.0, np.nan]), uncertainty=float("inf"), method="gum")
    assert strict(value.to_json())["value"] == [1.0, None] and strict(value.to_json())["uncertainty"] is None
    x = np.arange(2.0)
    fit = fit_curve(lambda x, p: p[0] + p[1] * x, x, 2 * x, [0.0, 1.0])  # no degree of freedom: stderr undefined
    assert strict(fit.to_json())["stderr"] == [None, None]
