"""``probskin simulate``, ``batch``, ``fetch-example`` and ``report``: subjects and studies, public
recordings, and the HTML report of result folders."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from probskin.cli.common import MAX_SUBJECTS, cores, headless, landed, prepare_out, short, wrote
from probskin.errors import InputError
from probskin.interrupts import EXIT_INTERRUPTED, EXIT_TERMINATED, Terminated


# --------------------------------------------------------------------------- simulate
def cmd_simulate(args) -> int:
    from probskin.inference.settings import MAX_SEED
    from probskin.simulate import POSTURES, TRIALS, SimOptions, simulate_study
    from probskin.simulate.study import subject_names
    from probskin.storage.atomic import atomic_folder

    if args.subjects < 1:
        raise InputError(f"Expected --subjects of at least 1, got {args.subjects}.")
    if args.subjects > MAX_SUBJECTS:
        raise InputError(f"Expected --subjects of at most {MAX_SUBJECTS}, got {short(args.subjects)}; simulate "
                         "fewer subjects at a time.")
    if not 0 <= args.seed <= MAX_SEED:
        within = "of at least 0" if args.seed < 0 else f"of at most {short(MAX_SEED)}"
        raise InputError(f"Expected --seed {within}, got {short(args.seed)}.")
    if not (np.isfinite(args.noise_mm) and args.noise_mm >= 0):
        raise InputError(f"Expected --noise-mm to be a finite number of at least 0, got {args.noise_mm}.")
    options = SimOptions(side=args.side, landmarks=args.landmarks, sta=args.sta, noise_mm=args.noise_mm,
                         screw_home=args.screw_home, palpation=args.palpation)
    out = prepare_out(args.out, create=False, folders=tuple(subject_names(args.subjects)))
    with atomic_folder(out) as stage:
        folders = simulate_study(stage, args.subjects, args.seed, options)
    for folder in folders:
        palpated = " (and truth_palpated_<trial>.csv, the truth the palpated landmarks define)" if (
            options.palpation and options.landmarks == "palpated") else ""
        print(f"wrote {landed(stage, out, folder)}: model.toml, subject.json, truth_postures.csv, "
              f"static_<posture>.trc of {len(POSTURES)} postures, and <trial>.trc with truth_<trial>.csv{palpated} of "
              f"{len(TRIALS)} trials")
    return 0




# --------------------------------------------------------------------------- report
def cmd_report(args) -> int:
    from probskin.report.html import write_report
    from probskin.storage.atomic import check_writable_folder
    from probskin.storage.outputs import REPORT_SIGNATURE, check_own_file

    out = Path(args.out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"Expected --out to name an .html file, got {out}.")
    if out.is_dir():
        raise InputError(f"Expected --out to name an .html file, got a folder {out}; add a file name.")
    check_writable_folder(out.parent)
    check_own_file(out, REPORT_SIGNATURE)  # an earlier report is replaced, a page of the user's is not
    headless()
    print(f"wrote {write_report(args.folders, out, frame=args.frame, progress=True)}")
    return 0




# --------------------------------------------------------------------------- batch
def cmd_batch(args) -> int:
    from probskin.batch import run_study

    if args.scheduler is not None and args.jobs is not None:
        raise InputError("Expected either --jobs (local processes) or --scheduler (a Dask cluster), got both.")
    jobs = cores() if args.jobs is None else args.jobs
    try:
        result = run_study(args.study, args.out, jobs=jobs, scheduler=args.scheduler, progress=True,
                           connect_timeout_s=args.connect_timeout, allow_outside=args.allow_outside)
    except KeyboardInterrupt as err:  # BatchInterrupted says what was kept; a bare one came before any unit
        terminated = isinstance(err, Terminated) or getattr(err, "terminated", False)
        text = str(err) or (f"{'Terminated' if terminated else 'Interrupted'}: finished units stay in {args.out}; "
                            "run the same command again to resume.")
        print(text, file=sys.stderr)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
    print(f"{result.n_units} units: {result.n_ran} run, {result.n_reused} reused from an earlier run, "
          f"{result.n_failed} failed; {wrote(result.paths.values())}, with each unit's folder in "
          f"{Path(result.out) / 'units'} and its log in {Path(result.out) / 'logs'}")
    if result.n_failed:
        unit, error = result.failed[0]
        more = f" (and {result.n_failed - 1} more)" if result.n_failed > 1 else ""
        print(f"Unit {unit} failed{more}: {error} See {Path(args.out) / 'failed'}.", file=sys.stderr)
        return 1
    return 0


# --------------------------------------------------------------------------- fetch-example
def cmd_fetch_example(args) -> int:
    from probskin.datasets.examples import EXAMPLES, cache_folder, fetch_example

    if args.list or args.name is None:
        print(f"examples ('probskin fetch-example NAME' puts one in {cache_folder()}/NAME, or in --to):")
        for example in EXAMPLES.values():
            print(f"  {example.name:<13} {example.size / 1e6:4.2f} MB  {example.licence:<12}  {example.description}")
        return 0
    fetched = fetch_example(args.name, dest=args.to, source=args.source)
    example = fetched.example
    if fetched.written:
        print(wrote(fetched.written))
    if fetched.present:
        print(f"kept {', '.join(str(p) for p in fetched.present)} (already there, SHA-256 checked)")
    print(f"{example.name}: {example.source}, licence {example.licence}; cite {example.citation}")
    return 0
