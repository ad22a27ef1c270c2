"""The ``probskin`` command line: each subcommand parses, calls the library, writes files.

Exit code 0 on success, 2 on bad input with one plain sentence on stderr (no traceback).
Heavy libraries load inside the subcommand that needs them.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from probskin import conventions as cv
from probskin.interrupts import EXIT_INTERRUPTED, EXIT_TERMINATED, Terminated, terminate_as_interrupt
from probskin.io.atomic import OWN_FILES


class _Parser(argparse.ArgumentParser):
    """Argument errors as one sentence and exit code 2."""

    def error(self, message):
        raise _UsageError(f"{self.prog}: {message}.")


class _UsageError(Exception):
    pass


def _whole(text: str) -> int:
    """An option's whole number: ``500``, ``1e7`` and ``500.0`` alike (argparse ``type``)."""
    from probskin.io.schema import short

    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and value == int(value)):
        raise argparse.ArgumentTypeError(f"expected a whole number, got {short(text)}")
    return int(value)


def _real(text: str) -> float:
    """An option's number (argparse ``type``), echoed short when it is not one."""
    from probskin.io.schema import short

    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {short(text)}") from None


#: The most subjects ``simulate`` writes at once (each is about 1.2 MB).
MAX_SUBJECTS = 10_000


def _short(x) -> str:
    from probskin.io.schema import short_number

    return short_number(x)


def _deg(a) -> list[float]:
    return [float(x) for x in np.rad2deg(a)]


# --------------------------------------------------------------------------- info
#: In the first bytes of every static picture ``info --figure`` writes (a PNG text chunk).
STATIC_FIGURE_SIGNATURE = b"probskin static picture"


def _cmd_info(args) -> int:
    from probskin.calibration import calibrate
    from probskin.io.model import load_model
    from probskin.io.tables import json_text

    model = load_model(args.model)
    cals = calibrate(model)
    figure = None
    if args.figure:
        from probskin.report.static import plot_static
        from probskin.static_picture import static_picture

        from probskin.io.atomic import atomic_path
        from probskin.io.outputs import check_own_file

        _headless()
        figure = Path(args.figure)
        check_own_file(figure, STATIC_FIGURE_SIGNATURE, what="--figure")
        fig = plot_static(static_picture(model, next(iter(cals.values()))))
        with atomic_path(figure) as tmp:  # the signature in its first bytes: replaced only if probskin drew it
            fig.savefig(tmp, format="png", dpi=110, metadata={"Software": STATIC_FIGURE_SIGNATURE.decode()})
    if args.json:
        out = {
            "model": str(model.path),
            "side": model.side,
            "calibrations": {
                name: {
                    **dict(zip(cv.ANGLE_NAMES, _deg(cal.angles))),
                    "residual_mm": cal.residual_mm,
                    "noise_mm": dict(cal.noise_mm),
                    "frames": cal.n_frames,
                    "source": cal.source,
                }
                for name, cal in cals.items()
            },
        }
        correction = next(iter(cals.values())).axis_correction
        out["flexion_axis"] = None if correction is None else correction.summary()
        out["artefact_amplitude"] = {f"{a},{b}": post.to_dict() for (a, b), post in _pair_amplitudes(cals).items()}
        print(json_text(out))
        return 0
    print(f"model {model.path} ({model.side} leg)")
    print(f"  thigh cluster: {', '.join(model.segments['thigh'])}")
    print(f"  shank cluster: {', '.join(model.segments['shank'])}")
    print(f"  {'posture':<20} {'frames':>6} {'resid mm':>9} {'noise mm':>12} {'flex deg':>9} {'add deg':>8} "
          f"{'int rot deg':>11}")
    for name, cal in cals.items():
        f, a, r = _deg(cal.angles)
        noise = "/".join(f"{cal.noise_mm[seg]:.2f}" for seg in cv.SEGMENTS)
        print(f"  {name:<20} {cal.n_frames:>6d} {cal.residual_mm:>9.2f} {noise:>12} {f:>9.1f} {a:>8.1f} {r:>11.1f}")
    correction = next(iter(cals.values())).axis_correction
    if correction is not None:
        print(f"  {correction.sentence()}")
    pairs = _pair_amplitudes(cals)
    if pairs:
        print("  artefact amplitude given the two postures' mismatch, against the prior learned across labs "
              "(median [90 %], thigh; shank):")
        for (a, b), post in pairs.items():
            q = post.quantiles([0.5, 0.05, 0.95])
            print(f"    {a + ', ' + b:<40} " + "; ".join(f"{q[k, 0]:.2f} [{q[k, 1]:.2f}, {q[k, 2]:.2f}]"
                                                     for k in range(2))
                  + ("" if post.z is not None else "  (no evidence: the pair differs in rotation or too little "
                                                   "in flexion; the hyperprior)"))
    if figure is not None:
        print(f"  wrote {figure}: the markers, landmarks and frames of posture {next(iter(cals))!r}")
    return 0


def _pair_amplitudes(cals) -> dict:
    """The artefact amplitude's posterior (:mod:`probskin.inference.amplitude`, default prior) of the
    first posture paired with each other one."""
    from probskin.inference.amplitude import amplitude_posterior
    from probskin.inference.discrepancy import DiscrepancyPrior

    names = list(cals)
    prior = DiscrepancyPrior()
    return {(names[0], other): amplitude_posterior(prior, [cals[names[0]], cals[other]]) for other in names[1:]}


# --------------------------------------------------------------------------- init
def _cmd_init(args) -> int:
    from probskin.init_model import propose_model
    from probskin.init_text import write_proposal

    out = Path(args.out)
    proposal = propose_model(args.static, args.side, knee_width_mm=args.knee_width, ankle_width_mm=args.ankle_width)
    write_proposal(proposal, out)
    model = proposal.model
    checks = [d for d in proposal.decisions if d.check]
    print(f"{args.static}: {proposal.marker_set}; wrote the {model.side} leg's model to {out}")
    for key, label in model.landmarks.items():
        print(f"  {key:<20} {label}{'  (virtual)' if label in model.virtual else ''}")
    for segment, labels in model.segments.items():
        print(f"  {segment:<20} {', '.join(labels)}")
    for sentence in (*proposal.undecided, *proposal.notes):
        print(f"note: {sentence}")
    if checks:
        print(f"check: {', '.join(d.key for d in checks)} (marked CHECK in {out})")
    print(f"next: probskin info {out} --figure static.png")
    return 0


# --------------------------------------------------------------------------- estimate
def _split_names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise ValueError(f"Expected posture names separated by commas in --calibrations, got {text!r}.")
    return names


