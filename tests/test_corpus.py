"""A corpus of bad inputs, each run through the command line: exit code 2 and one plain sentence.

Every case starts from a valid simulated subject (copied into the test's own folder), breaks
one thing, and runs ``probskin`` in-process; a few also run in a real subprocess, to prove
that no traceback reaches the user. Each message must be one line and one sentence, and name
the file, the line or field, and what to do (the case lists the words that say so).
"""

import errno
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from probskin.cli import main
from probskin.errors import InputError
from probskin.readers.trc import read_trc, write_trc
from probskin.readers.trial import MarkerTrial
from probskin.results.layout import LAYOUT
from probskin.simulate import SimOptions, simulate_study

CASES = {}


def case(func):
    """Register ``func(subject) -> (argv, expected substrings)`` under its name."""
    CASES[func.__name__] = func
    return func


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return simulate_study(tmp_path_factory.mktemp("corpus"), 1, 7, SimOptions())[0]


@pytest.fixture
def subject(base, tmp_path):
    folder = tmp_path / "subject"
    shutil.copytree(base, folder)
    return folder


# --------------------------------------------------------------------------- helpers
def _estimate(s: Path, trial="flexion_2s.trc", *extra, method="lu"):
    return ["estimate", str(s / "model.toml"), str(s / trial), "--method", method, *extra, "--out", str(s / "out")]


def _proposed(s: Path, trial, calibrations, *extra):
    return _estimate(s, trial, "--calibrations", calibrations, *extra, method="proposed")


def _edit_model(s: Path, old: str, new: str):
    path = s / "model.toml"
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


def _edit_lines(s: Path, name: str, edit, out: str | None = None) -> str:
    """Write ``out`` (default ``name``) from the lines of ``name`` with ``edit(lines)`` applied."""
    lines = (s / name).read_text().split("\n")
    edit(lines)
    (s / (out or name)).write_text("\n".join(lines))
    return out or name


def _set_field(lines, lineno, column, value):
    fields = lines[lineno - 1].split("\t")
    fields[column - 1] = value
    lines[lineno - 1] = "\t".join(fields)


def _edit_trial(s: Path, name: str, edit, units="mm", scale=1.0):
    """Rewrite a trial from its arrays: ``edit(labels, positions)`` may change both in place."""
    trial = read_trc(s / name)
    labels, positions = list(trial.labels), np.array(trial.positions_m)
    edit(labels, positions)
    write_trc(s / name, MarkerTrial.from_arrays(labels, positions * scale, trial.rate_hz), units=units)


def _rescale_statics(s: Path, scale: float, units: str):
    for path in s.glob("static_*.trc"):
        _edit_trial(s, path.name, lambda labels, positions: None, units=units, scale=scale)


# --------------------------------------------------------------------------- marker files
@case
def trial_missing(s):
    return _estimate(s, "nothere.trc"), ["nothere.trc", "no such file", "check the path"]


@case
def trial_unreadable(s):
    path = s / "locked.trc"
    shutil.copy(s / "flexion_2s.trc", path)
    path.chmod(0)
    if not os.access(path, os.R_OK):
        return _estimate(s, "locked.trc"), ["locked.trc", "Permission denied", "check the file's permissions"]
    # root reads any file whatever its mode: give a folder where the file should be instead
    path.unlink()
    path.mkdir()
    return _estimate(s, "locked.trc"), ["locked.trc", "got a folder", "give the trial's"]


@case
def trial_empty(s):
    (s / "empty.trc").write_text("")
    return _estimate(s, "empty.trc"), ["empty.trc", "empty file", "re-export"]


@case
def trial_truncated(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: lines.__delitem__(slice(46, None)), "cut.trc")
    return _estimate(s, name), ["cut.trc", "Expected 100 data rows", "NumFrames on line 3", "got 40", "truncated"]


@case
def trial_truncated_mid_row(s):
    def cut(lines):
        del lines[41:]
        lines[40] = lines[40][:60]

    name = _edit_lines(s, "flexion_2s.trc", cut, "cut.trc")
    return _estimate(s, name), ["cut.trc", "at line 41", "tab-separated fields", "fix the row"]


@case
def trial_header_only(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: lines.__delitem__(slice(3, None)), "head.trc")
    return _estimate(s, name), ["head.trc", "5 header lines", "got 3", "re-export"]


@case
def trial_non_numeric(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: _set_field(lines, 11, 6, "12,5"))
    return _estimate(s, name), ["flexion_2s.trc", "line 11, column 6", "marker 'RTH2' X", "'12,5'",
                                "leave the field empty for a gap"]


@case
def trial_non_numeric_time(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: _set_field(lines, 9, 2, "0.06s"))
    return _estimate(s, name), ["flexion_2s.trc", "Time at line 9, column 2", "'0.06s'", "fix the value"]


@case
def trial_numframes_disagrees(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: _set_field(lines, 3, 3, "150"))
    return _estimate(s, name), ["flexion_2s.trc", "Expected 150 data rows", "NumFrames on line 3", "got 100"]


@case
def trial_nummarkers_not_a_count(s):
    # a NumMarkers that disagrees with the labels is read from the labels with a note (issue 13)
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: _set_field(lines, 3, 4, "nine"))
    return _estimate(s, name), ["flexion_2s.trc", "NumMarkers on line 3", "an integer", "got 'nine'",
                                "correct the header"]


@case
def trial_duplicate_labels(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: _set_field(lines, 4, 6, "RTH1"))
    return _estimate(s, name), ["flexion_2s.trc", "unique marker labels", "'RTH1' twice", "rename one"]


@case
def trial_unknown_units(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: _set_field(lines, 3, 5, "inch"))
    return _estimate(s, name), ["flexion_2s.trc", "Units field on line 3", "'inch'", "convert the file"]


@case
def trial_zero_rate(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: _set_field(lines, 3, 1, "0"))
    return _estimate(s, name), ["flexion_2s.trc", "DataRate on line 3", "positive number", "correct the header"]


@case
def trial_frames_not_consecutive(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: _set_field(lines, 20, 1, "99"))
    return _estimate(s, name), ["flexion_2s.trc", "frame number 14 at line 20", "consecutive"]


@case
def trial_not_a_trc(s):
    (s / "notes.trc").write_text("subject 1, knee flexion\nrecorded on Monday\n")
    return _estimate(s, "notes.trc"), ["notes.trc", "line 1", "'PathFileType'", "not a TRC file"]


@case
def trial_c3d_that_is_not_a_c3d(s):
    shutil.copy(s / "flexion_2s.trc", s / "flexion_2s.c3d")
    return _estimate(s, "flexion_2s.c3d"), ["flexion_2s.c3d", "ezc3d cannot read", "check that it is a C3D file"]


