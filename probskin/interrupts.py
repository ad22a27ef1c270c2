"""SIGTERM handled as Ctrl-C: one exception, so the same cleanups run for both.

``kill`` and a job scheduler's time limit send SIGTERM. Where :func:`terminate_as_interrupt`
is active (the command line's ``main``, a batch run), SIGTERM raises :class:`Terminated`, a
``KeyboardInterrupt``: every cleanup that Ctrl-C runs (staging folders, partial files, worker
processes) runs for it too, and the command line exits with 143 (128 + SIGTERM) instead of 130.
:func:`probskin.inference.pool.held_interrupt` holds it as a flag where Ctrl-C is held.

A light module (the standard library only): the command line installs the handler before it
knows which command runs.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from typing import Iterator

__all__ = ["EXIT_INTERRUPTED", "EXIT_TERMINATED", "Terminated", "check_terminated", "raise_terminated",
           "terminate_as_interrupt"]

#: Exit codes of a command stopped by Ctrl-C (128 + SIGINT) and by SIGTERM (128 + SIGTERM).
EXIT_INTERRUPTED, EXIT_TERMINATED = 128 + signal.SIGINT, 128 + signal.SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM came: raised as Ctrl-C's ``KeyboardInterrupt`` is, so the same cleanups run."""


#: Whether SIGTERM came while :func:`terminate_as_interrupt` was active. Python ignores an
#: exception raised where it cannot propagate (a weakref callback, ``__del__``); a signal
#: handler's exception raised there is printed and lost, so :func:`check_terminated` raises it
#: again where results are about to be committed.
_PENDING = {"terminated": False}


def raise_terminated(signum, frame) -> None:
    """The SIGTERM handler of :func:`terminate_as_interrupt`: raise :class:`Terminated` (and
    remember it, for :func:`check_terminated`)."""
    _PENDING["terminated"] = True
    raise Terminated


def check_terminated() -> None:
    """Raise :class:`Terminated` if SIGTERM came and its exception was lost (see ``_PENDING``).

    :func:`probskin.io.atomic.atomic_folder` calls it before it moves results into place, so a
    terminated command never completes as if nothing had happened.
    """
    if _PENDING["terminated"]:
        raise Terminated


@contextlib.contextmanager
def terminate_as_interrupt(force: bool = False) -> Iterator[None]:
    """Handle SIGTERM as Ctrl-C while the context is active, in the main thread.

    Parameters
    ----------
    force : bool
        Replace a SIGTERM handler of the caller's own; by default one is kept, and only the
        default action (or this module's handler) is replaced. Elsewhere than in the main
        thread nothing changes.
    """
    if threading.current_thread() is not threading.main_thread() or not (
            force or signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, raise_terminated)):
        yield
        return
    previous = signal.signal(signal.SIGTERM, raise_terminated)
    hook = sys.unraisablehook
    _PENDING["terminated"] = False

    def quiet(unraisable) -> None:
        # Terminated raised where Python cannot propagate it is remembered (_PENDING): it needs
        # no "Exception ignored … Traceback" printed to the user
        if not isinstance(unraisable.exc_value, Terminated):
            hook(unraisable)

    sys.unraisablehook = quiet
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        sys.unraisablehook = hook
        _PENDING["terminated"] = False