def _frame_window(text: str) -> tuple[int, int]:
    """``--frames A:B``: 1-based frame numbers as in the file, inclusive (argparse ``type``)."""
    from probskin.io.schema import short

    first, colon, last = str(text).partition(":")
    try:
        window = (int(first), int(last))
    except ValueError:
        window = None
    if not colon or window is None or window[0] > window[1]:
        raise argparse.ArgumentTypeError(f"expected A:B, the first and last frame numbers (1-based, inclusive, "
                                         f"A <= B), got {short(text)}")
    return window


def _load_inputs(args):
    """Model (its ``lowpass_hz`` that of ``--lowpass`` if given), calibrations (named, or the model's
    first for rigid methods), trial with virtual points (low-pass filtered and cut to ``--frames``
    if asked), and the ``--zero`` posture's calibration."""
    from probskin.calibration import calibrate, read_trial
    from probskin.io.lowpass import lowpass
    from probskin.io.model import load_model

    model = load_model(args.model)
    names = _split_names(args.calibrations)
    if names is None:
        if getattr(args, "method", None) == "proposed":
            raise ValueError(
                "Expected --calibrations with two or four postures for --method proposed, got none; "
                f"the model has {', '.join(model.calibration_names)}."
            )
        names = list(model.calibration_names[:1])
    _check_postures(model, [*names, *([args.zero] if args.zero else [])])
    if args.lowpass is None:
        trial = read_trial(args.trial, model)
    else:  # --lowpass replaces the model file's lowpass_hz; 0 turns the filter off
        trial = read_trial(args.trial, replace(model, lowpass_hz=None))
        trial = lowpass(trial, args.lowpass, where="--lowpass") if args.lowpass != 0 else trial
    if args.frames is not None:
        trial = trial.window(*args.frames)
    cals = calibrate(model, names)  # refuses a posture named twice
    zero = None if not args.zero else cals.get(args.zero) or calibrate(model, [args.zero])[args.zero]
    if args.lowpass is not None:  # the other trials the model reads (sample --with) are filtered alike
        model = replace(model, lowpass_hz=args.lowpass or None)
    return model, list(cals.values()), trial, zero


def _add_trial_options(q) -> None:
    """``--frames``, ``--lowpass`` and ``--zero``, shared by estimate and sample."""
    q.add_argument("--frames", type=_frame_window, metavar="A:B",
                   help="work on frames A to B only (1-based frame numbers as in the file, inclusive, as the model "
                        "file's calibration windows); e.g. the frames every marker a segment needs is seen in")
    q.add_argument("--lowpass", type=_real, metavar="HZ",
                   help="low-pass filter every marker at HZ first (zero-lag Butterworth, each gap-free run on its own; "
                        "about 6 for walking); 0 for none (default: the model file's lowpass_hz, else none)")
    q.add_argument("--zero", metavar="NAME",
                   help="express the angles relative to the posture NAME of the model file (e.g. a standing static): "
                        "its angles are subtracted from every frame (default: anatomical angles)")


def _preprocessed(result, model, trial, zero, args):
    """The result with the model file, the frames, the filter and the zero in its provenance."""
    from probskin.inference.zero import relative_to

    result = _with_model(result, model)
    lowpass = args.lowpass if args.lowpass is not None else model.lowpass_hz
    options = {**result.provenance.get("options", {}), "frames": list(args.frames) if args.frames else None,
               "lowpass_hz": lowpass or None}
    result = replace(result, provenance={**result.provenance, "options": options})
    return relative_to(result, zero) if zero is not None else result


def _check_postures(model, names) -> None:
    """Unknown postures (did-you-mean) and unsafe posture names, before any work."""
    from probskin.io.names import check_name

    for name in names:
        model.calibration(name)
        check_name(name, f"posture names in {model.path}", "rename the calibration in the model file")


#: What each command writes into its --out folder (checked for folders in the way before any work).
ESTIMATE_FILES = ("angles.csv", "residuals.csv", "result.json", "angles.mot", "static.json")
SAMPLE_FILES = ("angles.csv", "posterior.nc", "diagnostics.json", "quantities.csv", "angles.mot", "angles_long.csv",
                "cycles_long.csv", "static.json")
COMPARE_FILES = OWN_FILES["compare"]
CONTRAST_FILES = OWN_FILES["contrast"]


def _prepare_out(path: str, files: tuple[str, ...] = (), create: bool = True, folders: tuple[str, ...] = (),
                 command: str | None = None) -> Path:
    """Check that the --out folder can be written, with no folder where one of ``files`` goes,
    and that every file in the way of ``files`` and ``folders`` is one probskin wrote
    (:func:`probskin.io.atomic.check_own_files`): a user's own ``angles.csv`` is not replaced.

    With ``create=False`` nothing is created: the results go in later, all at once, through
    :func:`probskin.io.atomic.atomic_folder`. With ``command``, a folder holding the results of
    another command (:func:`probskin.io.atomic.check_not_another_commands`) is refused: the two
    would be mixed, and read back as neither.
    """
    from probskin.io.atomic import write_error
    from probskin.io.outputs import prepare_out

    out = prepare_out(path, files, folders, command=command)
    if create:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise write_error(out, err) from None
    return out


def _written(stage: Path, out: Path, path) -> Path:
    """Where a file written into the staging folder ends up."""
    return out / Path(path).relative_to(stage)


def _wrote(paths) -> str:
    """``wrote A, B and C``: every file (or folder) a command wrote, by name."""
    names = [str(p) for p in paths]
    return "wrote " + (", ".join(names[:-1]) + " and " + names[-1] if len(names) > 1 else "".join(names))


def _with_model(result, model):
    """The result with the model file added to its provenance inputs (hashed)."""
    from probskin.provenance import file_sha256, recorded_path

    inputs = dict(result.provenance.get("inputs", {}))
    inputs["model"] = {"path": recorded_path(model.path), "sha256": file_sha256(model.path) if model.path else None}
    return replace(result, provenance={**result.provenance, "inputs": inputs})


def _save_static(stage: Path, model, calibration) -> Path:
    """``static.json``: the first posture's markers, landmarks and frames, for the report's picture."""
    from probskin.static_picture import static_picture

    return static_picture(model, calibration).save(stage)


def _print_notes(notes) -> None:
    for note in notes:
        print(f"note: {note}")


def _cmd_estimate(args) -> int:
    from probskin.estimation import estimate
    from probskin.io.atomic import atomic_folder

    files = ESTIMATE_FILES if args.format == "mot" else tuple(f for f in ESTIMATE_FILES if f != "angles.mot")
    out = _prepare_out(args.out, files, create=False, command="estimate")
    model, cals, trial, zero = _load_inputs(args)
    result = estimate(trial, cals, method=args.method, delta=args.delta, solver=args.solver, progress=True)
    result = _preprocessed(result, model, trial, zero, args)
    with atomic_folder(out, stale=ESTIMATE_FILES) as stage:
        paths = result.save(stage, formats=("csv", args.format) if args.format != "csv" else ("csv",))
        _save_static(stage, model, cals[0])  # for the report's picture of the static
    _print_notes(result.notes)
    s = result.summary()
    print(
        f"{args.method} ({s['shape']}: {', '.join(s['calibrations'])}) on {trial.source}: "
        f"{s['n_frames_estimated']}/{s['n_frames']} frames estimated; "
        f"{_wrote(_written(stage, out, p) for p in paths.values())}"
    )
    if zero is not None:
        from probskin.inference.zero import zero_sentence

        print(zero_sentence(result))
    return 0


