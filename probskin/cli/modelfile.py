"""``probskin info`` and ``probskin init``: a model file checked and described, or written from a
static trial."""

from __future__ import annotations

from pathlib import Path

from probskin import conventions as cv
from probskin.cli.common import deg, headless

# --------------------------------------------------------------------------- info
#: In the first bytes of every static picture ``info --figure`` writes (a PNG text chunk).
STATIC_FIGURE_SIGNATURE = b"probskin static picture"


def cmd_info(args) -> int:
    from probskin.calibration import calibrate
    from probskin.config.model import load_model
    from probskin.storage.tables import json_text

    model = load_model(args.model)
    cals = calibrate(model)
    figure = None
    if args.figure:
        from probskin.report.static import plot_static
        from probskin.static_picture import static_picture
        from probskin.storage.atomic import atomic_path
        from probskin.storage.outputs import check_own_file

        headless()
        figure = Path(args.figure)
        check_own_file(figure, STATIC_FIGURE_SIGNATURE, what="--figure")
        fig = plot_static(static_picture(model, next(iter(cals.values())))).figure
        with atomic_path(figure) as tmp:  # the signature in its first bytes: replaced only if probskin drew it
            fig.savefig(tmp, format="png", dpi=110, metadata={"Software": STATIC_FIGURE_SIGNATURE.decode()})
    if args.json:
        out = {
            "model": str(model.path),
            "side": model.side,
            "calibrations": {
                name: {
                    **dict(zip(cv.ANGLE_NAMES, deg(cal.angles))),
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
        f, a, r = deg(cal.angles)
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
def cmd_init(args) -> int:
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
