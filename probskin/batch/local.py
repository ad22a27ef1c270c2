"""The local executor: units in this process (``jobs=1``) or on worker processes that die with it.

The workers are :class:`probskin.pool.WorkerPool`'s (the sampler's too), started
from a fork server that imported :data:`PRELOAD` once, so they start warm and inherit nothing
of the batch's own process. Each is given one unit at a time, so after Ctrl-C nothing new
starts. On Ctrl-C (or SIGTERM, handled as Ctrl-C by the runner) the runner is told first
(``on_stop``: no unit of this run may start or publish any more), then the running units are
asked to stop (SIGTERM, which a worker turns into ``SystemExit`` so
:func:`probskin.batch.units.run_unit` removes its temporary folder) and killed after
:data:`probskin.pool.GRACE_S`; they are discarded. A unit whose worker died
(killed, out of memory) is that unit's failure, and a fresh worker takes the next unit.
"""

from __future__ import annotations

from typing import Callable, Sequence

from probskin.batch.units import Unit, crash_outcome, run_unit
from probskin.pool import WorkerPool

#: Modules imported once by the fork server, so workers start warm.
PRELOAD = ("probskin.batch", "probskin.estimation", "probskin.inference", "probskin.comparison")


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
    units = list(units)
    with WorkerPool(run_unit, min(jobs, len(units)), warm=PRELOAD, cleanup=True) as pool:
        try:
            for index, ok, outcome in pool.completed(units):
                # an error outside run_unit's own handling, or the worker's death
                done(outcome if ok else crash_outcome(units[index], outcome))
        except KeyboardInterrupt:
            on_stop()  # before the pool ends the running units: none of them publishes
            raise
