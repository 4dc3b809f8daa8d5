"""The runner's scheduling: a recipe starts as soon as its inputs are done, the pump beside the recipes that
run at the same time, one pool of workers for the run, and a bad input stops the run once what is running
has ended.

The recipes are the reduced shipped ones with their work replaced. ``runner._execute`` becomes
:func:`_fake_execute`: a pool worker receives it by name (pickled as this module's function; the spawned
worker imports this module) and there puts :data:`_FAKE_RUNNERS` in place of its own ``_RUNNERS`` (in the test
process they are patched), then calls the real ``_execute``; so the runner's code around the work (the
bad-input path, ``.partial/``, the install) is what runs for the real kinds. What each recipe does comes
from an environment variable, which the workers inherit. Each start and end is one line appended to a log
(one ``write`` with ``O_APPEND``: whole lines, in the order they happened, across processes; no clocks). A
recipe may wait (at most :data:`_PATIENCE_S`) until another one has started: "B started before C ended" is
then certain when the scheduler can start B beside C, and false when it cannot (C ends after its wait, and
only then does B start), whatever the machine's speed.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import pytest

from checkvalve.errors import ParameterError
from checkvalve.workflow import runner
from checkvalve.workflow.recipes import load_recipes
from checkvalve.workflow.runner import RunContext, run_recipes

_PLAN = "CHECKVALVE_TEST_RUNNER_PLAN"
_PATIENCE_S = 20.0
_REAL_EXECUTE = runner._execute


def _events(log: Path) -> list[tuple[str, ...]]:
    """The log's lines: (recipe, "start" or "end", process id, thread name)."""
    return [tuple(line.split()) for line in log.read_text().splitlines()] if log.is_file() else []


def _write(log: Path, name: str, what: str) -> None:
    fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
    try:
        os.write(fd, f"{name} {what} {os.getpid()} {threading.current_thread().name}\n".encode())
    finally:
        os.close(fd)


def _fake_run(r, out, inputs, ctx):
    """A recipe's work as the plan says: wait until the recipe ``wait_for`` has started, sleep ``sleep`` s, then
    write ``fake.txt``, or with ``bad`` write a file and raise a bad-input error."""
    plan = json.loads(os.environ[_PLAN])
    step, log = plan["steps"].get(r.name, {}), Path(plan["log"])
    _write(log, r.name, "start")
    deadline = time.monotonic() + _PATIENCE_S
    while "wait_for" in step and time.monotonic() < deadline:
        if any(e[:2] == (step["wait_for"], "start") for e in _events(log)):
            break
        time.sleep(0.02)
    time.sleep(step.get("sleep", 0.0))
    out.mkdir(parents=True, exist_ok=True)
    (out / "fake.txt").write_text(r.name)
    _write(log, r.name, "end")
    if step.get("bad"):
        raise ParameterError("a bad input")
    return [out / "fake.txt"], True, ""


_FAKE_RUNNERS = dict.fromkeys(runner._RUNNERS, _fake_run)


def _fake_execute(recipe, out, inputs, ctx):
    if runner._RUNNERS is not _FAKE_RUNNERS:  # in a pool worker (the test process has them patched)
        runner._RUNNERS = _FAKE_RUNNERS
    return _REAL_EXECUTE(recipe, out, inputs, ctx)


@pytest.fixture
def schedule(tmp_path, monkeypatch):
    """``schedule(names, steps, workers)``: run the reduced shipped recipes ``names`` (all for None) with the
    fake work ``steps`` (recipe -> what it does); (the stages, the events, the progress messages)."""
    from tests.conftest import reduced_recipes

    folder = reduced_recipes(tmp_path / "calibration")
    log = tmp_path / "events.log"
    monkeypatch.setattr(runner, "_execute", _fake_execute)
    monkeypatch.setattr(runner, "_RUNNERS", _FAKE_RUNNERS)

    def run(names, steps, workers=2):
        for p in folder.glob("*.toml"):
            if names is not None and p.stem not in names:
                p.unlink()
        monkeypatch.setenv(_PLAN, json.dumps({"log": str(log), "steps": steps}))
        messages = []
        ctx = RunContext(out_root=tmp_path / "reports", workers=workers, progress=messages.append)
        try:
            stages = run_recipes(load_recipes(folder), None, ctx)
        finally:
            run.events, run.messages = _events(log), messages
        return stages, run.events, messages

    return run


