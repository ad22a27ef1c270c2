"""Tests of probskin.readers.trc: round trips, the real OpenSim files, and every refused file."""

import os
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
from _helpers import assert_same_trial, marker_trials
from _paths import real_file, real_path
from hypothesis import given, settings
from hypothesis import strategies as st

from probskin.readers.markers import read_markers
from probskin.readers.trc import read_trc, write_trc
from probskin.readers.trial import MarkerTrial

GAIT = "gait2354_subject01"
LABELS = ("RLE", "R.Knee.Med", "LLE", "L.Knee.Med", "Top Head")
FIRST_DATA_LINE = 7  # five header lines and a blank line


def _trial(n_frames=20, labels=LABELS, first_frame=1, seed=0):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-2.0, 2.0, (n_frames, len(labels), 3))
    positions[rng.random((n_frames, len(labels))) < 0.2] = np.nan
    return MarkerTrial.from_arrays(labels, positions, 100.0, first_frame=first_frame, source="test")


def _written(tmp_path, **kwargs) -> Path:
    path = tmp_path / "trial.trc"
    write_trc(path, _trial(**kwargs))
    return path


def _edit(path: Path, edit) -> Path:
    """Rewrite ``path`` with ``edit(lines)`` applied to its lines (0-based list)."""
    lines = path.read_text(encoding="utf-8").split("\n")
    edit(lines)
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def _set_field(lines, lineno, column, value):
    fields = lines[lineno - 1].split("\t")
    fields[column - 1] = value
    lines[lineno - 1] = "\t".join(fields)


def _set_header(lines, key, value):
    _set_field(lines, 3, lines[1].split("\t").index(key) + 1, value)


# --- round trips -------------------------------------------------------------------------


@pytest.mark.parametrize("units", ["mm", "cm", "m"])
def test_round_trip_keeps_labels_rate_frames_time_positions_and_gaps(tmp_path, units):
    trial = _trial(first_frame=5)
    path = tmp_path / "trial.trc"
    write_trc(path, trial, units=units)
    assert path.read_text().split("\n")[2].split("\t")[4] == units
    read = read_trc(path)
    assert_same_trial(read, trial)
    assert read.source == str(path)
    assert not read.positions_m.flags.writeable


def test_method_and_read_markers_dispatch(tmp_path):
    trial = _trial()
    path = tmp_path / "trial.trc"
    write_trc(path, trial, units="m")
    assert_same_trial(read_trc(path), trial)
    assert_same_trial(read_markers(path), trial)


def test_written_file_looks_like_opensim(tmp_path):
    path = tmp_path / "trial.trc"
    write_trc(path, _trial(n_frames=3, labels=("A", "B")))
    lines = path.read_text().split("\n")
    assert lines[0] == "PathFileType\t4\t(X/Y/Z)\ttrial.trc"
    assert lines[2].split("\t") == ["100", "100", "3", "2", "mm", "100", "1", "3"]
    assert lines[3] == "Frame#\tTime\tA\t\t\tB\t\t\t"
    assert lines[4] == "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\t"
    assert lines[5] == ""
    assert lines[6].startswith("1\t0.000000000\t")


def test_no_temporary_file_is_left(tmp_path):
    write_trc(tmp_path / "trial.trc", _trial())
    assert [p.name for p in tmp_path.iterdir()] == ["trial.trc"]


@settings(max_examples=60, deadline=None)
@given(trial=marker_trials(), units=st.sampled_from(["mm", "m"]))
def test_round_trip_property(trial, units):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "t.trc"
        write_trc(path, trial, units=units)
        assert_same_trial(read_trc(path), trial)


# --- reading quirks that are allowed ----------------------------------------------------


def test_crlf_line_endings_and_trailing_blank_rows(tmp_path):
    trial = _trial()
    path = tmp_path / "trial.trc"
    write_trc(path, trial)
    path.write_bytes(path.read_bytes().replace(b"\n", b"\r\n") + b"\r\n\t\t\r\n\r\n")
    assert_same_trial(read_trc(path), trial)


