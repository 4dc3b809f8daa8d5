"""``calibrate run`` and ``calibrate report`` end to end on a reduced copy of the shipped recipes
(one trace file per contact fit, no profiles, 6 Monte Carlo samples, one condition), the cache, the
failure paths, and the page in a real browser (headless Chromium)."""

from __future__ import annotations

import json
import os
import shutil

import pytest

from checkvalve.cli import main
from tests.conftest import SHIPPED_RECIPES, reduced_recipes

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def test_the_report_runs_every_recipe_and_writes_the_page_and_the_json(reduced_report):
    code, _, out = reduced_report
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    assert results["status"] == "ok"
    assert set(results["stages"]) == SHIPPED_RECIPES
    rig = results["stages"]["contact_rig"]["data"]["experiments"][0]["rejected_samples"]
    assert {(r["channel"], r["reason"], r["count"]) for r in rig} >= {("cylinder_pressure", "outlier", 10)}
    assert "rig recording, rig_import" in results["summary"]
    # two stages fit the delivery seat: each keeps its own line in the summary
    for stage in ("contact_delivery", "contact_rig"):
        assert results["summary"][f"delivery k_seat ({stage})"]["source"] == stage
    assert all(not s["cached"] for s in results["stages"].values())
    pump = results["stages"]["pump"]["data"]
    delivery = pump["conditions"]["baseline"]["predictions"]["delivery"]
    assert delivery["monte_carlo"]["samples"] == 6
    # the calibrated seat parameters and their scale-factor groups are what is sampled: the inlet's stiff seat
    # too, since its windows show no seating scatter beyond their noise (the SYNTHETIC discs seat repeatably)
    inlet = results["stages"]["contact_inlet"]["data"]  # the reduced recipes: no profiles, so carried by its error
    assert inlet["parameters"]["k_seat"]["identifiability"] == "not_profiled"
    assert inlet["parameters"]["k_seat"]["stderr"] < 0.25 * inlet["parameters"]["k_seat"]["value"]
    assert [t["contact"] for t in inlet["seating"]] == ["seat"]
    assert inlet["seating"][0]["estimated"] and inlet["seating"][0]["sigma_um"] < 0.3
    assert [g["name"] for g in pump["groups"]] == [
        "cd",
        "contact_inlet",
        "contact_inlet: LTS scale factor",
        "contact_delivery",
        "contact_delivery: LTS scale factor",
    ]
    # the scale factor's uncertainty reaches the contact parameters: d ln k / d ln s is about -1
    scale = results["stages"]["contact_delivery"]["data"]["scale_factor"]
    assert scale["sensitivity"]["k_seat"] == pytest.approx(-1.0, abs=0.05)
    page = (out / "index.html").read_text()
    for heading in (
        "Summary",
        "Optics chain",
        "Discharge coefficient",
        "Seat and stop contact",
        "Pump predictions",
        "Force budget",
        "Uncertainty budgets",
        "What to measure next",
        "Provenance",
    ):
        assert heading in page
    # the design stages: the flow-bench plan lowers Cd's sd over the pump's range; the rig plan answers seat
    # and stop of each valve (the delivery seat is identifiable at 900 rpm, no stop is in range)
    bench = results["stages"]["design_cd"]["data"]
    assert bench["sd_factor"] > 1.2 and sum(p["runs"] for p in bench["plan"]) == bench["n_runs"]
    assert (out / "design_cd" / "plan.csv").is_file()
    rig = results["stages"]["design_contact_delivery"]["data"]
    answers = {name: c["answer"] for name, c in rig["contacts"].items()}
    assert answers == {"seat": "plan", "stop": "none"}
    assert "900 rpm, 4.655 MPa: 10" in page
    # each contact fit says how its seating repeatability was obtained, and the table gives each error's dof
    assert page.count("Seating repeatability (the per-seating") == 3 and '<th class="">its dof</th>' in page
    for stage in ("contact_inlet", "contact_delivery", "contact_rig"):
        for t in results["stages"][stage]["data"]["seating"]:  # as contact_fit.json keeps them
            assert f"{t['contact']} ({t['seatings']} seating(s)): " in page
    assert "http://" not in page and "https://" not in page  # self-contained
    assert page.count("data:image/png;base64,") == len([f for fs in results["figures"].values() for f in fs])


