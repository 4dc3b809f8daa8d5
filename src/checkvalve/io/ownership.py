"""Who wrote a result folder, and what a command may replace there.

Every result folder a command writes holds an owner record, ``.checkvalve.json``: the command, the
recipe (for a folder of ``calibrate run`` / ``calibrate report``), checkvalve's version, the time, and
the files it wrote. A command replaces or removes only files that its own record lists; a folder that
another command owns is refused with the folder and its record named, and a file that no record lists
is never replaced or removed (the error names it). The record is written before the files it lists take
their names, so a file whose writing was interrupted is still known as the command's.

A standalone command's folder holds one result set: with ``force``, a new set replaces the earlier one
as a whole (a file of the earlier set that the new one does not have, such as the overlay of a fit that
converged before and not now, is removed), after every new file was written.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from checkvalve import __version__
from checkvalve.errors import DatasetError, OutputExistsError
from checkvalve.io.output import check_output_folder, utc_now, write_files
from checkvalve.schemas import Record, entry

__all__ = [
    "OWNER_FILE",
    "STAGE_RECORD",
    "OwnerRecord",
    "read_owner",
    "write_owner",
    "owned_files",
    "check_result_folder",
    "write_result_set",
    "claim_files",
]

#: the owner record of a result folder
OWNER_FILE = ".checkvalve.json"
#: the record of a recipe's run in its folder (:mod:`checkvalve.workflow.runner`), also a sign of its owner
STAGE_RECORD = "stage.json"


@dataclass(frozen=True)
class OwnerRecord(Record):
    """A result folder's owner: the command (``"calibrate cd"``), the recipe if the folder is a recipe's,
    the files it wrote there, checkvalve's version and when (UTC)."""

    command: str
    files: tuple[str, ...]
    stage: str | None = entry(optional=True, default=None)
    checkvalve: str = __version__
    created: str = field(default_factory=utc_now)


def read_owner(folder: str | Path) -> OwnerRecord | None:
    """The owner record of ``folder``, or None if it has none.

    Parameters
    ----------
    folder : str or pathlib.Path
        The result folder.

    Returns
    -------
    OwnerRecord or None
        The record, or None where ``.checkvalve.json`` does not exist.

    Raises
    ------
    checkvalve.errors.OutputExistsError
        If the record cannot be read as one (named, with what to do).
    """
    path = Path(folder) / OWNER_FILE
    if not path.is_file():
        return None
    try:
        return OwnerRecord.from_json(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, DatasetError) as exc:
        raise OutputExistsError(
            f"{path}: not an owner record checkvalve can read ({exc}); the folder's files are not known as "
            "checkvalve's: choose another output folder (--out), or remove the record if they are yours to replace"
        ) from None


def write_owner(folder: str | Path, record: OwnerRecord) -> None:
    """Write (or replace) the owner record of ``folder``, atomically.

    Parameters
    ----------
    folder : str or pathlib.Path
        The result folder (created if needed).
    record : OwnerRecord
        Its new record.
    """
    write_files({Path(folder) / OWNER_FILE: lambda p: p.write_text(record.to_json(), encoding="utf-8")}, True)


def owned_files(folder: str | Path, command: str, stage: str | None = None) -> set[str]:
    """The files of ``folder`` that ``command`` (for a recipe's folder: the recipe ``stage``) owns, after
    checking that nobody else owns the folder.

    A folder without a record is nobody's (its files are no command's), unless it holds a recipe's
    ``stage.json`` (a folder of ``calibrate run`` from before the records): that is a recipe's folder.

    Parameters
    ----------
    folder : str or pathlib.Path
        The result folder.
    command : str
        The command asking (``"calibrate cd"``).
    stage : str or None, optional
        The recipe whose folder this is meant to be (for ``calibrate run`` / ``calibrate report``).

    Returns
    -------
    set of str
        The names of the files the record lists (empty without a record).

    Raises
    ------
    checkvalve.errors.OutputExistsError
        If another command or recipe owns the folder; the message names it and its record.
    """
    folder = Path(folder)
    record = read_owner(folder)
    if record is None:
        if stage is None and (folder / STAGE_RECORD).is_file():
            raise OutputExistsError(
                f"{folder}: holds the results of a recipe ({STAGE_RECORD}); "
                f"give {command} another output folder (--out)"
            )
        return set()
    if record.stage == stage and (stage is not None or record.command == command):
        return set(record.files)
    owner = f"recipe {record.stage!r} ({record.command})" if record.stage else record.command
    mine = f"recipe {stage!r}" if stage else command
    raise OutputExistsError(
        f"{folder}: holds the results of {owner}, see its {OWNER_FILE}; give {mine} another output folder (--out)"
    )