def test_partial_coordinates_and_nan_are_gaps(tmp_path):
    trial = _trial(seed=1)
    path = tmp_path / "trial.trc"
    write_trc(path, trial)

    def edit(lines):
        _set_field(lines, FIRST_DATA_LINE, 3, "")  # only X of marker 1, frame 1
        _set_field(lines, FIRST_DATA_LINE + 1, 7, "NaN")  # only Y of marker 2, frame 2

    read = read_trc(_edit(path, edit))
    assert np.isnan(read.positions_m[0, 0]).all()
    assert np.isnan(read.positions_m[1, 1]).all()


def test_time_comes_from_frame_numbers_not_the_rounded_column(tmp_path):
    path = _written(tmp_path, first_frame=3)

    def edit(lines):
        for k in range(1, 20):  # off by 4 ms, within half a frame plus the last decimal's half
            _set_field(lines, FIRST_DATA_LINE + k, 2, f"{0.5 + k / 100 + 0.004:.3f}")
        _set_field(lines, FIRST_DATA_LINE, 2, "0.5")

    read = read_trc(_edit(path, edit))
    np.testing.assert_allclose(read.time_s, 0.5 + np.arange(20) / 100.0, rtol=0, atol=1e-12)
    assert read.frame_numbers[0] == 3


@pytest.mark.parametrize("units, factor", [("MM", 1e-3), ("cm", 1e-2), ("M", 1.0)])
def test_units_are_case_insensitive(tmp_path, units, factor):
    path = tmp_path / "trial.trc"
    write_trc(path, _trial(), units="m")
    read = read_trc(_edit(path, lambda lines: _set_header(lines, "Units", units)))
    np.testing.assert_allclose(read.positions_m, _trial().positions_m * factor, rtol=0, atol=1e-12)


def test_header_with_runs_of_tabs_spaces_and_float_counts(tmp_path):
    """OpenSim's Moco example writes its header so; OpenSim collapses the runs, and so does probskin."""
    trial = _trial()
    path = tmp_path / "trial.trc"
    write_trc(path, trial)

    def edit(lines):
        lines[0] = "PathFileType  4\t(X/Y/Z) C:\\data\\"
        lines[1] = "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames"
        lines[2] = "  100.0\t\t  100.0\t\t    20.0\t\t     5\t\t mm\t  100.0\t      1\t    20\t\t"

    read = read_trc(_edit(path, edit))
    assert_same_trial(read, trial)
    assert read.notes == ()


def test_padded_fields_and_rows_without_trailing_tab(tmp_path):
    trial = _trial(labels=("A", "B"))
    path = tmp_path / "trial.trc"
    write_trc(path, trial)

    def edit(lines):
        for k in range(FIRST_DATA_LINE - 1, len(lines)):
            if lines[k]:
                lines[k] = "\t".join(f"  {f}" if f else f for f in lines[k].rstrip("\t").split("\t"))
                lines[k] += "\t" * (2 + 3 * 2 - len(lines[k].split("\t")))  # the tabs of a trailing gap stay

    assert_same_trial(read_trc(_edit(path, edit)), trial)


@pytest.mark.parametrize("key", ["NumFrames", "NumMarkers"])
def test_missing_count_is_taken_from_the_data_with_a_note(tmp_path, key):
    trial = _trial()
    path = tmp_path / "trial.trc"
    write_trc(path, trial)

    def edit(lines):
        keys, values = lines[1].split("\t"), lines[2].split("\t")
        k = keys.index(key)
        lines[1], lines[2] = "\t".join(keys[:k] + keys[k + 1:]), "\t".join(values[:k] + values[k + 1:])

    read = read_trc(_edit(path, edit))
    assert_same_trial(read, trial)
    (note,) = read.notes
    assert f"has no {key} on line 3" in note and ("20 data rows" in note or "5 markers labelled" in note)


