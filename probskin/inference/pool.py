"""Blocks of frames on worker processes, in order, stopped promptly by Ctrl-C.

The sampler and the leave-one-out refits hand independent blocks to a process pool. Workers
ignore SIGINT (the main process owns Ctrl-C, so a terminal's interrupt does not print a
traceback from every worker) and die with the main process (Linux ``PR_SET_PDEATHSIG``).
On an interrupt or an error the queued blocks are cancelled and the running ones ended at
once, instead of being waited for.
"""

from __future__ import annotations

import collections
import signal
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterable, Iterator, Sequence

__all__ = ["ordered_map", "die_with_parent"]

#: ``prctl`` option: the signal a Linux process gets when its parent dies.
PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Have the kernel SIGKILL this process when its parent dies (Linux; elsewhere nothing)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass


def _init_worker() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()


def ordered_map(fn: Callable, tasks: Sequence, jobs: int) -> Iterator:
    """``fn(task)`` for every task, yielded in order as they finish.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to the workers).
    tasks : sequence
    jobs : int
        Worker processes; 1 (or a single task) runs in this process.

    Yields
    ------
    The results, in the order of ``tasks``.
    """
    if jobs <= 1 or len(tasks) <= 1:
        yield from map(fn, tasks)
        return
    pool = ProcessPoolExecutor(min(jobs, len(tasks)), initializer=_init_worker)
    futures = collections.deque(pool.submit(fn, task) for task in tasks)
    try:
        while futures:
            # a result is let go as soon as it is handed on: memory stays bounded by a few
            # blocks however long the trial (keeping the futures kept every block's draws)
            result = futures.popleft().result()
            yield result
            del result
    except BaseException:
        _stop(pool, futures)
        raise
    finally:
        pool.shutdown(wait=True)


def _stop(pool: ProcessPoolExecutor, futures: Iterable) -> None:
    for future in futures:
        future.cancel()
    # the running blocks would finish first otherwise; their results are not wanted
    for process in list(getattr(pool, "_processes", {}).values()):
        process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
