"""Local parallel work: tasks on worker processes that die with this one, stopped within seconds.

One mechanism serves both kinds of local parallel work: the sampler's and the leave-one-out
refits' blocks of frames (:func:`ordered_map`, results in the order of the tasks) and
``probskin batch``'s units (:func:`probskin.batch.local.run_local`, outcomes as they finish, a
crashed unit reported as its failure). :class:`WorkerPool` is plain ``multiprocessing``
processes, each handed one task at a time over its own pipe; nothing is queued in a worker in
advance, so after Ctrl-C no new task starts, and no hidden thread of the pool's own can be left
waiting on a worker. The guarantees:

- *Prompt interrupt*: workers ignore SIGINT (a terminal's Ctrl-C reaches the whole process
  group); the main process holds Ctrl-C as a flag while it waits for a worker
  (:func:`held_interrupt`) and raises it within :data:`POLL_S`. Leaving the pool by an
  exception ends the running tasks (SIGTERM, SIGKILL after :data:`GRACE_S`); their results are
  discarded.
- *No orphans*: a worker exits as soon as the main process is gone, however it went (even
  SIGKILL): a thread blocks on a pipe whose only writer is the main process and reads end of
  file when it dies; on Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` backs this up.
- *Single-threaded BLAS*: the thread-count variables (:data:`THREAD_VARIABLES`) left unset are
  1 in the workers, so that the workers do not oversubscribe the cores they share.
- *A dead worker is one task's failure*: a worker that dies (killed, out of memory), also
  while it sends a result, ends its pipe; its task is reported failed and a fresh worker takes
  the next task.

The workers start either from this process (the platform's default start method: fork on
Linux, so they inherit what the sampler built before, its compiled density) or, for the
batch, from a fork server that imported the modules named once (``warm``).

While the main process waits for a worker, Ctrl-C only sets a flag that the wait checks
(:func:`held_interrupt`): Python raises ``KeyboardInterrupt`` in whatever code runs next, and
when that is a weakref callback or a finaliser the exception is printed as "ignored" and lost,
leaving the process waiting on its workers.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
import traceback
from typing import Any, Callable, Iterator, Sequence

from probskin.interrupts import Terminated, check_interrupted, raise_interrupted, raise_terminated

__all__ = ["WorkerPool", "ordered_map", "die_with_parent", "held_interrupt"]

#: Seconds between two looks at the interrupt flag while waiting for a worker.
POLL_S = 0.05
#: Seconds a stopped worker has to end (a batch unit removes its temporary folder) before it
#: is killed.
GRACE_S = 5.0
#: Thread-count variables set to 1 in worker processes (unless already set), so that
#: numpy's BLAS and OpenMP do not oversubscribe the cores the workers share.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
                    "NUMEXPR_NUM_THREADS")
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


class _Flag:
    """A SIGINT (and SIGTERM) handler that only records that the signal came."""

    def __init__(self):
        self.hit = False
        self.terminated = False

    def __call__(self, signum, frame=None):
        self.hit = True
        self.terminated = self.terminated or signum == signal.SIGTERM

    def check(self) -> bool:
        """Whether SIGINT came; raises :class:`Terminated` if SIGTERM did, and either signal's
        exception if it came before this flag held it and was lost
        (:func:`probskin.interrupts.check_interrupted`)."""
        if self.terminated:
            raise Terminated
        check_interrupted()
        return self.hit


@contextlib.contextmanager
def held_interrupt() -> Iterator[Callable[[], bool]]:
    """Hold Ctrl-C as a flag while the context is active; raise ``KeyboardInterrupt`` on
    leaving it if SIGINT came.

    The code inside checks the flag where an interrupt is safe (between two sampler steps,
    between two waits for a worker) and raises there itself. Nested contexts share the
    outermost one's flag. It does nothing outside the main thread or where SIGINT is not
    Python's default handler or :func:`probskin.interrupts.raise_interrupted` (pool workers ignore it).

    SIGTERM is held alike where :func:`~probskin.interrupts.terminate_as_interrupt` handles it: the check then
    raises :class:`Terminated` itself, and so does leaving the context.

    Yields
    ------
    callable
        ``() -> bool``: whether SIGINT arrived (it raises :class:`Terminated` if SIGTERM did).
    """
    current = signal.getsignal(signal.SIGINT)
    if isinstance(current, _Flag):  # an outer context holds it, and raises on leaving
        yield current.check
        return
    if threading.current_thread() is not threading.main_thread() or current not in (signal.default_int_handler,
                                                                                    raise_interrupted):
        yield lambda: False
        return
    flag = _Flag()
    term = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGINT, flag)
    if term is raise_terminated:
        signal.signal(signal.SIGTERM, flag)
    try:
        yield flag.check
    finally:
        signal.signal(signal.SIGINT, current)
        if term is raise_terminated:
            signal.signal(signal.SIGTERM, term)
    if flag.terminated:  # arrived after the last check
        raise Terminated
    if flag.hit:
        raise KeyboardInterrupt


# --------------------------------------------------------------------------- the workers' side
class RemoteTraceback(Exception):
    """The traceback of an exception raised in a worker: the ``__cause__`` of the exception
    re-raised here."""

    def __str__(self):
        return "\n" + self.args[0]


def _raise_exit(signum, frame):
    raise SystemExit(128 + signum)


def _init_worker(cleanup: bool) -> None:
    """One BLAS/OpenMP thread; Ctrl-C left to the main process; SIGTERM ends the worker, by
    ``SystemExit`` if ``cleanup`` (the task's ``finally`` blocks run), else at once."""
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # a forked worker inherits the main process's handlers: SIGTERM must end it, not raise
    # Terminated in the middle of a task
    signal.signal(signal.SIGTERM, _raise_exit if cleanup else signal.SIG_DFL)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


def _exit_when_parent_dies(alive) -> None:
    """Exit this worker as soon as the main process is gone (``alive``: its pipe's read end)."""
    def watch():
        try:
            alive.recv()
        except (EOFError, OSError):
            pass
        os._exit(1)  # the main process is gone: stop writing into its output files now

    threading.Thread(target=watch, name="probskin-parent-watch", daemon=True).start()
    die_with_parent()  # where it is unavailable, the pipe above still ends the worker


def _portable(err: Exception) -> tuple[BaseException, str]:
    """``err`` (or a RuntimeError that says what it was, if it does not pickle) and its traceback."""
    import pickle

    text = "".join(traceback.format_exception(err))
    try:
        pickle.loads(pickle.dumps(err))
    except Exception:  # noqa: BLE001 - any failure to pickle or rebuild it
        err = RuntimeError(f"{type(err).__name__}: {err}")
    return err, text


def _serve(fn: Callable, conn, alive_r, alive_w, cleanup: bool) -> None:
    """A worker's loop: receive a task, send ``(True, fn(task))`` or ``(False, (error,
    traceback))``; ``None`` or end of file ends it."""
    alive_w.close()  # a forked worker's copy: the main process must hold the only one
    _init_worker(cleanup)
    _exit_when_parent_dies(alive_r)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        try:
            reply = (True, fn(task))
        except Exception as err:  # noqa: BLE001 - the caller's to raise or report
            reply = (False, _portable(err))
        try:
            conn.send(reply)  # pickled whole before a byte is written
        except (EOFError, OSError):
            return
        except Exception as err:  # noqa: BLE001 - a result that does not pickle
            conn.send((False, _portable(err)))
        del reply


# --------------------------------------------------------------------------- the main side
@contextlib.contextmanager
def _single_threaded_children():
    """Set the :data:`THREAD_VARIABLES` left unset to 1 while worker processes start."""
    unset = [name for name in THREAD_VARIABLES if name not in os.environ]
    os.environ.update({name: "1" for name in unset})
    try:
        yield
    finally:
        for name in unset:
            os.environ.pop(name, None)


def _context(warm: Sequence[str] | None):
    import multiprocessing

    if warm is None:
        return multiprocessing.get_context()
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(list(warm))
    return ctx


class WorkerPool:
    """Worker processes, each handed one task at a time; a context manager.

    Leaving the context normally lets the workers finish and exit; leaving it by an exception
    (Ctrl-C, an error, a generator closed early) ends the running tasks at once: SIGTERM, and
    SIGKILL for a worker still alive after :data:`GRACE_S`.

    Parameters
    ----------
    fn : callable
        ``fn(task)``, a module-level function (it is pickled to the workers).
    n : int
        Worker processes.
    warm : sequence of str, optional
        Start the workers from a fork server that imported these modules once (``spawn``
        where there is none): they inherit nothing of this process. By default they start
        by the platform's default method (fork on Linux: they inherit this process's state).
    cleanup : bool
        SIGTERM raises ``SystemExit`` in a worker, so that the task's ``finally`` blocks run;
        by default it ends the worker at once.
    """

    def __init__(self, fn: Callable, n: int, *, warm: Sequence[str] | None = None, cleanup: bool = False):
        self.fn, self.cleanup = fn, cleanup
        self.ctx = _context(warm)
        self.alive_r, self.alive_w = self.ctx.Pipe(duplex=False)
        self.workers: dict = {}  # connection -> process
        self.busy: dict = {}  # connection -> index of the task it runs
        for _ in range(n):
            self._start()

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is not None:
            self._stop()
        self._close()

    def _start(self):
        parent, child = self.ctx.Pipe()
        with _single_threaded_children():
            process = self.ctx.Process(target=_serve, args=(self.fn, child, self.alive_r, self.alive_w, self.cleanup),
                                       daemon=True, name="probskin-worker")
            process.start()
        child.close()
        self.workers[parent] = process
        return parent

    def _give(self, conn, index: int, task) -> None:
        self.busy[conn] = index
        with contextlib.suppress(OSError):  # a worker that died: its pipe reads end of file next
            conn.send(task)

    def _retire(self, conn) -> None:
        with contextlib.suppress(OSError):
            conn.send(None)

    def _receive(self, conn) -> tuple[bool, Any]:
        """What ``conn``'s worker sent, or ``(False, error)`` if it died before it finished."""
        try:
            ok, value = conn.recv()
        except (EOFError, OSError) as err:  # the worker died (killed, out of memory, a crash)
            process = self.workers.pop(conn)
            process.join(timeout=GRACE_S)
            conn.close()
            return False, err if process.exitcode is None else ChildProcessError(f"exit code {process.exitcode}")
        if not ok:
            value, text = value
            value.__cause__ = RemoteTraceback(text)
        return ok, value

    def _wait(self) -> list:
        """The busy workers' connections that can be read, waiting for one; Ctrl-C is raised
        within :data:`POLL_S`."""
        from multiprocessing.connection import wait

        with held_interrupt() as interrupted:
            while True:
                ready = wait(list(self.busy), timeout=POLL_S)
                if interrupted():  # (raises Terminated itself on SIGTERM)
                    raise KeyboardInterrupt
                if ready:
                    return ready

    def completed(self, tasks: Sequence, window: int | None = None) -> Iterator[tuple[int, bool, Any]]:
        """Run every task; yield ``(index, ok, value)`` for each as it finishes.

        Parameters
        ----------
        tasks : sequence
            Started in their order.
        window : int, optional
            Task ``i`` starts only once every task before ``i - window`` has finished, so that
            a caller putting the results in order holds fewer than ``window`` of them.

        Yields
        ------
        index : int
            The task's place in ``tasks``.
        ok : bool
            Whether ``value`` is the task's result.
        value
            The result, or the exception that stopped the task: the one it raised (its
            traceback in the worker as ``__cause__``), or, if its worker died,
            ``ChildProcessError`` with the exit code.
        """
        idle = list(self.workers)
        started = 0

        def hand_out():
            nonlocal started
            while idle and started < len(tasks):
                oldest = min(self.busy.values(), default=started)
                if window is not None and started >= oldest + window:
                    break
                self._give(idle.pop(), started, tasks[started])
                started += 1
            if started == len(tasks):
                while idle:
                    self._retire(idle.pop())

        hand_out()
        while self.busy:
            for conn in self._wait():
                index = self.busy.pop(conn)
                ok, value = self._receive(conn)
                if conn in self.workers:
                    idle.append(conn)
                elif started < len(tasks):
                    idle.append(self._start())
                hand_out()  # before the result is handed on: no worker waits for the caller
                yield index, ok, value
                del value

    def _stop(self) -> None:
        """End the running tasks (SIGTERM, then SIGKILL after :data:`GRACE_S`) and every worker."""
        for conn, process in self.workers.items():
            if conn in self.busy and process.is_alive():
                process.terminate()
            else:
                self._retire(conn)
        deadline = time.monotonic() + GRACE_S
        for process in self.workers.values():
            process.join(timeout=max(0.0, deadline - time.monotonic()))
        for process in self.workers.values():
            if process.is_alive():  # SIGTERM was not enough (stuck in a system call)
                process.kill()
                process.join(timeout=1.0)

    def _close(self) -> None:
        for conn in self.workers:
            self._retire(conn)
            conn.close()
        for process in self.workers.values():
            process.join(timeout=GRACE_S)
        self.workers.clear()
        self.busy.clear()
        self.alive_w.close()
        self.alive_r.close()


def ordered_map(fn: Callable, tasks: Sequence, jobs: int) -> Iterator:
    """``fn(task)`` for every task, yielded in order as they finish.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to the workers).
    tasks : sequence
    jobs : int
        Worker processes (started by the platform's default method: on Linux they inherit
        this process's state); 1 (or a single task) runs in this process.

    Yields
    ------
    The results, in the order of ``tasks``.

    Raises
    ------
    Exception
        The first exception a task raised (its traceback in the worker as ``__cause__``), or
        ``ChildProcessError`` if a worker died; the running tasks are then ended.
    """
    if jobs <= 1 or len(tasks) <= 1:
        yield from map(fn, tasks)
        return
    workers = min(jobs, len(tasks))
    finished, following = {}, 0
    with WorkerPool(fn, workers) as pool:
        # a few tasks ahead per worker: none waits for a slow one, and memory stays bounded
        # by a few blocks however long the trial
        for index, ok, value in pool.completed(tasks, window=2 * workers):
            if not ok:
                raise value
            finished[index] = value
            del value
            while following in finished:
                result = finished.pop(following)
                following += 1
                yield result
                del result  # let go as soon as it is handed on