def _small_c3d(s: Path, name: str) -> bytes:
    """A C3D of the motion trial's markers written by ezc3d, as bytes."""
    import ezc3d

    trial = read_trc(s / "flexion_2s.trc")
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [trial.rate_hz]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(trial.labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    points = np.ones((4, trial.n_markers, trial.n_frames))
    points[:3] = np.transpose(trial.positions_m * 1000.0, (2, 1, 0))
    c3d["data"]["points"] = points
    c3d.write(str(s / name))
    return (s / name).read_bytes()


@case
def trial_c3d_truncated(s):
    data = _small_c3d(s, "whole.c3d")
    (s / "cut.c3d").write_bytes(data[: len(data) // 2])
    return _estimate(s, "cut.c3d"), ["cut.c3d", "Expected 100 frames", "truncated", "copy or export it again"]


@case
def trial_c3d_cut_in_its_parameters(s):
    (s / "cut.c3d").write_bytes(_small_c3d(s, "whole.c3d")[:1000])  # ezc3d said "not standard" (at 700: no return)
    return _estimate(s, "cut.c3d"), ["cut.c3d", "its parameter section", "ends after 1000 bytes", "truncated"]


@case
def trial_label_differs_only_in_case(s):
    _edit_trial(s, "flexion_2s.trc", lambda labels, p: labels.__setitem__(labels.index("RTH2"), "rth2"))
    return _estimate(s), ["'RTH2'", "flexion_2s.trc", "it has 'rth2'", "differs only in letter case"]


@case
def calibration_static_marker_at_origin(s):
    # an exporter's (0, 0, 0) for a marker it never saw: calibrated as a marker at the lab origin before
    _edit_trial(s, "static_extended.trc", lambda labels, p: p[:, labels.index("RTH2")].fill(0.0))
    return _estimate(s), ["'RTH2'", "calibration 'extended'", "only gaps", "(0, 0, 0) throughout", "fill the gap"]


@case
def trial_unknown_extension(s):
    shutil.copy(s / "flexion_2s.trc", s / "flexion_2s.csv")
    return _estimate(s, "flexion_2s.csv"), ["flexion_2s.csv", ".trc or .c3d", "export the trial as TRC or C3D"]


# --------------------------------------------------------------------------- model files
@case
def model_missing(s):
    return ["info", str(s / "nomodel.toml")], ["nomodel.toml", "no such file", "check the path"]


@case
def model_is_a_folder(s):
    (s / "folder.toml").mkdir()
    return ["info", str(s / "folder.toml")], ["folder.toml", "got a folder", "give the model's .toml file"]


@case
def model_toml_syntax_error(s):
    _edit_model(s, 'side = "right"', 'side = "right')
    return _estimate(s), ["model.toml", "valid TOML", "line 1", "fix the file"]


@case
def model_missing_section(s):
    path = s / "model.toml"
    text = path.read_text()
    start = text.index("[segments]")
    path.write_text(text[:start] + text[text.index("[calibrations]"):])
    return _estimate(s), ["model.toml", "Expected segments", "no such key", "add it"]


@case
def model_wrong_type(s):
    _edit_model(s, 'side = "right"', "side = 1")
    return _estimate(s), ["model.toml", "Expected side", "got 1 (int)", "say which leg is modelled"]


@case
def model_wrong_type_of_list(s):
    _edit_model(s, 'thigh = ["RTH1", "RTH2", "RTH3", "RTH4"]', 'thigh = "RTH1"')
    return _estimate(s), ["model.toml", "segments.thigh", "a list of marker labels", "'RTH1' (str)", "write it as"]


@case
def model_unknown_key(s):
    _edit_model(s, "lateral_epicondyle =", "lateral_epicondyl =")
    return _estimate(s), ["model.toml", "landmarks", "unknown key 'lateral_epicondyl'",
                          "did you mean 'lateral_epicondyle'?"]


@case
def model_cluster_of_two(s):
    _edit_model(s, 'thigh = ["RTH1", "RTH2", "RTH3", "RTH4"]', 'thigh = ["RTH1", "RTH2"]')
    return _estimate(s), ["model.toml", "segments.thigh", "3 or more markers", "got 2", "add cluster markers"]


@case
def model_marker_in_two_clusters(s):
    _edit_model(s, '"RTH4"]', '"RTH4", "RFH"]')
    return _estimate(s), ["model.toml", "share no marker", "'RFH' in both", "assign each marker to one segment"]


@case
def model_without_proximal_landmark(s):
    _edit_model(s, 'greater_trochanter = "RGT"\n', "")
    return _estimate(s), ["model.toml", "landmarks.greater_trochanter", "got neither", "give the hip joint centre"]


@case
def model_landmark_absent_from_static(s):
    _edit_trial(s, "static_extended.trc", lambda labels, p: labels.__setitem__(labels.index("RLE"), "RLX"))
    return _estimate(s), ["static_extended.trc", "marker 'RLE'", "no such label", "correct the label"]


@case
def model_static_file_missing(s):
    _edit_model(s, 'extended = "static_extended.trc"', 'extended = "static_nothere.trc"')
    return _estimate(s), ["model.toml", "calibrations.extended", "static_nothere.trc", "no such file",
                          "correct the file name"]


@case
def model_side_disagrees_lateral_epicondyle_medial(s):
    _edit_model(s, 'lateral_epicondyle = "RLE"', 'lateral_epicondyle = "RME"')
    _edit_model(s, 'medial_epicondyle = "RME"', 'medial_epicondyle = "RLE"')
    return _estimate(s), ["static_extended.trc", "calibration 'extended'", "internal rotation within ±90 deg",
                          "lateral and medial labels", "swapped"]


@case
def model_side_disagrees_in_a_flexed_posture(s):
    _edit_model(s, 'side = "right"', 'side = "left"')
    return ["info", str(s / "model.toml")], ["static_flexed.trc", "knee flexion above -20 deg",
                                             "side (left)", "swapped"]


@case
def model_side_disagrees_in_the_motion(s):
    _edit_model(s, 'side = "right"', 'side = "left"')  # the extended posture alone cannot tell
    return _estimate(s), ["flexion_2s.trc", "median knee flexion above -20 deg", "side (left)", "swapped"]


# --------------------------------------------------------------------------- calibration
@case
def calibration_window_outside_trial(s):
    _edit_model(s, 'flexed = "static_flexed.trc"', 'flexed = { file = "static_flexed.trc", frames = [10, 500] }')
    return _proposed(s, "flexion_2s.trc", "extended,flexed"), [
        "calibrations.flexed.frames", "static_flexed.trc", "within 1..50", "[10, 500]", "choose frames inside"]


@case
def calibration_postures_too_close_in_delta(s):
    return _proposed(s, "rotation_2s.trc", "internal,external", "--delta", "flexion"), [
        "'internal' and 'external'", "at least 5 deg of flexion", "calibrate two postures at the extremes"]


@case
def calibration_four_postures_do_not_span(s):
    return _proposed(s, "combined_6s.trc", "extended,extended_internal,extended_external,flexed"), [
        "spanning flexion × internal rotation", "condition number", "choose four corner postures"]


@case
def calibration_three_postures(s):
    return _proposed(s, "combined_6s.trc", "extended,flexed,internal"), [
        "two or four calibrations", "got 3", "--calibrations A,B or A,B,C,D"]


@case
def calibration_same_posture_twice(s):
    return _proposed(s, "flexion_2s.trc", "extended,extended"), ["distinct posture names", "'extended' twice",
                                                                 "name each posture once"]


@case
def calibration_coincident_landmarks(s):
    _edit_model(s, 'medial_epicondyle = "RME"', 'medial_epicondyle = "RLE"')
    return _estimate(s), ["static_extended.trc", "distinct landmarks", "medio-lateral axis",
                          "check the landmark labels"]


@case
def calibration_collinear_landmarks(s):
    def on_the_epicondyle_line(labels, p):
        gt, le, me = (labels.index(k) for k in ("RGT", "RLE", "RME"))
        p[:, gt] = p[:, le] + 5.0 * (p[:, le] - p[:, me])

    _edit_trial(s, "static_extended.trc", on_the_epicondyle_line)
    return _estimate(s), ["static_extended.trc", "span a plane", "collinear", "check the landmark labels"]


@case
def calibration_static_all_gaps(s):
    _edit_trial(s, "static_extended.trc", lambda labels, p: p.fill(np.nan))
    return _estimate(s), ["static_extended.trc", "calibration 'extended'", "only gaps", "fill the gap"]


@case
def calibration_metres_labelled_millimetres(s):
    _rescale_statics(s, 1e-3, "mm")
    return _estimate(s), ["static_extended.trc", "thigh length", "0.2-0.7 m", "units are probably wrong",
                          "metres written as millimetres", "check the file's units"]


@case
def calibration_millimetres_labelled_metres(s):
    _rescale_statics(s, 1e3, "m")
    return _estimate(s), ["static_extended.trc", "thigh length", "millimetres written as metres"]


@case
def calibration_unknown_posture(s):
    return _proposed(s, "flexion_2s.trc", "extended,flexd"), ["model.toml", "got 'flexd'", "did you mean 'flexed'?"]


# --------------------------------------------------------------------------- estimation
@case
def motion_cluster_label_missing(s):
    _edit_trial(s, "flexion_2s.trc", lambda labels, p: labels.__setitem__(labels.index("RTH2"), "XTH2"))
    return _estimate(s), ["flexion_2s.trc", "marker 'RTH2'", "no such label", "XTH2",
                          "correct the label in the model file or in the trial"]


@case
def motion_segment_left_with_two_markers(s):
    def gaps(labels, p):
        p[:, [labels.index("RTH2"), labels.index("RTH3")]] = np.nan

    _edit_trial(s, "flexion_2s.trc", gaps)
    return _estimate(s), ["flexion_2s.trc", "at least 3 thigh cluster markers", "got 2", "RTH2, RTH3",
                          "fill the gaps"]


@case
def motion_metres_labelled_millimetres(s):
    _edit_trial(s, "flexion_2s.trc", lambda labels, p: None, scale=1e-3)
    return _proposed(s, "flexion_2s.trc", "extended,flexed"), [
        "flexion_2s.trc", "thigh cluster", "size calibrated", "units are probably wrong", "check its units"]


# --------------------------------------------------------------------------- command line
@case
def cli_proposed_without_calibrations(s):
    return _estimate(s, method="proposed"), ["--calibrations with two or four postures", "got none", "extended"]


@case
def cli_empty_calibrations(s):
    return _estimate(s, "flexion_2s.trc", "--calibrations", ","), ["--calibrations", "got ','"]


@case
def cli_ci_zero(s):
    return ["sample", str(s / "model.toml"), str(s / "flexion_2s.trc"), "--ci", "0", "--out", str(s / "o")], [
        "--ci strictly between 0 and 1", "got 0.0"]


@case
def cli_ci_above_one(s):
    return ["sample", str(s / "model.toml"), str(s / "flexion_2s.trc"), "--ci", "1.5", "--out", str(s / "o")], [
        "--ci strictly between 0 and 1", "got 1.5"]


@case
def cli_jobs_zero(s):
    return ["sample", str(s / "model.toml"), str(s / "flexion_2s.trc"), "--jobs", "0", "--out", str(s / "o")], [
        "--jobs of at least 1", "got 0"]


@case
def cli_sample_three_postures(s):
    argv = ["sample", str(s / "model.toml"), str(s / "flexion_2s.trc"), "--calibrations", "extended,flexed,internal",
            "--out", str(s / "o")]
    return argv, ["one, two or four calibrations", "got 3", "--calibrations"]


@case
def cli_output_folder_under_a_file(s):
    argv = _estimate(s)
    argv[-1] = str(s / "model.toml" / "out")
    return argv, ["writable output folder", "model.toml/out", "Not a directory"]


@case
def cli_output_folder_in_proc(s):
    argv = _estimate(s)
    argv[-1] = "/proc/probskin-cannot-write-here/out"
    return argv, ["writable output folder", "/proc/probskin-cannot-write-here/out"]


@case
def cli_unknown_method(s):
    return _estimate(s, method="kalman"), ["--method", "invalid choice: 'kalman'"]


@case
def cli_missing_out(s):
    return _estimate(s)[:-2], ["the following arguments are required: --out"]


# --------------------------------------------------------------------------- options, before any work
def _sample(s: Path, *extra, trial="flexion_2s.trc"):
    return ["sample", str(s / "model.toml"), str(s / trial), *extra, "--out", str(s / "out")]


def _compare(s: Path, *candidates, extra=()):
    candidates = candidates or ("rigid=extended", "two=extended,flexed")
    return ["compare", str(s / "model.toml"), str(s / "flexion_2s.trc"),
            *(f"--candidate={c}" for c in candidates), *extra, "--out", str(s / "out")]


@case
def option_tau_inf(s):
    return _sample(s, "--tau", "inf"), ["Expected --tau to be", "finite number above 0", "got inf", "prior width"]


@case
def option_tau_nan(s):
    return _sample(s, "--tau", "nan"), ["Expected --tau to be", "finite number above 0", "got nan"]


@case
def option_tau_negative(s):
    return _sample(s, "--tau", "-0.1"), ["Expected --tau to be", "got -0.1"]


@case
def option_nu_zero(s):
    return _sample(s, "--likelihood", "student_t", "--nu", "0"), ["Expected --nu to be", "finite number above 0", "got 0.0",
                                                                  "degrees of freedom"]


@case
def option_nu_inf(s):
    return _sample(s, "--nu", "inf"), ["Expected --nu to be", "got inf"]


@case
def option_seed_negative(s):
    return _sample(s, "--seed", "-1"), ["Expected --seed to be", "whole number of at least 0", "got -1"]


@case
def option_ci_nan(s):
    return _sample(s, "--ci", "nan"), ["--ci strictly between 0 and 1", "got nan"]


@case
def option_compare_ci_nan(s):
    return _compare(s, extra=("--ci", "nan")), ["--ci strictly between 0 and 1", "got nan"]


@case
def option_compare_tau_inf(s):
    return _compare(s, extra=("--tau", "inf")), ["Expected --tau to be", "got inf"]


@case
def option_compare_seed_negative(s):
    return _compare(s, extra=("--seed", "-5")), ["Expected --seed to be", "got -5"]


@case
def option_compare_jobs_zero(s):
    return _compare(s, extra=("--jobs", "0")), ["--jobs of at least 1", "got 0"]


@case
def option_simulate_no_subjects(s):
    return ["simulate", str(s / "out"), "--subjects", "0"], ["--subjects of at least 1", "got 0"]


@case
def option_simulate_seed_negative(s):
    return ["simulate", str(s / "out"), "--seed", "-1"], ["--seed of at least 0", "got -1"]


@case
def option_simulate_noise_nan(s):
    return ["simulate", str(s / "out"), "--noise-mm", "nan"], ["--noise-mm", "finite number of at least 0", "got nan"]


# --------------------------------------------------------------------------- names
@case
def name_candidate_latex(s):
    return _compare(s, r"$\foo$=extended", "two=extended,flexed"), [
        "--candidate names", "letters, digits", r"'$\\foo$'", "rename the candidate"]


@case
def name_candidate_with_slash(s):
    return _compare(s, "a/b=extended", "two=extended,flexed"), ["--candidate names", "'a/b'", "file name"]


@case
def name_candidate_dot_dot(s):
    return _compare(s, "..=extended", "two=extended,flexed"), ["--candidate names", "'..'"]


@case
def name_candidate_clashes_with_an_output_file(s):
    return _compare(s, "compare.csv=extended", "two=extended,flexed"), ["--candidate names", "'compare.csv'"]


@case
def name_candidate_starts_with_a_dash(s):
    return _compare(s, "-x=extended", "two=extended,flexed"), ["--candidate names", "not starting with '-'", "'-x'"]


@case
def name_candidate_too_long(s):
    return _compare(s, "a" * 300 + "=extended", "two=extended,flexed"), ["--candidate names", "at most 100"]


@case
def name_posture_latex(s):
    _edit_model(s, 'extended = "static_extended.trc"', '"$\\\\theta$" = "static_extended.trc"')
    return _estimate(s, "flexion_2s.trc", "--calibrations", "$\\theta$"), [
        "posture names in", "model.toml", r"'$\\theta$'", "rename the calibration in the model file"]


@case
def name_posture_with_a_space(s):
    _edit_model(s, 'flexed = "static_flexed.trc"', '"knee flexed" = "static_flexed.trc"')
    return _proposed(s, "flexion_2s.trc", "extended,knee flexed"), ["posture names in", "'knee flexed'"]


@case
def name_compare_posture_latex(s):
    _edit_model(s, 'flexed = "static_flexed.trc"', '"$f$" = "static_flexed.trc"')
    return _compare(s, "rigid=extended", "two=extended,$f$"), ["posture names in", "'$f$'"]


# --------------------------------------------------------------------------- output folders
@case
def out_result_json_is_a_folder(s):
    (s / "out" / "result.json").mkdir(parents=True)
    return _estimate(s), ["out/result.json", "a file the results can replace", "got a folder", "remove or rename it"]


@case
def out_posterior_is_a_folder(s):
    (s / "out" / "posterior.nc").mkdir(parents=True)
    return _sample(s), ["out/posterior.nc", "got a folder"]


@case
def out_compare_csv_is_a_folder(s):
    (s / "out" / "compare.csv").mkdir(parents=True)
    return _compare(s), ["out/compare.csv", "got a folder"]


@case
def out_candidate_folder_is_a_file(s):
    (s / "out").mkdir()
    (s / "out" / "two").write_text("not a folder\n")
    return _compare(s), ["out/two", "a folder the results can replace", "got a file"]


@case
def out_holds_a_file_probskin_did_not_write(s):
    # a user's own residuals.csv in --out was silently replaced
    (s / "out").mkdir()
    (s / "out" / "residuals.csv").write_text("my own residuals\n")
    return _estimate(s), ["out/residuals.csv", "which probskin did not write", "move or rename it",
                          "choose another --out folder"]


@case
def out_is_a_file(s):
    (s / "out").write_text("a file\n")
    return _sample(s), ["writable output folder", "out is not a directory", "Not a directory"]


@case
def out_under_a_file_for_sample(s):
    argv = _sample(s)
    argv[-1] = str(s / "model.toml" / "out")
    return argv, ["writable output folder", "model.toml/out", "Not a directory"]


@case
def out_report_is_a_folder(s):
    (s / "out" / "r.html").mkdir(parents=True)
    shutil.copytree(s, s.parent / "est", ignore=shutil.ignore_patterns("out"))
    return ["report", str(s), "--out", str(s / "out" / "r.html")], ["--out to name an .html file", "got a folder"]


@case
def out_report_in_proc(s):
    return ["report", str(s), "--out", "/proc/probskin-cannot-write-here/r.html"], [
        "writable output folder", "/proc/probskin-cannot-write-here"]


# --------------------------------------------------------------------------- cluster geometry
def _on_a_line(labels, p, markers=("RTH1", "RTH2", "RTH3"), off_mm=0.0):
    """Put the third marker on the line through the first two (``off_mm`` beside it)."""
    a, b, c = (labels.index(k) for k in markers)
    p[:, c] = p[:, a] + 1.7 * (p[:, b] - p[:, a])
    if off_mm:
        side = np.cross(p[:, b] - p[:, a], [0.0, 0.0, 1.0])
        p[:, c] += off_mm / 1000.0 * side / np.linalg.norm(side, axis=-1, keepdims=True)


def _three_marker_thigh(s, **kwargs):
    _edit_model(s, 'thigh = ["RTH1", "RTH2", "RTH3", "RTH4"]', 'thigh = ["RTH1", "RTH2", "RTH3"]')
    for path in s.glob("*.trc"):
        _edit_trial(s, path.name, lambda labels, p: _on_a_line(labels, p, **kwargs))


@case
def cluster_collinear_thigh(s):
    _three_marker_thigh(s)
    return _estimate(s), ["static_extended.trc", "thigh cluster markers RTH1, RTH2, RTH3", "span a plane",
                          "nearly on one line", "spread ratio", "move or add a marker off the line"]


@case
def cluster_nearly_collinear_thigh(s):
    _three_marker_thigh(s, off_mm=2.0)  # 2 mm beside a line some 15 cm long
    return _proposed(s, "flexion_2s.trc", "extended,flexed"), ["thigh cluster markers RTH1, RTH2, RTH3",
                                                               "nearly on one line", "below 0.05"]


@case
def cluster_collinear_shank_in_sample(s):
    _edit_model(s, 'shank = ["RFH", "RTT", "RSH1", "RSH2", "RSH3", "RSH4"]', 'shank = ["RSH1", "RSH2", "RSH3"]')
    for path in s.glob("*.trc"):
        _edit_trial(s, path.name, lambda labels, p: _on_a_line(labels, p, ("RSH1", "RSH2", "RSH3")))
    return _sample(s), ["shank cluster markers RSH1, RSH2, RSH3", "nearly on one line"]


# --------------------------------------------------------------------------- files that used to give tracebacks
@case
def calibration_file_is_a_symlink_loop(s):
    os.symlink(s / "loop_b.trc", s / "loop_a.trc")
    os.symlink(s / "loop_a.trc", s / "loop_b.trc")
    _edit_model(s, 'extended = "static_extended.trc"', 'extended = "loop_a.trc"')
    return _estimate(s), ["calibrations.extended", "loop_a.trc", "symbolic link that leads nowhere", "point the link"]


def _estimate_folder(s: Path) -> Path:
    assert main(_estimate(s)) == 0
    folder = s / "out"
    folder.rename(s / "est")
    return s / "est"


def _report(s: Path, folder: Path):
    return ["report", str(folder), "--out", str(s / "out" / "report.html")]


_REFUSED = "report refuses truncated or inconsistent result folders"


@case
def report_result_json_missing_a_key(s):
    folder = _estimate_folder(s)
    meta = json.loads((folder / "result.json").read_text())
    del meta["summary"]["method"]
    (folder / "result.json").write_text(json.dumps(meta))
    return _report(s, folder), ["est", "result.json's summary without 'method'", _REFUSED]


@case
def report_result_json_not_a_table(s):
    folder = _estimate_folder(s)
    (folder / "result.json").write_text("[1, 2]")
    return _report(s, folder), ["est", "result.json holding list", _REFUSED]


@case
def report_angles_cut_mid_row(s):
    folder = _estimate_folder(s)
    text = (folder / "angles.csv").read_text()
    (folder / "angles.csv").write_text(text[: len(text) // 2])
    return _report(s, folder), ["angles.csv cut short", _REFUSED]


@case
def report_angles_missing_rows(s):
    folder = _estimate_folder(s)
    lines = (folder / "angles.csv").read_text().splitlines(keepends=True)
    (folder / "angles.csv").write_text("".join(lines[:41]))
    return _report(s, folder), ["angles.csv with 40 rows", "says 100 frames", _REFUSED]


def _sample_like_folder(s: Path) -> Path:
    """A sample folder from an estimate's angles, consistent except for what a case breaks."""
    folder = _estimate_folder(s)
    sample = s / "samp"
    sample.mkdir()
    shutil.copy(folder / "angles.csv", sample / "angles.csv")
    (sample / "diagnostics.json").write_text(json.dumps(
        {"layout": LAYOUT, "n_frames": 100, "ci": 0.9, "n_failed": 0, "settings": {}, "failed_frames": []}))
    return sample


@case
def report_posterior_truncated(s):
    sample = _sample_folder(s)  # every other file whole, so the posterior is what is refused
    (sample / "posterior.nc").write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(200))
    return _report(s, sample), ["samp", "posterior.nc that cannot be read", _REFUSED]


@case
def report_diagnostics_missing_a_key(s):
    sample = _sample_like_folder(s)
    (sample / "diagnostics.json").write_text(json.dumps({"layout": LAYOUT, "n_frames": 100, "ci": 0.9}))
    return _report(s, sample), ["diagnostics.json without 'n_failed', 'settings'", _REFUSED]


@case
def report_sample_rows_disagree(s):
    sample = _sample_like_folder(s)
    (sample / "diagnostics.json").write_text(json.dumps({"layout": LAYOUT, "n_frames": 120, "ci": 0.9, "n_failed": 0,
                                                         "settings": {}}))
    return _report(s, sample), ["angles.csv with 100 rows", "says 120 frames", _REFUSED]


# --------------------------------------------------------------------------- study files and batch
_STUDY = """\
subjects = ["model.toml"]
trials = ["flexion_2s.trc"]
methods = ["lu", "sample"]

[models]
extended = ["extended"]
"""


def _batch(s: Path, extra: str = "", study: str = _STUDY, *options):
    (s / "study.toml").write_text(study + extra)
    return ["batch", str(s / "study.toml"), "--out", str(s / "out"), "--jobs", "1", *options]


@case
def study_tau_inf(s):
    return _batch(s, "[sampler]\ntau = inf\n"), ["sampler.tau", "study.toml", "a finite number > 0", "got inf"]


@case
def study_ci_nan(s):
    return _batch(s, "[sampler]\nci = nan\n"), ["sampler.ci", "study.toml", "got nan"]


@case
def study_nu_zero(s):
    return _batch(s, "[sampler]\nnu = 0.0\n"), ["sampler.nu", "got 0.0"]


@case
def study_seed_negative(s):
    return _batch(s, "[sampler]\nseed = -1\n"), ["sampler.seed", "non-negative", "got -1"]


@case
def study_one_walker(s):
    return _batch(s, "[sampler]\nn_walkers = 1\n"), ["In [sampler] of", "study.toml", "n_walkers", "at least 4",
                                                     "got 1"]


@case
def study_model_name_latex(s):
    return _batch(s, study=_STUDY.replace("extended = [", '"$x$" = [')), ["[models]", "letters, digits", "'$x$'"]


@case
def study_posture_name_latex(s):
    _edit_model(s, 'extended = "static_extended.trc"', '"$e$" = "static_extended.trc"')
    return _batch(s, study=_STUDY.replace('extended = ["extended"]', 'extended = ["$e$"]')), [
        "posture names of models.extended", "study.toml", "'$e$'", "rename the calibration in"]


@case
def batch_tls_without_certificates(s):
    return _batch(s)[:-2] + ["--scheduler", "tls://127.0.0.1:1"], ["CA certificate", "tls:// scheduler", "got none",
                                                                     "distributed.comm.tls.ca-file"]


@case
def batch_unknown_scheduler_scheme(s):
    return _batch(s)[:-2] + ["--scheduler", "udp://127.0.0.1:1"], ["scheduler address such as tls://HOST:8786",
                                                                     "'udp://127.0.0.1:1'"]


@case
def batch_out_is_a_file(s):
    (s / "out").write_text("a file\n")
    return _batch(s), ["writable output folder", "out is not a directory"]


# --------------------------------------------------------------------------- the checks
_ONE_SENTENCE = re.compile(r"^(Expected|In |probskin)[^\n]*[.?]$")
_SECOND_SENTENCE = re.compile(r"[.?!] +[A-Z]")


def _check_message(err: str, expected):
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    message = lines[0]
    assert _ONE_SENTENCE.match(message), message
    assert not _SECOND_SENTENCE.search(message), f"more than one sentence: {message}"
    for part in expected:
        assert part in message, f"{part!r} not in {message!r}"


def test_the_corpus_is_large_enough():
    assert len(CASES) >= 100


def _listing(path: Path):
    """What is at ``path``: None, a file's bytes, or a folder's entries (recursively)."""
    if not (path.exists() or path.is_symlink()):
        return None
    if not path.is_dir():
        return path.read_bytes()
    return sorted(p.relative_to(path).as_posix() for p in path.rglob("*"))


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_exits_2_with_one_sentence(name, subject, capsys):
    argv, expected = CASES[name](subject)
    out = Path(argv[argv.index("--out") + 1]) if "--out" in argv else None
    before = _listing(out) if out is not None else None
    capsys.readouterr()
    assert main(argv) == 2
    captured = capsys.readouterr()
    _check_message(captured.err, expected)
    assert not (subject / "out" / "angles.csv").exists()
    if out is not None:  # refused before any work: --out is as it was (not even created)
        assert _listing(out) == before


@pytest.mark.parametrize("name", ["trial_non_numeric", "model_toml_syntax_error", "calibration_unknown_posture"])
def test_bad_input_in_a_real_process_has_no_traceback(name, subject):
    argv, expected = CASES[name](subject)
    proc = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-m", "probskin.cli", *argv],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    _check_message(proc.stderr, expected)
    assert proc.stdout == ""


# --------------------------------------------------------------------------- not errors
def test_cluster_marker_that_is_a_gap_throughout_is_left_out_with_a_note(subject, capsys):
    """A marker that fell off (label present, every frame a gap) should not sink the trial: the
    segment still has three or more markers, so it runs without it and says so in result.json.
    A label missing altogether is an error instead (motion_cluster_label_missing): that is a
    naming mistake the user wants to hear about, not a data gap."""
    _edit_trial(subject, "flexion_2s.trc", lambda labels, p: p[:, labels.index("RTH2")].fill(np.nan))
    assert main(_estimate(subject)) == 0
    result = json.loads((subject / "out" / "result.json").read_text())["summary"]
    assert result["n_frames_estimated"] == result["n_frames"] == 100
    assert result["notes"][:1] == [f"thigh marker 'RTH2' has only gaps in {subject / 'flexion_2s.trc'} and was left out"]
    assert capsys.readouterr().err == ""


def test_cluster_marker_at_the_origin_is_a_gap_with_a_note(subject, capsys):
    """Exporters write (0, 0, 0) for a marker they did not see. Read as a position, it made the
    cluster 2.5 times its calibrated size and the trial was refused as a unit error; in some
    frames only, it sank those frames. It is a gap, with a note, in estimate and sample alike."""
    clean = subject / "clean"
    assert main([*_estimate(subject)[:-1], str(clean)]) == 0

    def edit(labels, p):
        p[:, labels.index("RTH2")] = 0.0
        p[10:20, labels.index("RSH1")] = 0.0
    _edit_trial(subject, "flexion_2s.trc", edit)
    assert main(_estimate(subject)) == 0
    notes = json.loads((subject / "out" / "result.json").read_text())["summary"]["notes"]
    where = subject / "flexion_2s.trc"
    assert notes[:3] == [
        f"marker 'RTH2' is at exactly (0, 0, 0) in 100 frame(s) of {where}, which exporters write for a missing "
        "marker, read as gaps",
        f"marker 'RSH1' is at exactly (0, 0, 0) in 10 frame(s) of {where}, which exporters write for a missing "
        "marker, read as gaps",
        f"thigh marker 'RTH2' has only gaps in {where} and was left out",
    ]
    angles = np.genfromtxt(subject / "out" / "angles.csv", delimiter=",", names=True)
    reference = np.genfromtxt(clean / "angles.csv", delimiter=",", names=True)
    np.testing.assert_allclose(angles["flexion"], reference["flexion"], atol=1.0)
    assert capsys.readouterr().err == ""


def test_a_model_file_with_a_byte_order_mark_is_read(subject, capsys):
    """Windows Notepad saves UTF-8 with a byte-order mark; tomllib called it a syntax error at line 1."""
    path = subject / "model.toml"
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes().replace(b"\n", b"\r\n"))
    assert main(["info", str(path)]) == 0
    assert "extended" in capsys.readouterr().out


def test_permission_denied_is_one_sentence_even_as_root(subject, capsys, monkeypatch):
    """chmod 000 does not stop root (trial_unreadable then gives a folder): simulate the error."""
    def denied(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", denied)
    assert main(_estimate(subject)) == 2
    _check_message(capsys.readouterr().err, ["flexion_2s.trc", "readable TRC file", "Permission denied",
                                             "check the file's permissions"])


# --------------------------------------------------------------------------- write failures
def _nothing_left(out: Path) -> None:
    """No result folder, or one with nothing but what was there before: no CSV, no staging folder."""
    if out.exists():
        left = [p.name for p in out.rglob("*")]
        assert not [n for n in left if n.endswith((".csv", ".json", ".tmp")) or n.startswith(".probskin-stage")], left


@pytest.mark.parametrize("code, words", [
    (errno.ENOSPC, ["No space left on device", "free some space"]),
    (errno.EROFS, ["Read-only file system", "read-only"]),
    (errno.EACCES, ["Permission denied", "fix the folder's permissions"]),
    (errno.EDQUOT, ["quota", "free some space"]),
])
def test_a_failed_write_names_the_file_and_leaves_nothing(subject, capsys, monkeypatch, code, words):
    """The second file of the result fails to reach the disk (angles.csv is already written):
    exit 2, one sentence naming that file (not a temporary one), and no result folder."""
    from probskin.storage import writes

    real = writes._fsync

    def fail_on_residuals(path):
        if ".residuals.csv." in path.name:
            raise OSError(code, os.strerror(code), str(path))
        real(path)

    monkeypatch.setattr(writes, "_fsync", fail_on_residuals)
    assert main(_estimate(subject)) == 2
    _check_message(capsys.readouterr().err, ["Expected to write", str(subject / "out" / "residuals.csv"), *words])
    assert not (subject / "out").exists()


def test_a_folder_that_appears_during_the_run_is_refused_before_anything_moves(subject, capsys, monkeypatch):
    import probskin.estimation

    real = probskin.estimation.estimate

    def estimate_then_block(*args, **kwargs):
        result = real(*args, **kwargs)
        (subject / "out" / "result.json").mkdir(parents=True)  # someone else's folder, made meanwhile
        return result

    monkeypatch.setattr(probskin.estimation, "estimate", estimate_then_block)
    assert main(_estimate(subject)) == 2
    _check_message(capsys.readouterr().err, ["out/result.json", "free for the results", "a folder in the way"])
    assert sorted(p.name for p in (subject / "out").iterdir()) == ["result.json"]


@pytest.fixture
def small_disk(tmp_path):
    """A small tmpfs (root only; skipped where mounting is not allowed), unmounted afterwards."""
    mount = tmp_path / "small"
    mount.mkdir()

    def make(options):
        proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(mount)], capture_output=True)
        if proc.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.decode().strip()}")
        return mount

    yield make
    subprocess.run(["umount", str(mount)], capture_output=True)


def test_a_full_disk_gives_one_sentence_and_leaves_nothing(subject, small_disk):
    mount = small_disk("size=8k")
    argv = _estimate(subject)
    argv[-1] = str(mount / "out")
    proc = subprocess.run([sys.executable, "-m", "probskin.cli", *argv], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    _check_message(proc.stderr, ["Expected to write", str(mount / "out"), "No space left on device"])
    assert list(mount.iterdir()) == []


def test_a_read_only_file_system_is_refused_before_any_work(subject, small_disk):
    mount = small_disk("size=1m,ro")
    argv = _sample(subject)
    argv[-1] = str(mount / "out")
    proc = subprocess.run([sys.executable, "-m", "probskin.cli", *argv], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    _check_message(proc.stderr, ["writable output folder", str(mount / "out"), "Read-only file system"])
    assert proc.stdout == ""  # nothing ran


# --------------------------------------------------------------------------- interrupts
def test_ctrl_c_during_sample_exits_130_with_one_sentence_and_nothing_written(subject):
    argv = _sample(subject, "--jobs", "1")
    proc = subprocess.Popen([sys.executable, "-m", "probskin.cli", *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    chunks, started = [], threading.Event()

    def read_stderr():
        # the signal goes as soon as the sampling bar appears (imports, calibration and the
        # MAP fit are done), however fast the machine
        while chunk := proc.stderr.read(1):
            chunks.append(chunk)
            if chunk == ":" and "sampling" in "".join(chunks[-12:]):
                started.set()
        started.set()

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    assert started.wait(timeout=120)
    assert proc.poll() is None, "sample finished before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    reader.join(timeout=10)
    proc.stderr.close()
    stderr = "".join(chunks)
    assert proc.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    last = stderr.strip().splitlines()[-1].split("\r")[-1]
    assert re.fullmatch(r"probskin sample: interrupted; results are written only when complete, so nothing was "
                        r"written to .*/out\.", last), last
    assert not (subject / "out").exists()


# --------------------------------------------------------------------------- not errors: gaps on a line
def test_frames_left_with_collinear_markers_are_not_estimated_and_named(subject, capsys):
    """Three thigh markers on a line and a fourth off it: the cluster calibrates, but the frames
    where the fourth is a gap are refused (status collinear_markers, a note naming the markers),
    not "converged" with an internal rotation anywhere about that line."""
    for path in subject.glob("*.trc"):
        def edit(labels, p, motion=path.name == "flexion_2s.trc"):
            _on_a_line(labels, p)
            if motion:
                p[10:31, labels.index("RTH4")] = np.nan
        _edit_trial(subject, path.name, edit)
    assert main(_proposed(subject, "flexion_2s.trc", "extended,flexed")) == 0
    out = capsys.readouterr().out
    assert "thigh markers RTH1, RTH2, RTH3, the only ones visible in 21 frame(s)" in out and "first 11" in out
    summary = json.loads((subject / "out" / "result.json").read_text())["summary"]
    assert summary["status_counts"]["collinear_markers"] == 21 and summary["n_frames_estimated"] == 79
    angles = np.genfromtxt(subject / "out" / "angles.csv", delimiter=",", names=True)
    assert np.isnan(angles["internal_rotation"][10:31]).all() and np.isfinite(angles["internal_rotation"][31:]).all()


# ---- issue 25: inputs
import crafted  # noqa: E402  (tests/crafted.py: the crafted files, also a script)

_C3D_CRAFTED = {
    # generator: words the one sentence must hold
    "c3d_labels_255x255": ["POINT:LABELS", "dimensions 255 × 255", "65025 bytes", "fit in the parameter section"],
    "c3d_labels_4_dims": ["POINT:LABELS", "255 × 255 × 255 × 255", "4228250625 bytes"],
    "c3d_labels_7_dims": ["POINT:LABELS", "7.01e+16 bytes"],
    "c3d_labels_127_dims": ["at most 7 dimensions for POINT:LABELS", "a dimension count of 127"],
    "c3d_first_frame_after_last": ["first frame (word 4) to be at most its last frame (word 5)",
                                   "first frame 200 after last frame 100", "re-export"],
    "c3d_nan_rate": ["POINT:RATE", "sampling rate between 1 and 100000 Hz", "got nan", "correct the rate"],
    "c3d_negative_rate": ["POINT:RATE", "got -100.0"],
    "c3d_huge_point_count": ["32767 point(s) (POINT:USED)", "fit in the data section", "524272 bytes"],
    "c3d_negative_point_count": ["POINT:USED to be a count of at least 0", "got -1"],
}


def _c3d_case(generator, words):
    def make(s):
        path = getattr(crafted, generator)(s)
        return _estimate(s, path.name), [path.name, *words]
    make.__name__ = f"inputs_{generator}"
    return case(make)


for _generator, _words in _C3D_CRAFTED.items():
    _c3d_case(_generator, _words)


@case
def inputs_model_dotted_key_of_50000_parts(s):
    text = (s / "model.toml").read_text()
    (s / "model.toml").write_text(text + "a" + ".a" * 49999 + " = 1\n")  # 100 kB
    line = text.count("\n") + 1
    return _estimate(s), ["model.toml", "nested at most 32 levels", "a key of 50000 dotted parts", f"line {line})"]


@case
def inputs_model_arrays_nested_100000_deep(s):
    (s / "model.toml").write_text((s / "model.toml").read_text() + "x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    return _estimate(s), ["model.toml", "arrays or tables nested 100000 deep", "right file"]


@case
def inputs_model_tables_nested_100000_deep(s):
    (s / "model.toml").write_text((s / "model.toml").read_text() + "x = " + "{a=" * 100_000 + "1" + "}" * 100_000)
    return _estimate(s), ["model.toml", "arrays or tables nested 100000 deep"]


@case
def inputs_model_of_10_mb(s):
    _edit_model(s, 'side = "right"', 'side = "' + "x" * 10_000_000 + '"')
    return _estimate(s), ["model.toml", "at most 1 MiB", "got 9.5 MiB"]


@case
def inputs_model_long_value_is_cut(s):
    _edit_model(s, 'side = "right"', 'side = "' + "x" * 500_000 + '"')
    return _estimate(s), ["model.toml", "Expected side", "'xxxxxxxx", "… (500002 characters) (str)",
                          "say which leg is modelled"]


@case
def inputs_study_nested_100000_deep(s):
    return _batch(s, "x = " + "[" * 100_000 + "]" * 100_000 + "\n"), ["study.toml", "a study file nested at most 32"]


@case
def inputs_model_is_a_device(s):
    return ["info", "/dev/zero"], ["/dev/zero", "a device or socket", "not a regular file", "copy the model"]


@case
def inputs_model_is_a_symlink_loop(s):
    os.symlink(s / "loop_b.toml", s / "loop_a.toml")
    os.symlink(s / "loop_a.toml", s / "loop_b.toml")
    return ["info", str(s / "loop_a.toml")], ["loop_a.toml", "symbolic link loop", "point the link at the file"]


@case
def inputs_trc_with_nul_bytes(s):
    data = (s / "flexion_2s.trc").read_bytes()
    (s / "nul.trc").write_bytes(data[:200] + b"\0" * 64 + data[264:])
    return _estimate(s, "nul.trc"), ["nul.trc", "holds NUL bytes", "the first at line", "export it again"]


@case
def inputs_trc_count_of_1e300(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: _set_field(lines, 3, 3, "1e300"))
    return _estimate(s, name), ["Expected 1e+300 data rows", "NumFrames on line 3", "got 100"]


@case
def inputs_trc_count_of_301_digits(s):
    name = _edit_lines(s, "flexion_2s.trc", lambda lines: _set_field(lines, 3, 3, "1" + "0" * 300))
    return _estimate(s, name), ["Expected 1e+300 data rows", "NumFrames on line 3"]


def _epicondyles_apart(s: Path, mm: float, name="static_extended.trc"):
    """Move the epicondyle markers of a static along their line, about their midpoint, ``mm`` apart."""
    def edit(labels, p):
        le, me = labels.index("RLE"), labels.index("RME")
        mid, axis = 0.5 * (p[:, le] + p[:, me]), p[:, le] - p[:, me]
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        p[:, le], p[:, me] = mid + axis * mm / 2e3, mid - axis * mm / 2e3
    _edit_trial(s, name, edit)


@case
def inputs_epicondyles_260_mm_apart(s):
    _epicondyles_apart(s, 260.0)
    return ["info", str(s / "model.toml")], ["static_extended.trc", "epicondylar width", "20-250 mm", "got 260 mm",
                                             "epicondyle labels"]


@case
def inputs_epicondyles_250_point_2_mm_apart(s):
    _epicondyles_apart(s, 250.2)  # the number shown never contradicts the limit: not "got 250 mm"
    return ["info", str(s / "model.toml")], ["20-250 mm", "got 250.2 mm"]


@case
def inputs_model_170000_labels_in_1_mib(s):
    """A model file just under 1 MiB with 170,000 distinct cluster labels (the most that fit)."""
    import itertools
    import string

    letters = string.ascii_lowercase + string.digits
    labels = ["".join(p) for p in itertools.product(letters, repeat=3)][:170_000]
    listed = ",".join(f'"{label}"' for label in labels)
    _edit_model(s, 'thigh = ["RTH1", "RTH2", "RTH3", "RTH4"]', f'thigh = ["RTH1","RTH2","RTH3","RTH4",{listed}]')
    return ["info", str(s / "model.toml")], ["static_extended.trc", "marker 'aaa'", "no such label"]


def test_inputs_c3d_crafted_files_in_a_bounded_process(subject, tmp_path):
    """Every crafted C3D through the real CLI with 1 GB of address space: exit 2, one sentence, no signal.
    (ezc3d segfaulted, allocated over 2 GB or never returned on them.)"""
    files = [getattr(crafted, name)(subject) for name in _C3D_CRAFTED]
    script = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); "
              "from probskin.cli import main; from probskin.readers.c3d import read_c3d\n"
              "for path in sys.argv[1:]:\n"
              "    try: read_c3d(path)\n"
              "    except ValueError as err: print(str(err))\n"
              "    else: print('read', path)\n")
    proc = subprocess.run([sys.executable, "-c", script, *map(str, files)], capture_output=True, text=True,
                          timeout=60, env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == len(files) and all(line.startswith("Expected") for line in lines), lines


def test_inputs_pre_check_passes_real_c3d_files():
    """The check refuses none of the conformance files nor walking2 (FP1.C3D's parameters run one
    block past their declared section, as ezc3d reads them)."""
    from _paths import real_path

    from probskin.readers.c3d_check import check_c3d

    files = sorted((Path(__file__).parent / "data" / "conformance" / "c3d").iterdir())
    walking2 = real_path("opensim_walking2/walking2.c3d")
    for path in files + ([walking2] if walking2.exists() else []):
        check_c3d(path)  # raises on a refusal


def test_inputs_crafted_script_writes_every_file(tmp_path):
    proc = subprocess.run([sys.executable, str(Path(__file__).parent / "crafted.py"), str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.splitlines()) == len(crafted.GENERATORS)
    assert {p.name for p in (tmp_path / "out").iterdir()} >= {"labels_255x255.c3d", "nan_rate.c3d"}


def test_inputs_toml_bombs_are_bounded_in_memory_and_time(subject):
    """The 50,000-part dotted key (14.7 GB in tomllib) and arrays 100,000 deep, in a real process
    with 1 GB of address space: refused in one sentence (how long: benchmarks/bench_inputs.py)."""
    bombs = crafted.TOML_BOMBS
    for name, text in bombs.items():
        (subject / name).write_text(text)
    script = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); "
              "from probskin.cli import main; sys.exit(main(['info', sys.argv[1]]))")
    for name in bombs:
        proc = subprocess.run([sys.executable, "-c", script, str(subject / name)], capture_output=True, text=True,
                              timeout=60, env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})
        assert proc.returncode == 2, proc.stderr[-2000:]
        _check_message(proc.stderr, [name, "nested at most 32 levels"])


def test_inputs_200000_labels_are_checked_in_linear_time(subject):
    """200,000 labels (duplicates, shared between segments, virtual inputs) are checked, and their
    problems found at the very end (how long it takes: benchmarks/bench_inputs.py; the quadratic
    checks took over 2 minutes)."""
    from probskin.config.model import parse_model

    data = crafted.many_labels_model()
    labels = data["segments"]["thigh"] + data["segments"]["shank"]
    model = parse_model(data, base_dir=subject, source="model.toml")
    assert len(model.cluster_labels) == 200_000
    data["segments"]["shank"] = labels[100_000:] + [labels[99_999]]  # shared, found at the very end
    with pytest.raises(InputError, match=r"share no marker, got 'M99999' in both"):
        parse_model(data, base_dir=subject, source="model.toml")
    data["segments"]["shank"] = labels[100_000:] + [labels[100_000]]  # a duplicate at the very end
    with pytest.raises(InputError, match=r"distinct markers, got 'M100000' twice"):
        parse_model(data, base_dir=subject, source="model.toml")


def test_inputs_20000_virtual_points_are_added_in_linear_time(subject):
    from probskin.calibration import with_virtual_points
    from probskin.config.model import load_model

    path = subject / "model.toml"
    path.write_text(path.read_text() + crafted.virtual_chain_toml(20_000))
    model = load_model(path)
    trial = read_trc(subject / "static_extended.trc")
    out = with_virtual_points(trial, model)
    assert out.n_markers == trial.n_markers + 20_000
    np.testing.assert_array_equal(out.marker("V19999"), trial.marker("RLE"))


def test_inputs_epicondyles_150_mm_apart_are_read(subject, capsys):
    """150.2 mm (was refused with "40-150 mm … got 150 mm"): real statics measure up to 145 mm."""
    import warnings

    _epicondyles_apart(subject, 150.2)
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        assert main(["info", str(subject / "model.toml")]) == 0
    assert capsys.readouterr().err == ""


def test_inputs_epicondyles_190_mm_apart_warn_in_one_line(subject, capsys):
    import warnings

    _epicondyles_apart(subject, 190.0)
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        assert main(["info", str(subject / "model.toml")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("PlausibilityWarning: The epicondyle markers in calibration 'extended'"), err
    assert "lie 190 mm apart, outside the usual 60-170 mm" in err


_INPUT_CASES = sorted(name for name in CASES if name.startswith("inputs_"))


@pytest.mark.parametrize("name", _INPUT_CASES)
def test_inputs_bad_input_exits_2_with_one_sentence(name, subject, capsys):
    """The cases above, as the corpus test runs its own (registered after its parametrize ran)."""
    test_bad_input_exits_2_with_one_sentence(name, subject, capsys)
# ---- issue 25: report and resume
import resource  # noqa: E402

import crafted  # noqa: E402

_TEMPLATES: dict[str, Path] = {}
#: The cases registered before this section: the parametrised test above was made from them,
#: so this section's cases run through it by a test of their own (at the section's end).
_BEFORE_REPORT_AND_RESUME = frozenset(CASES)


@pytest.fixture(scope="module", autouse=True)
def _template_root(tmp_path_factory):
    """Where the one tiny sample folder of this module is kept (made on first use)."""
    _TEMPLATES["root"] = tmp_path_factory.mktemp("issue25-templates")
    yield
    _TEMPLATES.clear()


def _short_trial(s: Path, n: int = 6) -> str:
    trial = read_trc(s / "flexion_2s.trc")
    write_trc(s / "short.trc", MarkerTrial.from_arrays(list(trial.labels), np.array(trial.positions_m)[:n],
                                                       trial.rate_hz), units="mm")
    return "short.trc"


def _sample_folder(s: Path) -> Path:
    """A real sample folder (posterior.nc and all) of a 6-frame trial, copied to ``s/samp``:
    one ``probskin sample`` of 100 draws per module (about 5 s)."""
    if "sample" not in _TEMPLATES:
        out = _TEMPLATES["root"] / "sample"
        import warnings

        from probskin.inference import SamplingWarning

        trial = _short_trial(s)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)  # 6 frames, 100 draws: too short to converge
            assert main(["sample", str(s / "model.toml"), str(s / trial), "--calibrations", "extended,flexed",
                         "--draws", "100", "--jobs", "1", "--out", str(out)]) == 0
        _TEMPLATES["sample"] = out
    shutil.copytree(_TEMPLATES["sample"], s / "samp")
    return s / "samp"


def _finished_batch(s: Path) -> Path:
    """A finished one-unit batch (lu on a 6-frame trial) in ``s/out``; its unit.json's path."""
    trial = _short_trial(s)
    (s / "study.toml").write_text(_STUDY.replace('"flexion_2s.trc"', f'"{trial}"').replace('"lu", "sample"', '"lu"'))
    assert main(["batch", str(s / "study.toml"), "--out", str(s / "out"), "--jobs", "1"]) == 0
    (unit,) = (s / "out" / "units").glob("*/*/*/unit.json")
    return unit


def _resume(s: Path):
    return ["batch", str(s / "study.toml"), "--out", str(s / "out"), "--jobs", "1"]


def _compare_like_folder(s: Path, candidate: str) -> Path:
    """A compare folder whose compare.json names ``candidate`` (other files consistent)."""
    folder = s / "cmp"
    folder.mkdir()
    row = {"candidate": candidate, "elpd": -10.0, "se": 1.0, "elpd_diff": 0.0, "dse": 0.0, "p_loo": 2.0,
           "warning": ""}
    (folder / "compare.json").write_text(json.dumps({"layout": LAYOUT, "table": [row], "n_observations": 60}))
    (folder / "compare.csv").write_text("candidate,elpd\nx,-10\n")
    (folder / "compare_angles.csv").write_text("frame,time\n1,0.0\n")
    return folder


@case
def report_result_json_nested_100000_deep(s):
    folder = _estimate_folder(s)
    (folder / "result.json").write_text(crafted.nested_json(100_000))
    return _report(s, folder), ["result.json", "nested at most 32 levels deep", "got 100000 levels", "write it again"]


@case
def report_diagnostics_json_too_large(s):
    sample = _sample_like_folder(s)
    shutil.copyfile(crafted.json_sparse_100_mb(s), sample / "diagnostics.json")
    return _report(s, sample), ["diagnostics.json", "of at most 64 MB", "got 100 MB"]


@case
def report_n_frames_1e999(s):
    sample = _sample_like_folder(s)
    crafted.edit_json(sample / "diagnostics.json", lambda r: r.update(n_frames=1e999))
    return _report(s, sample), ["samp", "diagnostics.json with n_frames = inf", "a whole number from 0 to 10000000",
                                _REFUSED]


@case
def report_n_frames_of_5000_digits(s):
    sample = _sample_like_folder(s)
    path = sample / "diagnostics.json"
    path.write_text(path.read_text().replace('"n_frames": 100', '"n_frames": 1' + "0" * 5000))
    return _report(s, sample), ["diagnostics.json with n_frames = inf", _REFUSED]


@case
def report_ci_abc(s):
    sample = _sample_like_folder(s)
    crafted.edit_json(sample / "diagnostics.json", lambda r: r.update(ci="abc"))
    return _report(s, sample), ["diagnostics.json with ci = 'abc'", "strictly between 0 and 1", _REFUSED]


@case
def report_calibrations_an_int(s):
    folder = _estimate_folder(s)
    crafted.edit_json(folder / "result.json", lambda r: r["summary"].update(calibrations=3))
    return _report(s, folder), ["result.json with summary.calibrations = 3", "a list of at least 1", _REFUSED]


@case
def report_angles_with_text_where_numbers_go(s):
    folder = _estimate_folder(s)
    text = (folder / "angles.csv").read_text().splitlines(keepends=True)
    fields = text[5].split(",")
    fields[2] = "abc"
    text[5] = ",".join(fields)
    (folder / "angles.csv").write_text("".join(text))
    return _report(s, folder), ["angles.csv with 'abc' in its column flexion", _REFUSED]


@case
def report_study_json_units_a_number(s):
    folder = s / "study_out"
    folder.mkdir()
    (folder / "study.json").write_text(json.dumps({"layout": LAYOUT, "units": 5, "n_units": 1}))
    (folder / "summary.csv").write_text("unit,status\n")
    (folder / "curves.csv").write_text("curve,trial\n")
    return _report(s, folder), ["study_out", "study.json with units = 5", "a list of at most", _REFUSED]


@case
def report_truth_json_a_list(s):
    folder = s / "truth"
    folder.mkdir()
    (folder / "truth.json").write_text("[1, 2]")
    (folder / "truth_errors.csv").write_text("method,n_frames\nlu,100\n")
    return _report(s, folder), ["truth.json holding list instead of a table", _REFUSED]


@case
def report_posterior_renamed_dimension(s):
    sample = _sample_folder(s)
    crafted.posterior_renamed_dimension(s, sample / "posterior.nc", name="renamed.nc").replace(
        sample / "posterior.nc")
    return _report(s, sample), ["posterior/flexion has the dimensions chain, draw, frames, band instead of chain, draw, frame, band",
                                _REFUSED]


@case
def report_posterior_angles_as_strings(s):
    sample = _sample_folder(s)
    crafted.posterior_angles_as_text(s, sample / "posterior.nc", name="strings.nc").replace(sample / "posterior.nc")
    return _report(s, sample), ["posterior/flexion holds object values, not numbers", _REFUSED]


@case
def report_posterior_declaring_2e9_values(s):
    sample = _sample_folder(s)
    crafted.posterior_declaring_2e9_values(s, sample / "posterior.nc", name="big.nc").replace(sample / "posterior.nc")
    return _report(s, sample), ["posterior.nc that declares 14.9 GiB of data in a file of",
                                "constant_data/big: 2000000000 values", "more than any compression holds", _REFUSED]


@case
def report_compare_candidate_an_absolute_path(s):
    sample = _sample_folder(s)
    folder = _compare_like_folder(s, str(sample))
    return _report(s, folder), ["cmp", f"naming the candidate '{sample}'", "not a plain folder name inside the compare "
                                "folder", _REFUSED]


@case
def report_compare_candidate_climbing_out(s):
    _sample_folder(s)
    folder = _compare_like_folder(s, "../samp")
    return _report(s, folder), ["naming the candidate '../samp'", "not a plain folder name", _REFUSED]


@case
def report_compare_candidate_a_link_outside(s):
    sample = _sample_folder(s)
    folder = _compare_like_folder(s, "two")
    (folder / "two").symlink_to(sample)
    return _report(s, folder), [f"a candidate folder {folder / 'two'} that leads outside the compare folder", _REFUSED]


@case
def resume_unit_json_rows_a_string(s):
    unit = _finished_batch(s)
    crafted.edit_json(unit, lambda r: r.update(rows="abc"))
    return _resume(s), [str(unit), "unit.json with rows = 'abc'", "a list of at most", "delete the unit's folder",
                        "to run the unit again"]


@case
def resume_unit_json_nested_100000_deep(s):
    unit = _finished_batch(s)
    unit.write_text(crafted.nested_json(100_000))
    return _resume(s), [str(unit), "nested at most 32 levels deep", "got 100000 levels", "delete the unit's folder"]


@case
def resume_unit_json_seed_a_float(s):
    unit = _finished_batch(s)
    crafted.edit_json(unit, lambda r: r.update(seed=0.5))
    return _resume(s), ["unit.json with seed = 0.5", "a whole number"]


def _sample_argv(s: Path, *extra):
    return ["sample", str(s / "model.toml"), str(s / "flexion_2s.trc"), "--calibrations", "extended,flexed", *extra,
            "--out", str(s / "out")]


@case
def sample_draws_beyond_memory(s):
    return _sample_argv(s, "--draws", "1e7", "--jobs", "1"), [
        "Expected --draws that fit in memory, got 10000000, which needs about", "GiB where this machine has",
        "GiB available", "lower --draws to at most"]


@case
def sample_draws_1e300(s):
    return _sample_argv(s, "--draws", "1e300"), ["--draws", "got 1e+300", "needs about", "e+29"]


@case
def sample_draws_not_a_number(s):
    return _sample_argv(s, "--draws", "x" * 500), ["argument --draws: expected a whole number, got 'xxx", "…'"]


@case
def sample_draws_a_fraction(s):
    return _sample_argv(s, "--draws", "1.5"), ["argument --draws: expected a whole number, got '1.5'"]


@case
def sample_seed_of_301_digits(s):
    return _sample_argv(s, "--seed", "1" + "0" * 300), ["Expected --seed to be", "of at most 9.22e+18", "got 1e+300"]


@case
def compare_draws_beyond_memory(s):
    return ["compare", str(s / "model.toml"), str(s / "flexion_2s.trc"), "--candidate", "one=extended",
            "--candidate", "two=extended,flexed", "--draws", "3e6", "--jobs", "1", "--out", str(s / "out")], [
        "Expected --draws that fit in memory, got 3000000", "lower --draws to at most"]


@case
def simulate_subjects_1e300(s):
    return ["simulate", str(s / "out"), "--subjects", "1e300"], ["--subjects of at most 10000", "got 1e+300",
                                                                                "fewer subjects"]


@pytest.mark.parametrize("name", sorted(set(CASES) - _BEFORE_REPORT_AND_RESUME))
def test_report_and_resume_bad_input_exits_2_with_one_sentence(name, subject, capsys):
    test_bad_input_exits_2_with_one_sentence(name, subject, capsys)


def test_the_memory_estimate_refuses_what_would_not_fit_and_its_advice_fits():
    """The estimate grows with the draws, the frames of a block and the blocks sampled at once,
    and the largest --draws the message offers passes the same check."""
    import re as _re

    from probskin.inference.settings import SamplerSettings, check_memory, sampling_memory

    small, big = SamplerSettings(draws=500), SamplerSettings(draws=50_000)
    assert sampling_memory(big, 2, 100) > 50 * sampling_memory(small, 2, 100) / 10
    assert sampling_memory(SamplerSettings(draws=5000, jobs=2), 2, 100) > sampling_memory(SamplerSettings(draws=5000),
                                                                                        2, 100)
    # the measurement it is built on: 1.65 GB at 5,000 draws on one 50-frame block
    assert 1.3e9 < sampling_memory(SamplerSettings(draws=5000), 2, 50) < 2.5e9
    with pytest.raises(InputError, match=r"at most (\d+)") as err:
        check_memory(SamplerSettings(draws=10**7, jobs=2), 2, 100, available=8 << 30)
    most = int(_re.search(r"at most (\d+)", str(err.value)).group(1))
    check_memory(SamplerSettings(draws=most, jobs=2), 2, 100, available=8 << 30)  # fits


def _peak_of_a_report(folder: Path, out: Path) -> tuple[subprocess.CompletedProcess, int]:
    code = ("import resource, sys\nfrom probskin.cli import main\nrc = main(sys.argv[1:])\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, flush=True)\nsys.exit(rc)\n")
    proc = subprocess.run([sys.executable, "-c", code, "report", str(folder), "--out", str(out)], capture_output=True,
                          text=True, timeout=120)
    return proc, int(proc.stdout.strip().splitlines()[-1]) * 1024


def test_a_posterior_declaring_2e9_values_is_refused_in_a_real_process_within_1_gb(subject):
    """It allocated 14.9 GiB; now only the file's structure is read, and the peak stays that of
    the libraries (about 0.2 GB)."""
    sample = _sample_folder(subject)
    crafted.posterior_declaring_2e9_values(subject, sample / "posterior.nc", name="big.nc").replace(
        sample / "posterior.nc")
    proc, peak = _peak_of_a_report(sample, subject / "out" / "report.html")
    assert proc.returncode == 2, proc.stderr
    _check_message(proc.stderr, ["declares 14.9 GiB"])
    assert peak < 1 << 30, f"peak {peak / 2**30:.2f} GiB"
    print(f"peak of the refused report: {peak / 2**20:.0f} MiB")
    assert not (subject / "out").exists()


def test_a_json_nested_100000_deep_is_refused_before_parsing_and_fast(subject, capsys):
    folder = _estimate_folder(subject)
    (folder / "result.json").write_text(crafted.nested_json(1_000_000))  # 2 MB
    assert main(_report(subject, folder)) == 2
    _check_message(capsys.readouterr().err, ["got 1000000 levels"])


def test_load_posterior_refuses_a_crafted_posterior_in_one_sentence(subject):
    from probskin.inference.result import load_posterior

    sample = _sample_folder(subject)
    crafted.edit_json(sample / "diagnostics.json", lambda r: r.update(n_frames=1e999))
    with pytest.raises(InputError, match=r"^Expected a complete sample folder at .*samp, got diagnostics\.json with "
                                         r"n_frames = inf \(expected a whole number from 0 to 10000000\); sample the "
                                         r"trial again\.$"):
        load_posterior(sample)
    crafted.edit_json(sample / "diagnostics.json", lambda r: r.update(n_frames=6))
    crafted.posterior_renamed_dimension(subject, sample / "posterior.nc", name="r.nc").replace(sample / "posterior.nc")
    with pytest.raises(InputError, match=r"posterior/flexion has the dimensions chain, draw, frames"):
        load_posterior(sample)


# ---- issue 25: writes, signals and network
# Nothing a user owns is deleted or overwritten, every --out passes one gate
# (probskin.storage.atomic.prepare_out), a full disk is one sentence with nothing left, SIGTERM is
# Ctrl-C with exit 143, a scheduler that never answers (or answers garbage) is one sentence in
# bounded time, and study globs stay inside their folders. Crafted files: tests/crafted.py.
import socket  # noqa: E402
import time  # noqa: E402

import crafted  # noqa: E402

WRITES_CASES = {}


def writes_case(func):
    """A case of this section, also counted in :data:`CASES`."""
    WRITES_CASES[func.__name__] = CASES[func.__name__] = func
    return func


def _state(path: Path):
    """What is at ``path``, a symbolic link (dangling or looping) included: as :func:`_listing`."""
    if path.is_symlink() and not path.exists():
        return ("link", os.readlink(path))
    return _listing(path)


def _out_link(s: Path, kind: str, name: str) -> Path:
    return crafted.dangling_link(s, name) if kind == "dangling" else crafted.looping_link(s, name)


def _link_words(link: Path, kind: str, option: str = "--out", what: str = "folder") -> list[str]:
    it = "a symbolic link to no-such-folder/out, which does not exist" if kind == "dangling" else \
        "a symbolic link that loops"
    return [f"Expected {option} to be a {what} or the name of a new one", f"got {link}, {it}", "remove",
            f"choose another {option} {what}"]


def _with_out(argv: list[str], out: Path, option: str = "--out") -> list[str]:
    argv = list(argv)
    if option in argv:
        argv[argv.index(option) + 1] = str(out)
    else:
        argv += [option, str(out)]
    return argv


#: Every command that writes, as argv builders whose output goes to ``out``.
_WRITERS = {
    "estimate": lambda s, out: _with_out(_estimate(s), out),
    "sample": lambda s, out: _with_out(_sample(s), out),
    "compare": lambda s, out: _with_out(_compare(s), out),
    "simulate": lambda s, out: ["simulate", str(out)],
    "demo": lambda s, out: ["demo", "--out", str(out)],
    "batch": lambda s, out: _with_out(_batch(s), out),
    "fetch-example": lambda s, out: ["fetch-example", "gait2354", "--to", str(out)],
    "report": lambda s, out: ["report", str(s), "--out", str(out)],
}

for _command in _WRITERS:
    for _kind in ("dangling", "looping"):
        def _link_case(s, command=_command, kind=_kind):
            out = _out_link(s, kind, f"{kind}_out" + (".html" if command == "report" else ""))  # report: a file
            option = "--to" if command == "fetch-example" else "--out"
            return _WRITERS[command](s, out), _link_words(out, kind, option, "file" if command == "report" else "folder")
        _link_case.__name__ = f"out_{_kind}_link_{_command.replace('-', '_')}"
        writes_case(_link_case)


@writes_case
def out_below_a_dangling_link(s):
    out = crafted.dangling_link(s) / "results"
    return _with_out(_estimate(s), out), _link_words(s / "dangling_out", "dangling")


@writes_case
def report_over_a_users_page(s):
    (s / "notes.html").write_text("<html><body>my notes</body></html>\n")
    return ["report", str(s), "--out", str(s / "notes.html")], [
        "Expected --out to name a new file or one probskin wrote", f"got {s / 'notes.html'}",
        "which probskin did not write", "move or rename it"]


@writes_case
def fetch_example_over_a_users_file(s):
    to = s / "data"
    to.mkdir()
    (to / "subject01_static.trc").write_text("my own recording\n")
    return ["fetch-example", "gait2354", "--to", str(to)], [
        "--to folder in which probskin replaces only files it wrote", str(to / "subject01_static.trc")]


@writes_case
def demo_over_a_file_added_after_it_ran(s):
    """A demo folder whose files were sealed when it finished (as ``demo`` does), then a file added."""
    from probskin.cli.demo import DEMO_FOLDERS
    from probskin.storage.manifest import seal_files

    out = s / "demo"
    (out / "subject" / "subject_01").mkdir(parents=True)
    (out / "subject" / "subject_01" / "model.toml").write_text("# probskin's\n")
    seal_files(out, [*DEMO_FOLDERS, "report.html"])
    (out / "subject" / "subject_01" / "mine.txt").write_text("mine\n")
    return ["demo", "--out", str(out)], ["replaces only files it wrote", str(out / "subject/subject_01/mine.txt")]


@writes_case
def study_glob_absolute(s):
    return ["batch", str(crafted.study_glob_absolute(s)), "--out", str(s / "out")], [
        "subjects[1]", "study_glob_absolute.toml", "'/**/model.toml'", "is absolute", "--allow-outside"]


@writes_case
def study_glob_parent(s):
    return ["batch", str(crafted.study_glob_parent(s)), "--out", str(s / "out")], [
        "subjects[1]", "'../*/model.toml'", "climbs with ..", "inside the study file's folder", "--allow-outside"]


@writes_case
def study_glob_home(s):
    return ["batch", str(crafted.study_glob_home(s)), "--out", str(s / "out")], [
        "subjects[1]", "'~/**/model.toml'", "starts with ~", "--allow-outside"]


@writes_case
def study_trial_glob_parent(s):
    return ["batch", str(crafted.study_trial_glob_parent(s)), "--out", str(s / "out")], [
        "trials[1]", "'../**/*.trc'", "inside each subject's folder", "--allow-outside"]


@writes_case
def batch_connect_timeout_zero(s):
    return _batch(s)[:-2] + ["--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "0"], [
        "--connect-timeout", "positive number of seconds", "got 0.0"]


@pytest.mark.parametrize("name", sorted(WRITES_CASES))
def test_issue25_writes_bad_input_exits_2_with_one_sentence(name, subject, capsys):
    """As test_bad_input_exits_2_with_one_sentence, for this section's cases: refused before any
    work, and whatever was at --out (or --to) is as it was, a user's file included."""
    argv, expected = WRITES_CASES[name](subject)
    option = "--to" if "--to" in argv else "--out"
    out = Path(argv[argv.index(option) + 1]) if option in argv else None
    before = _state(out) if out is not None else None
    capsys.readouterr()
    assert main(argv) == 2
    captured = capsys.readouterr()
    _check_message(captured.err, expected)
    assert captured.out == ""  # nothing ran
    if out is not None:
        assert _state(out) == before
    assert not (subject / "no-such-folder").exists()  # a dangling link's target is never created


def test_simulate_keeps_a_users_file_in_a_subject_folder(tmp_path, capsys):
    """The issue's case: simulate DIR, a file of the user's in DIR/subject_01, simulate DIR again."""
    out = tmp_path / "sim"
    assert main(["simulate", str(out)]) == 0
    (out / "subject_01" / "mydata.txt").write_text("mine\n")
    listing = _listing(out)
    capsys.readouterr()
    assert main(["simulate", str(out)]) == 2
    _check_message(capsys.readouterr().err, [str(out / "subject_01" / "mydata.txt"), "which probskin did not write"])
    assert (out / "subject_01" / "mydata.txt").read_text() == "mine\n"
    assert _listing(out) == listing  # nothing else moved either


def test_report_replaces_its_own_report_only(subject, capsys):
    folder = _estimate_folder(subject)
    page = subject / "report.html"
    assert main(["report", str(folder), "--out", str(page)]) == 0
    first = page.read_bytes()
    page.write_bytes(first.replace(b"</body>", b"<!-- probskin's, edited --></body>"))
    assert main(["report", str(folder), "--out", str(page)]) == 0  # still probskin's report: replaced
    assert b"edited" not in page.read_bytes() and page.read_bytes().startswith(b"<!DOCTYPE html>")


def test_a_study_glob_outside_runs_with_allow_outside(subject, capsys):
    """The same glob that is refused without the flag plans and runs with it."""
    studies = subject / "studies"
    studies.mkdir()
    study = studies / "study.toml"
    study.write_text(f'subjects = ["../model*.toml"]\n{crafted.STUDY_BODY}')
    argv = ["batch", str(study), "--out", str(subject / "out"), "--jobs", "1"]
    assert main(argv) == 2
    assert "--allow-outside" in capsys.readouterr().err
    assert main([*argv, "--allow-outside"]) == 0
    assert json.loads((subject / "out" / "study.json").read_text())["n_units"] == 1


# ---- full disk
def test_a_full_disk_during_compare_is_one_sentence_and_leaves_nothing(subject, small_disk):
    """posterior.nc of a candidate does not fit (HDF5 segfaulted there, exit 139): exit 2, one
    sentence naming it, no staging folder; a real process, so that a crash would show."""
    crafted.short_trial(subject)  # 10 frames: each candidate's posterior.nc is about 140 kB
    mount = small_disk("size=100k")
    argv = _with_out(_compare(subject, "one=extended", "other=flexed", extra=("--jobs", "1", "--no-refit")),
                     mount / "out")
    proc = subprocess.run([sys.executable, "-m", "probskin.cli", *argv], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 2, proc.stderr[-3000:]
    last = proc.stderr.strip().splitlines()[-1].split("\r")[-1]
    _check_message(last, ["Expected to write", str(mount / "out"), "posterior.nc", "No space left on device",
                          "MB needed", "free some space"])
    assert "Traceback" not in proc.stderr and "h5py" not in proc.stderr
    assert list(mount.iterdir()) == []


def test_no_space_for_a_batch_units_posterior_fails_the_unit_and_the_summary_is_written(subject, capsys,
                                                                                         monkeypatch):
    """ENOSPC simulated (a disk reported nearly full), where no tmpfs can be mounted too: the
    sample unit fails with a sentence naming its own folder's posterior.nc, and the summary
    and the failure record are still written."""
    import shutil as _shutil
    from collections import namedtuple

    real = _shutil.disk_usage
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(_shutil, "disk_usage",
                        lambda path: usage(10**9, 10**9 - 300_000, 300_000) if "units" in str(path) else real(path))
    crafted.short_trial(subject)
    study = _STUDY.replace('methods = ["lu", "sample"]', 'methods = ["sample"]')
    out = subject / "out"
    argv = _batch(subject, "", study)
    assert main(argv) == 1  # a failed unit: the study went on, as for any failure
    err = capsys.readouterr().err
    line = [x for x in err.splitlines() if "failed" in x][-1].split("\r")[-1]
    assert "No space left on device" in line and "MB needed" in line
    assert re.search(r"out/units/subject/flexion_2s/sample-extended/posterior\.nc", line), line
    assert ".tmp-" not in line  # the unit's folder, not its temporary one
    summary = json.loads((out / "study.json").read_text())
    assert summary["n_failed"] == 1 and (out / "summary.csv").is_file()
    assert [p.name for p in (out / "failed").rglob("*.json")] == ["sample-extended.json"]
    assert not [p for p in (out / "units").rglob(".*") if p.is_dir()]  # no temporary unit folder


def test_free_space_is_checked_before_hdf5_writes_a_byte(tmp_path, monkeypatch):
    """check_free_space and write_bytes, simulated: nothing is created."""
    import shutil as _shutil
    from collections import namedtuple

    from probskin.storage.atomic import WriteError, write_bytes

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(_shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 1000, 1000))
    with pytest.raises(WriteError, match=r"Expected to write .*p\.nc, got an error: No space left on device "
                                         r"\(0\.0 MB needed, 0\.0 MB free\)|needed"):
        write_bytes(tmp_path / "p.nc", b"x" * 5000)
    assert list(tmp_path.iterdir()) == []


# ---- SIGTERM
def test_sigterm_during_sample_exits_143_and_removes_the_staging_folder(subject):
    """A real process: SIGTERM once posterior.nc.partial is in the staging folder: exit 143,
    one sentence, no traceback, and no --out (no staging folder, no partial file)."""
    out = subject / "out"
    argv = _sample(subject, "--jobs", "2")  # default draws: a block ends in about a second
    proc = subprocess.Popen([sys.executable, "-m", "probskin.cli", *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    try:
        deadline = time.monotonic() + 90
        while not list(out.glob(".probskin-stage-*/posterior.nc.partial")):
            assert proc.poll() is None, proc.stderr.read()[-2000:]
            assert time.monotonic() < deadline, "sample never created its partial posterior"
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 143, stderr[-2000:]
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    last = stderr.strip().splitlines()[-1].split("\r")[-1]
    assert re.fullmatch(r"probskin sample: terminated \(SIGTERM\); results are written only when complete, so nothing "
                        r"was written to .*/out\.", last), last
    assert not out.exists()


# ---- network
class _FakeScheduler:
    """A local TCP server that accepts every connection and sends ``reply`` (None: nothing, ever)."""

    def __init__(self, reply: bytes | None):
        self.reply, self.connections = reply, []
        self.server = socket.create_server(("127.0.0.1", 0))
        self.address = f"tcp://127.0.0.1:{self.server.getsockname()[1]}"
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.server.accept()
            except OSError:
                return
            self.connections.append(conn)
            if self.reply:
                try:
                    conn.sendall(self.reply)
                except OSError:
                    pass

    def close(self):
        self.server.close()
        for conn in self.connections:
            conn.close()


@pytest.fixture
def fake_scheduler():
    servers = []

    def make(name):
        servers.append(_FakeScheduler(crafted.SCHEDULER_REPLIES[name]))
        return servers[-1]

    yield make
    for server in servers:
        server.close()


def test_a_scheduler_that_never_answers_is_named_within_the_timeout(subject, fake_scheduler):
    """A real process against a server that accepts and says nothing (batch hung > 6 min)."""
    server = fake_scheduler("silent")
    argv = _batch(subject)[:-2] + ["--scheduler", server.address, "--connect-timeout", "1.5"]
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "probskin.cli", *argv], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    seconds = time.monotonic() - start
    assert proc.returncode == 2, proc.stderr[-2000:]
    _check_message(proc.stderr, [f"Expected a Dask scheduler at {server.address}", "got no answer within 1.5 s",
                                 "check the address"])
    assert server.connections, "batch never connected"
    assert seconds < 30, f"{seconds:.1f} s"
    assert not (subject / "out").exists()


@pytest.mark.parametrize("name", ["short_frames", "huge_frames", "http"])
def test_a_scheduler_that_answers_garbage_is_one_sentence(subject, fake_scheduler, capsys, name):
    """A bogus frame header (struct.error), an absurd frame size, a web server's reply."""
    server = fake_scheduler(name)
    argv = _batch(subject)[:-2] + ["--scheduler", server.address, "--connect-timeout", "5"]
    result = []
    run = threading.Thread(target=lambda: result.append(main(argv)), daemon=True)  # a hang fails, not blocks
    run.start()
    run.join(timeout=30)
    assert result == [2], "batch hung on the scheduler's reply" if not result else result
    _check_message(capsys.readouterr().err, [f"Expected a Dask scheduler at {server.address}",
                                             "got a reply that is not Dask's protocol", "Dask scheduler's",
                                             *(["(struct.error: "] if name == "short_frames" else [])])
    assert not (subject / "out").exists()


def test_a_crafted_manifest_in_out_is_ignored_so_nothing_is_replaced(subject, capsys):
    # a manifest nested 100,000 deep (Python's json recurses once per level) is unreadable: the
    # files beside it are then not probskin's, and a run that would replace one is refused
    out = subject / "out"
    out.mkdir()
    (out / ".probskin-manifest.json").write_text('{"files": ' + "[" * 100_000 + "]" * 100_000 + "}")
    (out / "angles.csv").write_text("mine\n")
    assert main(_estimate(subject)) == 2
    err = capsys.readouterr().err
    assert "angles.csv" in err and "did not write" in err and err.count("\n") == 1
    assert (out / "angles.csv").read_text() == "mine\n"


def test_a_sigterm_whose_exception_python_lost_still_stops_the_commit(tmp_path):
    # a signal handler's exception raised inside a weakref callback or __del__ is printed and
    # lost (seen once in test_sigterm_during_sample_...: the sample then ran to the end, exit 0);
    # the results are then not moved into place, and Terminated is raised again
    from probskin.interrupts import Terminated, raise_terminated, terminate_as_interrupt
    from probskin.storage.atomic import atomic_folder

    out = tmp_path / "out"
    with terminate_as_interrupt(force=True):
        with pytest.raises(Terminated):
            with atomic_folder(out) as stage:
                (stage / "angles.csv").write_text("x\n")
                try:
                    raise_terminated(signal.SIGTERM, None)  # as the handler would, then lost
                except Terminated:
                    pass
        assert not (out / "angles.csv").exists() and not any(tmp_path.rglob(".probskin-stage-*"))
    # and a new context starts clean
    with terminate_as_interrupt(force=True), atomic_folder(out) as stage:
        (stage / "angles.csv").write_text("y\n")
    assert (out / "angles.csv").read_text() == "y\n"


def test_a_lost_sigterm_is_seen_by_the_sampler_at_its_next_check():
    # held_interrupt's check (between sampler steps, between waits for a worker) also raises a
    # SIGTERM whose exception was lost before the flag held it, so sampling stops there
    from probskin.pool import held_interrupt
    from probskin.interrupts import Terminated, raise_terminated, terminate_as_interrupt

    with terminate_as_interrupt(force=True):
        try:
            raise_terminated(signal.SIGTERM, None)  # as the handler would, then lost
        except Terminated:
            pass
        with pytest.raises(Terminated):
            with held_interrupt() as interrupted:
                interrupted()


def test_a_lost_sigterm_prints_no_traceback(capfd):
    # Python prints "Exception ignored in … Traceback" for an exception raised where it cannot
    # propagate; a lost Terminated is remembered instead, so nothing is printed
    import gc

    from probskin.interrupts import Terminated, raise_terminated, terminate_as_interrupt

    class Dies:
        def __del__(self):
            raise_terminated(signal.SIGTERM, None)

    with terminate_as_interrupt(force=True):
        Dies()
        gc.collect()
        with pytest.raises(Terminated):
            from probskin.interrupts import check_interrupted

            check_interrupted()
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception ignored" not in err, err


def test_a_finaliser_that_fails_after_an_interrupt_prints_no_traceback(capfd):
    # SIGTERM while h5netcdf opened posterior.nc.partial left a File without its _closed
    # attribute, whose __del__ then printed "Exception ignored … AttributeError" (seen once in
    # test_sigterm_during_sample_...): after an interrupt, what finalisers raise is its consequence
    from probskin.interrupts import Terminated, raise_terminated, terminate_as_interrupt

    class HalfMade:
        def __init__(self):
            raise_terminated(signal.SIGTERM, None)  # the signal lands in the constructor

        def close(self):
            if not self._closed:  # never set: the constructor did not finish
                pass

        def __del__(self):
            self.close()

    stopped = False
    with terminate_as_interrupt(force=True):  # as the command line's main: the sentence, then exit 143
        try:
            HalfMade()
        except Terminated:
            stopped = True  # leaving this block frees the half-made object, inside the context
    err = capfd.readouterr().err
    assert stopped
    assert "Traceback" not in err and "Exception ignored" not in err, err
    # without an interrupt a failing finaliser still reaches the hook the caller had
    seen = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "unraisablehook", lambda u: seen.append(type(u.exc_value)))
        with terminate_as_interrupt(force=True):
            obj = HalfMade.__new__(HalfMade)
            del obj
    assert seen == [AttributeError]


# ---- issue 32: readers bounded before they allocate, one sentence for any malformed table,
# nothing of the user's removed. The held-out corpus stays held out: these are cases of our own
# for each of its classes. Crafted files: tests/crafted.py (section "issue 32").
from probskin.readers.csvfile import MAX_FIELD_CHARS, MAX_LINE_CHARS  # noqa: E402

ISSUE32_CASES = {}


def issue32_case(func):
    """A case of this section, also counted in :data:`CASES`."""
    ISSUE32_CASES[func.__name__] = CASES[func.__name__] = func
    return func


def _sample_events(s: Path, events: Path, trial: str = "flexion_2s.trc"):
    return _sample(s, "--calibrations", "extended,flexed", "--events", str(events), trial=trial)


@issue32_case
def events_field_of_200000_characters(s):
    path = crafted.events_csv_field_of_200000_characters(s)
    return _sample_events(s, path), [str(path), f"lines of at most {MAX_LINE_CHARS} characters",
                                     "got 200016 characters on line 2", "correct the file"]


@issue32_case
def events_field_of_20000_characters(s):
    path = crafted.events_csv_field_of_20000_characters(s)
    return _sample_events(s, path), [str(path), f"fields of at most {MAX_FIELD_CHARS} characters",
                                     "got one of 20000 characters at line 2, column 2"]


@issue32_case
def events_of_300_mb(s):
    path = crafted.events_csv_of_300_mb(s)
    return _sample_events(s, path), [f"an events CSV of at most 16 MB at {path}", "got 300 MB"]


@issue32_case
def events_more_than_frames(s):
    crafted.short_trial(s, frames=30)
    path = crafted.events_csv_of_20000_events(s)
    return _sample_events(s, path), ["at most 30 rows (no more events than the 30 frames of", str(path),
                                     "got more (line 32 is row 31)"]


@issue32_case
def events_not_utf8(s):
    path = crafted.events_csv_in_latin1(s)
    return _sample_events(s, path), [f"Expected UTF-8 text in {path}", "the byte 0xf4 at byte offset 62 (line 3)",
                                     "save the file as UTF-8"]


@issue32_case
def c3d_event_times_of_the_wrong_shape(s):
    path = crafted.c3d_trial_with_events(s, s / "flexion_2s.trc", np.array([0.1, 0.2, 0.3]))
    return _sample(s, "--calibrations", "extended,flexed", trial=path.name), [
        "EVENT:TIMES of walk.c3d to be 2 × n", "got an array of shape (3,)", "events CSV"]


@issue32_case
def c3d_event_times_as_text(s):
    path = crafted.c3d_trial_with_events(s, s / "flexion_2s.trc", ["0.1", "abc", "0.3"])
    return _sample(s, "--calibrations", "extended,flexed", trial=path.name), [
        "EVENT:TIMES of walk.c3d to hold numbers", "got text ['0.1', 'abc', '0.3']"]


def _two_sample_folders(s: Path) -> tuple[Path, Path]:
    """Two sample folders of the same trial and statics (the module's one sample, copied)."""
    first = _sample_folder(s)
    second = s / "samp2"
    shutil.copytree(first, second)
    return first, second


def _contrast(s: Path, first: Path, second: Path):
    return ["contrast", str(first), str(second), "--out", str(s / "out")]


#: quantities.csv broken as the corpus broke it: the crafted edit, what contrast's sentence says
#: and what report's says (the same problem, each in its own sentence).
_QUANTITIES_BROKEN = {
    "field_of_200000_characters": (
        crafted.quantities_field_of_200000_characters,
        [f"lines of at most {MAX_LINE_CHARS} characters", "quantities.csv", "on line 2", "sample the trial again"],
        ["quantities.csv with a line of", f"(line 2), more than the {MAX_LINE_CHARS} a line may have"]),
    "of_100000_cycle_rows": (
        crafted.quantities_of_100000_cycle_rows,
        ["at most 39 rows (a row per quantity of at most 2 cycles of its 6 frames and their mean)", "quantities.csv",
         "got more (line 41 is row 40)"],
        ["quantities.csv with more than 39 rows"]),
    "start_s_as_text": (
        crafted.quantities_start_s_as_text,
        ["a number in column start_s of", "quantities.csv", "got 'abc' at line 2"],
        ["quantities.csv with 'abc' in its column start_s (line 2), which holds numbers"]),
}


def _quantities_case(name, edit, words):
    def make(s):
        first, second = _two_sample_folders(s)
        edit(second / "quantities.csv")
        return _contrast(s, first, second), words
    make.__name__ = f"contrast_quantities_{name}"
    issue32_case(make)


for _name, (_edit, _words, _) in _QUANTITIES_BROKEN.items():
    _quantities_case(_name, _edit, _words)


@issue32_case
def out_manifest_entry_without_a_hash(s):
    """A manifest claiming the user's angles.csv without a hash: no proof, so it is not replaced."""
    out = s / "out"
    out.mkdir()
    (out / ".probskin-manifest.json").write_text(json.dumps({"written_by": "probskin", "files": {"angles.csv": None}}))
    (out / "angles.csv").write_text("my own angles\n")
    return _estimate(s), [f"got {out / 'angles.csv'}, which probskin did not write", "move or rename it"]


@issue32_case
def out_manifest_edited_by_hand(s):
    """A manifest probskin wrote, whose entry for angles.csv the user set to the hash of their own file."""
    import hashlib

    assert main(_estimate(s)) == 0
    out = s / "out"
    (out / "angles.csv").write_text("my own angles\n")
    record = json.loads((out / ".probskin-manifest.json").read_text())
    record["files"]["angles.csv"] = hashlib.sha256(b"my own angles\n").hexdigest()  # its digest not updated
    (out / ".probskin-manifest.json").write_text(json.dumps(record))
    return _estimate(s), [f"got {out / 'angles.csv'} (and", "which probskin did not write"]


@issue32_case
def out_folder_claim_of_the_users_files(s):
    """A manifest claiming a whole folder ('estimate/', as demo used to): no proof of the files below it."""
    out = s / "demo"
    (out / "estimate").mkdir(parents=True)
    (out / "estimate" / "notes.txt").write_text("mine\n")
    (out / ".probskin-manifest.json").write_text(json.dumps({"written_by": "probskin", "files": {"estimate/": None}}))
    return ["demo", "--out", str(out)], [f"got {out / 'estimate' / 'notes.txt'}, which probskin did not write"]


@pytest.mark.parametrize("name", sorted(ISSUE32_CASES))
def test_issue32_bad_input_exits_2_with_one_sentence(name, subject, capsys):
    """As test_bad_input_exits_2_with_one_sentence, for this section's cases (within seconds: each
    is refused before any work)."""
    argv, expected = ISSUE32_CASES[name](subject)
    option = "--out"
    out = Path(argv[argv.index(option) + 1]) if option in argv else None
    before = _state(out) if out is not None else None
    capsys.readouterr()
    assert main(argv) == 2
    captured = capsys.readouterr()
    _check_message(captured.err, expected)
    if out is not None:
        assert _state(out) == before  # the user's files as they were


@pytest.mark.parametrize("name", ["events_of_300_mb", "events_more_than_frames", "c3d_event_times_as_text",
                                  "contrast_quantities_of_100000_cycle_rows"])
def test_issue32_cases_in_a_real_process_within_bounds_and_without_warnings(name, subject):
    """The same cases through a real process with 1 GB of address space and every RuntimeWarning an
    error: exit 2, one sentence, no traceback, within seconds (the 300 MB events file was read
    whole; 20,000 events took 93 s and 2.5 GB; 100,000 cycle rows tried to allocate 3.4 GiB)."""
    argv, expected = ISSUE32_CASES[name](subject)
    script = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); "
              "from probskin.cli import main; sys.exit(main(sys.argv[1:]))")
    proc = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-c", script, *argv], capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})
    assert proc.returncode == 2, proc.stderr[-2000:]
    _check_message(proc.stderr, expected)


def test_report_and_contrast_refuse_the_same_quantities_csv(subject, capsys):
    """report and contrast read quantities.csv through one function (read_quantities): for each
    broken file both exit 2, and both name the same problem."""
    for name, (edit, contrast_words, report_words) in _QUANTITIES_BROKEN.items():
        first, second = _two_sample_folders(subject)
        edit(second / "quantities.csv")
        capsys.readouterr()
        assert main(_contrast(subject, first, second)) == 2, name
        _check_message(capsys.readouterr().err, contrast_words)
        assert main(_report(subject, second)) == 2, name
        _check_message(capsys.readouterr().err, [_REFUSED, *report_words])
        shutil.rmtree(first)
        shutil.rmtree(second)
    first, second = _two_sample_folders(subject)  # and the intact files are read by both
    assert main(_contrast(subject, first, second)) == 0
    assert main(_report(subject, second)[:-1] + [str(subject / "report.html")]) == 0


def test_events_far_outside_the_trial_are_dropped_with_a_note_and_no_warning(subject, capsys):
    """Times of 1e308 s: a real process with RuntimeWarnings as errors, exit 0; the events are
    dropped with a note (as a C3D's events outside its frames are), the whole trial is the one
    cycle, and quantities.csv holds no 309-digit number."""
    crafted.short_trial(subject, frames=6)
    path = crafted.events_csv_times_of_1e308(subject)
    argv = _sample_events(subject, path)[:-2] + ["--draws", "100", "--jobs", "1", "--out", str(subject / "out")]
    proc = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-m", "probskin.cli", *argv],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONWARNINGS": "ignore::UserWarning"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "3 event(s) of" in proc.stdout + proc.stderr and "fall outside the frames 1-6" in proc.stdout + proc.stderr
    text = (subject / "out" / "quantities.csv").read_text()
    assert max(len(field) for line in text.splitlines() for field in line.split(",")) < 100
    assert {line.split(",")[1] for line in text.splitlines()[1:]} == {"trial", "mean"}


def test_c3d_event_times_that_are_nan_infinite_or_huge_are_dropped_without_a_warning(subject):
    from probskin.readers.c3d import read_c3d_events

    times = np.array([[0.0, np.nan, 1e308, 0.0, -np.inf], [0.05, 0.1, 0.2, 0.4, 0.3]])
    labels = ["Foot Strike", "Foot Off", "Foot Strike", "Foot Strike", "Foot Off"]
    path = crafted.c3d_trial_with_events(subject, subject / "flexion_2s.trc", times, labels)
    events = read_c3d_events(path)  # filterwarnings = error: a cast warning would fail here
    assert events.foot_strike_s["right"].tolist() == pytest.approx([0.05, 0.4])
    assert events.foot_off_s["right"].size == 0
    assert events.notes == ("3 foot event(s) of walk.c3d's EVENT group have a time that is not a finite number of "
                            "minutes and seconds and were not used",)


@pytest.mark.parametrize("generator, words", [
    ("sta_nested_100000_deep", ["elements nested more than 32 deep"]),
    ("sta_entity_expansion", ["a document type declaration (line 1)", "could expand entities"]),
    ("sta_empty_matrix", ["R_thigh/gRa to be a matrix of numbers (n × 9)", "got an empty matrix"]),
    ("sta_infinite_marker", ["finite numbers (or NaN for a gap)", "R_thigh/mrk/M01", "row 1"]),
    ("sta_mat_markers_as_a_matrix", ["R_thigh/mrk to be a structure of markers", "got a matrix of shape (3, 3)"]),
    ("sta_mat_landmarks_as_a_matrix", ["R_thigh/ALs to be a structure of landmarks", "got a matrix of shape (2, 3)"]),
    ("sta_mat_zlib_bomb", ["holding at most 200 MB uncompressed", "got more"]),
    ("sta_mat_nested_100000_deep", ["nested at most 32 deep", "got deeper"]),
    ("sta_mat_cell_of_a_billion", ["declaring 1e+09 elements in 48 bytes"]),
])
def test_sta_crafted_samples_are_one_sentence_in_a_bounded_process(tmp_path, generator, words):
    """read_sta on each crafted sample, in a real process with 1 GB of address space and every
    warning an error: one sentence (RecursionError, StopIteration, numpy's 'truth value of an
    array is ambiguous', a MemoryError or a crash before)."""
    path = getattr(crafted, generator)(tmp_path)
    script = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); "
              "from probskin.readers.sta_data import read_sta\n"
              "try: read_sta(sys.argv[1])\n"
              "except ValueError as err: print(str(err))\n"
              "else: print('read')\n")
    proc = subprocess.run([sys.executable, "-W", "error", "-c", script, str(path)], capture_output=True, text=True,
                          timeout=60, env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})
    assert proc.returncode == 0, proc.stderr[-2000:]
    _check_message(proc.stdout, [str(path.name), *words])