def test_the_force_budget_shows_the_papers_and_the_models_estimates_and_figure16(reduced_report):
    _, _, out = reduced_report
    results = json.loads((out / "results.json").read_text())
    fb = results["force_budget"]
    row = fb["conditions"]["baseline"]["delivery"]
    # the paper's Section 5 estimate from the (synthetic) trace beside the model's, and the reason they differ
    assert row["traces"]["synthetic"] and row["traces"]["openings"] >= 3
    assert fb["reproduced"]["within_tolerance"], fb["reproduced"]
    assert row["model"]["transient_flow_n"] > 10 * row["traces"]["transient_flow_n"]
    assert row["model"]["sampled_transient_flow_n"] == pytest.approx(row["traces"]["transient_flow_n"], rel=0.25)
    # Figure 16: stiction delays the inlet's opening, more for thinner films, and the trace rules each out
    runs = fb["figure16"]["runs"]
    delays = [r["delay_deg"] for r in runs]
    assert delays == sorted(delays, reverse=True) and delays[-1] > 0
    assert not any(r["consistent_with_traces"] for r in runs)
    assert "pump/pump_stiction.png" in results["figures"]["pump"]
    page = (out / "index.html").read_text()
    i, j = page.index("<h2 id='forces'>"), page.index("<h2 id='budgets'>")
    section = page[i:j]
    for text in ("The paper's estimate reproduced", "Why the model's numbers differ", "the paper's Figure 16",
                 "traces: steady [N]", "model: steady [N]", "SYNTHETIC"):  # fmt: skip
        assert text in section


def test_each_calibrated_group_shows_what_its_coverage_study_measured(reduced_report):
    from html import escape

    from checkvalve.report.coverage import load_coverage

    _, _, out = reduced_report
    results = json.loads((out / "results.json").read_text())
    shipped = load_coverage()  # the package's summary, written by benchmarks/bench_coverage.py --write
    assert results["coverage"] == shipped.to_dict()
    page = (out / "index.html").read_text()
    sections = {k: page[page.index(f"<h2 id='{k}'>") : page.index(f"<h2 id='{n}'>")]
                for k, n in (("optics", "cd"), ("cd", "contact"), ("contact", "pump"), ("pump", "forces"))}  # fmt: skip
    for name, section in (("cd", "cd"), ("prediction", "pump")):
        study = shipped.study(name)
        assert f"95 % intervals of {escape(study.estimator)}" in sections[section]
        assert f"<code>{escape(study.command)}</code>, {study.created[:10]}" in sections[section]
    assert "held the truth in" in sections["pump"] and "SYNTHETIC experiments" in sections["cd"]
    assert sections["optics"].count("no coverage study for this estimator") == 2  # refractive and lts
    contact = shipped.study("contact")
    if contact is None:  # not yet written into the shipped summary: each of the 3 contact fits says so
        assert sections["contact"].count("no coverage study for this estimator (benchmarks") == 3
    else:
        for valve in ("inlet", "delivery"):
            assert any(q.name in sections["contact"] for q in contact.quantities if q.labels["valve"] == valve)


