"""Results are never lost or mixed (issue 14): a recipe and a standalone command keep each other's results,
``--out`` is refused before any work when it is not what the command writes, a failed rerun replaces the
earlier result as a whole, a run killed with SIGKILL leaves no worker and nothing a rerun cannot redo, and
two runs on one folder take turns (or the second stops, naming the first's PID)."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

import checkvalve.estimation.cd as cd_module
from checkvalve.cli import main
from checkvalve.estimation.least_squares import fit_curve
from tests.conftest import REPO, reduced_recipes

CD_RUNS = REPO / "datasets" / "cd_runs.csv"
REFRACTIVE = REPO / "datasets" / "refractive_index.toml"
RIG = REPO / "datasets" / "rig"
LINUX = Path("/proc/self/stat").is_file()


def recipes(root: Path, *names: str) -> Path:
    """The reduced shipped recipes ``names`` (absolute dataset paths) in ``root/calibration``."""
    folder = reduced_recipes(root / "calibration")
    for p in folder.glob("*.toml"):
        if p.stem not in names:
            p.unlink()
    return folder


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def calibrate(*argv) -> subprocess.Popen:
    """``calibrate ARGV`` as its own process (stderr piped)."""
    cmd = [sys.executable, "-m", "checkvalve.cli", *map(str, argv)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


# ----------------------------------------------------------------------------------------------
# ownership: a recipe and a standalone command keep each other's results
# ----------------------------------------------------------------------------------------------


def test_a_recipe_runs_beside_a_standalone_result_and_keeps_it(tmp_path, monkeypatch, capsys):
    cal = recipes(tmp_path, "refractive")
    monkeypatch.chdir(tmp_path)
    assert main(["refractive", str(REFRACTIVE)]) == 0  # reports/refractive/refractive_index/, the default
    standalone = tmp_path / "reports" / "refractive" / "refractive_index"
    before = snapshot(standalone)
    assert main(["run", str(cal / "refractive.toml")]) == 0, capsys.readouterr().err  # reports/refractive/
    assert main(["run", str(cal / "refractive.toml"), "--force"]) == 0
    assert snapshot(standalone) == before
    assert json.loads((tmp_path / "reports" / "refractive" / "stage.json").read_text())["status"] == "ok"


def test_a_forced_recipe_run_keeps_a_standalone_result_in_its_folder(tmp_path, monkeypatch, capsys):
    cal = recipes(tmp_path, "cd")
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(cal / "cd.toml")]) == 0  # reports/cd/
    assert main(["cd", str(CD_RUNS)]) == 0  # reports/cd/cd_runs/, the default
    standalone = tmp_path / "reports" / "cd" / "cd_runs"
    before = snapshot(standalone)
    (tmp_path / "reports" / "cd" / "notes.txt").write_text("mine")  # no command's file
    assert main(["run", str(cal / "cd.toml"), "--force"]) == 0
    assert snapshot(standalone) == before
    assert (tmp_path / "reports" / "cd" / "notes.txt").read_text() == "mine"
    capsys.readouterr()
    # a standalone command never writes into a recipe's folder, nor a recipe into a standalone command's
    assert main(["cd", str(CD_RUNS), "--out", "reports/cd", "--force"]) == 2
    err = capsys.readouterr().err
    assert "reports/cd: holds the results of recipe 'cd'" in err and err.count("\n") == 1
    assert main(["cd", str(CD_RUNS), "--out", "elsewhere/cd"]) == 0
    before = snapshot(tmp_path / "elsewhere")
    assert main(["run", str(cal / "cd.toml"), "--out", "elsewhere", "--force"]) == 2
    err = capsys.readouterr().err.splitlines()[-1]
    assert "elsewhere/cd: holds the results of calibrate cd, see its .checkvalve.json" in err
    assert snapshot(tmp_path / "elsewhere") == before


# ----------------------------------------------------------------------------------------------
# outputs: what --out names is checked before any work, and nothing is written when it is refused
# ----------------------------------------------------------------------------------------------


def _no_work(*args, **kwargs):
    raise AssertionError("the work started before --out was checked")


def _fifo(tmp_path: Path) -> Path:
    os.mkfifo(tmp_path / "pipe")
    return tmp_path / "pipe"


def _device(tmp_path: Path) -> Path:
    if os.geteuid() != 0:
        pytest.skip("making a device node needs root (CI runs as root)")
    os.mknod(tmp_path / "null", stat.S_IFCHR | 0o666, os.makedev(1, 3))  # a copy of /dev/null
    return tmp_path / "null"


def _folder(tmp_path: Path) -> Path:
    (tmp_path / "folder").mkdir()
    return tmp_path / "folder"


def _file(tmp_path: Path) -> Path:
    (tmp_path / "file").write_text("mine")
    return tmp_path / "file"


def _import(out):
    return ["import", RIG / "rig_run.tdms", "--map", RIG / "rig_map_tdms.toml", "--out", out, "--force"]


#: (what --out is, the command, the function that would do the work, the error)
OUTPUTS = {
    "a pipe as the trace file": (_fifo, _import, "checkvalve.io.rig.importer.read_recording", "is a named pipe (FIFO)"),
    "a device as the trace file": (
        _device,
        _import,
        "checkvalve.io.rig.importer.read_recording",
        "is a character device",
    ),
    "a folder as the trace file": (
        _folder,
        _import,
        "checkvalve.io.rig.importer.read_recording",
        "is a folder; expected a file",
    ),
    "a file as the result folder": (
        _file,
        lambda out: ["cd", CD_RUNS, "--out", out, "--force"],
        "checkvalve.workflow.stages.fit_discharge_coefficient",
        "is a file, not a folder",
    ),
    "a pipe as the result folder": (
        _fifo,
        lambda out: ["refractive", REFRACTIVE, "--out", out],
        "checkvalve.estimation.optics.calibrate_refractive_indices",
        "is a named pipe (FIFO), not a folder",
    ),
    "a file as the report's folder": (
        _file,
        lambda out: ["report", "--recipes", REPO / "calibration", "--out", out],
        "checkvalve.workflow.run_recipes",
        "is a file, not a folder",
    ),
}


@pytest.mark.parametrize("case", OUTPUTS)
def test_an_out_that_is_not_what_the_command_writes_is_refused_before_any_work(case, tmp_path, monkeypatch, capsys):
    make, argv, work, message = OUTPUTS[case]
    out = make(tmp_path)
    mode, before = out.lstat().st_mode, snapshot(tmp_path)  # regular files only: a pipe is never read
    monkeypatch.setattr(work, _no_work)
    assert main([str(a) for a in argv(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and str(out) in err and err.count("\n") == 1 and "Traceback" not in err
    assert out.lstat().st_mode == mode  # still what it was
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # nothing written beside it
    assert snapshot(tmp_path) == before


@pytest.mark.skipif(not LINUX, reason="/proc: a folder nobody, root included, can create a file in")
def test_an_out_whose_folder_cannot_be_written_is_refused_before_any_work(monkeypatch, capsys):
    monkeypatch.setattr("checkvalve.io.rig.importer.read_recording", _no_work)
    assert main([str(a) for a in _import("/proc/checkvalve-test/run.h5")]) == 2
    err = capsys.readouterr().err
    assert "/proc/checkvalve-test/run.h5: cannot write in /proc" in err and err.count("\n") == 1


def test_simulate_never_replaces_a_special_file(tmp_path, capsys, monkeypatch):
    pipe = _fifo(tmp_path)
    monkeypatch.setattr("checkvalve.simulation.PumpSimulator.steady_state", _no_work)  # refused before any work
    assert main(["simulate", "--out", str(pipe), "--force"]) == 2
    assert "is a named pipe (FIFO), not a regular file" in capsys.readouterr().err
    assert stat.S_ISFIFO(pipe.lstat().st_mode) and sorted(tmp_path.iterdir()) == [pipe]


@pytest.mark.parametrize("name", ["results.json", "index.html"])
def test_the_report_never_replaces_a_file_of_its_set_it_did_not_write(tmp_path, capsys, name):
    cal = recipes(tmp_path, "refractive")
    out = tmp_path / "site"
    out.mkdir()
    (out / name).write_text("mine")
    assert main(["report", "--recipes", str(cal), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{out / name}: exists and was not written by calibrate report" in err and "--force" in err
    assert sorted(p.name for p in out.iterdir()) == [name] and (out / name).read_text() == "mine"  # before any work


def test_the_report_never_replaces_a_page_it_did_not_write_without_force(tmp_path, capsys):
    cal = recipes(tmp_path, "refractive")
    out = tmp_path / "site"
    out.mkdir()
    (out / "index.html").write_text("my own page")
    assert main(["report", "--recipes", str(cal), "--out", str(out)]) == 2
    capsys.readouterr()
    assert main(["report", "--recipes", str(cal), "--out", str(out), "--force"]) == 0
    assert (out / "index.html").read_text().startswith("<!DOCTYPE html>")
    assert main(["report", "--recipes", str(cal), "--out", str(out)]) == 0  # its own page: replaced


# ----------------------------------------------------------------------------------------------
# all or nothing
# ----------------------------------------------------------------------------------------------


def test_a_failed_rerun_replaces_the_earlier_result_as_a_whole(tmp_path, monkeypatch, capsys):
    out = tmp_path / "cd"
    assert main(["cd", str(CD_RUNS), "--out", str(out)]) == 0
    assert (out / "cd_overlay.toml").is_file()
    monkeypatch.setattr(cd_module, "fit_curve", lambda *a, **k: fit_curve(*a, **{**k, "max_nfev": 1}))
    assert main(["cd", str(CD_RUNS), "--out", str(out), "--force"]) == 1
    assert not (out / "cd_overlay.toml").exists()  # the earlier fit's overlay went with its set
    assert json.loads((out / "cd_fit.json").read_text())["success"] is False
    assert sorted(p.name for p in out.iterdir()) == [
        ".checkvalve.json",
        "cd_fit.json",
        "cd_fit.png",
        "cd_residuals.png",
    ]
    record = json.loads((out / ".checkvalve.json").read_text())
    assert record["command"] == "calibrate cd" and sorted(record["files"]) == [
        "cd_fit.json",
        "cd_fit.png",
        "cd_residuals.png",
    ]
    capsys.readouterr()
    assert main(["simulate", "--params", str(out / "cd_overlay.toml")]) == 2  # no stale overlay to use


# ----------------------------------------------------------------------------------------------
# crashes and concurrency
# ----------------------------------------------------------------------------------------------


def test_a_recipe_folder_left_by_a_killed_run_is_redone_without_help(tmp_path, capsys):
    cal = recipes(tmp_path, "cd")
    out = tmp_path / "reports"
    assert main(["run", str(cal / "cd.toml"), "--out", str(out)]) == 0
    folder = out / "cd"
    expected = json.loads((folder / "cd_fit.json").read_text())["parameters"]
    # what a kill while the new files took their names leaves: no stage.json, a file cut short, one
    # still in .partial/, a temporary file of the owner record, a half-written figure
    (folder / "stage.json").unlink()
    (folder / "cd_fit.json").write_text('{"parameters": ')
    (folder / ".partial").mkdir()
    (folder / "cd_overlay.toml").rename(folder / ".partial" / "cd_overlay.toml")
    (folder / "..checkvalve.x1y2z3.part.json").write_text("{")
    (folder / ".partial" / ".cd_fit.a1b2c3.part.png").write_bytes(b"\x89PNG")
    (folder / "notes.txt").write_text("mine")
    assert main(["run", str(cal / "cd.toml"), "--out", str(out)]) == 0, capsys.readouterr().err
    names = sorted(p.name for p in folder.iterdir())
    assert names == [".checkvalve.json", "cd_fit.json", "cd_fit.png", "cd_overlay.toml", "cd_residuals.png"] + [
        "notes.txt",
        "stage.json",
    ]
    assert json.loads((folder / "cd_fit.json").read_text())["parameters"] == expected
    assert json.loads((folder / "stage.json").read_text())["status"] == "ok"


def _descendants(pid: int) -> set[int]:
    """The processes below ``pid`` (from /proc)."""
    parents = {}
    for stat_file in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat_file.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(stat_file.parent.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


def _workers(pid: int) -> set[int]:
    """The pool's worker processes below ``pid`` (spawned interpreters running ``spawn_main``)."""
    found = set()
    for p in _alive(_descendants(pid)):
        try:
            if b"spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes():
                found.add(p)
        except OSError:
            continue
    return found


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(p)
    return alive


