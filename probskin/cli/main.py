"""``main``: the command line's entry point, and the boundary between a user's error and a bug.

Exit codes: 0 done; 2 bad input (:class:`probskin.errors.InputError`, an argument argparse refuses,
a path that cannot be read or written), one sentence on stderr; 1 a bug (any other exception):
one line that says so and names the file the traceback was written to; 130 / 143 interrupted /
terminated; 141 stdout closed (``| head``).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

from probskin.cli.common import UsageError
from probskin.cli.parser import build_parser, flag_names
from probskin.errors import InputError, name_parameters
from probskin.interrupts import EXIT_INTERRUPTED, EXIT_TERMINATED, Terminated, terminate_as_interrupt

#: Commands whose --out gets everything at once or nothing (:func:`probskin.storage.atomic.atomic_folder`).
ALL_OR_NOTHING = ("estimate", "sample", "compare", "simulate", "report")


def _warning_printer(flags):
    """``warnings.showwarning`` for the command line: a warning as one line, ``Category: sentence``,
    without the library's file and source line, its parameters named by ``flags``."""

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        print(f"{category.__name__}: {name_parameters(str(message), flags)}", file=sys.stderr if file is None else file)

    return show


#: Exit code when the reader of stdout has gone (``| head``): a program killed by SIGPIPE, 128 + 13.
EXIT_PIPE_CLOSED = 141


def _stdout_closed() -> bool:
    """Whether stdout is a pipe whose reader has gone; if so, stdout is pointed at os.devnull (so the
    interpreter's last flush cannot fail again)."""
    try:
        sys.stdout.flush()
        closed = False
    except BrokenPipeError:
        closed = True
    except (OSError, ValueError):
        return False
    if not closed:  # nothing was pending: ask the kernel (a pipe without a reader polls as an error)
        try:
            import select

            poller = select.poll()
            poller.register(sys.stdout.fileno(), select.POLLOUT)
            closed = any(events & select.POLLERR for _, events in poller.poll(0))
        except (OSError, ValueError, AttributeError):  # no fileno (captured), no poll (Windows)
            return False
    if closed:
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
    return closed


#: Exit code of a bug: an exception that is not the input's fault.
EXIT_BUG = 1


def _first_line(err: BaseException, names=None) -> str:
    """The first line of ``err``'s message (an :class:`InputError`'s with the flags of ``names``)."""
    text = (err.naming(names) if names is not None and isinstance(err, InputError) else str(err)).strip()
    return text.splitlines()[0] if text else type(err).__name__


def _traceback_file(err: BaseException) -> Path | None:
    """Write ``err``'s traceback to a new file in the system's temp folder; its path, or None."""
    name = f"probskin-traceback-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.txt"
    path = Path(tempfile.gettempdir()) / name
    try:
        path.write_text("".join(traceback.format_exception(err)), encoding="utf-8")
    except OSError:
        return None
    return path


def _bug(err: BaseException, command: str | None) -> int:
    """Say that ``err`` is a bug of probskin's, not the input's, and where its traceback went."""
    path = _traceback_file(err)
    where = f"its traceback is in {path}" if path else "its traceback could not be written"
    print(f"probskin{' ' + command if command else ''}: internal error (a bug in probskin, not in your input): "
          f"{type(err).__name__}: {_first_line(err)}; {where}. Please report it with that file.", file=sys.stderr)
    return EXIT_BUG


def main(argv=None) -> int:
    """Run the command line; returns the exit code."""
    import warnings

    parser = build_parser()
    flags = flag_names(parser)
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv:  # 'probskin' alone: what it can do, as a usage error (exit 2, on stderr)
        print(parser.format_help(), end="", file=sys.stderr)
        return 2
    args = None

    def stopped(err: KeyboardInterrupt) -> int:
        command = getattr(args, "command", None)
        how = "terminated (SIGTERM)" if isinstance(err, Terminated) else "interrupted"
        if command in ALL_OR_NOTHING:
            print(f"probskin {command}: {how}; results are written only when complete, so nothing was "
                  f"written to {args.out}.", file=sys.stderr)
        else:
            print(f"probskin: {how}.", file=sys.stderr)
        return EXIT_TERMINATED if isinstance(err, Terminated) else EXIT_INTERRUPTED

    try:
        # SIGTERM (kill, a job scheduler's limit) as Ctrl-C: the same cleanups, exit code 143
        with terminate_as_interrupt():
            try:
                args = parser.parse_args(argv)
                args.flags = flags  # how the library's parameters read here
                with warnings.catch_warnings():
                    warnings.showwarning = _warning_printer(flags)
                    return args.run(args)
            except KeyboardInterrupt as err:
                # handled inside the context: what the interrupt left half-made (a netCDF file being
                # opened) is finalised when this block ends, while its failures are kept quiet
                return stopped(err)
    except KeyboardInterrupt as err:  # one that lands as the context closes
        return stopped(err)
    except UsageError as err:
        print(_first_line(err), file=sys.stderr)
        return 2
    except InputError as err:  # the library names its parameters; the command line names its flags
        print(_first_line(err, flags), file=sys.stderr)
        return 2
    except OSError as err:
        if isinstance(err, BrokenPipeError) and _stdout_closed():
            return EXIT_PIPE_CLOSED  # the reader stopped early (| head): nothing to say, and no one to say it to
        where = f"{err.filename}: " if err.filename else "an error: "  # never "got : ..."
        print(f"Expected a readable and writable path, got {where}{err.strerror or type(err).__name__}.",
              file=sys.stderr)
        return 2
    except Exception as err:  # everything else is probskin's fault
        return _bug(err, getattr(args, "command", None))