def test_misaligned_labels_read_as_opensim_reads_them_when_nummarkers_agrees(tmp_path):
    trial = _trial(labels=("A", "B", "C"))
    path = tmp_path / "trial.trc"
    write_trc(path, trial)
    read = read_trc(_edit(path, lambda lines: lines.__setitem__(3, "Frame#\tTime\tA\tB\t\t\tC")))
    assert read.labels == ("A", "B", "C")
    _edit(path, lambda lines: _set_header(lines, "NumMarkers", "2"))
    with pytest.raises(ValueError, match=r"Expected marker labels in columns 3, 6, 9, \.\.\. of line 4 of .*trial\.trc"):
        read_trc(path)


def test_a_file_of_unlabelled_markers_only_is_refused(tmp_path):
    """Motion Analysis Cortex's 'Unnamed' export: NumMarkers 0, rows of unlabelled triplets."""
    path = tmp_path / "unnamed.trc"
    path.write_text(
        "PathFileType\t4\t(X/Y/Z)\tunnamed.trc\n"
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
        "400.00\t400.00\t       2\t0\tmm\t400.00\t1\t       2\nFrame#\tTime\t\n\t\t\n\n"
        "1\t0.000\t\n2\t0.002\t19.9\t1362.2\t-124.3\t\n"
    )
    with pytest.raises(ValueError, match=r"Expected marker labels on line 4 of .*unnamed\.trc, got none; the file holds "
                                         r"only unlabelled markers"):
        read_trc(path)


@pytest.mark.parametrize("value", ["1e19", "-1", "-0.0e0x"])
def test_huge_or_negative_frame_numbers_are_refused(tmp_path, value):
    path = _edit(_written(tmp_path), lambda lines: _set_field(lines, FIRST_DATA_LINE, 1, value))
    pattern = "an integer frame number" if value.endswith("x") else "a frame number between 0 and 2147483647"
    with pytest.raises(ValueError, match=rf"Expected {pattern} at line 7, column 1 of .*trial\.trc, got '{value}'"):
        read_trc(path)


def test_frame_numbers_from_zero_are_accepted(tmp_path):
    trial = _trial(first_frame=0)
    path = tmp_path / "trial.trc"
    write_trc(path, trial)
    assert read_trc(path).frame_numbers[0] == 0


def test_time_going_back_is_refused(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: _set_field(lines, FIRST_DATA_LINE + 5, 2, "0.03"))
    with pytest.raises(ValueError, match=r"Expected increasing times in the Time column of .*trial\.trc, got '0\.03' "
                                         r"at line 12 after '0\.040000000'"):
        read_trc(path)


def test_time_disagreeing_with_the_rate_is_refused(tmp_path):
    def edit(lines):  # a 100 Hz header over a 50 Hz time column
        for k in range(20):
            _set_field(lines, FIRST_DATA_LINE + k, 2, f"{k / 50:.3f}")

    path = _edit(_written(tmp_path), edit)
    with pytest.raises(ValueError, match=r"Expected the Time column of .*trial\.trc to advance by 1/DataRate \(0\.01 s\) per "
                                         r"frame, got '0\.380' at line 26, where frame 20 at 100 Hz gives 0\.19 s"):
        read_trc(path)


@pytest.mark.parametrize("value", ["1e-320", "0.5", "1e6"])
def test_implausible_data_rate_is_refused_without_warnings(tmp_path, value):
    path = _edit(_written(tmp_path), lambda lines: _set_header(lines, "DataRate", value))
    with pytest.raises(ValueError, match=r"Expected DataRate on line 3 of .*trial\.trc to be a sampling rate between 1 and "
                                         rf"100000 Hz, got {float(value)!r}"):
        read_trc(path)


def test_fifo_is_refused_as_not_a_regular_file(tmp_path):
    fifo = tmp_path / "trial.trc"
    os.mkfifo(fifo)
    for reader in (read_trc, read_markers):
        with pytest.raises(ValueError, match=r"trial\.trc, got a named pipe, not a regular file; copy the recording"):
            reader(fifo)


