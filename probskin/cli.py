"""The ``probskin`` command line: each subcommand parses, calls the library, writes files.

Exit code 0 on success, 2 on bad input with one plain sentence on stderr (no traceback).
Heavy libraries load inside the subcommand that needs them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from probskin import conventions as cv


class _Parser(argparse.ArgumentParser):
    """Argument errors as one sentence and exit code 2."""

    def error(self, message):
        raise _UsageError(f"{self.prog}: {message}.")


class _UsageError(Exception):
    pass


def _deg(a) -> list[float]:
    return [float(x) for x in np.rad2deg(a)]


# --------------------------------------------------------------------------- info
def _cmd_info(args) -> int:
    from probskin.calibration import calibrate
    from probskin.io.model import load_model

    model = load_model(args.model)
    cals = calibrate(model)
    if args.json:
        out = {
            "model": str(model.path),
            "side": model.side,
            "calibrations": {
                name: {
                    **dict(zip(cv.ANGLE_NAMES, _deg(cal.angles))),
                    "residual_mm": cal.residual_mm,
                    "frames": cal.n_frames,
                    "source": cal.source,
                }
                for name, cal in cals.items()
            },
        }
        print(json.dumps(out, indent=2))
        return 0
    print(f"model {model.path} ({model.side} leg)")
    print(f"  thigh cluster: {', '.join(model.segments['thigh'])}")
    print(f"  shank cluster: {', '.join(model.segments['shank'])}")
    print(f"  {'posture':<20} {'frames':>6} {'resid mm':>9} {'flex':>7} {'add':>7} {'int rot':>7}")
    for name, cal in cals.items():
        f, a, r = _deg(cal.angles)
        print(f"  {name:<20} {cal.n_frames:>6d} {cal.residual_mm:>9.2f} {f:>7.1f} {a:>7.1f} {r:>7.1f}")
    return 0


# --------------------------------------------------------------------------- estimate
def _split_names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise ValueError(f"Expected posture names separated by commas in --calibrations, got {text!r}.")
    return names


def _load_inputs(args):
    """Model, calibrations (named, or the model's first for rigid methods), trial with virtual points."""
    from probskin.calibration import calibrate, read_trial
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
    for name in names:
        model.calibration(name)  # unknown posture: did-you-mean error before any work
    trial = read_trial(args.trial, model)
    return model, list(calibrate(model, names).values()), trial


def _prepare_out(path: str) -> Path:
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".probskin-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise ValueError(f"Expected a writable output folder at {out}, got an error: {err.strerror}.") from None
    return out


def _cmd_estimate(args) -> int:
    from probskin.estimation import estimate

    out = _prepare_out(args.out)
    model, cals, trial = _load_inputs(args)
    result = estimate(trial, cals, method=args.method, delta=args.delta, solver=args.solver, progress=True)
    paths = result.save(out, formats=("csv", args.format) if args.format != "csv" else ("csv",))
    s = result.summary()
    print(
        f"{args.method} ({s['shape']}: {', '.join(s['calibrations'])}) on {trial.source}: "
        f"{s['n_frames_estimated']}/{s['n_frames']} frames estimated; wrote {paths['angles']}"
    )
    return 0


# --------------------------------------------------------------------------- sample
def _cmd_sample(args) -> int:
    from probskin.inference import SamplerSettings, sample

    if not 0.0 < args.ci < 1.0:
        raise ValueError(f"Expected --ci strictly between 0 and 1, got {args.ci}.")
    if args.jobs < 1:
        raise ValueError(f"Expected --jobs of at least 1, got {args.jobs}.")
    out = _prepare_out(args.out)
    model, cals, trial = _load_inputs(args)
    settings = SamplerSettings(tau=args.tau, likelihood=args.likelihood, nu=args.nu, seed=args.seed, jobs=args.jobs)
    result = sample(trial, cals, settings, ci=args.ci, delta=args.delta, progress=True)
    paths = result.save(out)
    d = result.diagnostics
    print(
        f"posterior ({len(cals)} calibration{'s' if len(cals) > 1 else ''}: {', '.join(c.name for c in cals)}) on "
        f"{trial.source}: bands for {d.get('n_ok', 0)}/{d['n_frames']} frames; "
        f"{d['n_failed']} frames without bands (see diagnostics.json); wrote {paths['angles']}"
    )
    return 0


# --------------------------------------------------------------------------- simulate
def _cmd_simulate(args) -> int:
    from probskin.simulate import SimOptions, simulate_study

    options = SimOptions(side=args.side, landmarks=args.landmarks, sta=args.sta, noise_mm=args.noise_mm)
    folders = simulate_study(Path(args.out), args.subjects, args.seed, options)
    for folder in folders:
        print(folder)
    return 0


def _build_parser() -> argparse.ArgumentParser:
    from probskin import __version__

    p = _Parser(prog="probskin", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"probskin {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    q = sub.add_parser("info", help="validate a model file and report its calibrated postures")
    q.add_argument("model", help="model file (TOML)")
    q.add_argument("--json", action="store_true", help="machine-readable output (degrees, mm)")
    q.set_defaults(run=_cmd_info)

    q = sub.add_parser("estimate", help="knee angles of a trial by one method")
    q.add_argument("model", help="model file (TOML)")
    q.add_argument("trial", help="motion trial (.trc or .c3d)")
    q.add_argument("--method", choices=("local", "lu", "proposed"), required=True)
    q.add_argument("--calibrations", help="postures A,B (linear) or A,B,C,D (bilinear); local/lu use the first")
    q.add_argument("--delta", choices=cv.ANGLE_NAMES, help="angle driving a two-posture shape")
    q.add_argument("--solver", choices=("lm", "ipopt"), default="lm")
    q.add_argument("--format", choices=("csv", "mot"), default="csv", help="mot: also write an OpenSim .mot")
    q.add_argument("--out", required=True, help="output folder")
    q.set_defaults(run=_cmd_estimate)

    q = sub.add_parser("sample", help="posterior knee angles with credible bands (emcee)")
    q.add_argument("model", help="model file (TOML)")
    q.add_argument("trial", help="motion trial (.trc or .c3d)")
    q.add_argument("--calibrations", help="postures: one (rigid, Lu's model), two (linear) or four (bilinear)")
    q.add_argument("--delta", choices=cv.ANGLE_NAMES, help="angle driving a two-posture shape")
    q.add_argument("--ci", type=float, default=0.9, help="credible mass of the bands (default 0.9)")
    q.add_argument("--tau", type=float, default=0.1, help="prior width of λ about λ(δ) (default 0.1)")
    q.add_argument("--likelihood", choices=("gaussian", "student_t"), default="gaussian")
    q.add_argument("--nu", type=float, default=4.0, help="Student-t degrees of freedom")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--jobs", type=int, default=1, help="processes (blocks of 100 frames)")
    q.add_argument("--out", required=True, help="output folder")
    q.set_defaults(run=_cmd_sample)

    q = sub.add_parser("simulate", help="write simulated subjects (model, statics, trials, truth)")
    q.add_argument("out", help="output folder")
    q.add_argument("--subjects", type=int, default=1)
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--side", choices=cv.SIDES, default="right")
    q.add_argument("--landmarks", choices=("palpated", "skin"), default="palpated")
    q.add_argument(
        "--sta", choices=("realistic", "zero", "linear_flexion", "linear_internal_rotation", "bilinear"),
        default="realistic",
    )
    q.add_argument("--noise-mm", type=float, default=0.3)
    q.set_defaults(run=_cmd_simulate)
    return p


def main(argv=None) -> int:
    """Run the command line; returns the exit code."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
        return args.run(args)
    except (_UsageError, ValueError) as err:
        print(str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__, file=sys.stderr)
        return 2
    except OSError as err:
        print(f"Expected a readable and writable path, got {err.filename or ''}: {err.strerror}.", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