# --------------------------------------------------------------------------- sample
def _check_ci(ci: float) -> None:
    if not 0.0 < ci < 1.0:  # also refuses nan
        raise ValueError(
            f"Expected --ci strictly between 0 and 1, got {ci}; give the credible mass as a fraction, e.g. 0.9."
        )


def _sampler_settings(args, **extra):
    """The sampler settings of ``args``, validated (``SamplerSettings`` refuses what it cannot use)."""
    from probskin.inference import SamplerSettings

    if args.jobs < 1:
        raise ValueError(f"Expected --jobs of at least 1, got {_short(args.jobs)}.")
    tau = {} if args.tau is None else {"tau": args.tau}
    draws = {} if args.draws is None else {"draws": args.draws}
    return SamplerSettings(seed=args.seed, jobs=args.jobs, **tau, **draws, **_band_option(args.band), **extra)


def _cmd_sample(args) -> int:
    from probskin.inference import sample
    from probskin.quantities import trial_cycles, trial_events
    from probskin.quantities.export import write_exports
    from probskin.calibration import read_session
    from probskin.inference.amplitude import amplitude_sentence
    from probskin.inference.discrepancy import parts_sentence
    from probskin.inference.landmarks import landmark_sentence
    from probskin.report.text import monte_carlo_sentence
    from probskin.inference.zero import zero_sentence
    from probskin.io.atomic import atomic_folder

    _check_ci(args.ci)
    settings = _sampler_settings(args, likelihood=args.likelihood, nu=args.nu)
    out = _prepare_out(args.out, SAMPLE_FILES, create=False, command="sample")
    model, cals, trial, zero = _load_inputs(args)
    session, session_notes = read_session(model, args.companions)
    events = trial_events(args.trial, trial, model, args.events)
    cycles, method, event_notes = trial_cycles(events, model.side, trial.time_s)
    with atomic_folder(out, stale=SAMPLE_FILES) as stage:
        # the draws stream into the staging folder: memory stays bounded by a block of frames
        result = _preprocessed(sample(trial, cals, settings, ci=args.ci, delta=args.delta, progress=True,
                                      store=stage / "posterior.nc", keep=args.posterior, session=session),
                               model, trial, zero, args)
        paths = {k: _written(stage, out, v) for k, v in result.save(stage).items()}
        _save_static(stage, model, cals[0])  # for the report's picture of the static
        written, table = write_exports(stage, result, cycles, method)
        exports = {k: _written(stage, out, v) for k, v in written.items()}
    d = result.diagnostics
    _print_notes([*d.get("notes", []), *event_notes, *session_notes])
    print(
        f"posterior ({len(cals)} calibration{'s' if len(cals) > 1 else ''}: {', '.join(c.name for c in cals)}) on "
        f"{trial.source}: bands for {d.get('n_ok', 0)}/{d['n_frames']} frames; "
        f"{d['n_failed']} frames without bands (see diagnostics.json); {_wrote(paths.values())}"
    )
    print(d["band_includes"])
    if monte_carlo_sentence(d.get("monte_carlo")):
        print(monte_carlo_sentence(d["monte_carlo"]))
    if "band_parts_sd_deg" in d:
        print(parts_sentence(d["band_parts_sd_deg"]))
    if "artefact_amplitude" in d:
        print(amplitude_sentence(d["artefact_amplitude"]))
    if "landmark_posterior" in d:
        print(landmark_sentence(d["landmark_posterior"]))
    print(f"for OpenSim's plotter and pandas: {_wrote([exports['mot'], exports['angles_long']])}")
    if table is not None:
        complete = int(table.complete().sum())
        print(f"key values of {complete}/{len(cycles)} cycle(s) with draws at every frame (cycles: {method}): "
              f"{_wrote([out / 'quantities.csv', exports['cycles_long']])}")
        _print_notes(dict.fromkeys(r for r in table.reasons if r))  # why the others are empty, and what to do
    if zero is not None:
        print(zero_sentence(result))
    return 0


def _add_band_argument(parser) -> None:
    parser.add_argument("--band", choices=("full", "markers"), default="full",
                        help="full: bands carry marker noise, the shape model's rigid discrepancy and "
                             "landmark error; markers: marker noise alone, given the shape model and the landmarks")


def _band_option(band: str) -> dict:
    """``--band``: ``full`` keeps the default discrepancy prior, ``markers`` drops it."""
    return {} if band == "full" else {"discrepancy": None}


# --------------------------------------------------------------------------- simulate
def _cmd_simulate(args) -> int:
    from probskin.io.atomic import atomic_folder
    from probskin.simulate import POSTURES, TRIALS, SimOptions, simulate_study
    from probskin.simulate.study import subject_names

    from probskin.inference.settings import MAX_SEED

    if args.subjects < 1:
        raise ValueError(f"Expected --subjects of at least 1, got {args.subjects}.")
    if args.subjects > MAX_SUBJECTS:
        raise ValueError(f"Expected --subjects of at most {MAX_SUBJECTS}, got {_short(args.subjects)}; simulate "
                         "fewer subjects at a time.")
    if not 0 <= args.seed <= MAX_SEED:
        within = "of at least 0" if args.seed < 0 else f"of at most {_short(MAX_SEED)}"
        raise ValueError(f"Expected --seed {within}, got {_short(args.seed)}.")
    if not (np.isfinite(args.noise_mm) and args.noise_mm >= 0):
        raise ValueError(f"Expected --noise-mm to be a finite number of at least 0, got {args.noise_mm}.")
    options = SimOptions(side=args.side, landmarks=args.landmarks, sta=args.sta, noise_mm=args.noise_mm,
                         screw_home=args.screw_home, palpation=args.palpation)
    out = _prepare_out(args.out, create=False, folders=tuple(subject_names(args.subjects)))
    with atomic_folder(out) as stage:
        folders = simulate_study(stage, args.subjects, args.seed, options)
    for folder in folders:
        palpated = " (and truth_palpated_<trial>.csv, the truth the palpated landmarks define)" if (
            options.palpation and options.landmarks == "palpated") else ""
        print(f"wrote {_written(stage, out, folder)}: model.toml, subject.json, truth_postures.csv, "
              f"static_<posture>.trc of {len(POSTURES)} postures, and <trial>.trc with truth_<trial>.csv{palpated} of "
              f"{len(TRIALS)} trials")
    return 0


