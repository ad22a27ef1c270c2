"""Ctrl-C and SIGTERM as one exception, never lost: the same cleanups run for both.

``kill`` and a job scheduler's time limit send SIGTERM. Where :func:`terminate_as_interrupt`
is active (the command line's ``main``, a batch run), SIGTERM raises :class:`Terminated`, a
``KeyboardInterrupt``: every cleanup that Ctrl-C runs (staging folders, partial files, worker
processes) runs for it too, and the command line exits with 143 (128 + SIGTERM) instead of 130.
:func:`probskin.pool.held_interrupt` holds both as a flag where Ctrl-C is held.

Python ignores an exception raised where it cannot propagate (a weakref callback,
``__del__``): it prints "Exception ignored in …" and goes on, and a signal whose handler
raised there would be lost, the command running to the end as if nothing had happened. So
while the context is active both signals are handled by this module: the handler remembers
the signal before it raises, ``sys.unraisablehook`` passes over the lost exception without a
word, and :func:`check_interrupted` raises it again where results are about to be committed
(:func:`probskin.storage.atomic.atomic_folder`) and where the sampler checks for Ctrl-C.

A light module (the standard library only): the command line installs the handlers before it
knows which command runs.
"""

from __future__ import annotations

import contextlib
import gc
import signal
import sys
import threading
from typing import Iterator

__all__ = ["EXIT_INTERRUPTED", "EXIT_TERMINATED", "Terminated", "check_interrupted", "raise_interrupted",
           "raise_terminated", "terminate_as_interrupt"]

#: Exit codes of a command stopped by Ctrl-C (128 + SIGINT) and by SIGTERM (128 + SIGTERM).
EXIT_INTERRUPTED, EXIT_TERMINATED = 128 + signal.SIGINT, 128 + signal.SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM came: raised as Ctrl-C's ``KeyboardInterrupt`` is, so the same cleanups run."""


#: Which signals came while :func:`terminate_as_interrupt` was active, for :func:`check_interrupted`.
_PENDING = {"terminated": False, "interrupted": False}


def raise_terminated(signum, frame) -> None:
    """The SIGTERM handler of :func:`terminate_as_interrupt`: raise :class:`Terminated` (and
    remember it, for :func:`check_interrupted`)."""
    _PENDING["terminated"] = True
    raise Terminated


def raise_interrupted(signum, frame) -> None:
    """The SIGINT handler of :func:`terminate_as_interrupt`: raise ``KeyboardInterrupt``, as
    Python's own handler does (and remember it, for :func:`check_interrupted`)."""
    _PENDING["interrupted"] = True
    raise KeyboardInterrupt


def check_interrupted() -> None:
    """Raise :class:`Terminated` if SIGTERM came, else ``KeyboardInterrupt`` if Ctrl-C did, while
    :func:`terminate_as_interrupt` was active: their exception may have been lost (see the
    module's docstring), and a command must not complete as if nothing had happened."""
    if _PENDING["terminated"]:
        raise Terminated
    if _PENDING["interrupted"]:
        raise KeyboardInterrupt


def _install(signum: int, handler, defaults, force: bool):
    """Install ``handler`` for ``signum`` unless the caller has its own (``force``: replace it);
    return the handler to restore, or None if nothing changed."""
    current = signal.getsignal(signum)
    if not force and current not in defaults:
        return None
    signal.signal(signum, handler)
    return current


@contextlib.contextmanager
def terminate_as_interrupt(force: bool = False) -> Iterator[None]:
    """Handle SIGTERM as Ctrl-C, and both so that neither is lost, while the context is active.

    Parameters
    ----------
    force : bool
        Replace a SIGTERM handler of the caller's own; by default one is kept, and only the
        default action (or this module's handler) is replaced. A SIGINT handler of the caller's
        own is always kept. Elsewhere than in the main thread nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    term = _install(signal.SIGTERM, raise_terminated, (signal.SIG_DFL, raise_terminated), force)
    intr = _install(signal.SIGINT, raise_interrupted, (signal.default_int_handler, raise_interrupted), False)
    if term is None and intr is None:
        yield
        return
    hook = sys.unraisablehook
    pending = dict(_PENDING)
    _PENDING.update(terminated=False, interrupted=False)

    def quiet(unraisable) -> None:
        # an interrupt raised where Python cannot propagate it is remembered (_PENDING): it
        # needs no "Exception ignored … Traceback" printed to the user; nor does what a finaliser
        # raises once an interrupt came: an object whose construction the interrupt cut short
        # (a half-opened netCDF file) fails in its __del__, a consequence of the interrupt
        if not (isinstance(unraisable.exc_value, KeyboardInterrupt) or any(_PENDING.values())):
            hook(unraisable)

    sys.unraisablehook = quiet
    try:
        yield
    finally:
        for signum, previous in ((signal.SIGTERM, term), (signal.SIGINT, intr)):
            if previous is not None:
                signal.signal(signum, previous)
        if any(_PENDING.values()):
            gc.collect()  # finalise what the interrupt left half-made while the quiet hook is in place
        sys.unraisablehook = hook
        _PENDING.update(pending)
