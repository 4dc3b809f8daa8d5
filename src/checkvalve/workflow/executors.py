"""Where the Monte Carlo solves run: local processes, or a Dask distributed cluster.

Both give a ``concurrent.futures``-style executor (``submit`` returning futures), so the code that
uses it does not know which it has. The numbers do not depend on the choice: every task is a pure
function of its arguments (see :mod:`checkvalve.prediction`).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator
from contextlib import contextmanager

from checkvalve.errors import ParameterError

__all__ = ["open_executor", "check_scheduler"]

_CONNECT_TIMEOUT_S = 10


def check_scheduler(scheduler: str) -> None:
    """Connect to a Dask scheduler and disconnect: a wrong address fails before any work is done.

    Parameters
    ----------
    scheduler : str
        The scheduler's address, such as ``tcp://HOST:PORT``.

    Raises
    ------
    ParameterError
        If ``distributed`` is not installed or the scheduler cannot be reached within 10 s.
    """
    with open_executor(scheduler):
        pass


@contextmanager
def open_executor(scheduler: str | None = None, workers: int | None = None) -> Iterator:
    """An executor: a Dask ``Client(scheduler).get_executor()`` when ``scheduler`` is an address such as
    ``tcp://HOST:PORT``, else a pool of ``workers`` local processes (default: one per core).

    Local processes are started with ``spawn`` (a clean interpreter each; CasADi and CVODES state is
    never forked), so a script that calls this must guard its entry point with
    ``if __name__ == "__main__":``, as the ``calibrate`` command does.

    Parameters
    ----------
    scheduler : str or None, optional
        A Dask scheduler's address; ``None`` or empty for local processes.
    workers : int or None, optional
        The number of local processes (ignored with a scheduler); default: one per core.

    Yields
    ------
    concurrent.futures.Executor
        The executor, shut down (or the Dask client closed) when the ``with`` block ends.

    Raises
    ------
    ParameterError
        If ``distributed`` is not installed or the scheduler cannot be reached within 10 s.
    """
    if scheduler:
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - distributed is a dependency
            raise ParameterError("--scheduler needs the 'distributed' package (pip install distributed)") from None
        try:
            client = Client(scheduler, timeout=_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler ({exc})") from None
        try:
            yield client.get_executor()
        finally:
            client.close()
        return
    from concurrent.futures import ProcessPoolExecutor

    n = workers or os.cpu_count() or 1
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=n, mp_context=context, initializer=_quiet_stdout) as pool:
        yield pool


def _quiet_stdout() -> None:
    """In a local worker: standard output to /dev/null. CasADi prints a failed integrator's inputs
    there (pages of numbers); the failure itself comes back as the task's result or exception, and
    progress goes to standard error."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)