# --------------------------------------------------------------------------- compare
def _headless() -> None:
    import matplotlib

    matplotlib.use("Agg")


def _save_png(fig, path: Path) -> None:
    from probskin.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)


def _print_comparison(result, truth_errors=None) -> None:
    """The comparison table, its sentence and its warnings; with ``truth_errors``
    (:func:`~probskin.report.truth.errors_against_truth` of the candidates) each candidate's RMSE
    against the truth beside its ELPD, and whether the pick is the closest."""
    from probskin.report.text import describe_comparison, pareto_warnings
    from probskin.report.truth import describe_pick

    head, rmse = "", {}
    if truth_errors is not None:
        short = ("flex", "add", "int rot")
        head = "".join(f" {'RMSE ' + name:>13}" for name in short)
        rmse = {str(m): "".join(f" {truth_errors[f'rmse_{a}'][i]:>11.2f} °" for a in cv.ANGLE_NAMES)
                for i, m in enumerate(truth_errors["method"])}
    print(f"  {'candidate':<16} {'elpd':>12} {'se':>8} {'elpd_diff':>11} {'dse':>8} {'dse_blocks':>11} {'p_loo':>8}"
          + head)
    for row in result.table:
        print(f"  {row['candidate']:<16} {row['elpd']:>12.1f} {row['se']:>8.1f} {row['elpd_diff']:>11.1f} "
              f"{row['dse']:>8.1f} {row.get('dse_blocks', float('nan')):>11.1f} {row['p_loo']:>8.1f}"
              + rmse.get(row["candidate"], ""))
    print(describe_comparison(result.table))
    if truth_errors is not None:
        print(describe_pick(result.best, truth_errors))
    for line in pareto_warnings(result.table):
        print(f"warning: {line}")


def _cmd_compare(args) -> int:
    from probskin.calibration import calibrate, read_trial
    from probskin.comparison import compare, parse_candidate
    from probskin.inference.settings import check_memory
    from probskin.io.atomic import atomic_folder
    from probskin.io.model import load_model
    from probskin.io.names import check_name
    from probskin.report.figures import plot_compare

    candidates = {}
    for text in args.candidate:
        name, postures = parse_candidate(text)
        if name in candidates:
            raise ValueError(f"Expected distinct candidate names, got {name!r} twice; rename one --candidate.")
        check_name(name, "--candidate names", "rename the candidate, e.g. --candidate two=extended,flexed")
        candidates[name] = postures
    if len(candidates) < 2:
        raise ValueError(f"Expected at least two --candidate options to compare, got {len(candidates)}.")
    _check_ci(args.ci)
    settings = _sampler_settings(args)
    out = _prepare_out(args.out, COMPARE_FILES, create=False, folders=tuple(candidates), command="compare")
    model = load_model(args.model)
    names = list(dict.fromkeys(p for postures in candidates.values() for p in postures))
    _check_postures(model, names)
    trial = read_trial(args.trial, model)
    check_memory(settings, max(len(p) for p in candidates.values()), trial.n_frames, held=len(candidates))
    cals = calibrate(model, names)
    _headless()
    print(f"sampling {len(candidates)} candidates on {trial.source} ({trial.n_frames} frames)...", flush=True)
    result = compare(trial, {k: [cals[p] for p in v] for k, v in candidates.items()}, settings, ci=args.ci,
                     progress=True, refit=args.refit)
    with atomic_folder(out) as stage:
        paths = {k: _written(stage, out, v) for k, v in result.save(stage).items()}
        _save_png(plot_compare(result, title=f"{Path(args.trial).name}: {', '.join(candidates)}"),
                  stage / "compare.png")
    refitted = ", ".join(f"{r['candidate']} {r['n_refit']}" for r in result.table)
    print(f"PSIS-LOO on {result.n_observations} marker observations of {trial.source} ({len(result.frames)} frames); "
          f"refitted exactly where Pareto k > 0.7: {refitted}:")
    _print_comparison(result)
    print(f"{_wrote([*paths.values(), out / 'compare.png'])}, and each candidate's sample folder: "
          + ", ".join(str(out / name) for name in candidates))
    return 0


# --------------------------------------------------------------------------- contrast
def _contrast_band(provenances, folders) -> str:
    """``session`` for two sample folders calibrated on the same statics with one model file (by
    their SHA-256), ``absolute`` for two sessions (statics that differ); refuses one set of statics
    sampled with two model files, and folders without the statics' hashes."""
    inputs = [p.get("inputs", {}) for p in provenances]
    cals = [{k.split(":", 1)[1]: v for k, v in i.items() if k.startswith("calibration:")} for i in inputs]
    if not cals[0] or not cals[1]:
        raise ValueError(f"Expected the statics' hashes in the diagnostics.json of both folders, got none in "
                         f"{folders[0] if not cals[0] else folders[1]}; sample the trial again with this version.")
    same = set(cals[0]) == set(cals[1]) and all(cals[0][k].get("sha256") == cals[1][k].get("sha256") for k in cals[0])
    if not same:
        return "absolute"
    models = [i.get("model", {}).get("sha256") for i in inputs]
    if models[0] != models[1]:
        raise ValueError(f"Expected two trials of one session sampled with the same model file, got the same statics "
                         f"with different model files in {folders[0]} and {folders[1]}; sample both with one model "
                         "file.")
    return "session"


def _cmd_contrast(args) -> int:
    from probskin.inference.result import load_posterior
    from probskin.io.atomic import atomic_folder
    from probskin.quantities import KeyValues
    from probskin.quantities.contrast import contrast

    _check_ci(args.ci)
    out = _prepare_out(args.out, CONTRAST_FILES, create=False, command="contrast")
    folders = (args.first, args.second)
    results = [load_posterior(f) for f in folders]
    band = _contrast_band([r.provenance for r in results], folders)
    tables = []
    for folder, result in zip(folders, results):
        if result.datatree is None:
            raise ValueError(f"Expected posterior draws in {folder}, got a folder where no frame was sampled.")
        if not result.quantities:
            raise ValueError(f"Expected the key values of a sample folder at {result.path / 'quantities.csv'}, but "
                             "there is no such file; sample the trial again with this version.")
        tables.append(KeyValues.from_posterior(result, result.cycles, result.events, band=band))
    found = contrast(*tables, seed=args.seed, band=band)
    with atomic_folder(out) as stage:
        paths = [_written(stage, out, p) for p in found.result(args.ci).save(stage).values()]
    rows = found.summary(args.ci)
    how = ("within-session band: one session's statics, so the calibration's shared error cancels" if band == "session"
           else "absolute bands: the statics differ, so the two are sessions of their own and each one's landmark "
                "and artefact parts enter the difference, independent of the other's")
    print(f"{Path(args.second).name} minus {Path(args.first).name}, means over {found.cycles[1]} and "
          f"{found.cycles[0]} cycle(s), {how} ({args.ci:.0%} intervals):")
    for j, name in enumerate(rows["quantity"]):
        print(f"  {name:<28} {rows['difference'][j]:+7.2f} [{rows['lower'][j]:+7.2f}, {rows['upper'][j]:+7.2f}] "
              f"{rows['unit'][j]:<8} P(> 0) = {rows['p_positive'][j]:.2f}")
    print(_wrote(paths))
    return 0


