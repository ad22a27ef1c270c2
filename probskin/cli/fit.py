"""``probskin estimate`` and ``probskin sample``: one trial's angles, by one method or with bands."""

from __future__ import annotations

from probskin.cli.common import (ESTIMATE_FILES, SAMPLE_FILES, landed, load_inputs, prepare_out, preprocessed,
                                 print_notes, sampler_settings, save_static, wrote)
from probskin.conventions import check_level


def cmd_estimate(args) -> int:
    from probskin.estimation import estimate
    from probskin.storage.atomic import atomic_folder

    files = ESTIMATE_FILES if args.format == "mot" else tuple(f for f in ESTIMATE_FILES if f != "angles.mot")
    out = prepare_out(args.out, files, create=False, command="estimate")
    model, cals, trial, zero = load_inputs(args)
    result = estimate(trial, cals, method=args.method, delta=args.delta, solver=args.solver, progress=True)
    result = preprocessed(result, model, trial, zero, args)
    with atomic_folder(out, stale=ESTIMATE_FILES) as stage:
        paths = result.save(stage, formats=("csv", args.format) if args.format != "csv" else ("csv",))
        save_static(stage, model, cals[0])  # for the report's picture of the static
    print_notes(result.notes, args)
    s = result.summary()
    print(
        f"{args.method} ({s['shape']}: {', '.join(s['calibrations'])}) on {trial.source}: "
        f"{s['n_frames_estimated']}/{s['n_frames']} frames estimated; "
        f"{wrote(landed(stage, out, p) for p in paths.values())}"
    )
    if zero is not None:
        from probskin.inference.zero import zero_sentence

        print(zero_sentence(result))
    return 0




def cmd_sample(args) -> int:
    from probskin.calibration import read_session
    from probskin.inference import sample
    from probskin.inference.amplitude import amplitude_sentence
    from probskin.inference.discrepancy import parts_sentence
    from probskin.inference.landmarks import landmark_sentence
    from probskin.inference.zero import zero_sentence
    from probskin.quantities import trial_cycles, trial_events
    from probskin.quantities.export import write_exports
    from probskin.report.text import monte_carlo_sentence
    from probskin.storage.atomic import atomic_folder

    check_level(args.ci)
    settings = sampler_settings(args, likelihood=args.likelihood, nu=args.nu)
    out = prepare_out(args.out, SAMPLE_FILES, create=False, command="sample")
    model, cals, trial, zero = load_inputs(args)
    session, session_notes = read_session(model, args.companions)
    events = trial_events(args.trial, trial, model, args.events)
    cycles, method, event_notes = trial_cycles(events, model.side, trial.time_s)
    with atomic_folder(out, stale=SAMPLE_FILES) as stage:
        # the draws stream into the staging folder: memory stays bounded by a block of frames
        result = preprocessed(sample(trial, cals, settings, ci=args.ci, delta=args.delta, progress=True,
                                      store=stage / "posterior.nc", keep=args.posterior, session=session),
                               model, trial, zero, args)
        paths = {k: landed(stage, out, v) for k, v in result.save(stage).items()}
        save_static(stage, model, cals[0])  # for the report's picture of the static
        written, table = write_exports(stage, result, cycles, method)
        exports = {k: landed(stage, out, v) for k, v in written.items()}
    d = result.diagnostics
    print_notes([*d.get("notes", []), *event_notes, *session_notes], args)
    print(
        f"posterior ({len(cals)} calibration{'s' if len(cals) > 1 else ''}: {', '.join(c.name for c in cals)}) on "
        f"{trial.source}: bands for {d.get('n_ok', 0)}/{d['n_frames']} frames; "
        f"{d['n_failed']} frames without bands (see diagnostics.json); {wrote(paths.values())}"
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
    print(f"for OpenSim's plotter and pandas: {wrote([exports['mot'], exports['angles_long']])}")
    if table is not None:
        complete = int(table.complete().sum())
        print(f"key values of {complete}/{len(cycles)} cycle(s) with draws at every frame (cycles: {method}): "
              f"{wrote([out / 'quantities.csv', exports['cycles_long']])}")
        print_notes(dict.fromkeys(r for r in table.reasons if r), args)  # why the others are empty, and what to do
    if zero is not None:
        print(zero_sentence(result))
    return 0