def test_broken_link_and_link_loop(tmp_path):
    (tmp_path / "dangling.trc").symlink_to(tmp_path / "gone.trc")
    with pytest.raises(ValueError, match=r"dangling\.trc, got a symbolic link to nothing"):
        read_trc(tmp_path / "dangling.trc")
    (tmp_path / "loop.trc").symlink_to(tmp_path / "loop.trc")
    with pytest.raises(ValueError, match=r"Expected a TRC file at .*loop\.trc, got a symbolic link loop \(.+\), which never reaches a "
                       r"file; point the link at the file"):
        read_trc(tmp_path / "loop.trc")


def test_notes_survive_window_and_added_markers(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: _set_header(lines, "NumFrames", "19"))
    read = read_trc(path)
    assert read.window(2, 5).notes == read.notes
    assert read.with_markers(["V"], np.zeros((20, 1, 3))).notes == read.notes


# --- the real OpenSim files ------------------------------------------------------------


@real_file(f"{GAIT}/subject01_static.trc")
def test_real_static_trial():
    trial = read_trc(real_path(f"{GAIT}/subject01_static.trc"))
    assert (trial.rate_hz, trial.n_frames, trial.n_markers) == (60.0, 300, 49)
    assert trial.labels[:3] == ("R.ASIS", "L.ASIS", "V.Sacral")
    assert {"R.Knee.Lat", "R.Knee.Med", "R.Ankle.Lat", "R.Ankle.Med"} <= set(trial.labels)
    # frame 1 of R.ASIS is 608.664310 1072.713130 157.442150 mm in the file
    np.testing.assert_allclose(trial.marker("R.ASIS")[0], [0.60866431, 1.07271313, 0.15744215], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(trial.frame_numbers, np.arange(1, 301))
    assert not np.isnan(trial.positions_m).any()


@real_file(f"{GAIT}/subject01_walk1.trc")
def test_real_walking_trial():
    trial = read_trc(real_path(f"{GAIT}/subject01_walk1.trc"))
    assert (trial.rate_hz, trial.n_frames, trial.n_markers) == (60.0, 151, 41)
    assert trial.time_s[1] - trial.time_s[0] == pytest.approx(1 / 60, abs=1e-12)  # the file says 0.017
    assert trial.time_s[-1] == pytest.approx(2.5, abs=1e-12)
    assert "R.Knee.Lat" not in trial.labels  # landmarks are only in the static trial


# --- refused files ---------------------------------------------------------------------


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"Expected a TRC file at .*nothere\.trc, got no such file"):
        read_trc(tmp_path / "nothere.trc")


def test_empty_file(tmp_path):
    path = tmp_path / "empty.trc"
    path.write_text("\n\n")
    with pytest.raises(ValueError, match=r"empty\.trc, got an empty file"):
        read_trc(path)


def test_missing_header_lines(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: lines.__delitem__(slice(3, None)))
    with pytest.raises(ValueError, match=r"Expected 5 header lines in .*trial\.trc, got 3"):
        read_trc(path)


def test_not_a_trc_file(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: lines.__setitem__(0, "Hello"))
    with pytest.raises(ValueError, match=r"line 1 of .*trial\.trc to start with 'PathFileType'"):
        read_trc(path)


def test_missing_label_line(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: lines.__delitem__(3))
    with pytest.raises(ValueError, match=r"line 4 of .*trial\.trc to start with 'Frame#' and 'Time'"):
        read_trc(path)


def test_missing_header_field(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: _set_header(lines, "Units", ""))
    with pytest.raises(ValueError, match=r"Expected a Units field on lines 2-3 of .*trial\.trc"):
        read_trc(path)


def test_truncated_file_states_both_counts(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: lines.__delitem__(slice(-6, None)))
    with pytest.raises(ValueError, match=r"Expected 20 data rows in .*trial\.trc \(NumFrames on line 3\), got 15; .*truncated"):
        read_trc(path)


def test_more_rows_than_numframes_reads_them_all_with_a_note(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: _set_header(lines, "NumFrames", "19"))
    read = read_trc(path)
    assert read.n_frames == 20
    (note,) = read.notes
    assert "announces 19 frames (NumFrames on line 3) but holds 20 complete rows; read all 20" in note


