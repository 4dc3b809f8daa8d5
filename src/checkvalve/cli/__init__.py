"""The ``calibrate`` command line. Argument parsing only: each subcommand calls the library.

Exit codes: 0 success, 2 bad input (unknown condition or key, bad value, bad file), 1 solver failure
or a periodic solution that did not converge. Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Sequence

from checkvalve.cli.commands import COMMANDS
from checkvalve.cli.parser import build_parser
from checkvalve.errors import CheckvalveError

__all__ = ["main"]

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``) and return the exit code.

    Sets ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` and ``MKL_NUM_THREADS`` to 1 unless the user has
    set them, configures logging to stderr (INFO with ``--verbose``), and runs the subcommand.

    Parameters
    ----------
    argv : sequence of str or None, optional
        The arguments after the program name; None reads ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code: 0 on success (and for ``--help`` / ``--version``), 2 for a usage error or bad
        input (:class:`~checkvalve.errors.ParameterError`, :class:`~checkvalve.errors.DatasetError`,
        :class:`~checkvalve.errors.OutputExistsError`), 1 for a solver or estimation failure, a
        periodic solution or Cd fit that did not converge, or a workflow recipe that did not succeed.
        A :class:`~checkvalve.errors.CheckvalveError` is printed as one line on stderr, never raised; so is
        an :class:`OSError` from a path (a read-only or full output folder: exit code 2, naming the file).
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help, --version or a usage error
        return int(exc.code or 0)
    args.argv = list(argv if argv is not None else sys.argv[1:])  # as given, for the record of the run
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s", stream=sys.stderr
    )
    # one BLAS thread per process: the solvers' matrices are small, and BLAS threads only fight over
    # the two cores with the worker processes (the user's own setting wins)
    for var in _THREAD_VARIABLES:
        os.environ.setdefault(var, "1")
    try:
        return COMMANDS[args.command](args)
    except CheckvalveError as exc:
        print(f"calibrate: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:  # the last resort for a path the readers and writers did not name themselves
        print(f"calibrate: error: {_os_error(exc)}", file=sys.stderr)
        return 2


def _os_error(exc: OSError) -> str:
    """``<file>: <reason>`` for an operating-system error on a user's path (a read-only or full folder)."""
    files = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f is not None)
    reason = exc.strerror or str(exc)
    return f"{files}: {reason}" if files else f"{reason} (writing or reading a file given on the command line)"
