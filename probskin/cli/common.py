"""What the commands share: argument types, the inputs every fit reads, the output folder's
checks, and how a command says what it wrote."""

from __future__ import annotations

import argparse
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from probskin.errors import InputError, name_parameters
from probskin.storage.atomic import OWN_FILES


class Parser(argparse.ArgumentParser):
    """Argument errors as one sentence and exit code 2."""

    def error(self, message):
        raise UsageError(f"{self.prog}: {message}.")


class UsageError(Exception):
    pass


def whole(text: str) -> int:
    """An option's whole number: ``500``, ``1e7`` and ``500.0`` alike (argparse ``type``)."""
    from probskin.messages import short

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


def real(text: str) -> float:
    """An option's number (argparse ``type``), echoed short when it is not one."""
    from probskin.messages import short

    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {short(text)}") from None


#: The most subjects ``simulate`` writes at once (each is about 1.2 MB).
MAX_SUBJECTS = 10_000


def short(x) -> str:
    from probskin.messages import short_number

    return short_number(x)


def deg(a) -> list[float]:
    return [float(x) for x in np.rad2deg(a)]



def _split_names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise InputError(f"Expected posture names separated by commas in --calibrations, got {text!r}.")
    return names


def _frame_window(text: str) -> tuple[int, int]:
    """``--frames A:B``: 1-based frame numbers as in the file, inclusive (argparse ``type``)."""
    from probskin.messages import short

    first, colon, last = str(text).partition(":")
    try:
        window = (int(first), int(last))
    except ValueError:
        window = None
    if not colon or window is None or window[0] > window[1]:
        raise argparse.ArgumentTypeError(f"expected A:B, the first and last frame numbers (1-based, inclusive, "
                                         f"A <= B), got {short(text)}")
    return window


def load_inputs(args):
    """Model (its ``lowpass_hz`` that of ``--lowpass`` if given), calibrations (named, or the model's
    first for rigid methods), trial with virtual points (low-pass filtered and cut to ``--frames``
    if asked), and the ``--zero`` posture's calibration."""
    from probskin.calibration import calibrate, read_trial
    from probskin.config.model import load_model
    from probskin.readers.lowpass import lowpass

    model = load_model(args.model)
    names = _split_names(args.calibrations)
    if names is None:
        if getattr(args, "method", None) == "proposed":
            raise InputError(
                "Expected --calibrations with two or four postures for --method proposed, got none; "
                f"the model has {', '.join(model.calibration_names)}."
            )
        names = list(model.calibration_names[:1])
    check_postures(model, [*names, *([args.zero] if args.zero else [])])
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


def add_trial_options(q) -> None:
    """``--frames``, ``--lowpass`` and ``--zero``, shared by estimate and sample."""
    q.add_argument("--frames", type=_frame_window, metavar="A:B",
                   help="work on frames A to B only (1-based frame numbers as in the file, inclusive, as the model "
                        "file's calibration windows); e.g. the frames every marker a segment needs is seen in")
    q.add_argument("--lowpass", type=real, metavar="HZ",
                   help="low-pass filter every marker at HZ first (zero-lag Butterworth, each gap-free run on its own; "
                        "about 6 for walking); 0 for none (default: the model file's lowpass_hz, else none)")
    q.add_argument("--zero", metavar="NAME",
                   help="express the angles relative to the posture NAME of the model file (e.g. a standing static): "
                        "its angles are subtracted from every frame (default: anatomical angles)")


def preprocessed(result, model, trial, zero, args):
    """The result with the model file, the frames, the filter and the zero in its provenance."""
    from probskin.inference.zero import relative_to

    result = _with_model(result, model)
    lowpass = args.lowpass if args.lowpass is not None else model.lowpass_hz
    options = {**result.provenance.get("options", {}), "frames": list(args.frames) if args.frames else None,
               "lowpass_hz": lowpass or None}
    result = replace(result, provenance={**result.provenance, "options": options})
    return relative_to(result, zero) if zero is not None else result


def check_postures(model, names) -> None:
    """Unknown postures (did-you-mean) and unsafe posture names, before any work."""
    from probskin.storage.names import check_name

    for name in names:
        model.calibration(name)
        check_name(name, f"posture names in {model.path}", "rename the calibration in the model file")