@pytest.mark.parametrize("value", ["-3", "2.5", "many"])
def test_bad_numframes(tmp_path, value):
    path = _edit(_written(tmp_path), lambda lines: _set_header(lines, "NumFrames", value))
    with pytest.raises(ValueError, match=rf"Expected NumFrames on line 3 of .*trial\.trc to be an integer.*got '{value}'"):
        read_trc(path)


def test_non_numeric_value_names_line_column_and_marker(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: _set_field(lines, FIRST_DATA_LINE + 2, 7, "1.2.3"))
    with pytest.raises(
        ValueError, match=r"Expected a number for marker 'R\.Knee\.Med' Y at line 9, column 7 of .*trial\.trc, got '1\.2\.3'"
    ):
        read_trc(path)


@pytest.mark.parametrize("value", ["inf", "-Infinity"])
def test_infinite_value_is_refused(tmp_path, value):
    path = _edit(_written(tmp_path), lambda lines: _set_field(lines, FIRST_DATA_LINE, 5, value))
    with pytest.raises(ValueError, match=r"marker 'RLE' Z at line 7, column 5"):
        read_trc(path)


def test_non_numeric_time(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: _set_field(lines, FIRST_DATA_LINE + 1, 2, "noon"))
    with pytest.raises(ValueError, match=r"Expected a number for Time at line 8, column 2"):
        read_trc(path)


@pytest.mark.parametrize("value", ["x", "1.5", ""])
def test_bad_frame_number(tmp_path, value):
    path = _edit(_written(tmp_path), lambda lines: _set_field(lines, FIRST_DATA_LINE + 1, 1, value))
    with pytest.raises(ValueError, match=r"Expected an integer frame number at line 8, column 1"):
        read_trc(path)


def test_non_consecutive_frames(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: _set_field(lines, FIRST_DATA_LINE + 1, 1, "7"))
    with pytest.raises(ValueError, match=r"Expected frame number 2 at line 8 of .*trial\.trc, got 7"):
        read_trc(path)


def test_nummarkers_disagreeing_with_the_labels_reads_the_labelled_markers(tmp_path):
    trial = _trial()
    path = tmp_path / "trial.trc"
    write_trc(path, trial)
    read = read_trc(_edit(path, lambda lines: _set_header(lines, "NumMarkers", "4")))
    assert_same_trial(read, trial)
    (note,) = read.notes
    assert "announces 4 markers (NumMarkers on line 3) but labels 5 on line 4; read the 5 labelled" in note


def test_empty_label_in_the_middle(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: _set_field(lines, 4, 6, ""))
    with pytest.raises(ValueError, match=r"Expected a marker label in column 6 of line 4 of .*trial\.trc"):
        read_trc(path)


def test_duplicate_labels_name_the_file(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: _set_field(lines, 4, 6, "RLE"))
    with pytest.raises(ValueError, match=r"unique marker labels in .*trial\.trc, got 'RLE' twice"):
        read_trc(path)


@pytest.mark.parametrize("change, got", [("drop", 17), ("blank", 0), ("cut", None)])
def test_short_row_is_refused_counting_its_fields_without_trailing_tabs(tmp_path, change, got):
    def edit(lines):
        row = FIRST_DATA_LINE + 3 - 1
        if change == "drop":  # the row loses its last two values but keeps tabs after them
            lines[row] = lines[row].rsplit("\t", 3)[0] + "\t\t\t"
        elif change == "cut":
            lines[row] = "\t".join(lines[row].split("\t")[:8])
        else:
            lines[row] = ""

    path = _edit(_written(tmp_path, seed=3), edit)
    if change == "cut":  # trailing empty fields (gaps or separators) are not counted
        got = len(path.read_text().split("\n")[FIRST_DATA_LINE + 2].rstrip("\t").split("\t"))
    if change == "drop":  # the tabs keep the count: the last marker reads as a gap
        assert np.isnan(read_trc(path).positions_m[2, -1]).all()
        return
    with pytest.raises(ValueError, match=rf"Expected 17 tab-separated fields .* at line 10 of .*trial\.trc, got {got}; "
                                         r"the row is short"):
        read_trc(path)