def _at(events, name: str, what: str) -> int:
    return next(i for i, e in enumerate(events) if e[:2] == (name, what))


def test_a_recipe_starts_when_its_inputs_are_done_not_when_the_others_are(schedule, tmp_path):
    # cd is slow (it waits for lts to start, then 0.5 s: the two never end together); lts needs only refractive.
    # A scheduler by waves runs lts after cd.
    stages, events, _ = schedule({"cd", "refractive", "lts"}, {"cd": {"wait_for": "lts", "sleep": 0.5}})
    assert _at(events, "refractive", "end") < _at(events, "lts", "start") < _at(events, "cd", "end")
    assert list(stages) == [e[0] for e in events if e[1] == "end"]  # in the order they finished
    assert all(s.ok and not s.cached for s in stages.values())
    for name in stages:
        assert (tmp_path / "reports" / name / "fake.txt").read_text() == name
        assert json.loads((tmp_path / "reports" / name / "stage.json").read_text())["status"] == "ok"
        assert not (tmp_path / "reports" / name / ".partial").exists()


def test_the_pump_runs_beside_the_designs_and_a_design_beside_the_slow_fit(schedule):
    stages, events, _ = schedule(
        None,
        {
            "contact_delivery": {"wait_for": "design_contact_inlet"},  # the slow fit
            "design_contact_delivery": {"wait_for": "pump"},
        },
    )
    assert len(stages) == 11 and all(s.ok for s in stages.values())
    assert _at(events, "contact_inlet", "end") < _at(events, "design_contact_inlet", "start")
    assert _at(events, "design_contact_inlet", "start") < _at(events, "contact_delivery", "end")
    assert _at(events, "pump", "start") < _at(events, "design_contact_delivery", "end")
    # the pump in a thread of this process (it opens a pool of its own); the others in one pool of 2 workers
    pump = events[_at(events, "pump", "start")]
    assert int(pump[2]) == os.getpid() and pump[3].startswith("checkvalve-pump")
    workers = {int(e[2]) for e in events if int(e[2]) != os.getpid()}
    assert 1 <= len(workers) <= 2, events


def test_with_one_worker_every_recipe_runs_in_this_process_one_after_the_other(schedule):
    stages, events, _ = schedule({"cd", "refractive", "lts", "design_cd"}, {}, workers=1)
    assert [e[:2] for e in events] == [(n, what) for n in stages for what in ("start", "end")]
    assert {(int(e[2]), e[3]) for e in events} == {(os.getpid(), threading.main_thread().name)}
    assert set(stages) == {"cd", "refractive", "lts", "design_cd"}


def test_a_bad_input_stops_the_run_after_what_is_running_has_ended(schedule, tmp_path):
    # cd and refractive start side by side (2 workers), rig_import waits for a worker; refractive's input is
    # bad while cd runs
    steps = {"refractive": {"wait_for": "cd", "bad": True}, "cd": {"sleep": 2.0}}
    with pytest.raises(ParameterError, match=r"refractive\.toml: a bad input$"):
        schedule({"cd", "refractive", "lts", "rig_import"}, steps)
    events, messages = schedule.events, schedule.messages
    assert [e[:2] for e in events if e[0] == "refractive"] == [("refractive", "start"), ("refractive", "end")]
    assert ("cd", "end") in [e[:2] for e in events]  # ended before run_recipes returned: nothing writes after it
    assert not any(e[0] in ("rig_import", "lts") for e in events)  # not started: never started
    assert "stopping: waiting for cd to end" in messages
    reports = tmp_path / "reports"
    assert not (reports / "refractive" / ".partial").exists()  # the bad recipe leaves no partial output
    assert not (reports / "refractive" / "stage.json").exists() and not (reports / "cd" / "stage.json").exists()