#: What each command writes into its --out folder (checked for folders in the way before any work).
ESTIMATE_FILES = ("angles.csv", "residuals.csv", "result.json", "angles.mot", "static.json")
SAMPLE_FILES = ("angles.csv", "posterior.nc", "diagnostics.json", "quantities.csv", "angles.mot", "angles_long.csv",
                "cycles_long.csv", "static.json")
COMPARE_FILES = OWN_FILES["compare"]
CONTRAST_FILES = OWN_FILES["contrast"]


def prepare_out(path: str, files: tuple[str, ...] = (), create: bool = True, folders: tuple[str, ...] = (),
                 command: str | None = None) -> Path:
    """Check that the --out folder can be written, with no folder where one of ``files`` goes,
    and that every file in the way of ``files`` and ``folders`` is one probskin wrote
    (:func:`probskin.storage.atomic.check_own_files`): a user's own ``angles.csv`` is not replaced.

    With ``create=False`` nothing is created: the results go in later, all at once, through
    :func:`probskin.storage.atomic.atomic_folder`. With ``command``, a folder holding the results of
    another command (:func:`probskin.storage.atomic.check_not_another_commands`) is refused: the two
    would be mixed, and read back as neither.
    """
    from probskin.storage.atomic import write_error
    from probskin.storage.outputs import prepare_out

    out = prepare_out(path, files, folders, command=command)
    if create:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise write_error(out, err) from None
    return out


def landed(stage: Path, out: Path, path) -> Path:
    """Where a file written into the staging folder ends up."""
    return out / Path(path).relative_to(stage)


def wrote(paths) -> str:
    """``wrote A, B and C``: every file (or folder) a command wrote, by name."""
    names = [str(p) for p in paths]
    return "wrote " + (", ".join(names[:-1]) + " and " + names[-1] if len(names) > 1 else "".join(names))


def _with_model(result, model):
    """The result with the model file added to its provenance inputs (hashed)."""
    from probskin.provenance import file_sha256, recorded_path

    inputs = dict(result.provenance.get("inputs", {}))
    inputs["model"] = {"path": recorded_path(model.path), "sha256": file_sha256(model.path) if model.path else None}
    return replace(result, provenance={**result.provenance, "inputs": inputs})


def save_static(stage: Path, model, calibration) -> Path:
    """``static.json``: the first posture's markers, landmarks and frames, for the report's picture."""
    from probskin.static_picture import static_picture

    return static_picture(model, calibration).save(stage)


def print_notes(notes, args) -> None:
    """Each of the library's notes as ``note: …``, its parameters named by the command's flags."""
    for note in notes:
        print(f"note: {name_parameters(str(note), getattr(args, 'flags', {}))}")




def sampler_settings(args, **extra):
    """The sampler settings of ``args``, validated (``SamplerSettings`` refuses what it cannot use)."""
    from probskin.inference import SamplerSettings

    if args.jobs < 1:
        raise InputError(f"Expected --jobs of at least 1, got {short(args.jobs)}.")
    tau = {} if args.tau is None else {"tau": args.tau}
    draws = {} if args.draws is None else {"draws": args.draws}
    return SamplerSettings(seed=args.seed, jobs=args.jobs, **tau, **draws, **_band_option(args.band), **extra)



def add_band_argument(parser) -> None:
    parser.add_argument("--band", choices=("full", "markers"), default="full",
                        help="full: bands carry marker noise, the shape model's rigid discrepancy and "
                             "landmark error; markers: marker noise alone, given the shape model and the landmarks")


def _band_option(band: str) -> dict:
    """``--band``: ``full`` keeps the default discrepancy prior, ``markers`` drops it."""
    return {} if band == "full" else {"discrepancy": None}




def headless() -> None:
    import matplotlib

    matplotlib.use("Agg")


def save_png(fig, path: Path) -> None:
    from probskin.storage.atomic import atomic_path

    with atomic_path(path) as tmp:
        fig.figure.savefig(tmp, format="png", dpi=100)




def cores() -> int:
    """Processors this process may run on (its CPU affinity), the default of --jobs."""
    return len(os.sched_getaffinity(0))
