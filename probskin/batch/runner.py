"""Running a study: plan, reuse what is finished and intact, run the rest, write the summary.

:func:`run_study` holds the output folder's lock (:func:`lock`) for the whole run, so two
runs never write into one folder at once; an interrupted run stops promptly, keeps exactly
the units that finished, logs and summarises what it did, and raises
:class:`BatchInterrupted`.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import sys
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping

from probskin.batch.dask_cluster import CONNECT_TIMEOUT_S
from probskin.batch.planning import plan_study
from probskin.batch.summary import summarise
from probskin.batch.units import STOP_FILE, Unit, check_finished, check_own_outputs, is_finished
from probskin.config.study import Study, load_study
from probskin.errors import InputError
from probskin.interrupts import Terminated, terminate_as_interrupt
from probskin.storage.atomic import check_links, check_writable_folder, write_error, write_text
from probskin.storage.manifest import check_own_files, is_temporary, seal_files
from probskin.storage.manifest import owned as probskins
from probskin.storage.outputs import prepare_out

#: Rough relative cost of a unit: the longest are started first, which shortens the run.
COST = {"compare": 3, "sample": 2, "proposed": 1, "lu": 1, "local": 0}
LOCK_FILE = ".batch.lock"
#: What a batch writes into its output folder: files, and folders of its own (the units' are
#: checked against each unit's ``unit.json`` too, :func:`~probskin.batch.units.check_own_outputs`).
BATCH_FILES = ("study.json", "summary.csv", "curves.csv", "curves_subjects.csv", "key_values.csv", "batch.log")
BATCH_FOLDERS = ("units", "logs", "failed")


@dataclass(frozen=True)
class BatchResult:
    """What a batch run did.

    Attributes
    ----------
    out : Path
        The study's output folder.
    n_units : int
        Units in the study's plan, whether they ran or not.
    n_ran, n_reused, n_failed : int
        Units run now, finished before with the same inputs and settings, and failed.
    failed : tuple of (unit id, error)
    paths : Mapping[str, str]
        ``study``, ``summary``, ``curves``, ``curves_subjects``, ``key_values``.
    seconds : float
        Wall-clock time of the run, s.
    notes : tuple of str
        E.g. finished units run again because their outputs changed.
    """

    out: Path
    n_units: int
    n_ran: int
    n_reused: int
    n_failed: int
    failed: tuple
    paths: Mapping[str, str]
    seconds: float
    notes: tuple = ()


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a batch run; what was kept and what was not.

    Attributes
    ----------
    out : Path
    n_finished : int
        Units that finished in this run (kept, each checked on disk).
    n_failed : int
        Units that failed in this run (recorded in ``failed/``).
    n_unfinished : int
        Units that were running (stopped, their partial output removed) or not yet started.
    n_reused : int
        Units kept from earlier runs.
    terminated : bool
        Whether SIGTERM stopped it rather than Ctrl-C.
    """

    def __init__(self, out: Path, n_finished: int, n_failed: int, n_unfinished: int, n_reused: int,
                 terminated: bool = False):
        super().__init__()
        self.out, self.n_finished, self.n_failed = out, n_finished, n_failed
        self.n_unfinished, self.n_reused = n_unfinished, n_reused
        self.terminated = terminated

    def __str__(self) -> str:
        return (f"{'Terminated' if self.terminated else 'Interrupted'}: the {self.n_finished} units finished in this run are kept in {self.out} (with "
                f"{self.n_reused} from earlier runs), the units running were stopped and discarded and no other unit "
                f"was started ({self.n_unfinished} not run), so run the same command again to resume.")


def _cost(unit: Unit) -> tuple:
    """Sort key of a unit's expected run time: method, number of models, trial file size."""
    try:
        size = os.path.getsize(unit.trial_file)
    except OSError:
        size = 0
    return COST[unit.method], len(unit.candidates), size


def _clean_temporaries(out: Path) -> None:
    """Remove the temporary and replaced unit folders that killed runs left (the lock is held,
    so no live run has any): only those carrying probskin's record (:mod:`probskin.storage.manifest`),
    never a folder that merely looks like one."""
    units = out / "units"
    if not units.is_dir():
        return
    for path in sorted(units.rglob(".*"), reverse=True):
        if path.is_dir() and not path.is_symlink() and re.fullmatch(r"\..+\.(tmp|old)-[0-9a-f]{8,32}", path.name) \
                and is_temporary(path):
            shutil.rmtree(path, ignore_errors=True)