@pytest.mark.skipif(not LINUX, reason="reads the process tree from /proc")
def test_kill_9_during_a_stage_leaves_no_worker_and_a_rerun_succeeds(tmp_path):
    cal = recipes(tmp_path, "refractive", "lts", "contact_inlet", "contact_delivery")
    out = tmp_path / "reports"
    report = calibrate("report", "--recipes", cal, "--out", out, "--workers", "2")
    try:
        deadline = time.monotonic() + 120
        while len(_workers(report.pid)) < 2:  # the two contact fits, side by side
            assert report.poll() is None and time.monotonic() < deadline, "the contact fits did not start"
            time.sleep(0.2)
        time.sleep(3)  # inside the fits (they take about 12 s)
        workers = _alive(_descendants(report.pid))
        assert report.poll() is None, "the report ended before it could be killed"
        report.send_signal(signal.SIGKILL)
        report.wait()
    finally:
        if report.poll() is None:
            report.kill()
    survivors = workers
    for _ in range(30):  # 3 s
        survivors = _alive(survivors)
        if not survivors:
            break
        time.sleep(0.1)
    assert not survivors, f"worker processes outlived the killed report: {sorted(survivors)}"
    rerun = calibrate("report", "--recipes", cal, "--out", out, "--workers", "2")
    _, err = rerun.communicate(timeout=300)
    assert rerun.returncode == 0, err
    results = json.loads((out / "results.json").read_text())
    assert {n: s["status"] for n, s in results["stages"].items()} == dict.fromkeys(
        ("refractive", "lts", "contact_inlet", "contact_delivery"), "ok"
    )
    assert results["stages"]["lts"]["cached"] and not results["stages"]["contact_inlet"]["cached"]
    assert not list(out.glob("*/.partial")) and not (out / ".checkvalve.lock").exists()


