"""``probskin compare`` (shape models of one trial by PSIS-LOO) and ``probskin contrast`` (the key
values of two trials)."""

from __future__ import annotations

from pathlib import Path

from probskin import conventions as cv
from probskin.cli.common import (COMPARE_FILES, CONTRAST_FILES, check_postures, headless, landed, prepare_out,
                                 sampler_settings, save_png, wrote)
from probskin.conventions import check_level
from probskin.errors import InputError


def print_comparison(result, truth_errors=None) -> None:
    """The comparison table, its sentence and its warnings; with ``truth_errors``
    (:func:`~probskin.report.truth.errors_against_truth` of the candidates) each candidate's RMSE
    against the truth beside its ELPD, and whether the pick is the closest."""
    from probskin.report.text import describe_comparison, pareto_warnings
    from probskin.report.truth import describe_pick

    head, rmse = "", {}
    if truth_errors is not None:
        names = ("flex", "add", "int rot")
        head = "".join(f" {'RMSE ' + name:>13}" for name in names)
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


def cmd_compare(args) -> int:
    from probskin.calibration import calibrate, read_trial
    from probskin.comparison import compare, parse_candidate
    from probskin.config.model import load_model
    from probskin.inference.settings import check_memory
    from probskin.report.figures import plot_compare
    from probskin.storage.atomic import atomic_folder
    from probskin.storage.names import check_name

    candidates = {}
    for text in args.candidate:
        name, postures = parse_candidate(text)
        if name in candidates:
            raise InputError(f"Expected distinct candidate names, got {name!r} twice; rename one --candidate.")
        check_name(name, "--candidate names", "rename the candidate, e.g. --candidate two=extended,flexed")
        candidates[name] = postures
    if len(candidates) < 2:
        raise InputError(f"Expected at least two --candidate options to compare, got {len(candidates)}.")
    check_level(args.ci)
    settings = sampler_settings(args)
    out = prepare_out(args.out, COMPARE_FILES, create=False, folders=tuple(candidates), command="compare")
    model = load_model(args.model)
    names = list(dict.fromkeys(p for postures in candidates.values() for p in postures))
    check_postures(model, names)
    trial = read_trial(args.trial, model)
    check_memory(settings, max(len(p) for p in candidates.values()), trial.n_frames, held=len(candidates))
    cals = calibrate(model, names)
    headless()
    print(f"sampling {len(candidates)} candidates on {trial.source} ({trial.n_frames} frames)...", flush=True)
    result = compare(trial, {k: [cals[p] for p in v] for k, v in candidates.items()}, settings, ci=args.ci,
                     progress=True, refit=args.refit)
    with atomic_folder(out) as stage:
        paths = {k: landed(stage, out, v) for k, v in result.save(stage).items()}
        save_png(plot_compare(result, title=f"{Path(args.trial).name}: {', '.join(candidates)}"),
                  stage / "compare.png")
    refitted = ", ".join(f"{r['candidate']} {r['n_refit']}" for r in result.table)
    print(f"PSIS-LOO on {result.n_observations} marker observations of {trial.source} ({len(result.frames)} frames); "
          f"refitted exactly where Pareto k > 0.7, or above ArviZ's lower limit for the draws kept: {refitted}:")
    print_comparison(result)
    print(f"{wrote([*paths.values(), out / 'compare.png'])}, and each candidate's sample folder: "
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
        raise InputError(f"Expected the statics' hashes in the diagnostics.json of both folders, got none in "
                         f"{folders[0] if not cals[0] else folders[1]}; sample the trial again with this version.")
    same = set(cals[0]) == set(cals[1]) and all(cals[0][k].get("sha256") == cals[1][k].get("sha256") for k in cals[0])
    if not same:
        return "absolute"
    models = [i.get("model", {}).get("sha256") for i in inputs]
    if models[0] != models[1]:
        raise InputError(f"Expected two trials of one session sampled with the same model file, got the same statics "
                         f"with different model files in {folders[0]} and {folders[1]}; sample both with one model "
                         "file.")
    return "session"


def cmd_contrast(args) -> int:
    from probskin.inference.result import load_posterior
    from probskin.quantities import KeyValues
    from probskin.quantities.contrast import contrast
    from probskin.storage.atomic import atomic_folder

    check_level(args.ci)
    out = prepare_out(args.out, CONTRAST_FILES, create=False, command="contrast")
    folders = (args.first, args.second)
    results = [load_posterior(f) for f in folders]
    band = _contrast_band([r.provenance for r in results], folders)
    tables = []
    for folder, result in zip(folders, results):
        if result.datatree is None:
            raise InputError(f"Expected posterior draws in {folder}, got a folder where no frame was sampled.")
        if not result.quantities:
            raise InputError(f"Expected the key values of a sample folder at {result.path / 'quantities.csv'}, but "
                             "there is no such file; sample the trial again with this version.")
        tables.append(KeyValues.from_posterior(result, result.cycles, result.events, band=band))
    found = contrast(*tables, seed=args.seed, band=band)
    with atomic_folder(out) as stage:
        paths = [landed(stage, out, p) for p in found.result(args.ci).save(stage).values()]
    rows = found.summary(args.ci)
    how = ("within-session band: one session's statics, so the calibration's shared error cancels" if band == "session"
           else "absolute bands: the statics differ, so the two are sessions of their own and each one's landmark "
                "and artefact parts enter the difference, independent of the other's")
    print(f"{Path(args.second).name} minus {Path(args.first).name}, means over {found.cycles[1]} and "
          f"{found.cycles[0]} cycle(s), {how} ({args.ci:.0%} intervals):")
    for j, name in enumerate(rows["quantity"]):
        print(f"  {name:<28} {rows['difference'][j]:+7.2f} [{rows['lower'][j]:+7.2f}, {rows['upper'][j]:+7.2f}] "
              f"{rows['unit'][j]:<8} P(> 0) = {rows['p_positive'][j]:.2f}")
    print(wrote(paths))
    return 0
