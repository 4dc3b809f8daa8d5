"""Recipes run in dependency order, each result cached under the content hash of its inputs.

``run_recipes`` is what ``calibrate run`` and ``calibrate report`` call. A recipe starts as soon as the
recipes it reads are done, beside the others that are running (one pool of worker processes; the pump
recipe, which has a pool of its own, in a thread). Each recipe writes into
``<out>/<recipe name>/``: the files of its calibration (the same functions as the single-purpose
subcommands) and ``stage.json``, the record of the run (status, hash, files, timing, provenance).
A recipe runs in ``<out>/<recipe name>/.partial/``; only when it is done do its files replace its earlier
run's as a whole (:func:`_install`), listed first in the folder's owner record (:mod:`checkvalve.io.ownership`).
A run killed at any point leaves the earlier complete result, or files that the record lists and no
``stage.json``: the next run removes them and runs the recipe again. Nothing else in the folder (a
standalone command's subfolder such as ``reports/cd/cd_runs/``, a file no record lists) is touched.
A recipe whose hash (recipe text, input files' bytes, the hashes of the results it reads, the code
version, and the command-line options that change numbers) matches its record is not run again.

Statuses: ``ok``; ``failed`` (the fit ran and did not converge, or a solver failed: the page and the
JSON show it, never as a result); ``skipped`` (an input recipe failed). Bad input (a missing column, a
NaN, a bad key) is not a status: it stops the run with a one-line error naming the recipe.
"""

from __future__ import annotations

import functools
import logging
import os
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from contextlib import ExitStack
from dataclasses import dataclass, field, replace
from pathlib import Path

from checkvalve import __version__
from checkvalve.errors import CheckvalveError, DatasetError, ParameterError
from checkvalve.io.output import leftover_temporaries, utc_now
from checkvalve.io.ownership import (
    OWNER_FILE,
    STAGE_RECORD,
    OwnerRecord,
    check_result_folder,
    write_owner,
    write_result_set,
)
from checkvalve.schemas import Record, entry
from checkvalve.workflow.recipes import Recipe, contact_bounds, content_hash, dependency_order
from checkvalve.workflow.results import STAGE_RESULTS, FileRef
from checkvalve.workflow.stages import IMPORTED_TRACE

__all__ = ["StageResult", "RunContext", "RESULT_FILE", "run_recipes", "require_targets", "print_progress"]

log = logging.getLogger(__name__)

_RECORD = STAGE_RECORD
#: the subfolder of a recipe's folder where it runs, before its files take their names
_PARTIAL = ".partial"
#: the main result file of each kind, inside the recipe's folder
RESULT_FILE = {
    "import": "import.json",
    "refractive": "refractive.json",
    "lts": "lts.json",
    "cd": "cd_fit.json",
    "contact": "contact_fit.json",
    "design_cd": "cd_design.json",
    "design_contact": "contact_design.json",
    "pump": "pump.json",
}