# --------------------------------------------------------------------------- report
def _cmd_report(args) -> int:
    from probskin.io.atomic import check_writable_folder
    from probskin.io.outputs import REPORT_SIGNATURE, check_own_file
    from probskin.report.html import write_report

    out = Path(args.out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"Expected --out to name an .html file, got {out}.")
    if out.is_dir():
        raise ValueError(f"Expected --out to name an .html file, got a folder {out}; add a file name.")
    check_writable_folder(out.parent)
    check_own_file(out, REPORT_SIGNATURE)  # an earlier report is replaced, a page of the user's is not
    _headless()
    print(f"wrote {write_report(args.folders, out, frame=args.frame, progress=True)}")
    return 0


# --------------------------------------------------------------------------- demo
#: The demo's shape models: two postures along flexion, and the four corners (bilinear).
DEMO_TWO = ("extended", "flexed")
DEMO_FOUR = ("flexed_internal", "flexed_external", "extended_internal", "extended_external")
#: The folders the demo writes into its --out (with report.html beside them).
DEMO_FOLDERS = ("subject", "estimate", "sample", "truth", "compare", "truth_compare")
#: Coverage of the demo's 90 % two-posture bands on flexion_4s, mean over the subjects of
#: seeds 0-9 (flexion, adduction, internal rotation), and the RMSE (deg) of lu and proposed (linear)
#: against the bones and against the palpated landmarks, the same means: measured by
#: ``python benchmarks/bench_demo.py`` (each seed's figures too).
DEMO_COVERAGE_SEEDS_0_9 = (0.972, 0.932, 0.9555)
DEMO_RMSE_SEEDS_0_9 = {"lu": {"bones": (3.99, 6.50, 6.17), "palpated landmarks": (4.25, 4.55, 6.32)},
                       "proposed": {"bones": (1.61, 4.09, 5.42), "palpated landmarks": (0.70, 0.82, 1.42)}}


def _degrees(values) -> str:
    """Three angles' figures as ``a / b / c°``."""
    return " / ".join(f"{v:.2f}" for v in values) + "°"


def _cmd_demo(args) -> int:
    import time

    from probskin.calibration import calibrate, read_trial
    from probskin.comparison import compare
    from probskin.estimation import estimate
    from probskin.inference import SamplerSettings, sample
    from probskin.io.manifest import seal_files
    from probskin.io.model import load_model
    from probskin.io.tables import read_csv
    from probskin.report.figures import plot_compare
    from probskin.report.html import write_report
    from probskin.report.truth import errors_against_truth, format_truth_table, save_truth
    from probskin.simulate import SimOptions, simulate_study

    if args.jobs < 1:
        raise ValueError(f"Expected --jobs of at least 1, got {_short(args.jobs)}.")
    out = _prepare_out(args.out, files=("report.html",), folders=DEMO_FOLDERS)
    _headless()
    start = time.perf_counter()

    def step(text: str, *written: str) -> None:
        # what the step wrote, by hash: the next demo replaces it, and refuses a file added or edited since
        seal_files(out, written)
        print(f"[{time.perf_counter() - start:5.1f} s] {text}", flush=True)

    (subject,) = simulate_study(out / "subject", 1, args.seed, SimOptions(palpation=True))
    step(f"simulated one subject with the soft-tissue artefact and landmarks palpated with the literature's "
         f"errors: {subject}", "subject")
    model = load_model(subject / "model.toml")
    cals = calibrate(model, [*DEMO_TWO, *DEMO_FOUR])

    def trial(name: str):
        t = read_trial(subject / f"{name}.trc", model)
        first = int(t.frame_numbers[0])
        return t if args.frames is None else t.window(first, first + args.frames - 1)

    flexion = trial("flexion_4s")
    folders, scored = [out / "truth"], {}
    for folder, method, names in (("local", "local", DEMO_TWO[:1]), ("lu", "lu", DEMO_TWO[:1]),
                                  ("proposed_2", "proposed", DEMO_TWO), ("proposed_4", "proposed", DEMO_FOUR)):
        result = estimate(flexion, [cals[n] for n in names], method=method)
        result.save(out / "estimate" / folder)
        folders.append(out / "estimate" / folder)
        scored[f"{method} ({result.shape_kind})"] = result
        step(f"estimated flexion_4s by {method} ({', '.join(names)}): {out / 'estimate' / folder}", f"estimate/{folder}")
    settings = SamplerSettings(seed=args.seed, jobs=args.jobs)
    posterior = sample(flexion, [cals[n] for n in DEMO_TWO], settings, progress=True)
    posterior.save(out / "sample")
    folders.append(out / "sample")
    scored["posterior median (linear)"] = posterior
    step(f"sampled the posterior of flexion_4s ({posterior.diagnostics.get('n_ok', 0)} frames with bands): "
         f"{out / 'sample'}", "sample")
    truth_path, palpated_path = subject / "truth_flexion_4s.csv", subject / "truth_palpated_flexion_4s.csv"
    errors = errors_against_truth(scored, read_csv(truth_path), read_csv(palpated_path))
    save_truth(out / "truth", errors, truth_path, ci=posterior.ci, trial=subject / "flexion_4s.trc",
               palpated_path=palpated_path)
    print("flexion_4s against the simulated bone truth (RMSE against the bones and against the palpated landmarks, "
          f"and how often the {posterior.ci:.0%} bands hold the bones):")
    print("\n".join(format_truth_table(errors)))
    print("RMSE, bones: the error against the knee angles of the true bones, what a user of these markers and this "
          "palpation gets.")
    print("RMSE, palpated landmarks: the error against the true bone motion seen in the anatomical frames this "
          "subject's palpated landmarks define, what compensating the soft-tissue artefact alone can reach (no method "
          "sees a landmark's palpation offset).")
    print(f"Bands hold the bones: the share of frames whose {posterior.ci:.0%} band holds the bones' knee angle.")
    coverage = " / ".join(f"{errors[f'coverage_{a}'][-1]:.0%}" for a in cv.ANGLE_NAMES)
    print(f"The {posterior.ci:.0%} bands hold this subject's truth in {coverage} of the frames (flexion / adduction / "
          "internal rotation).")
    print("(Its landmarks were palpated with the literature's errors, which the bands' landmark part assumes, and its "
          "artefact was drawn at the size the bands' artefact part was fitted to on real bone motion. One subject's "
          "palpation offsets can add to an artefact error or cancel it, so one subject's table does not rank the "
          "methods: the two RMSE columns say which part is which. Over the subjects of seeds 0-9, RMSE against the "
          "palpated landmarks: " + "; ".join(f"{m} {_degrees(DEMO_RMSE_SEEDS_0_9[m]['palpated landmarks'])}"
                                             for m in DEMO_RMSE_SEEDS_0_9)
          + "; against the bones: " + "; ".join(f"{m} {_degrees(DEMO_RMSE_SEEDS_0_9[m]['bones'])}"
                                                for m in DEMO_RMSE_SEEDS_0_9)
          + ". A trial's landmark error is one offset, so one subject's coverage is nearly all or nothing: on those "
          "subjects the bands held " + " / ".join(f"{c:.0%}" for c in DEMO_COVERAGE_SEEDS_0_9) + " of the frames on "
          "average. Against real bone motion, each lab left out of the fit and the landmarks palpated, two-posture "
          "bands cover 0.91 / 0.92 / 0.93 of the frames: docs/validation.md.)")
    candidates = {"two": [cals[n] for n in DEMO_TWO], "four": [cals[n] for n in DEMO_FOUR]}
    result = compare(trial("combined_6s"), candidates, settings, progress=True)
    result.save(out / "compare")
    folders.append(out / "compare")
    compare_truth = subject / "truth_combined_6s.csv"
    compare_errors = errors_against_truth({row["candidate"]: result.posteriors[row["candidate"]]
                                           for row in result.table}, read_csv(compare_truth))
    save_truth(out / "truth_compare", compare_errors, compare_truth, ci=result.posteriors[result.best].ci,
               trial=subject / "combined_6s.trc")
    folders.append(out / "truth_compare")
    _save_png(plot_compare(result, title="combined_6s: two vs four calibrations", truth=compare_truth),
              out / "compare" / "compare.png")
    step(f"compared two vs four calibrations on combined_6s, and scored each one's posterior median against the "
         f"truth: {out / 'compare'}, {out / 'truth_compare'}", "truth", "compare", "truth_compare")
    _print_comparison(result, compare_errors)
    report = write_report(folders, out / "report.html", progress=True)
    step("wrote the report", "report.html")
    print(report.resolve())
    return 0