def test_two_reports_on_one_folder_take_turns_or_the_second_stops(tmp_path, capsys):
    cal = recipes(tmp_path, "cd", "refractive", "lts")
    out = tmp_path / "reports"
    first = calibrate("report", "--recipes", cal, "--out", out)
    try:
        deadline = time.monotonic() + 60
        while not (out / ".checkvalve.lock").is_file() or not (out / ".checkvalve.lock").read_text().strip():
            assert first.poll() is None and time.monotonic() < deadline, (
                "the first report ran without taking the folder's lock"
            )
            time.sleep(0.05)
        assert main(["report", "--recipes", str(cal), "--out", str(out), "--no-wait"]) == 2
        err = capsys.readouterr().err
        assert f"{out}: in use by another checkvalve run (PID {first.pid}" in err and err.count("\n") == 1
        # --force takes the lock before it removes anything: refused here, and the first run (checked below)
        # finishes with its results whole
        assert main(["report", "--recipes", str(cal), "--out", str(out), "--force", "--no-wait"]) == 2
        assert f"in use by another checkvalve run (PID {first.pid}" in capsys.readouterr().err
        second = calibrate("report", "--recipes", cal, "--out", out)
        _, second_err = second.communicate(timeout=120)
        _, first_err = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, first_err
    assert second.returncode == 0, second_err
    assert f"in use by another checkvalve run (PID {first.pid}); waiting for it to finish" in second_err
    results = json.loads((out / "results.json").read_text())  # the second's: what the first computed
    assert all(s["cached"] for s in results["stages"].values())