def _peak_of_read_sta(path: Path) -> tuple[str, int, int]:
    """read_sta(path) in a real process: what it printed, its peak and its peak before reading (bytes)."""
    script = ("import resource, sys\nfrom probskin.readers.sta_data import read_sta\n"
              "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
              "try: print(read_sta(sys.argv[1]).n_frames)\n"
              "except ValueError as err: print(str(err))\n"
              "print(before, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n")
    proc = subprocess.run([sys.executable, "-W", "error", "-c", script, str(path)], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})
    assert proc.returncode == 0, proc.stderr[-2000:]
    *said, peaks = proc.stdout.strip().splitlines()
    before, peak = (int(v) * 1024 for v in peaks.split())
    return "\n".join(said), before, peak


def test_a_144_mb_sample_is_read_within_three_times_its_size(tmp_path):
    """144 MB of two-character numbers ('0 0 0;') took 2.8 GB and 41 s: now refused in one sentence
    with at most three times the file's size (plus a block) added to the process; a well-formed
    40 MB sample is read in less than its size."""
    zeros = crafted.sta_short_numbers(tmp_path)
    said, before, peak = _peak_of_read_sta(zeros)
    _check_message(said, ["numbers of an STA sample", "more than three times the file's 144 MB"])
    assert peak - before < 3 * zeros.stat().st_size + (16 << 20), f"{(peak - before) / 1e6:.0f} MB"
    print(f"144 MB of short numbers: {(peak - before) / 1e6:.0f} MB added")
    zeros.unlink()
    big = crafted.sta_xml_of_size(tmp_path, 40)
    said, before, peak = _peak_of_read_sta(big)
    assert said.strip().isdigit() and int(said) > 50_000, said
    assert peak - before < big.stat().st_size, f"{(peak - before) / 1e6:.0f} MB for {big.stat().st_size / 1e6:.0f} MB"
    print(f"a 40 MB sample: {(peak - before) / 1e6:.0f} MB added")