# --------------------------------------------------------------------------- batch
def _cmd_batch(args) -> int:
    from probskin.batch import run_study

    if args.scheduler is not None and args.jobs is not None:
        raise ValueError("Expected either --jobs (local processes) or --scheduler (a Dask cluster), got both.")
    jobs = _cores() if args.jobs is None else args.jobs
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
          f"{result.n_failed} failed; {_wrote(result.paths.values())}, with each unit's folder in "
          f"{Path(result.out) / 'units'} and its log in {Path(result.out) / 'logs'}")
    if result.n_failed:
        unit, error = result.failed[0]
        more = f" (and {result.n_failed - 1} more)" if result.n_failed > 1 else ""
        print(f"Unit {unit} failed{more}: {error} See {Path(args.out) / 'failed'}.", file=sys.stderr)
        return 1
    return 0


# --------------------------------------------------------------------------- fetch-example
def _cmd_fetch_example(args) -> int:
    from probskin.io.examples import EXAMPLES, cache_folder, fetch_example

    if args.list or args.name is None:
        print(f"examples ('probskin fetch-example NAME' puts one in {cache_folder()}/NAME, or in --to):")
        for example in EXAMPLES.values():
            print(f"  {example.name:<13} {example.size / 1e6:4.2f} MB  {example.licence:<12}  {example.description}")
        return 0
    fetched = fetch_example(args.name, dest=args.to, source=args.source)
    example = fetched.example
    if fetched.written:
        print(_wrote(fetched.written))
    if fetched.present:
        print(f"kept {', '.join(str(p) for p in fetched.present)} (already there, SHA-256 checked)")
    print(f"{example.name}: {example.source}, licence {example.licence}; cite {example.citation}")
    return 0


#: The top-level help, for the terminal.
_DESCRIPTION = """\
Knee angles from skin-marker motion capture, corrected for the soft-tissue artefact, with
credible bands. Angles are Grood & Suntay's, in degrees: flexion, adduction (varus) and
internal rotation positive.

A first session:
  probskin demo                                   simulate, estimate, sample, compare, report
  probskin simulate subjects --subjects 1         a simulated subject with its truth
  probskin init STATIC --out model.toml           a model file from a static's marker set
  probskin info MODEL --figure static.png         check a model file, see its mapping
  probskin estimate MODEL TRIAL --method proposed --calibrations extended,flexed --out DIR
  probskin fetch-example gait2354                 a real recording, for the examples

Run 'probskin COMMAND --help' for a command's options. Exit code 0 on success, 2 on bad
input with one sentence on stderr.
"""


class _Formatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """Descriptions as written; each option's default after its help, unless it has none to show."""

    def _get_help_string(self, action):
        if action.default is None or action.nargs == 0 or "(default" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


def _cores() -> int:
    """Processors this process may run on (its CPU affinity), the default of --jobs."""
    return len(os.sched_getaffinity(0))


#: A simulated subject, as ``probskin simulate subjects`` writes it: the examples' inputs.
_S = "subjects/subject_01"
_FOUR = "flexed_internal,flexed_external,extended_internal,extended_external"
#: Two runnable examples per command, ending its --help (:data:`_BEFORE` says what each needs
#: first: ``probskin simulate subjects`` in the same folder, for most).
EXAMPLES = {
    "init": (f"probskin init {_S}/static_extended.trc --out my_model.toml",
             f"probskin init {_S}/static_extended.trc --side right --out my_model.toml"),
    "info": (f"probskin info {_S}/model.toml",
             f"probskin info {_S}/model.toml --json"),
    "estimate": (f"probskin estimate {_S}/model.toml {_S}/flexion_2s.trc --method lu --out out/lu",
                 f"probskin estimate {_S}/model.toml {_S}/flexion_2s.trc --method proposed "
                 "--calibrations extended,flexed --format mot --out out/proposed"),
    "sample": (f"probskin sample {_S}/model.toml {_S}/flexion_2s.trc --calibrations extended,flexed --out out/bands",
               f"probskin sample {_S}/model.toml {_S}/rotation_2s.trc --calibrations internal,external --ci 0.8 "
               "--seed 1 --out out/rotation_bands"),
    "simulate": ("probskin simulate subjects",
                 "probskin simulate left_subjects --subjects 3 --seed 1 --side left"),
    "compare": (f"probskin compare {_S}/model.toml {_S}/rotation_2s.trc --candidate one=extended "
                "--candidate two=internal,external --out out/cmp",
                f"probskin compare {_S}/model.toml {_S}/combined_6s.trc --candidate two=extended,flexed "
                f"--candidate four={_FOUR} --no-refit --out out/cmp_four"),
    "contrast": ("probskin contrast out/bands out/combined --out out/contrast",
                 "probskin contrast out/bands out/combined --ci 0.8 --seed 1 --out out/contrast80"),
    "report": ("probskin report out/lu out/proposed out/bands --out report.html",
               "probskin report out/cmp --frame 50 --out compare.html"),
    "demo": ("probskin demo",
             "probskin demo --out my-demo --seed 1 --jobs 1"),
    "batch": ("probskin batch examples/study/study.toml --out out/study",
              "probskin batch examples/study/study.toml --out out/study --jobs 1  # again: reuses every finished unit"),
    "fetch-example": ("probskin fetch-example --list",
                      "probskin fetch-example gait2354 --to gait2354-data"),
}
#: What the examples of each command need first.
_BEFORE = {"simulate": "", "demo": "", "report": ", after those of estimate, sample and compare",
           "contrast": f", after sample's first and 'probskin sample {_S}/model.toml {_S}/combined_6s.trc "
                       "--calibrations extended,flexed --out out/combined'",
           "batch": ", from the repository's root after 'probskin simulate examples/study/subjects --subjects 3 --seed 1'",
           "fetch-example": " (the second downloads 0.7 MB)"}