@dataclass(frozen=True, kw_only=True)
class StageResult(Record):
    """One recipe's run (or its cached record) and its main result, loaded.

    Its record, ``stage.json``: name, kind, status, content hash, message, the files written, the run time
    [s], when, the input files by recipe key, the checkvalve version. Not in it: the folder, whether it came
    from the cache, and ``data``, the typed main result (:data:`checkvalve.workflow.results.STAGE_RESULTS`;
    None where the stage wrote none, e.g. a failed fit).
    """

    name: str
    kind: str
    status: str
    hash: str
    message: str = ""
    files: tuple[str, ...] = ()
    wall_time_s: float = 0.0
    created: str = ""
    inputs: dict[str, tuple[FileRef, ...]] = field(default_factory=dict)
    checkvalve: str = __version__
    out_dir: Path = entry(transient=True, default=Path())
    cached: bool = entry(transient=True, default=False)
    data: Record | None = entry(transient=True, default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def summary(self) -> str:
        """One line: name, kind, status, run time or cache, message (the list ``calibrate run`` prints)."""
        where = "cached" if self.cached else f"{self.wall_time_s:.1f} s"
        return (
            f"  {self.name:18s} {self.kind:11s} {self.status:8s} ({where}){'  ' + self.message if self.message else ''}"
        )


@dataclass(frozen=True)
class RunContext:
    """What the command line adds: where results go, options that change numbers, progress, executor."""

    out_root: Path = Path("reports")
    samples: int | None = None  # overrides the pump recipe's predictions.samples
    scheduler: str | None = None
    workers: int | None = None
    force: bool = False  # ignore the cache
    progress: Callable[[str], None] | None = None
    command: str = "checkvalve.workflow.run_recipes"  # who writes, for the folders' owner records

    def say(self, message: str) -> None:
        """Report progress: to ``progress`` if set, and to the module's logger at INFO level.

        Parameters
        ----------
        message : str
            One line, without a trailing newline.
        """
        if self.progress:
            self.progress(message)
        log.info(message)


def _load_record(out: Path, digest: str) -> StageResult | None:
    try:
        rec = StageResult.from_json((out / _RECORD).read_text())
    except (OSError, DatasetError):
        return None
    if rec.hash != digest or not all((out / f).is_file() for f in rec.files):
        return None
    return replace(rec, out_dir=out, cached=True, data=_main_result(out, rec.kind))


def _main_result(out: Path, kind: str) -> Record | None:
    """The recipe's main result file, loaded as its kind's class (None where it wrote none, e.g. a failed fit)."""
    path = out / RESULT_FILE[kind]
    return STAGE_RESULTS[kind].from_json(path.read_text()) if path.is_file() else None


def _prepare(out: Path, name: str, ctx: RunContext) -> None:
    """Before recipe ``name`` runs into ``out/.partial/``: check that ``out`` is the recipe's folder or nobody's,
    take over an old folder's ``stage.json`` list (from before the owner records), and remove what a killed
    run left (``.partial/``, temporary files of the recipe's files)."""
    earlier = check_result_folder(out, ctx.command, True, stage=name)
    if not earlier and (out / _RECORD).is_file():
        try:
            legacy = StageResult.from_json((out / _RECORD).read_text()).files
        except (OSError, DatasetError):
            legacy = ()
        earlier = {*legacy, _RECORD}
        write_owner(out, OwnerRecord(ctx.command, tuple(sorted(earlier)), stage=name))
    shutil.rmtree(out / _PARTIAL, ignore_errors=True)
    for f in {*earlier, OWNER_FILE, _RECORD}:
        for tmp in leftover_temporaries(out / f):
            tmp.unlink()


def _install(stage: StageResult, ctx: RunContext) -> None:
    """Put a recipe's new files (from ``.partial/``) and its ``stage.json`` in place of its earlier run's, as a
    whole (:func:`checkvalve.io.ownership.write_result_set`). The earlier ``stage.json`` goes first: until the
    new one is in place the folder is an unfinished run, which the next run redoes, never a cached mixture."""
    out = stage.out_dir
    (out / _RECORD).unlink(missing_ok=True)
    writers = {name: functools.partial(os.replace, out / _PARTIAL / name) for name in stage.files}
    writers[_RECORD] = lambda p: p.write_text(stage.to_json())
    write_result_set(out, writers, ctx.command, force=True, stage=stage.name)
    shutil.rmtree(out / _PARTIAL, ignore_errors=True)


# ----------------------------------------------------------------------------------------------
# the kinds
# ----------------------------------------------------------------------------------------------


def _result_from(r: Recipe, key: str, kind: str, inputs: Mapping[str, StageResult]) -> Path | None:
    """The main result file of the ``kind`` recipe that entry ``key`` (``inputs.*_from``) names; None without it."""
    src = r.get(key)
    return inputs[src].out_dir / RESULT_FILE[kind] if src else None


def _run_import(r: Recipe, out: Path, inputs: Mapping[str, StageResult], ctx: RunContext):
    from checkvalve.workflow.stages import import_rig

    return import_rig(r.file("inputs.data"), r.file("inputs.map"), out).files, True, ""


def _run_refractive(r: Recipe, out: Path, inputs: Mapping[str, StageResult], ctx: RunContext):
    from checkvalve.workflow.optics_stages import calibrate_refractive

    run = calibrate_refractive(r.file("inputs.data"), out, r.get("options.trials"), r.get("options.seed", 0), True)
    return run.files, True, ""


def _run_lts(r: Recipe, out: Path, inputs: Mapping[str, StageResult], ctx: RunContext):
    from checkvalve.workflow.optics_stages import calibrate_lts_geometry

    indices = _result_from(r, "inputs.indices_from", "refractive", inputs)
    run = calibrate_lts_geometry(
        r.file("inputs.data"), out, indices, r.get("options.trials"), r.get("options.seed", 0), force=True
    )
    return run.files, True, ""


def _run_cd(r: Recipe, out: Path, inputs: Mapping[str, StageResult], ctx: RunContext):
    from checkvalve.workflow.stages import calibrate_cd

    run = calibrate_cd(
        r.file("inputs.data"),
        out,
        overlays=r.files.get("inputs.params", ()),
        columns=r.get("inputs.columns"),
        loss=r.get("fit.loss", "linear"),
        starts=r.get("fit.starts", 8),
        drop_invalid=r.get("fit.drop_invalid", False),
        absolute_sigma=r.get("fit.absolute_sigma", False),
        sheet=r.get("inputs.sheet"),
        drop_duplicates=r.get("fit.drop_duplicates", False),
        force=True,
    )
    fit = run.result.fit
    return run.files, fit.success, "" if fit.success else f"the Cd fit failed: {fit.message}"


def _run_contact(r: Recipe, out: Path, inputs: Mapping[str, StageResult], ctx: RunContext):
    from checkvalve.estimation.contact import ContactSettings
    from checkvalve.workflow.stages import calibrate_contact

    settings = ContactSettings(
        phases=r.get("options.phases", "firm"),
        phase_average=r.get("options.phase_average", False),
        max_iter=r.get("options.max_iter", 500),
        mask_invalid=r.get("options.mask_invalid", False),
        reject_outliers=not r.get("options.keep_outliers", False),
        seating_sigma=r.get("options.seating_sigma_um", 2.0) * 1e-6,
        seating_estimate=not r.get("options.assume_seating", False),
        bounds=contact_bounds(r),
    )
    imported = [inputs[n].out_dir / IMPORTED_TRACE for n in r.needs.get("inputs.traces_from", ())]
    run = calibrate_contact(
        [*r.files.get("inputs.traces", ()), *imported],
        r.get("fit.valve"),
        free=r.get("fit.free"),
        overlays=r.files.get("inputs.params", ()),
        out_dir=out,
        lts=_result_from(r, "inputs.lts_from", "lts", inputs),
        settings=settings,
        profiles=r.get("options.profiles", True),
        force=True,
        progress=lambda m: ctx.say(f"{r.name}: {m}"),
    )
    return run.files, True, ""


def _run_pump(r: Recipe, out: Path, inputs: Mapping[str, StageResult], ctx: RunContext):
    from checkvalve.workflow.stages import predict_pump

    run = predict_pump(
        [inputs[n] for n in r.needs["inputs.calibrations"]],
        r.get("predictions.conditions"),
        out,
        overlays=r.files.get("inputs.params", ()),
        samples=ctx.samples or r.get("predictions.samples", 200),
        seed=r.get("predictions.seed", 0),
        scheduler=ctx.scheduler,
        workers=ctx.workers,
        say=lambda m: ctx.say(f"{r.name}: {m}"),
    )
    return run.files, True, ""


def _run_design_cd(r: Recipe, out: Path, inputs: Mapping[str, StageResult], ctx: RunContext):
    from checkvalve.workflow.design_stages import plan_cd

    run = plan_cd(
        r.file("inputs.data"),
        out,
        fit=_result_from(r, "inputs.fit_from", "cd", inputs),
        overlays=r.files.get("inputs.params", ()),
        points=r.get("design.points"),
        criterion=r.get("design.criterion", "I"),
        flow_max=r.get("design.flow_max"),
        flow_min=r.get("design.flow_min"),
        conditions=r.get("design.conditions"),
        force=True,
    )
    return run.files, True, ""


def _run_design_contact(r: Recipe, out: Path, inputs: Mapping[str, StageResult], ctx: RunContext):
    from checkvalve.workflow.design_stages import plan_contact

    run = plan_contact(
        r.get("design.valve"),
        out,
        fit=_result_from(r, "inputs.fit_from", "contact", inputs),
        candidates=r.file("inputs.candidates") if r.get("inputs.candidates") else None,
        revolutions=r.get("design.revolutions", 10),
        free=r.get("design.free"),
        target=r.get("design.target"),
        overlays=r.files.get("inputs.params", ()),
        force=True,
        progress=lambda m: ctx.say(f"{r.name}: {m}"),
    )
    return run.files, True, ""


_RUNNERS = {
    "import": _run_import,
    "refractive": _run_refractive,
    "lts": _run_lts,
    "cd": _run_cd,
    "contact": _run_contact,
    "design_cd": _run_design_cd,
    "design_contact": _run_design_contact,
    "pump": _run_pump,
}


# ----------------------------------------------------------------------------------------------
# running
# ----------------------------------------------------------------------------------------------


def _extra(recipe: Recipe, ctx: RunContext) -> dict:
    return {"samples": ctx.samples} if recipe.kind == "pump" and ctx.samples else {}


def print_progress(message: str) -> None:
    """Progress on stderr (what the command line shows; module level, so that worker processes can use it).
    One write per line: the pump's thread and the main thread never mix their lines.

    Parameters
    ----------
    message : str
        One line; it is printed indented by two spaces.
    """
    sys.stderr.write(f"  {message}\n")
    sys.stderr.flush()


def _execute(recipe: Recipe, out: Path, inputs: Mapping[str, StageResult], ctx: RunContext):
    """Run one recipe into ``out`` (its ``.partial/`` folder): (files, ok, message, wall time). Bad input
    raises, naming the recipe, and leaves no file."""
    t0 = time.perf_counter()
    try:
        files, ok, message = _RUNNERS[recipe.kind](recipe, out, inputs, ctx)
    except CheckvalveError as exc:
        if exc.exit_code == 2:  # bad input: stop, naming the recipe
            shutil.rmtree(out, ignore_errors=True)
            raise type(exc)(f"{recipe.path}: {exc}") from None
        files, ok, message = (), False, str(exc)
    return tuple(Path(f).name for f in files), ok, message, time.perf_counter() - t0


def _partial(recipe: Recipe, ctx: RunContext) -> Path:
    return ctx.out_root / recipe.name / _PARTIAL


def _inputs(recipe: Recipe, done: Mapping[str, StageResult]) -> dict[str, StageResult]:
    return {n: done[n] for n in recipe.upstream()}


def _settle(
    name: str, recipes: Mapping[str, Recipe], done: dict[str, StageResult], ctx: RunContext, strict_upstream: bool
) -> tuple[Recipe, str] | None:
    """A recipe whose inputs are done: recorded in ``done`` as skipped (an input did not succeed) or from the
    cache (None), or its folder prepared for a run: (the recipe, its content hash)."""
    r = recipes[name]
    out = ctx.out_root / name
    digest = content_hash(r, {n: done[n].hash for n in r.upstream()}, _extra(r, ctx))
    bad = [(k, n) for k, names in r.needs.items() for n in names if not done[n].ok]
    if bad:
        key, n = bad[0]
        why = f"the earlier result {n!r} {done[n].status}" + (f": {done[n].message}" if done[n].message else "")
        if strict_upstream:
            raise r.error(key, why)
        done[name] = StageResult(
            name=name, kind=r.kind, status="skipped", hash=digest, message=why, out_dir=out, created=utc_now()
        )
        ctx.say(f"{name}: skipped ({why})")
        return None
    cached = None if ctx.force else _load_record(out, digest)
    if cached is not None:
        done[name] = cached
        ctx.say(f"{name}: {cached.status} (cached, inputs unchanged; {cached.wall_time_s:.1f} s when it ran)")
        return None
    _prepare(out, name, ctx)
    return r, digest


def _finish(recipe: Recipe, digest: str, outcome: tuple, ctx: RunContext, done: dict[str, StageResult]) -> None:
    """A recipe that ran (``outcome``: what :func:`_execute` returned): its record and files put in place
    (:func:`_install`) and the stage, its main result loaded, recorded in ``done``."""
    files, ok, message, wall = outcome
    out = ctx.out_root / recipe.name
    stage = StageResult(
        name=recipe.name,
        kind=recipe.kind,
        status="ok" if ok else "failed",
        hash=digest,
        message=message,
        out_dir=out,
        files=files,
        wall_time_s=wall,
        created=utc_now(),
        inputs={k: tuple(FileRef(**f) for f in fs) for k, fs in recipe.input_files.items()},
    )
    _install(stage, ctx)
    done[recipe.name] = replace(stage, data=_main_result(out, recipe.kind))
    ctx.say(f"{recipe.name}: {stage.status} in {wall:.1f} s" + (f" ({message})" if message else ""))


def run_recipes(
    recipes: Mapping[str, Recipe],
    targets: Sequence[str] | None = None,
    ctx: RunContext | None = None,
    strict_upstream: bool = False,
) -> dict[str, StageResult]:
    """Run ``targets`` (default: every recipe) and what they need, in dependency order, from the cache
    where the inputs are unchanged. Returns the stages by name, in the order the runner saw them finish
    (recipes found finished together: in the order they started).

    Each recipe starts as soon as every recipe it reads is done (skipped or from the cache at once). With
    ``ctx.workers`` (default: one per core) of at least 2, recipes that can run at the same time run side by
    side: the pump recipe in a thread of this process, since it has a process pool (or a cluster) of its
    own, at most one at a time; the others in one pool of that many processes, opened when two recipes first
    overlap (the contact fits). A recipe that is the only one to run runs in this process, as does every
    recipe, one after the other in the order they became ready, with ``workers=1``. A recipe's bad input
    stops the run: recipes not yet started never start, those running are waited for (their files stay in
    ``.partial/``, which the next run removes), then the error is raised.
    ``strict_upstream``: an input recipe that failed raises :class:`ParameterError` naming the recipe
    and the key (``calibrate run``); otherwise the recipe is recorded as ``skipped`` (``calibrate report``).

    Parameters
    ----------
    recipes : Mapping of str to Recipe
        The recipes by name (:func:`checkvalve.workflow.recipes.load_recipes`).
    targets : sequence of str or None, optional
        The recipes to run, with what they need; ``None`` or empty for all.
    ctx : RunContext or None, optional
        Output folder, options, progress and executor settings; default ``RunContext()``.
    strict_upstream : bool, optional
        Raise instead of skipping when an input recipe did not succeed.

    Returns
    -------
    dict of str to StageResult
        The stages by name, with their main results loaded as ``data``.

    Raises
    ------
    ParameterError
        If an input recipe failed or was skipped and ``strict_upstream`` is true, or a recipe's input is
        bad (the message then names the recipe's file).
    DatasetError
        If a recipe's data file cannot be read as its kind expects (named likewise).
    OutputExistsError
        If a recipe's output folder is a file, or holds another command's results (its owner record), or a
        file that a recipe would write and that no record lists as the recipe's.
    """
    ctx = ctx or RunContext()
    workers = ctx.workers or os.cpu_count() or 1
    child = replace(ctx, progress=print_progress if ctx.progress else None)  # what a pool worker can pickle
    done: dict[str, StageResult] = {}
    pending = dependency_order(recipes, list(targets) if targets else None)
    queued: list[tuple[Recipe, str]] = []  # ready, folder prepared, not started
    running: dict[Future, tuple[Recipe, str]] = {}
    with ExitStack() as stack:  # the pool and the pump's thread, shut down (waited for) at the end
        pool = thread = None
        try:
            while pending or queued or running:
                while ready := [n for n in pending if all(u in done for u in recipes[n].upstream())]:
                    pending = [n for n in pending if n not in ready]
                    for name in ready:
                        if job := _settle(name, recipes, done, ctx, strict_upstream):
                            queued.append(job)
                if queued and not running and (workers < 2 or len(queued) == 1):  # nothing to run beside it
                    r, digest = queued.pop(0)
                    ctx.say(f"{r.name}: running ({r.kind})")
                    _finish(r, digest, _execute(r, _partial(r, ctx), _inputs(r, done), ctx), ctx, done)
                    continue
                for job in list(queued):
                    r = job[0]
                    pumps = [k.kind == "pump" for k, _ in running.values()]
                    if r.kind == "pump":
                        if any(pumps):
                            continue
                        if thread is None:
                            thread = stack.enter_context(ThreadPoolExecutor(1, thread_name_prefix="checkvalve-pump"))
                        future = thread.submit(_execute, r, _partial(r, ctx), _inputs(r, done), ctx)
                    else:
                        if pumps.count(False) >= workers:
                            continue
                        if pool is None:
                            from checkvalve.workflow.executors import open_executor

                            pool = stack.enter_context(open_executor(workers=workers))
                        future = pool.submit(_execute, r, _partial(r, ctx), _inputs(r, done), child)
                    ctx.say(f"{r.name}: running ({r.kind})")
                    queued.remove(job)
                    running[future] = job
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in [f for f in running if f in finished]:  # in the order they started
                    r, digest = running.pop(future)
                    _finish(r, digest, future.result(), ctx, done)
        except BaseException:
            for future in running:
                future.cancel()
            if left := [r.name for f, (r, _) in running.items() if not f.done()]:
                ctx.say(f"stopping: waiting for {', '.join(left)} to end")
            raise
    return done


def require_targets(recipes: Mapping[str, Recipe], targets: Sequence[str]) -> None:
    """Check that every target names a recipe, before anything runs.

    Parameters
    ----------
    recipes : Mapping of str to Recipe
        The recipes by name.
    targets : sequence of str
        The recipe names asked for.

    Raises
    ------
    ParameterError
        If a target is not the name of a recipe.
    """
    for t in targets:
        if t not in recipes:
            raise ParameterError(f"no recipe {t!r} (recipes: {', '.join(recipes)})")