def test_a_second_run_comes_from_the_cache(reduced_report, tmp_path, capsys):
    # on a copy of the session's report (the other tests read it as it was written)
    _, written_recipes, written = reduced_report
    recipes, out = tmp_path / "calibration", tmp_path / "reports"
    shutil.copytree(written_recipes, recipes)
    shutil.copytree(written, out)
    before = (out / "cd" / "cd_fit.json").stat().st_mtime_ns
    assert main(["report", "--recipes", str(recipes), "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert all(s["cached"] for s in results["stages"].values())
    assert (out / "cd" / "cd_fit.json").stat().st_mtime_ns == before
    # a changed recipe reruns itself and what depends on it, nothing else
    path = recipes / "cd.toml"
    path.write_text(path.read_text().replace("starts = 8", "starts = 4"))
    assert main(["report", "--recipes", str(recipes), "--out", str(out)]) == 0
    cached = {n: s["cached"] for n, s in json.loads((out / "results.json").read_text())["stages"].items()}
    assert cached == {name: name not in ("cd", "design_cd", "pump") for name in SHIPPED_RECIPES}


def test_run_takes_one_recipe_and_its_inputs(reduced_report, tmp_path, capsys):
    _, recipes, _ = reduced_report
    out = tmp_path / "r"
    assert main(["run", str(recipes / "lts.toml"), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["lts", "refractive"]
    assert (out / "lts" / "lts.json").is_file()


def test_a_failed_calibration_is_shown_as_failed_and_never_as_a_result(reduced_report, tmp_path, capsys):
    # a copy of the session's report, its delivery fit then made to fail: the rest comes from the cache
    _, written_recipes, written = reduced_report
    recipes, out = tmp_path / "calibration", tmp_path / "reports"
    shutil.copytree(written_recipes, recipes)
    shutil.copytree(written, out)
    path = recipes / "contact_delivery.toml"
    path.write_text(path.read_text().replace('phases = "firm"', 'phases = "firm"\nmax_iter = 1'))
    assert main(["report", "--recipes", str(recipes), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "not every recipe succeeded: contact_delivery, design_contact_delivery, pump" in err
    results = json.loads((out / "results.json").read_text())
    assert results["status"] == "failed"
    st = results["stages"]["contact_delivery"]
    assert st["status"] == "failed" and "IPOPT" in st["message"] and st["data"] == {}
    assert results["stages"]["pump"]["status"] == "skipped"
    assert not (out / "contact_delivery" / "contact_overlay.toml").exists()
    page = (out / "index.html").read_text()
    assert "Not every calibration succeeded" in page and "contact_delivery" in page
    # calibrate run of a recipe whose input failed: one line naming the recipe and the key, exit 2
    assert main(["run", str(recipes / "pump.toml"), "--out", str(out)]) == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "pump.toml: inputs.calibrations: the earlier result 'contact_delivery' failed: IPOPT" in line


def test_bad_recipes_and_options_are_one_line_errors_with_exit_2(tmp_path, capsys):
    recipes = reduced_recipes(tmp_path / "calibration")
    assert main(["report", "--recipes", str(tmp_path / "none")]) == 2
    assert main(["report", "--recipes", str(recipes), "--samples", "1"]) == 2
    assert main(["run", str(recipes / "missing.toml")]) == 2
    path = recipes / "contact_inlet.toml"
    path.write_text(path.read_text().replace('"k_seat", "c_seat", "k_stop"', '"k_seat", "c_seat", "k_stp"'))
    out = tmp_path / "reports"
    assert main(["report", "--recipes", str(recipes), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("calibrate: error: ") and "contact_inlet.toml: fit.free: unknown value 'k_stp'" in err[-1]
    assert not out.exists()  # checked before anything ran


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"), reason="no chromium here (CI installs it)")
def test_the_page_renders_in_a_real_browser(reduced_report):
    from playwright.sync_api import sync_playwright

    _, _, out = reduced_report
    assert CHROMIUM, "chromium is not installed (.ci/run installs Debian's chromium package)"
    errors = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=CHROMIUM,
            args=[
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
            ],
        )
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
        page.goto((out / "index.html").as_uri())
        page.wait_for_load_state("load")
        images = page.evaluate("Array.from(document.images).map(i => [i.alt, i.complete && i.naturalWidth > 0])")
        page.screenshot(path=str(out / "index.png"), full_page=True)
        browser.close()
    assert images and all(ok for _, ok in images), [alt for alt, ok in images if not ok]
    assert errors == []
    assert (out / "index.png").stat().st_size > 10_000


def test_an_unreachable_scheduler_fails_before_any_work(tmp_path, capsys):
    recipes = reduced_recipes(tmp_path / "calibration")
    out = tmp_path / "reports"
    assert main(["report", "--recipes", str(recipes), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "cannot connect to a Dask scheduler" in capsys.readouterr().err
    assert not out.exists()
