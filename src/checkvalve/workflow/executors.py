"""Where the Monte Carlo solves run: local processes, or a Dask distributed cluster.

Both give a ``concurrent.futures``-style executor (``submit`` returning futures), so the code that
uses it does not know which it has. The numbers do not depend on the choice: every task is a pure
function of its arguments (see :mod:`checkvalve.prediction`).

A local worker ends when the process that started it dies, even by ``kill -9``: on Linux the kernel
sends it SIGKILL (``prctl(PR_SET_PDEATHSIG)``); elsewhere a watchdog thread in the worker sees its
parent change and exits. No worker outlives a killed ``calibrate report`` to write into its folders.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

from checkvalve.errors import ParameterError

__all__ = ["open_executor", "check_scheduler"]

_CONNECT_TIMEOUT_S = 10
_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_WATCHDOG_PERIOD_S = 0.5  # how often a worker without PR_SET_PDEATHSIG looks at its parent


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
    with ProcessPoolExecutor(
        max_workers=n, mp_context=context, initializer=_start_worker, initargs=(os.getpid(),)
    ) as pool:
        yield pool


def _start_worker(parent: int) -> None:
    """In a local worker: end with the ``parent`` process (:func:`_end_with_parent`), and standard output to
    /dev/null. CasADi prints a failed integrator's inputs there (pages of numbers); the failure itself
    comes back as the task's result or exception, and progress goes to standard error."""
    _end_with_parent(parent)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)


def _end_with_parent(parent: int) -> None:
    """Make this process end when ``parent`` dies: SIGKILL from the kernel on Linux, else a watchdog
    thread; and end now if the parent is already gone (it died before the request was made)."""
    if not _kernel_kills_orphan():
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="parent-watchdog").start()
    if os.getppid() != parent:
        os._exit(1)


def _kernel_kills_orphan() -> bool:
    """Ask Linux for SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG, SIGKILL)``); False elsewhere
    or if the call fails."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    """Exit the process as soon as its parent is no longer ``parent`` (it died; the orphan was adopted)."""
    while os.getppid() == parent:
        time.sleep(_WATCHDOG_PERIOD_S)
    os._exit(1)