def test_a_users_folder_named_like_a_staging_folder_is_kept(subject, capsys):
    """The clean-up removes only the staging folders probskin recorded making (a record inside,
    whose process is gone), never a folder that merely shares the prefix."""
    from probskin.storage.manifest import make_temporary

    out = subject / "out"
    (out / ".probskin-stage-notes").mkdir(parents=True)
    (out / ".probskin-stage-notes" / "mine.txt").write_text("mine\n")
    (out / ".probskin-stage-999999999-0123456789abcdef").mkdir()  # the pattern, but no record
    (out / ".probskin-stage-999999999-0123456789abcdef" / "mine.txt").write_text("mine too\n")
    killed = make_temporary(out, ".probskin-stage-")  # a killed run's: recorded, its process gone
    record = json.loads((killed / ".probskin-temporary.json").read_text())
    (killed / ".probskin-temporary.json").write_text(json.dumps({**record, "pid": 999999999}))
    (killed / "angles.csv").write_text("half written\n")
    assert main(_estimate(subject)) == 0
    assert (out / ".probskin-stage-notes" / "mine.txt").read_text() == "mine\n"
    assert (out / ".probskin-stage-999999999-0123456789abcdef" / "mine.txt").read_text() == "mine too\n"
    assert not killed.exists()
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".probskin-stage-")) == [
        ".probskin-stage-999999999-0123456789abcdef", ".probskin-stage-notes"]


