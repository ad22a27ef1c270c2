"""``probskin demo``: simulate, estimate, sample, compare and report one subject, end to end."""

from __future__ import annotations

from probskin import conventions as cv
from probskin.cli.common import headless, prepare_out, save_png, short
from probskin.cli.comparisons import print_comparison
from probskin.errors import InputError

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
DEMO_COVERAGE_SEEDS_0_9 = (0.9685, 0.9335, 0.9555)
DEMO_RMSE_SEEDS_0_9 = {"lu": {"bones": (3.98, 6.50, 6.13), "palpated landmarks": (4.23, 4.55, 6.32)},
                       "proposed": {"bones": (1.61, 4.09, 5.43), "palpated landmarks": (0.70, 0.82, 1.40)}}


def _degrees(values) -> str:
    """Three angles' figures as ``a / b / c°``."""
    return " / ".join(f"{v:.2f}" for v in values) + "°"


def cmd_demo(args) -> int:
    import time

    from probskin.calibration import calibrate, read_trial
    from probskin.comparison import compare
    from probskin.config.model import load_model
    from probskin.estimation import estimate
    from probskin.inference import SamplerSettings, sample
    from probskin.report.figures import plot_compare
    from probskin.report.html import write_report
    from probskin.report.truth import errors_against_truth, format_truth_table, save_truth
    from probskin.simulate import SimOptions, simulate_study
    from probskin.storage.manifest import seal_files
    from probskin.storage.tables import read_csv

    if args.jobs < 1:
        raise InputError(f"Expected --jobs of at least 1, got {short(args.jobs)}.")
    out = prepare_out(args.out, files=("report.html",), folders=DEMO_FOLDERS)
    headless()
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
    save_png(plot_compare(result, title="combined_6s: two vs four calibrations", truth=compare_truth),
              out / "compare" / "compare.png")
    step(f"compared two vs four calibrations on combined_6s, and scored each one's posterior median against the "
         f"truth: {out / 'compare'}, {out / 'truth_compare'}", "truth", "compare", "truth_compare")
    print_comparison(result, compare_errors)
    report = write_report(folders, out / "report.html", progress=True)
    step("wrote the report", "report.html")
    print(report.resolve())
    return 0
