"""The command line in-process: outputs, columns, exit codes and one-sentence errors."""

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from probskin.cli import main


@pytest.fixture(scope="module")
def subject(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim")
    assert main(["simulate", str(out), "--subjects", "1", "--seed", "4"]) == 0
    return out / "subject_01"


def test_simulate_with_palpation_writes_and_names_the_palpated_truth(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "p"), "--subjects", "1", "--seed", "4", "--palpation"]) == 0
    assert "with truth_<trial>.csv (and truth_palpated_<trial>.csv, the truth the palpated landmarks define)" in \
        capsys.readouterr().out
    assert (tmp_path / "p" / "subject_01" / "truth_palpated_rotation_4s.csv").is_file()


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_info_json_reproduces_true_posture_angles(subject, capsys):
    assert main(["info", str(subject / "model.toml"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    truth = {r["posture"]: r for r in _rows(subject / "truth_postures.csv")}
    assert set(info["calibrations"]) == set(truth)
    for name, cal in info["calibrations"].items():
        for angle in ("flexion", "adduction", "internal_rotation"):
            assert abs(cal[angle] - float(truth[name][angle])) < 0.1, (name, angle)
        assert cal["residual_mm"] < 1.0
        # the simulator's 0.3 mm noise, the posture's sway removed
        assert all(0.25 < cal["noise_mm"][seg] < 0.36 for seg in ("thigh", "shank")), cal["noise_mm"]


def test_info_json_is_standard_json_when_a_one_frame_static_has_no_noise_figure(subject, capsys):
    # one frame measures no marker noise (NaN): JSON has no NaN, so it is written as null
    model = subject / "model.toml"
    one = subject / "model_one_frame.toml"
    one.write_text(model.read_text().replace('extended = "static_extended.trc"',
                                             'extended = { file = "static_extended.trc", frames = [5, 5] }'))
    assert main(["info", str(one), "--json"]) == 0
    text = capsys.readouterr().out

    def refuse(constant):
        raise AssertionError(f"{constant} is not JSON")

    info = json.loads(text, parse_constant=refuse)
    assert info["calibrations"]["extended"]["frames"] == 1
    assert info["calibrations"]["extended"]["noise_mm"] == {"thigh": None, "shank": None}
    assert info["calibrations"]["flexed"]["noise_mm"]["thigh"] > 0


def test_estimate_writes_the_contract_columns_and_mot(subject, tmp_path, capsys):
    out = tmp_path / "est"
    code = main(["estimate", str(subject / "model.toml"), str(subject / "rotation_4s.trc"), "--method", "proposed",
                 "--calibrations", "internal,external", "--format", "mot", "--out", str(out)])
    assert code == 0
    rows = _rows(out / "angles.csv")
    assert list(rows[0]) == ["frame", "time", "flexion", "adduction", "internal_rotation"]
    truth = _rows(subject / "truth_rotation_4s.csv")
    err = [abs(float(a["internal_rotation"]) - float(t["internal_rotation"])) for a, t in zip(rows, truth)]
    # this subject's shank artefact amplitude is 2.41 (z = 1.1 about 1.55): 5.8 deg; 0.8 deg at the literature's size
    assert len(rows) == 200 and np.sqrt(np.mean(np.square(err))) < 7.0
    assert (out / "angles.mot").read_text().splitlines()[4] == "inDegrees=yes"
    res = _rows(out / "residuals.csv")
    assert {"thigh_rms_mm", "shank_rms_mm", "knee_mismatch_mm", "status"} <= set(res[0])
    summary = json.loads((out / "result.json").read_text())
    assert summary["summary"]["n_frames_estimated"] == 200
    assert summary["provenance"]["inputs"]["trial"]["sha256"]
    assert len(summary["provenance"]["inputs"]["model"]["sha256"]) == 64


def test_estimate_is_byte_reproducible(subject, tmp_path):
    for name in ("a", "b"):
        assert main(["estimate", str(subject / "model.toml"), str(subject / "flexion_2s.trc"), "--method", "lu",
                     "--out", str(tmp_path / name)]) == 0
    assert (tmp_path / "a" / "angles.csv").read_bytes() == (tmp_path / "b" / "angles.csv").read_bytes()


def test_sample_writes_bands_posterior_and_diagnostics(subject, tmp_path, capsys):
    out = tmp_path / "post"
    code = main(["sample", str(subject / "model.toml"), str(subject / "flexion_2s.trc"), "--calibrations",
                 "extended,flexed", "--ci", "0.8", "--seed", "3", "--out", str(out)])
    assert code == 0
    assert f"wrote {out / 'angles.csv'}, {out / 'posterior.nc'} and {out / 'diagnostics.json'}" in capsys.readouterr().out
    rows = _rows(out / "angles.csv")
    for angle in ("flexion", "adduction", "internal_rotation"):
        lo, mid, hi = (np.array([float(r[k] or "nan") for r in rows]) for k in (f"{angle}_lower", angle, f"{angle}_upper"))
        ok = np.isfinite(lo)
        assert ok.mean() > 0.9 and np.all(lo[ok] <= mid[ok]) and np.all(mid[ok] <= hi[ok])
    diag = json.loads((out / "diagnostics.json").read_text())
    assert diag["ci"] == 0.8 and diag["provenance"]["seed"] == 3
    assert diag["provenance"]["inputs"]["model"]["path"].endswith("model.toml")
    assert (out / "posterior.nc").stat().st_size > 0


@pytest.mark.parametrize(
    "argv, message",
    [
        (["estimate", "{m}", "{t}", "--method", "proposed", "--out", "{o}"], "Expected --calibrations with two or four"),
        (["estimate", "{m}", "{t}", "--method", "lu", "--calibrations", "extnded", "--out", "{o}"], "did you mean 'extended'"),
        (["estimate", "{m}", "{t}", "--method", "kalman", "--out", "{o}"], "invalid choice: 'kalman'"),
        (["estimate", "{m}", "{d}/missing.trc", "--method", "lu", "--out", "{o}"], "no such file"),
        (["sample", "{m}", "{t}", "--ci", "1.2", "--out", "{o}"], "--ci strictly between 0 and 1, got 1.2"),
        (["estimate", "{m}", "{t}", "--method", "lu", "--bogus", "--out", "{o}"], "unrecognized arguments: --bogus"),
        (["estimate", "{m}", "{t}", "--method", "lu", "--out", "/proc/forbidden/out"], "writable output folder"),
    ],
)
def test_bad_input_gives_one_sentence_and_exit_2(subject, tmp_path, capsys, argv, message):
    fill = {"m": str(subject / "model.toml"), "t": str(subject / "flexion_2s.trc"), "o": str(tmp_path / "o"),
            "d": str(subject)}
    assert main([a.format(**fill) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def _listing(folder):
    """Every file below ``folder`` with its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_file_probskin_did_not_write_is_never_replaced(subject, tmp_path, capsys):
    # a user's own angles.csv in --out was silently replaced
    estimate = ["estimate", str(subject / "model.toml"), str(subject / "flexion_2s.trc"), "--method", "lu", "--out"]
    out = tmp_path / "mine"
    out.mkdir()
    (out / "angles.csv").write_text("my own angles\n")
    capsys.readouterr()
    assert main([*estimate, str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"Expected an --out folder in which probskin replaces only files it wrote, got {out / 'angles.csv'}, "
                   "which probskin did not write (or which was changed since); move or rename it, or choose another "
                   "--out folder.\n"), err
    assert _listing(out) == {"angles.csv": b"my own angles\n"}  # nothing written
    # probskin's own results are replaced by a re-run; one edited since is the user's
    out = tmp_path / "fit"
    assert main([*estimate, str(out), "--format", "mot"]) == 0
    assert main([*estimate, str(out), "--format", "mot"]) == 0
    (out / "result.json").write_text("edited\n")
    before = _listing(out)
    assert main([*estimate, str(out)]) == 2
    assert "fit/result.json, which probskin did not write (or which was changed since)" in capsys.readouterr().err
    assert _listing(out) == before
    # an earlier run's angles.mot is removed beside new results without it, but not a user's own
    (out / "result.json").unlink()
    (out / "angles.mot").write_text("my own motion\n")
    assert main([*estimate, str(out)]) == 0
    assert (out / "angles.mot").read_text() == "my own motion\n"


def test_simulate_again_keeps_a_users_file_in_a_subject_folder(tmp_path, capsys):
    # simulate DIR replaced DIR/subject_01 whole: DIR/subject_01/mydata.txt disappeared, exit 0
    out = tmp_path / "sim"
    assert main(["simulate", str(out), "--seed", "4"]) == 0
    assert main(["simulate", str(out), "--seed", "4"]) == 0  # its own files: replaced
    (out / "subject_01" / "mydata.txt").write_text("mine\n")
    before = _listing(out)
    capsys.readouterr()
    assert main(["simulate", str(out), "--seed", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert f"got {out / 'subject_01' / 'mydata.txt'}, which probskin did not write" in err and "\n" not in err
    assert _listing(out) == before


def test_demo_refuses_a_report_it_did_not_write_before_any_work(tmp_path, capsys):
    (tmp_path / "report.html").write_text("<p>my notes</p>\n")
    capsys.readouterr()
    assert main(["demo", "--out", str(tmp_path)]) == 2
    assert f"got {tmp_path / 'report.html'}, which probskin did not write" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]


def test_probskin_alone_lists_the_commands(capsys):
    # 'probskin' alone said only "the following arguments are required: COMMAND"
    assert main([]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("usage: probskin")
    for name in ("info", "estimate", "sample", "simulate", "compare", "report", "demo", "batch"):
        assert f"\n    {name} " in captured.err, name
    assert "\n    fetch-example\n" in captured.err


def test_fetch_example_lists_fetches_names_each_file_and_refuses_an_unknown_name(tmp_path, monkeypatch, capsys):
    import hashlib

    from probskin.datasets import examples

    remote = tmp_path / "remote"
    remote.mkdir()
    (remote / "walk.trc").write_bytes(b"a recording\n")
    toy = examples.Example("toy", "a toy recording", (examples.ExampleFile(
        "walk.trc", (remote / "walk.trc").as_uri(), hashlib.sha256(b"a recording\n").hexdigest(), 12),),
        "nowhere", "CC0-1.0", "nobody")
    monkeypatch.setattr(examples, "EXAMPLES", {**examples.EXAMPLES, "toy": toy})
    monkeypatch.setenv("PROBSKIN_DATA", str(tmp_path / "cache"))
    # no NAME, or --list: the examples with their sizes and licences
    for argv in (["fetch-example"], ["fetch-example", "--list"]):
        assert main(argv) == 0
        out = capsys.readouterr().out
        assert f"puts one in {tmp_path / 'cache'}/NAME" in out
        assert re.search(r"\n  gait2354 +0\.73 MB  CC-BY-3\.0 +OpenSim's Gait2354", out)
        assert re.search(r"\n  walking2 +1\.37 MB  Apache-2\.0 +Treadmill walking", out)
    assert main(["fetch-example", "toy"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"wrote {tmp_path / 'cache' / 'toy' / 'walk.trc'}"
    assert out[1] == "toy: nowhere, licence CC0-1.0; cite nobody"
    assert main(["fetch-example", "toy", "--from", str(remote), "--to", str(tmp_path / "here")]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {tmp_path / 'here' / 'walk.trc'}\n")
    assert main(["fetch-example", "toy", "--to", str(tmp_path / "here")]) == 0
    assert capsys.readouterr().out.startswith(f"kept {tmp_path / 'here' / 'walk.trc'} (already there, SHA-256 checked)")
    # an unknown name: exit 2, one sentence with a did-you-mean, nothing written
    assert main(["fetch-example", "walking", "--to", str(tmp_path / "no")]) == 2
    captured = capsys.readouterr()
    names = ", ".join([*(name for name in examples.EXAMPLES if name != "toy"), "toy"])
    assert captured.out == "" and captured.err == (f"Expected an example name ({names}), got 'walking'; "
                                                   "did you mean 'walking2'?\n")
    assert main(["fetch-example", "toy", "--list"]) == 2
    assert "argument --list: not allowed with argument NAME" in capsys.readouterr().err
    assert not (tmp_path / "no").exists()


def test_every_command_help_ends_with_two_runnable_examples(tmp_path, monkeypatch, capsys):
    import argparse
    import shlex

    from probskin.cli.parser import EXAMPLES
    from probskin.cli.parser import build_parser as _build_parser

    parser = _build_parser()
    (commands,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert set(EXAMPLES) == set(commands.choices)
    for name, sub in commands.choices.items():
        last = sub.format_help().rstrip("\n").splitlines()[-2:]
        assert [line.strip() for line in last] == list(EXAMPLES[name]), name
        for line in EXAMPLES[name]:
            words = shlex.split(line, comments=True)
            assert words[:2] == ["probskin", name]
            assert parser.parse_args(words[1:]).command == name  # valid options and choices
    # and they run: the quick ones here, in a folder where 'probskin simulate subjects' ran
    monkeypatch.chdir(tmp_path)
    for name in ("simulate", "info", "estimate", "init"):
        for line in EXAMPLES[name][:1] if name == "simulate" else EXAMPLES[name]:
            assert main(shlex.split(line)[1:]) == 0, line
    printed = capsys.readouterr().out
    # every file written is named: estimate --format mot said only that it wrote angles.csv
    for name in ("angles.csv", "residuals.csv", "result.json", "angles.mot"):
        assert f"out/proposed/{name}" in printed, name
    assert "wrote subjects/subject_01: model.toml, subject.json" in printed


def test_an_internal_error_exits_1_says_it_is_a_bug_and_keeps_the_traceback(monkeypatch, tmp_path, capsys):
    """A bug (any exception that is not an InputError) is not blamed on the input: exit 1, one line, and
    the traceback in a file that line names."""
    import probskin.cli.modelfile as modelfile

    def broken(*args, **kwargs):
        raise ZeroDivisionError("the sentinel of this test")

    monkeypatch.setattr(modelfile, "load_model", broken, raising=False)
    monkeypatch.setattr("probskin.config.model.load_model", broken)
    code = main(["info", str(tmp_path / "model.toml")])
    err = capsys.readouterr().err.strip()
    assert code == 1
    assert len(err.splitlines()) == 1
    assert "internal error (a bug in probskin, not in your input): ZeroDivisionError: the sentinel of this test" in err
    path = Path(err.split("its traceback is in ")[1].split(". Please report")[0])
    try:
        text = path.read_text(encoding="utf-8")
        assert "Traceback (most recent call last)" in text and "the sentinel of this test" in text
        assert "def broken" not in err  # the traceback is in the file, not on the terminal
    finally:
        path.unlink()


def test_an_input_error_names_the_command_line_flag_of_the_library_parameter(capsys):
    """The library names its parameters; the command line puts its flags in their place."""
    from probskin.cli.main import _first_line
    from probskin.cli.parser import build_parser, flag_names
    from probskin.errors import InputError

    names = flag_names(build_parser())
    assert names["ci"] == "--ci" and names["calibrations"] == "--calibrations" and names["session"] == "--with"
    assert names["connect_timeout"] == "--connect-timeout" and names["noise_mm"] == "--noise-mm"
    err = InputError("Expected ci strictly between 0 and 1, got 1.5; give the credible mass, e.g. 0.9.", parameter="ci")
    assert _first_line(err, names) == "Expected --ci strictly between 0 and 1, got 1.5; give the credible mass, e.g. 0.9."
    assert _first_line(InputError("Expected calibrations of the model, got 'x'.", parameter="calibrations"),
                       names) == "Expected --calibrations of the model, got 'x'."
    # a parameter the command line has no flag for stays as the library names it
    assert _first_line(InputError("Expected rate of at least 1, got 0.", parameter="rate"), names) == \
        "Expected rate of at least 1, got 0."
