"""The argument parser: every command's options, help and examples."""

from __future__ import annotations

import argparse

from probskin import conventions as cv
from probskin.cli.common import Parser, add_band_argument, add_trial_options, cores, real, whole
from probskin.cli.comparisons import cmd_compare, cmd_contrast
from probskin.cli.demo import cmd_demo
from probskin.cli.fit import cmd_estimate, cmd_sample
from probskin.cli.modelfile import cmd_info, cmd_init
from probskin.cli.study import cmd_batch, cmd_fetch_example, cmd_report, cmd_simulate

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


def build_parser() -> argparse.ArgumentParser:
    from probskin import __version__

    p = Parser(prog="probskin", description=_DESCRIPTION, formatter_class=_Formatter)
    p.add_argument("--version", action="version", version=f"probskin {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser, metavar="COMMAND")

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
        q.add_argument("--ci", type=real, default=0.9, help="credible mass of the bands, a fraction")
        q.add_argument("--tau", type=real, default=None,
                       help="prior width of the interpolation weights λ about λ(δ); smaller keeps the shape "
                            "closer to the calibrated angle (default: 0.07)")
        add_band_argument(q)
        q.add_argument("--seed", type=whole, default=0, help="random seed of the sampler (same seed, same draws)")
        q.add_argument("--draws", type=whole, default=None,
                       help="draws kept per frame, for the bands and posterior.nc, at least 100 (default: 500); "
                            "fewer run faster, with lower ESS targets and a larger Monte Carlo error, which "
                            "diagnostics.json and the report state")
        q.add_argument("--posterior", choices=("compact", "full"), default="compact",
                       help="what posterior.nc keeps: compact (angles, λ, log posterior; about 9 kB per frame) or "
                            "full (also the poses and the pointwise log-likelihood; about 38 kB per frame)")
        q.add_argument("--jobs", type=whole, default=cores(),
                       help=f"worker processes sampling blocks of 50 frames (default: the available cores, "
                            f"{cores()} here)")

    q = command("init", "write a commented model file from a static trial's marker set")
    q.add_argument("static", help="static trial (.c3d or .trc)")
    q.add_argument("--side", choices=cv.SIDES, help="leg to model (default: the one the labels name, else right)")
    q.add_argument("--out", default="model.toml", help="model file to write (only one probskin init wrote is replaced)")
    q.add_argument("--knee-width", type=real, metavar="MM",
                   help="knee width for Plug-in Gait's chord function, mm (default: the C3D's PROCESSING group)")
    q.add_argument("--ankle-width", type=real, metavar="MM",
                   help="ankle width for Plug-in Gait's chord function, mm (default: the C3D's PROCESSING group)")
    q.set_defaults(run=cmd_init)

    q = command("info", "validate a model file and report its calibrated postures")
    q.add_argument("model", help="model file (TOML)")
    q.add_argument("--json", action="store_true", help="machine-readable output (angles in deg, residuals in mm)")
    q.add_argument("--figure", metavar="FILE.png",
                   help="draw the first posture's markers, landmarks (virtual ones marked) and frames, two views")
    q.set_defaults(run=cmd_info)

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
    add_trial_options(q)
    q.add_argument("--out", required=True, help="output folder")
    q.set_defaults(run=cmd_estimate)

    q = command("sample", "posterior knee angles with credible bands (emcee)")
    model_and_trial(q)
    q.add_argument("--calibrations", metavar="A[,B[,C,D]]",
                   help="postures: one (rigid, Lu's model), two (linear) or four (bilinear) "
                        "(default: the model's first posture)")
    delta(q)
    q.add_argument("--likelihood", choices=("gaussian", "student_t"), default="gaussian",
                   help="distribution of the marker residuals; student_t tolerates outlying markers")
    q.add_argument("--nu", type=real, default=4.0, help="degrees of freedom of the Student-t likelihood")
    sampler(q)
    q.add_argument("--events", metavar="FILE.csv",
                   help="gait events (columns side,event,time_s) cutting the trial into cycles for quantities.csv "
                        "(default: the C3D file's EVENT group, else detected from the model's [events] markers, "
                        "else the whole trial is one cycle)")
    q.add_argument("--with", dest="companions", metavar="OTHER_TRIAL", action="append", default=[],
                   help="another trial (TRC or C3D) recorded with the same markers, as evidence on the landmark "
                        "offsets the trials share (repeat for more; the model's [functional] knee trial is used too)")
    add_trial_options(q)
    q.add_argument("--out", required=True, help="output folder")
    q.set_defaults(run=cmd_sample)

    q = command("simulate", "write simulated subjects (model, statics, trials, truth)")
    q.add_argument("out", help="output folder (one subject_NN folder per subject)")
    q.add_argument("--subjects", type=whole, default=1, help="number of subjects")
    q.add_argument("--seed", type=whole, default=0, help="random seed (same seed, same subjects)")
    q.add_argument("--side", choices=cv.SIDES, default="right", help="leg of every subject")
    q.add_argument("--landmarks", choices=("palpated", "skin"), default="palpated",
                   help="palpated: landmarks digitised in the statics only; skin: landmark markers also tracked")
    q.add_argument(
        "--sta", choices=("realistic", "zero", "linear_flexion", "linear_internal_rotation", "bilinear"),
        default="realistic",
        help="soft-tissue artefact: realistic (literature amplitudes), zero (rigid clusters), or one that a "
             "linear (along flexion or internal rotation) or bilinear shape model reproduces exactly",
    )
    q.add_argument("--noise-mm", type=real, default=0.3, help="marker noise SD, mm")
    q.add_argument("--no-screw-home", dest="screw_home", action="store_false",
                   help="no coupled tibial rotation: flexion trials are pure flexion")
    q.add_argument("--palpation", action="store_true",
                   help="digitise the landmarks with a palpation error (literature SDs, one per subject)")
    q.set_defaults(run=cmd_simulate)

    q = command("compare", "compare shape models (sets of postures) of one trial by PSIS-LOO")
    model_and_trial(q)
    q.add_argument("--candidate", action="append", required=True, metavar="NAME=A,B[,C,D]",
                   help="a candidate: a name and one, two or four postures; repeat for each candidate")
    sampler(q)
    q.add_argument("--no-refit", dest="refit", action="store_false",
                   help="keep PSIS for observations with Pareto k > 0.7 instead of refitting them exactly "
                        "(faster; the table then warns about them)")
    q.add_argument("--out", required=True, help="output folder")
    q.set_defaults(run=cmd_compare)

    q = command("contrast", "differences of the key values of two trials: of one session, or of two sessions")
    q.add_argument("first", metavar="A", help="sample folder of the first trial (e.g. before)")
    q.add_argument("second", metavar="B", help="sample folder of the second trial (e.g. after); differences are B - A")
    q.add_argument("--ci", type=float, default=0.9, help="credible mass of the intervals, a fraction")
    q.add_argument("--seed", type=int, default=0, help="random seed pairing the two trials' draws")
    q.add_argument("--out", required=True, help="output folder")
    q.set_defaults(run=cmd_contrast)

    q = command("report", "one self-contained HTML report of result folders")
    q.add_argument("folders", nargs="+", metavar="DIR", help="result folders of estimate, sample, compare or batch")
    q.add_argument("--frame", type=whole, help="frame of the MCMC plots (default: the largest R-hat)")
    q.add_argument("--out", required=True, help="the HTML file to write")
    q.set_defaults(run=cmd_report)

    q = command("demo", "simulate, estimate, sample, compare and report one subject")
    q.add_argument("--out", default="probskin-demo", help="output folder")
    q.add_argument("--seed", type=whole, default=0, help="random seed of the simulated subject and the sampler")
    q.add_argument("--jobs", type=whole, default=2, help="worker processes for sampling")
    q.add_argument("--frames", type=whole, help=argparse.SUPPRESS)  # tests: cut every trial to its first N frames
    q.set_defaults(run=cmd_demo)

    q = command("batch", "run a study (subjects × trials × models) on local processes or Dask")
    q.add_argument("study", help="study file (TOML)")
    q.add_argument("--out", required=True, help="output folder; an existing one is resumed")
    q.add_argument("--jobs", type=whole, default=None,
                   help=f"local worker processes; 1 runs in this process (default: the available cores, "
                        f"{cores()} here)")
    q.add_argument("--scheduler", metavar="ADDRESS",
                   help="a Dask scheduler instead of --jobs: tls://HOST:PORT with certificates from the Dask "
                        "config (docs/batch.md), or tcp://HOST:PORT, which is unauthenticated: trusted networks only")
    q.add_argument("--connect-timeout", type=float, default=30.0, metavar="SECONDS",
                   help="seconds the --scheduler has to accept the connection and answer Dask's handshake")
    q.add_argument("--allow-outside", action="store_true",
                   help="let the study file's glob patterns climb above their folders (absolute, ~ or ..): "
                        "subjects above the study file's folder, trials above each subject's folder")
    q.set_defaults(run=cmd_batch)

    q = command("fetch-example", "download a public recording the examples use, checked against its pinned SHA-256")
    which = q.add_mutually_exclusive_group()
    which.add_argument("name", nargs="?", metavar="NAME", help="the example (--list lists them)")
    which.add_argument("--list", action="store_true", help="list the examples with their sizes and licences")
    q.add_argument("--to", metavar="DIR",
                   help="folder to put the files in (default: $PROBSKIN_DATA/NAME, else probskin/examples/NAME "
                        "in the user's cache folder)")
    q.add_argument("--from", dest="source", metavar="DIR",
                   help="copy the files from this folder instead of downloading them (each is checked alike)")
    q.set_defaults(run=cmd_fetch_example)
    return p


#: Library parameters that a command's flag sets under another name.
_PARAMETER_FLAGS = {"session": "--with", "connect_timeout_s": "--connect-timeout", "dest": "--to",
                    "knee_width_mm": "--knee-width", "ankle_width_mm": "--ankle-width"}


def flag_names(parser: argparse.ArgumentParser) -> dict[str, str]:
    """Each library parameter a flag sets -> the flag (``{"ci": "--ci", "session": "--with", ...}``):
    how :meth:`probskin.errors.InputError.naming` turns a library message into the command line's."""
    names = dict(_PARAMETER_FLAGS)
    todo = [parser]
    while todo:
        p = todo.pop()
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                todo.extend(action.choices.values())
            elif action.option_strings and action.dest not in names:
                names[action.dest] = max(action.option_strings, key=len)
    return names

