"""The local executor: units in this process (``jobs=1``) or on worker processes that die with it.

Workers are plain ``multiprocessing`` processes (forkserver where available, so they start
warm from :data:`PRELOAD`), each given one unit at a time over a pipe: no unit is queued in
advance, so after Ctrl-C nothing new starts. The guarantees:

- *Prompt interrupt*: workers ignore SIGINT (Ctrl-C reaches the whole process group); the
  main process stops handing out units, asks the running ones to stop (SIGTERM, which a
  worker turns into ``SystemExit`` so :func:`probskin.batch.units.run_unit` removes its
  temporary folder), waits :data:`GRACE_S` and kills what is left. The running units are
  discarded.
- *No orphans*: a worker exits as soon as the main process is gone, however it went (even
  SIGKILL): a thread blocks on a pipe whose only writer is the main process, and reads EOF
  when it dies; on Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` backs this up.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from contextlib import contextmanager
from typing import Callable, Sequence

from probskin.batch.units import Unit, crash_outcome, run_unit

#: Thread-count variables set to 1 in worker processes (unless already set), so that
#: numpy's BLAS and OpenMP do not oversubscribe the cores the workers share.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
                    "NUMEXPR_NUM_THREADS")
#: Modules imported once by the fork server, so workers start warm.
PRELOAD = ("probskin.batch", "probskin.estimation", "probskin.inference", "probskin.compare")
#: Seconds a stopped worker has to remove its temporary folder before it is killed.
GRACE_S = 5.0


def _exit_when_parent_dies(alive) -> None:
    """Exit this worker as soon as the main process is gone (``alive``: its pipe's read end)."""
    def watch():
        try:
            alive.recv()
        except (EOFError, OSError):
            pass
        os._exit(1)  # the main process is gone: stop writing into its output folder now

    from probskin.inference.pool import die_with_parent

    threading.Thread(target=watch, name="probskin-parent-watch", daemon=True).start()
    die_with_parent()  # where it is unavailable, the pipe above still ends the worker


def _raise_exit(signum, frame):
    raise SystemExit(128 + signum)


def init_worker() -> None:
    """One BLAS/OpenMP thread per worker; Ctrl-C left to the main process; SIGTERM stops the unit."""
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_exit)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


def _worker(conn, alive) -> None:
    """A worker's loop: receive a unit, run it, send its outcome; ``None`` or EOF ends it."""
    init_worker()
    _exit_when_parent_dies(alive)
    while True:
        try:
            unit = conn.recv()
        except (EOFError, OSError):
            return
        if unit is None:
            return
        try:
            outcome = run_unit(unit)
        except Exception as err:  # noqa: BLE001 - reported as the unit's failure
            outcome = crash_outcome(unit, err)
        conn.send(outcome)


@contextmanager
def _single_threaded_children():
    """Set the :data:`THREAD_VARIABLES` left unset to 1 while worker processes start."""
    unset = [name for name in THREAD_VARIABLES if name not in os.environ]
    os.environ.update({name: "1" for name in unset})
    try:
        yield
    finally:
        for name in unset:
            os.environ.pop(name, None)


def _context():
    import multiprocessing

    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(list(PRELOAD))
    return ctx


class _Pool:
    """Worker processes handed one unit at a time."""

    def __init__(self, n: int):
        self.ctx = _context()
        self.alive_r, self.alive_w = self.ctx.Pipe(duplex=False)
        self.workers: dict = {}  # connection -> process
        self.busy: dict = {}  # connection -> unit
        with _single_threaded_children():
            for _ in range(n):
                self.start_worker()

    def start_worker(self):
        parent, child = self.ctx.Pipe()
        process = self.ctx.Process(target=_worker, args=(child, self.alive_r), daemon=True, name="probskin-unit")
        process.start()
        child.close()
        self.workers[parent] = process
        return parent

    def give(self, conn, unit: Unit) -> None:
        conn.send(unit)
        self.busy[conn] = unit

    def retire(self, conn) -> None:
        process = self.workers.pop(conn)
        try:
            conn.send(None)
        except OSError:
            pass
        conn.close()
        process.join(timeout=GRACE_S)

    def stop(self) -> None:
        """Stop the running units (SIGTERM, then SIGKILL after :data:`GRACE_S`) and every worker."""
        for conn, process in self.workers.items():
            if conn in self.busy and process.is_alive():
                process.terminate()
            else:
                try:
                    conn.send(None)
                except OSError:
                    pass
        deadline = time.monotonic() + GRACE_S
        for process in self.workers.values():
            process.join(timeout=max(0.0, deadline - time.monotonic()))
        for process in self.workers.values():
            if process.is_alive():
                process.kill()
                process.join(timeout=1.0)
        self.close()

    def close(self) -> None:
        for conn in self.workers:
            conn.close()
        for process in self.workers.values():
            process.join(timeout=GRACE_S)
        self.workers.clear()
        self.busy.clear()
        self.alive_w.close()
        self.alive_r.close()


def run_local(units: Sequence[Unit], jobs: int, done: Callable[[dict], None], on_stop: Callable[[], None]) -> None:
    """Run ``units`` here (``jobs == 1``) or on ``jobs`` worker processes.

    Parameters
    ----------
    units : sequence of Unit
        In the order to start them.
    jobs : int
    done : callable
        Called with each unit's outcome as it finishes.
    on_stop : callable
        Called first on Ctrl-C (it tells units of this run not to start or publish).

    Raises
    ------
    KeyboardInterrupt
        After every running unit has been stopped and discarded and its worker has exited;
        no unit not yet started is started.
    """
    if jobs == 1:
        try:
            for unit in units:
                done(run_unit(unit))
        except KeyboardInterrupt:
            on_stop()
            raise
        return
    from multiprocessing.connection import wait

    queue = list(units)
    pool = _Pool(min(jobs, len(queue)))
    try:
        for conn in list(pool.workers):
            if queue:
                pool.give(conn, queue.pop(0))
            else:
                pool.retire(conn)
        while pool.busy:
            for conn in wait(list(pool.busy), timeout=1.0):
                unit = pool.busy.pop(conn)
                try:
                    outcome = conn.recv()
                except (EOFError, OSError) as err:  # the worker died (killed, out of memory, a crash)
                    process = pool.workers.pop(conn)
                    process.join(timeout=GRACE_S)
                    conn.close()
                    outcome = crash_outcome(unit, err if process.exitcode is None
                                            else ChildProcessError(f"exit code {process.exitcode}"))
                    if queue:
                        conn = pool.start_worker()
                done(outcome)
                if conn in pool.workers:
                    if queue:
                        pool.give(conn, queue.pop(0))
                    else:
                        pool.retire(conn)
    except KeyboardInterrupt:
        on_stop()
        pool.stop()
        raise
    finally:
        pool.close()