@contextmanager
def lock(out: Path):
    """Hold ``DIR/.batch.lock`` for the block: a POSIX record lock (``fcntl.lockf``).

    POSIX record locks are what NFS supports (NLM on NFSv3, built into NFSv4), unlike BSD
    ``flock``, which some NFS clients keep local to one host. The lock file names the holder
    (host and process), which the refusal quotes. Limits (docs/batch.md): a file system
    mounted without lock support (NFS ``nolock``, some FUSE and SMB mounts) grants every
    lock, so two hosts are then not kept apart; and no lock survives its holder, so a run
    whose host died is not mistaken for a live one.

    Raises
    ------
    InputError
        If another run holds the lock.
    """
    try:
        import fcntl
    except ImportError:  # not on POSIX: no protection against two runs on one folder
        yield
        return
    path = out / LOCK_FILE
    try:
        fh = open(path, "a+", encoding="utf-8")
    except OSError as err:
        raise write_error(path, err) from None
    with fh:
        try:
            fcntl.lockf(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "another run"
            raise InputError(
                f"Expected no other batch writing to {out}, got a lock held by {holder}; wait for it or stop it."
            ) from None
        try:
            fh.seek(0)
            fh.truncate()
            fh.write(f"host {socket.gethostname()} process {os.getpid()} since {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
            fh.flush()
            yield
        finally:
            fcntl.lockf(fh, fcntl.LOCK_UN)


def _progress(total: int, initial: int, enabled: bool):
    """The study's bar of finished units; it redraws every second (elapsed time, rate) so a run
    whose units each take minutes is not silent between them. ``bar.stop()`` ends the redraws."""
    if not enabled:
        return None
    import threading

    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, desc="study", unit="unit", file=sys.stderr, dynamic_ncols=True)
    stopped = threading.Event()

    def redraw() -> None:
        while not stopped.wait(1.0):
            bar.refresh()

    threading.Thread(target=redraw, name="study-progress", daemon=True).start()
    bar.stop = stopped.set
    return bar


def _tick(bar, outcome) -> None:
    if bar is None:
        return
    bar.update(1)
    if outcome["status"] == "failed":
        bar.failed = getattr(bar, "failed", 0) + 1
        bar.set_postfix_str(f"{bar.failed} failed")


def _log_run(out: Path, run: Mapping, seconds: float, where: str) -> None:
    line = (f"{time.strftime('%Y-%m-%d %H:%M:%S %z')} {run['state']} ({where}): {run['n_units']} units, "
            f"{run['n_ran']} run, {run['n_reused']} reused, {run['n_failed']} failed, "
            f"{run['n_unfinished']} not finished, {seconds:.1f} s\n")
    try:
        with open(out / "batch.log", "a", encoding="utf-8") as fh:
            fh.write(line)
    except OSError as err:
        raise write_error(out / "batch.log", err) from None


def run_study(
    study: Study | str | os.PathLike,
    out: str | os.PathLike,
    *,
    jobs: int = 1,
    scheduler=None,
    tls: Mapping | None = None,
    progress: bool = False,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
    allow_outside: bool = False,
) -> BatchResult:
    """Run every unfinished unit of a study and write the study summary.

    Parameters
    ----------
    study : Study or path-like
        A study, or a study file to load.
    out : path-like
        Output folder (created); an existing one is resumed.
    jobs : int
        Local worker processes; 1 runs the units in this process. Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        A Dask scheduler address (``tls://HOST:PORT``, or ``tcp://HOST:PORT`` on a trusted
        network only) or a connected client; the workers must see the inputs and ``out`` at
        the same absolute paths.
    tls : Mapping, optional
        Certificates for a ``tls://`` scheduler (:func:`probskin.batch.dask_cluster.security`);
        default from the Dask config.
    progress : bool
        A progress bar over units (done / total, ETA) on stderr.
    connect_timeout_s : float
        Seconds a ``scheduler`` address has to accept the connection and answer Dask's
        handshake (:func:`probskin.batch.dask_cluster.connect`).
    allow_outside : bool
        Let the study file's glob patterns climb above their folders
        (:func:`probskin.config.study.parse_study`); ignored for a ``Study``.

    Returns
    -------
    BatchResult

    Raises
    ------
    InputError
        On an invalid study (see :func:`probskin.config.study.parse_study`, :func:`plan_study`),
        ``jobs < 1``, an unwritable or locked output folder, a file in the way that probskin
        did not write (:func:`probskin.storage.atomic.check_own_files`), a missing dask, missing
        certificates or an unreachable scheduler.
    BatchInterrupted
        On Ctrl-C or SIGTERM, within seconds: the running units are stopped and discarded, no other
        unit starts; the finished ones stay, the log and summary say so, and a re-run
        resumes.
    """
    started = time.perf_counter()
    if not isinstance(study, Study):
        study = load_study(study, allow_outside=allow_outside)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError(f"Expected --jobs of at least 1, got {jobs!r}.")
    check_links(out)  # before resolving: a dangling link would resolve to its target, and be created
    out = Path(out).resolve()
    check_writable_folder(out)
    plan = plan_study(study, out)  # every check of the study and its inputs, before --out exists
    prepare_out(out, BATCH_FILES)  # a user's own summary.csv is not replaced (units' files: below)
    from probskin.batch.dask_cluster import connect, run_dask

    client, owned = connect(scheduler, tls, connect_timeout_s) if scheduler is not None else (None, False)
    try:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise write_error(out, err) from None
        with lock(out):
            run_id = uuid.uuid4().hex
            stop_file = out / STOP_FILE
            stop_file.unlink(missing_ok=True)
            _clean_temporaries(out)
            todo, notes = [], []
            for unit in plan.units:
                reusable, why = check_finished(unit)
                if reusable:
                    if probskins(out, unit.failed_path.relative_to(out).as_posix()):
                        unit.failed_path.unlink()  # left by a run interrupted after it finished
                    continue
                if why:
                    notes.append(f"unit {unit.id} is run again: {why}")
                todo.append(replace(unit, run_id=run_id))
            for unit in todo:  # a unit run again replaces its folder: it must hold only what it wrote
                check_own_outputs(unit)
            # and its log and failure record (a user's other files in logs/ and failed/ are not touched)
            check_own_files(out, [p.relative_to(out).as_posix() for u in todo for p in (u.log_path, u.failed_path)])
            n_reused = len(plan.units) - len(todo)
            todo.sort(key=_cost, reverse=True)  # longest first: the last units to finish are short
            outcomes: dict[str, dict] = {}
            bar = _progress(len(plan.units), n_reused, progress)

            def done(outcome: dict) -> None:
                outcomes[outcome["unit"]] = outcome
                _tick(bar, outcome)

            def on_stop() -> None:
                write_text(stop_file, run_id + "\n")

            state = "stopped by an error"
            try:
                with terminate_as_interrupt(force=True):
                    if todo and client is not None:
                        run_dask(todo, client, done, on_stop)
                    elif todo:
                        from probskin.batch.local import run_local

                        run_local(todo, jobs, done, on_stop)
                state = "finished"
            except KeyboardInterrupt as err:
                state = "interrupted"
                terminated = isinstance(err, Terminated)
                raise
            finally:
                if bar is not None:
                    bar.stop()
                    bar.close()
                n_ran = sum(is_finished(u) for u in todo)  # on disk: what this run kept
                n_failed = sum(o["status"] == "failed" for o in outcomes.values())
                run = {"state": state, "n_units": len(plan.units), "n_ran": n_ran, "n_reused": n_reused,
                       "n_failed": n_failed, "n_unfinished": len(todo) - n_ran - n_failed, "notes": notes}
                where = f"dask {getattr(client.scheduler, 'address', '')}" if client is not None else f"jobs {jobs}"
                paths = summarise(plan, run)  # first: on a full disk the summary matters more than the log line
                _log_run(out, run, time.perf_counter() - started, where)
                # what this run wrote in place, by hash: the next run replaces those, and only those
                # (each unit's folder carries its own manifest)
                seal_files(out, [*BATCH_FILES, *(p.relative_to(out).as_posix() for u in todo
                                                 for p in (u.log_path, u.failed_path))])
                # an interrupted run leaves its stop file: a unit still running on a Dask worker
                # then discards its result however late it ends (the next run has another id)
                if state == "interrupted":
                    raise BatchInterrupted(out, n_ran, n_failed, run["n_unfinished"], n_reused,
                                           terminated=terminated) from None
    finally:
        if owned:
            client.close()
    failed = tuple((o["unit"], o["error"]) for o in outcomes.values() if o["status"] == "failed")
    return BatchResult(out, len(plan.units), n_ran, n_reused, len(failed), failed, paths,
                       time.perf_counter() - started, tuple(notes))


__all__ = ["BatchInterrupted", "BatchResult", "lock", "run_study"]