def test_extra_unlabelled_columns_are_ignored_with_a_note(tmp_path):
    trial = _trial()
    path = tmp_path / "trial.trc"
    write_trc(path, trial)

    def edit(lines):
        for k in (FIRST_DATA_LINE + 1, FIRST_DATA_LINE + 4):
            lines[k - 1] += "1.5\t2.5\t3.5\t\t\t\t4.5\t5.5\t6.5\t"  # two unlabelled markers, the first a gap
        lines[FIRST_DATA_LINE + 6] += "7\t8\t9\t"

    read = read_trc(_edit(path, edit))
    assert_same_trial(read, trial)
    (note,) = read.notes
    assert "ignored up to 3 unlabelled marker(s) per row in 3 of 20 rows (coordinate columns from 18 on" in note


def test_text_in_the_unlabelled_columns_is_refused(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: lines.__setitem__(FIRST_DATA_LINE, lines[FIRST_DATA_LINE] + "\tabc"))
    with pytest.raises(ValueError, match=r"Expected a number for an unlabelled marker's coordinate at line 8, column 19"):
        read_trc(path)


@pytest.mark.parametrize("value", ["0", "-60", "fast", "nan"])
def test_data_rate_not_positive(tmp_path, value):
    path = _edit(_written(tmp_path), lambda lines: _set_header(lines, "DataRate", value))
    with pytest.raises(ValueError, match=rf"Expected DataRate on line 3 of .*trial\.trc to be a positive number \(Hz\), got '{value}'"):
        read_trc(path)


def test_unsupported_units_name_file_unit_and_accepted_ones(tmp_path):
    path = _edit(_written(tmp_path), lambda lines: _set_header(lines, "Units", "in"))
    with pytest.raises(ValueError, match=r"Expected length units mm, cm, m in the Units field on line 3 of .*trial\.trc, got 'in'"):
        read_trc(path)


# --- refused writes --------------------------------------------------------------------


def test_write_refuses_unknown_units(tmp_path):
    with pytest.raises(ValueError, match=re.escape("Expected length units mm, cm, m in the units argument of write_trc, got 'ft'")):
        write_trc(tmp_path / "t.trc", _trial(), units="ft")
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("label", ["A\tB", " A", "A\n", ""])
def test_write_refuses_labels_that_would_not_read_back(tmp_path, label):
    with pytest.raises(ValueError, match=r"Expected marker labels without surrounding whitespace"):
        write_trc(tmp_path / "t.trc", _trial(labels=("X", label)))


def test_write_refuses_an_empty_trial(tmp_path):
    with pytest.raises(ValueError, match=r"at least one frame"):
        write_trc(tmp_path / "t.trc", _trial(n_frames=0))


def test_reader_notes_reach_estimate_through_the_command_line(tmp_path, capsys):
    import json
    from dataclasses import replace

    from probskin.cli import main
    from probskin.config.model import write_model
    from probskin.simulate import SimOptions, Subject

    rng = np.random.default_rng(4)
    subject = Subject.random(rng, SimOptions(sta="zero", noise_mm=0.0))
    write_trc(tmp_path / "static.trc", subject.static("extended", rng))
    write_trc(tmp_path / "motion.trc", subject.motion("flexion_2s", rng)[0])
    model = subject.model(tmp_path / "model.toml")
    write_model(tmp_path / "model.toml", replace(model, calibrations={
        "extended": replace(model.calibrations["extended"], file=tmp_path / "static.trc")}))

    def edit(lines):  # an unlabelled marker on every row, as Motion Analysis exports them
        for k in range(FIRST_DATA_LINE - 1, len(lines)):
            if lines[k]:
                lines[k] += "1.0\t2.0\t3.0\t"

    _edit(tmp_path / "motion.trc", edit)
    out = tmp_path / "out"
    assert main(["estimate", str(tmp_path / "model.toml"), str(tmp_path / "motion.trc"), "--method", "local",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "note: " in printed and "ignored up to 1 unlabelled marker(s) per row" in printed
    notes = json.loads((out / "result.json").read_text())["summary"]["notes"]
    assert any("unlabelled marker(s)" in note for note in notes)