def test_write_lab_keeps_the_promise(tmp_path):
    """write_lab replaced a model.toml and a trial.trc it did not write: now refused before
    anything is written, while its own files are replaced."""
    from probskin.readers.sta_data import read_sta, write_lab

    sample = read_sta(crafted.sta_xml(tmp_path, n=5))
    placed = {"lateral_epicondyle": np.array([0, 0, 0.05]), "medial_epicondyle": np.array([0, 0, -0.05]),
              "hip_centre": np.array([0, 0.4, 0]), "lateral_malleolus": np.array([0, -0.4, 0.035]),
              "medial_malleolus": np.array([0, -0.4, -0.035])}
    lab = tmp_path / "lab"
    lab.mkdir()
    (lab / "model.toml").write_text("# my own model\n")
    with pytest.raises(InputError, match=r"^Expected a lab folder in which probskin replaces only files it wrote, "
                                         r"got .*model\.toml, which probskin did not write") as err:
        write_lab(sample, lab, {"first": [0]}, placed)
    _check_message(str(err.value), ["model.toml"])
    assert sorted(p.name for p in lab.iterdir()) == ["model.toml"] and (lab / "model.toml").read_text() == "# my own model\n"
    (lab / "model.toml").unlink()
    write_lab(sample, lab, {"first": [0]}, placed)
    write_lab(sample, lab, {"first": [1]}, placed)  # its own files: replaced
    assert read_trc(lab / "static_first.trc").frame_numbers.tolist() == [2]