def check_result_folder(folder: str | Path, command: str, force: bool = False, stage: str | None = None) -> set[str]:
    """Check, before any work, that ``command`` may write its result set into ``folder``.

    The folder must be absent or a folder, writable (:func:`checkvalve.io.output.check_output_folder`),
    not another command's or a recipe's (:func:`owned_files`), and, without ``force``, free of an
    earlier result of the command.

    Parameters
    ----------
    folder : str or pathlib.Path
        The output folder.
    command : str
        The command that writes (``"calibrate cd"``).
    force : bool, optional
        Whether an earlier result of the command may be replaced (``--force``).
    stage : str or None, optional
        The recipe whose folder this is (for ``calibrate run`` / ``calibrate report``).

    Returns
    -------
    set of str
        The files of the earlier result set (those the command's record lists).

    Raises
    ------
    checkvalve.errors.OutputExistsError
        If the folder is a file or something else, another command's or a recipe's, or holds an earlier
        result and ``force`` is false.
    checkvalve.errors.ParameterError
        If the folder cannot be written.
    """
    folder = check_output_folder(folder)
    earlier = owned_files(folder, command, stage)
    present = sorted(n for n in earlier if (folder / n).exists())
    if present and not force:
        raise OutputExistsError(f"{folder}: the result files already exist ({', '.join(present)}); use --force")
    return earlier


def write_result_set(
    folder: str | Path,
    writers: Mapping[str, Callable[[Path], None]],
    command: str,
    force: bool = False,
    stage: str | None = None,
) -> list[Path]:
    """Write a command's result set into ``folder``: all new files or none, then the earlier set's
    leftovers removed, with the owner record listing the files.

    Order: the checks of :func:`check_result_folder`, and that no file to write exists unless the record
    lists it; every writer (:func:`checkvalve.io.output.write_files`, into temporary files); the record,
    listing the earlier and the new files, renamed into place before them; the earlier set's files that
    the new one lacks removed; the record listing the new files.

    Parameters
    ----------
    writers : mapping of str to callable
        Each file's name in ``folder`` and its writer (as for :func:`checkvalve.io.output.write_files`).
    folder, command, force, stage
        As for :func:`check_result_folder`.

    Returns
    -------
    list of pathlib.Path
        The files written, in the order given.

    Raises
    ------
    checkvalve.errors.OutputExistsError
        As :func:`check_result_folder`, or if a file to write exists and is not the command's.
    checkvalve.errors.ParameterError
        If the folder cannot be written.
    """
    folder = Path(folder)
    earlier = check_result_folder(folder, command, force, stage)
    for name in writers:
        if (folder / name).exists() and name not in earlier:
            raise OutputExistsError(
                f"{folder / name}: exists and was not written by {f'recipe {stage!r}' if stage else command} "
                f"(no {OWNER_FILE} lists it); "
                "move it away or choose another output folder (--out)"
            )
    names = list(writers)
    claim = OwnerRecord(command, tuple(dict.fromkeys([*sorted(earlier), *names])), stage)
    targets = {folder / OWNER_FILE: lambda p: p.write_text(claim.to_json(), encoding="utf-8")}
    targets.update({folder / n: w for n, w in writers.items()})
    written = write_files(targets, overwrite=True)[1:]
    stale = earlier - set(names)
    if stale:
        for name in stale:
            (folder / name).unlink(missing_ok=True)
        write_owner(folder, OwnerRecord(command, tuple(names), stage))
    return written


def claim_files(folder: str | Path, names: Iterable[str], command: str, force: bool = False) -> None:
    """Record, before any work, that ``command`` will write the files ``names`` into ``folder`` (the
    report's ``index.html`` and ``results.json``), which another writer then writes.

    Parameters
    ----------
    folder : str or pathlib.Path
        The output folder.
    names : iterable of str
        The files' names.
    command : str
        The command (``"calibrate report"``).
    force : bool, optional
        Take over existing files that no record lists (``--force``).

    Raises
    ------
    checkvalve.errors.OutputExistsError
        If the folder is a file or another command's or a recipe's, or one of the files exists, is not
        the command's, and ``force`` is false.
    checkvalve.errors.ParameterError
        If the folder cannot be written.
    """
    folder = check_output_folder(folder)
    owned = owned_files(folder, command)
    names = list(names)
    alien = [n for n in names if (folder / n).exists() and n not in owned]
    if alien and not force:
        raise OutputExistsError(
            f"{folder / alien[0]}: exists and was not written by {command} (no {OWNER_FILE} lists it); "
            "move it away, choose another output folder (--out), or use --force to replace it"
        )
    if not set(names) <= owned:
        write_owner(folder, OwnerRecord(command, tuple(dict.fromkeys([*sorted(owned), *names]))))