def _epilog(name: str) -> str:
    """The examples that end a command's help."""
    before = _BEFORE.get(name, ", after 'probskin simulate subjects'")
    return f"examples{before}:\n" + "\n".join(f"  {line}" for line in EXAMPLES[name])


def _build_parser() -> argparse.ArgumentParser:
    from probskin import __version__

    p = _Parser(prog="probskin", description=_DESCRIPTION, formatter_class=_Formatter)
    p.add_argument("--version", action="version", version=f"probskin {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")

    def command(name: str, text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=text, description=text[0].upper() + text[1:] + ".", epilog=_epilog(name),
                              formatter_class=_Formatter)

    def model_and_trial(q) -> None:
        q.add_argument("model", help="model file (TOML): landmarks, clusters and calibrated postures")
        q.add_argument("trial", help="motion trial (.trc or .c3d)")

    def delta(q) -> None:
        q.add_argument("--delta", choices=cv.ANGLE_NAMES,
                       help="angle driving a two-posture shape (default: the one differing most between the two)")

    def sampler(q) -> None:
        q.add_argument("--ci", type=_real, default=0.9, help="credible mass of the bands, a fraction")
        q.add_argument("--tau", type=_real, default=None,
                       help="prior width of the interpolation weights λ about λ(δ); smaller keeps the shape "
                            "closer to the calibrated angle (default: 0.07)")
        _add_band_argument(q)
        q.add_argument("--seed", type=_whole, default=0, help="random seed of the sampler (same seed, same draws)")
        q.add_argument("--draws", type=_whole, default=None,
                       help="draws kept per frame, for the bands and posterior.nc, at least 100 (default: 500); "
                            "fewer run faster, with lower ESS targets and a larger Monte Carlo error, which "
                            "diagnostics.json and the report state")
        q.add_argument("--posterior", choices=("compact", "full"), default="compact",
                       help="what posterior.nc keeps: compact (angles, λ, log posterior; about 9 kB per frame) or "
                            "full (also the poses and the pointwise log-likelihood; about 38 kB per frame)")
        q.add_argument("--jobs", type=_whole, default=_cores(),
                       help=f"worker processes sampling blocks of 50 frames (default: the available cores, "
                            f"{_cores()} here)")

    q = command("init", "write a commented model file from a static trial's marker set")
    q.add_argument("static", help="static trial (.c3d or .trc)")
    q.add_argument("--side", choices=cv.SIDES, help="leg to model (default: the one the labels name, else right)")
    q.add_argument("--out", default="model.toml", help="model file to write (only one probskin init wrote is replaced)")
    q.add_argument("--knee-width", type=_real, metavar="MM",
                   help="knee width for Plug-in Gait's chord function, mm (default: the C3D's PROCESSING group)")
    q.add_argument("--ankle-width", type=_real, metavar="MM",
                   help="ankle width for Plug-in Gait's chord function, mm (default: the C3D's PROCESSING group)")
    q.set_defaults(run=_cmd_init)

    q = command("info", "validate a model file and report its calibrated postures")
    q.add_argument("model", help="model file (TOML)")
    q.add_argument("--json", action="store_true", help="machine-readable output (angles in deg, residuals in mm)")
    q.add_argument("--figure", metavar="FILE.png",
                   help="draw the first posture's markers, landmarks (virtual ones marked) and frames, two views")
    q.set_defaults(run=_cmd_info)

    q = command("estimate", "knee angles of a trial by one method")
    model_and_trial(q)
    q.add_argument("--method", choices=("local", "lu", "proposed"), required=True,
                   help="local: a rigid fit per segment; lu: Lu & O'Connor's fit with the knee centre kept "
                        "coincident; proposed: the double-calibration method (shapes interpolated between postures)")
    q.add_argument("--calibrations", metavar="A,B[,C,D]",
                   help="postures: two (linear) or four (bilinear) for proposed; local and lu use the first "
                        "(default: the model's first posture; proposed needs them)")
    delta(q)
    q.add_argument("--solver", choices=("lm", "ipopt"), default="lm",
                   help="lm: Levenberg-Marquardt vectorised over frames, Ipopt where it fails (fast); "
                        "ipopt: CasADi's Ipopt frame by frame, warm-started")
    q.add_argument("--format", choices=("csv", "mot"), default="csv", help="mot: also write an OpenSim .mot")
    _add_trial_options(q)
    q.add_argument("--out", required=True, help="output folder")
    q.set_defaults(run=_cmd_estimate)

    q = command("sample", "posterior knee angles with credible bands (emcee)")
    model_and_trial(q)
    q.add_argument("--calibrations", metavar="A[,B[,C,D]]",
                   help="postures: one (rigid, Lu's model), two (linear) or four (bilinear) "
                        "(default: the model's first posture)")
    delta(q)
    q.add_argument("--likelihood", choices=("gaussian", "student_t"), default="gaussian",
                   help="distribution of the marker residuals; student_t tolerates outlying markers")
    q.add_argument("--nu", type=_real, default=4.0, help="degrees of freedom of the Student-t likelihood")
    sampler(q)
    q.add_argument("--events", metavar="FILE.csv",
                   help="gait events (columns side,event,time_s) cutting the trial into cycles for quantities.csv "
                        "(default: the C3D file's EVENT group, else detected from the model's [events] markers, "
                        "else the whole trial is one cycle)")
    q.add_argument("--with", dest="companions", metavar="OTHER_TRIAL", action="append", default=[],
                   help="another trial (TRC or C3D) recorded with the same markers, as evidence on the landmark "
                        "offsets the trials share (repeat for more; the model's [functional] knee trial is used too)")
    _add_trial_options(q)
    q.add_argument("--out", required=True, help="output folder")
    q.set_defaults(run=_cmd_sample)

    q = command("simulate", "write simulated subjects (model, statics, trials, truth)")
    q.add_argument("out", help="output folder (one subject_NN folder per subject)")
    q.add_argument("--subjects", type=_whole, default=1, help="number of subjects")
    q.add_argument("--seed", type=_whole, default=0, help="random seed (same seed, same subjects)")
    q.add_argument("--side", choices=cv.SIDES, default="right", help="leg of every subject")
    q.add_argument("--landmarks", choices=("palpated", "skin"), default="palpated",
                   help="palpated: landmarks digitised in the statics only; skin: landmark markers also tracked")
    q.add_argument(
        "--sta", choices=("realistic", "zero", "linear_flexion", "linear_internal_rotation", "bilinear"),
        default="realistic",
        help="soft-tissue artefact: realistic (literature amplitudes), zero (rigid clusters), or one that a "
             "linear (along flexion or internal rotation) or bilinear shape model reproduces exactly",
    )
    q.add_argument("--noise-mm", type=_real, default=0.3, help="marker noise SD, mm")
    q.add_argument("--no-screw-home", dest="screw_home", action="store_false",
                   help="no coupled tibial rotation: flexion trials are pure flexion")
    q.add_argument("--palpation", action="store_true",
                   help="digitise the landmarks with a palpation error (literature SDs, one per subject)")
    q.set_defaults(run=_cmd_simulate)

    q = command("compare", "compare shape models (sets of postures) of one trial by PSIS-LOO")
    model_and_trial(q)
    q.add_argument("--candidate", action="append", required=True, metavar="NAME=A,B[,C,D]",
                   help="a candidate: a name and one, two or four postures; repeat for each candidate")
    sampler(q)
    q.add_argument("--no-refit", dest="refit", action="store_false",
                   help="keep PSIS for observations with Pareto k > 0.7 instead of refitting them exactly "
                        "(faster; the table then warns about them)")
    q.add_argument("--out", required=True, help="output folder")
    q.set_defaults(run=_cmd_compare)

    q = command("contrast", "differences of the key values of two trials: of one session, or of two sessions")
    q.add_argument("first", metavar="A", help="sample folder of the first trial (e.g. before)")
    q.add_argument("second", metavar="B", help="sample folder of the second trial (e.g. after); differences are B - A")
    q.add_argument("--ci", type=float, default=0.9, help="credible mass of the intervals, a fraction")
    q.add_argument("--seed", type=int, default=0, help="random seed pairing the two trials' draws")
    q.add_argument("--out", required=True, help="output folder")
    q.set_defaults(run=_cmd_contrast)

    q = command("report", "one self-contained HTML report of result folders")
    q.add_argument("folders", nargs="+", metavar="DIR", help="result folders of estimate, sample, compare or batch")
    q.add_argument("--frame", type=_whole, help="frame of the MCMC plots (default: the largest R-hat)")
    q.add_argument("--out", required=True, help="the HTML file to write")
    q.set_defaults(run=_cmd_report)

    q = command("demo", "simulate, estimate, sample, compare and report one subject")
    q.add_argument("--out", default="probskin-demo", help="output folder")
    q.add_argument("--seed", type=_whole, default=0, help="random seed of the simulated subject and the sampler")
    q.add_argument("--jobs", type=_whole, default=2, help="worker processes for sampling")
    q.add_argument("--frames", type=_whole, help=argparse.SUPPRESS)  # tests: cut every trial to its first N frames
    q.set_defaults(run=_cmd_demo)

    q = command("batch", "run a study (subjects × trials × models) on local processes or Dask")
    q.add_argument("study", help="study file (TOML)")
    q.add_argument("--out", required=True, help="output folder; an existing one is resumed")
    q.add_argument("--jobs", type=_whole, default=None,
                   help=f"local worker processes; 1 runs in this process (default: the available cores, "
                        f"{_cores()} here)")
    q.add_argument("--scheduler", metavar="ADDRESS",
                   help="a Dask scheduler instead of --jobs: tls://HOST:PORT with certificates from the Dask "
                        "config (docs/batch.md), or tcp://HOST:PORT, which is unauthenticated: trusted networks only")
    q.add_argument("--connect-timeout", type=float, default=30.0, metavar="SECONDS",
                   help="seconds the --scheduler has to accept the connection and answer Dask's handshake")
    q.add_argument("--allow-outside", action="store_true",
                   help="let the study file's glob patterns climb above their folders (absolute, ~ or ..): "
                        "subjects above the study file's folder, trials above each subject's folder")
    q.set_defaults(run=_cmd_batch)

    q = command("fetch-example", "download a public recording the examples use, checked against its pinned SHA-256")
    which = q.add_mutually_exclusive_group()
    which.add_argument("name", nargs="?", metavar="NAME", help="the example (--list lists them)")
    which.add_argument("--list", action="store_true", help="list the examples with their sizes and licences")
    q.add_argument("--to", metavar="DIR",
                   help="folder to put the files in (default: $PROBSKIN_DATA/NAME, else probskin/examples/NAME "
                        "in the user's cache folder)")
    q.add_argument("--from", dest="source", metavar="DIR",
                   help="copy the files from this folder instead of downloading them (each is checked alike)")
    q.set_defaults(run=_cmd_fetch_example)
    return p