def test_a_users_folder_named_like_a_batch_temporary_is_kept(subject, capsys):
    """The batch's clean-up of killed units' temporaries (units/…/.NAME.tmp-HEX) needs their record too."""
    crafted.short_trial(subject, frames=6)
    argv = _batch(subject, "", _STUDY.replace('"lu", "sample"', '"lu"'))
    assert main(argv) == 0
    mine = subject / "out" / "units" / "subject" / "flexion_2s" / ".lu-extended.tmp-deadbeef"
    mine.mkdir()
    (mine / "mine.txt").write_text("mine\n")
    assert main(argv) == 0
    assert (mine / "mine.txt").read_text() == "mine\n"


def _dies_with(handler, signum):
    class Dies:
        def __del__(self):
            handler(signum, None)
    return Dies


def test_a_ctrl_c_whose_exception_python_lost_still_stops_the_commit(tmp_path, capfd):
    """The hole closed for SIGTERM, for Ctrl-C: its KeyboardInterrupt raised inside __del__ (or a
    weakref callback) is printed as 'Exception ignored' and lost, and the command ran to exit 0.
    Now it is remembered: nothing is printed, and the results are not moved into place."""
    import gc

    from probskin.interrupts import raise_interrupted, terminate_as_interrupt
    from probskin.storage.atomic import atomic_folder

    out = tmp_path / "out"
    with terminate_as_interrupt(force=True):
        assert signal.getsignal(signal.SIGINT) is raise_interrupted
        with pytest.raises(KeyboardInterrupt):
            with atomic_folder(out) as stage:
                (stage / "angles.csv").write_text("x\n")
                _dies_with(raise_interrupted, signal.SIGINT)()
                gc.collect()
        assert not out.exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    with terminate_as_interrupt(force=True), atomic_folder(out) as stage:  # a new context starts clean
        (stage / "angles.csv").write_text("y\n")
    assert (out / "angles.csv").read_text() == "y\n"


