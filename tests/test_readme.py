"""The README's command-line sequence runs top to bottom, as a new user would type it.

The test reads the shell block under "## Command line" (so it follows the README as it
changes), and runs it in a fresh folder laid out like the repository (the example study's
file at examples/study/study.toml). Each ``probskin`` line runs in-process through
:func:`probskin.cli.main`; ``NAME=value`` lines set shell variables for ``$NAME``. Two things
keep it fast, and neither changes a command: the simulated subjects' motion trials are cut
to their first frames right after ``simulate`` (the statics stay whole), and ``--subjects``
is lowered to one. The README's Python block then runs on the same files.
"""

import re
import shlex
import shutil
from pathlib import Path

import pytest

from probskin.cli import main
from probskin.readers.trc import read_trc, write_trc

#: Runs for several seconds (the README's commands, top to bottom): left out by ``pytest -m 'not slow'``.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: Frames kept of every simulated motion trial: enough for every command to run, few enough to keep this quick
#: (the study's normalised curves, which need a trial's turning point, are not what this test checks).
FRAMES = 6


def _block(heading: str, language: str) -> str:
    text = README.read_text(encoding="utf-8")
    section = text.split(f"\n{heading}\n", 1)[1].split("\n## ", 1)[0]
    match = re.search(rf"```{language}\n(.*?)```", section, re.S)
    assert match, f"no {language} block under {heading}"
    return match.group(1)


def _commands(script: str) -> list[list[str]]:
    """The block's commands as argument lists: continuations joined, comments dropped."""
    lines = script.replace("\\\n", " ").splitlines()
    return [words for words in (shlex.split(line, comments=True) for line in lines) if words]


def _cut_trials(folder: Path) -> None:
    for path in folder.glob("subject_*/*.trc"):
        if not path.name.startswith("static"):
            trial = read_trc(path)
            first = int(trial.frame_numbers[0])
            write_trc(path, trial.window(first, first + FRAMES - 1))


def test_readme_command_line_runs_top_to_bottom(tmp_path, monkeypatch, capsys):
    study = tmp_path / "examples" / "study"
    study.mkdir(parents=True)
    shutil.copy(ROOT / "examples" / "study" / "study.toml", study / "study.toml")
    monkeypatch.chdir(tmp_path)
    commands = _commands(_block("## Command line", "bash"))
    assert [c[1] for c in commands if c[0] == "probskin"] == [
        "simulate", "init", "info", "estimate", "sample", "compare", "sample", "contrast", "report", "batch"]
    variables = {}
    for words in commands:
        if len(words) == 1 and "=" in words[0]:
            name, value = words[0].split("=", 1)
            variables[name] = value
            continue
        assert words[0] == "probskin", words
        args = [re.sub(r"\$(\w+)", lambda m: variables[m.group(1)], w) for w in words[1:]]
        if args[0] == "simulate":
            args = [("1" if prev == "--subjects" else a) for prev, a in zip(["", *args], args)]
        status = main(args)
        captured = capsys.readouterr()
        assert status == 0, f"probskin {' '.join(args)}: {captured.err}"
        if args[0] == "simulate":
            _cut_trials(Path(args[1]))
        if args[0] == "info":  # angles with their units
            assert "flex deg" in captured.out and "int rot deg" in captured.out
    assert (tmp_path / "report.html").stat().st_size > 0
    assert (tmp_path / "out" / "study" / "summary.csv").is_file()
    # every input is recorded as typed here: relative to the working folder, calibrations too
    import json

    inputs = json.loads((tmp_path / "out" / "rotation" / "result.json").read_text())["provenance"]["inputs"]
    assert {"trial", "model", "calibration:internal", "calibration:external"} <= set(inputs)
    for role, item in inputs.items():
        assert item["path"].startswith("examples/study/subjects/subject_01/"), (role, item["path"])

    # the Library block, on the files the commands wrote
    code = _block("## Library", "python")
    assert "probskin.read_trial(" in code and "read_markers" not in code
    namespace = {}
    exec(compile(code, str(README), "exec"), namespace)  # noqa: S102 - the README's own example
    assert namespace["posterior"].lower.shape == (FRAMES, 3)


def test_readme_quickstart_keeps_its_two_commands():
    quickstart = _block("## Quickstart", "bash")
    assert ".venv/bin/probskin demo" in quickstart
    assert "bash .ci/run" in quickstart
    # it did not say to activate the environment, so 'probskin' below it was not found
    commands = [line for line in quickstart.splitlines() if line and not line.startswith("#")]
    assert commands[1] == "source .venv/bin/activate"
    # and it says what .ci/run runs
    run = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert '"$VENV/bin/python" -m pip install --quiet ".[test]"' in run
    assert '"$VENV/bin/python" -m pytest -q -p no:cacheprovider "$@"' in run
    assert 'runs\n`python -m pytest -q -p no:cacheprovider`' in README.read_text(encoding="utf-8")


def test_help_explains_every_option_with_its_default(capsys):
    import argparse
    import os

    from probskin.cli.parser import build_parser as _build_parser

    parser = _build_parser()
    top = parser.format_help()
    assert "`" not in top and "probskin COMMAND --help" in top  # written for the terminal
    (commands,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for name, sub in commands.choices.items():
        text = " ".join(sub.format_help().split())
        for action in sub._actions:
            if action.help == argparse.SUPPRESS or isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{name} {action.dest}: no help"
            if action.option_strings and action.default is not None and action.nargs != 0:
                assert "(default" in " ".join(action.help.split()) or f"(default: {action.default})" in text, (
                    f"{name} {action.option_strings[0]}: default not shown")
    cores = len(os.sched_getaffinity(0))
    for name in ("sample", "compare"):
        jobs = next(a for a in commands.choices[name]._actions if a.dest == "jobs")
        assert jobs.default == cores
    batch = commands.choices["batch"].parse_args(["study.toml", "--out", "o"])
    assert batch.jobs is None  # resolved to the available cores, unless --scheduler is given