#: Commands whose --out gets everything at once or nothing (:func:`probskin.io.atomic.atomic_folder`).
ALL_OR_NOTHING = ("estimate", "sample", "compare", "simulate", "report")


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line, ``Category: sentence``, without the library's file and source line."""
    print(f"{category.__name__}: {message}", file=sys.stderr if file is None else file)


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


def main(argv=None) -> int:
    """Run the command line; returns the exit code."""
    import warnings

    parser = _build_parser()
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
                with warnings.catch_warnings():
                    warnings.showwarning = _show_warning
                    return args.run(args)
            except KeyboardInterrupt as err:
                # handled inside the context: what the interrupt left half-made (a netCDF file being
                # opened) is finalised when this block ends, while its failures are kept quiet
                return stopped(err)
    except KeyboardInterrupt as err:  # one that lands as the context closes
        return stopped(err)
    except (_UsageError, ValueError) as err:
        print(str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__, file=sys.stderr)
        return 2
    except OSError as err:
        if isinstance(err, BrokenPipeError) and _stdout_closed():
            return EXIT_PIPE_CLOSED  # the reader stopped early (| head): nothing to say, and no one to say it to
        where = f"{err.filename}: " if err.filename else "an error: "  # never "got : ..."
        print(f"Expected a readable and writable path, got {where}{err.strerror or type(err).__name__}.",
              file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