def test_a_lost_ctrl_c_is_seen_by_the_sampler_at_its_next_check():
    from probskin.pool import held_interrupt
    from probskin.interrupts import raise_interrupted, terminate_as_interrupt

    with terminate_as_interrupt(force=True):
        try:
            raise_interrupted(signal.SIGINT, None)  # as the handler would, then lost
        except KeyboardInterrupt:
            pass
        with pytest.raises(KeyboardInterrupt):
            with held_interrupt() as interrupted:
                assert signal.getsignal(signal.SIGINT) is not raise_interrupted  # held as a flag
                interrupted()


def test_ctrl_c_in_a_real_process_whose_exception_is_lost_exits_130(subject):
    """A real CLI process whose Ctrl-C lands in a finaliser (forced: a __del__ sends SIGINT to the
    process itself while the trial is estimated): exit 130, nothing written, nothing printed of
    the lost exception (it ran to exit 0 with 'Exception ignored in ... KeyboardInterrupt')."""
    out = subject / "out"
    code = ("import gc, os, signal, sys\n"
            "import probskin.estimation\n"
            "from probskin.cli import main\n"
            "class Dies:\n"
            "    def __del__(self):\n"
            "        os.kill(os.getpid(), signal.SIGINT)\n"
            "        for _ in range(1000): pass  # the handler runs here, inside __del__\n"
            "real = probskin.estimation.estimate\n"
            "def estimate(*args, **kwargs):\n"
            "    Dies(); gc.collect()\n"
            "    return real(*args, **kwargs)\n"
            "probskin.estimation.estimate = estimate\n"
            "sys.exit(main(sys.argv[1:]))\n")
    proc = subprocess.run([sys.executable, "-c", code, *_estimate(subject)], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})
    assert proc.returncode == 130, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines()[-1].startswith("probskin estimate: interrupted")
    assert not out.exists()


def test_a_result_saved_through_atomic_folder_keeps_the_promise(subject):
    """docs/errors.md: from Python, `save(folder)` replaces files of its names (as numpy's writers
    do); written through atomic_folder it replaces only what probskin wrote, as the command does."""
    from probskin.calibration import calibrate, read_trial
    from probskin.config.model import load_model
    from probskin.estimation import estimate
    from probskin.storage.atomic import atomic_folder

    model = load_model(subject / "model.toml")
    result = estimate(read_trial(subject / "flexion_2s.trc", model), [calibrate(model, ["extended"])["extended"]],
                      method="lu")
    folder = subject / "mine"
    folder.mkdir()
    (folder / "angles.csv").write_text("my own angles\n")
    with pytest.raises(InputError, match=r"got .*mine/angles\.csv, which probskin did not write"):
        with atomic_folder(folder) as stage:
            result.save(stage)
    assert (folder / "angles.csv").read_text() == "my own angles\n"
    assert sorted(p.name for p in folder.iterdir()) == ["angles.csv"]
    (folder / "angles.csv").unlink()
    for _ in range(2):  # its own files: replaced
        with atomic_folder(folder) as stage:
            result.save(stage)
    assert (folder / "result.json").is_file()
