"""Tests of probskin.readers.c3d: the real walking C3D, files written by ezc3d, and refused files."""

import os
import re
import struct

import ezc3d
import numpy as np
import pytest
from _paths import real_file, real_path

from probskin.readers import c3d as c3d_module
from probskin.readers.c3d import read_c3d
from probskin.readers.markers import read_markers

WALKING = "opensim_walking2/walking2.c3d"


def _write_c3d(path, labels=("A", "B"), units="mm", first_frame=0, n_frames=5, rate=100.0):
    """A small C3D through ezc3d; point j, axis a, frame f holds 100 j + 10 a + f (file units)."""
    c3d = ezc3d.c3d()
    point = c3d["parameters"]["POINT"]
    point["RATE"]["value"] = [rate]
    point["LABELS"]["value"] = tuple(labels)
    point["UNITS"]["value"] = [units] if units else []
    axis, point, frame = np.ix_(range(3), range(len(labels)), range(n_frames))
    points = np.ones((4, len(labels), n_frames))
    points[:3] = 100 * point + 10 * axis + frame
    points[:3, 0, 2] = np.nan  # point 0 is a gap in frame 2
    c3d["data"]["points"] = points
    c3d["header"]["points"]["first_frame"] = first_frame
    c3d.write(str(path))
    return path


@real_file(WALKING)
def test_real_walking_c3d():
    trial = read_c3d(real_path(WALKING))
    assert (trial.rate_hz, trial.n_frames, trial.n_markers) == (250.0, 1249, 44)
    assert {"RTH1", "RLFC", "RMFC", "RMMAL", "RLMAL", "RHJC"} <= set(trial.labels)
    assert all(label == label.strip() for label in trial.labels)
    np.testing.assert_array_equal(trial.frame_numbers, np.arange(1, 1250))
    assert trial.time_s[1] - trial.time_s[0] == pytest.approx(1 / 250, abs=1e-12)
    gaps = np.isnan(trial.positions_m)
    assert (gaps.any(axis=-1) == gaps.all(axis=-1)).all()  # a gap takes all three coordinates
    assert 0 < gaps.any(axis=-1).mean() < 1
    assert 1.0 < np.nanmax(np.abs(trial.positions_m)) < 10.0  # metres, not millimetres
    assert read_markers(real_path(WALKING)).labels == trial.labels


@pytest.mark.parametrize("units, per_m", [("mm", 1000.0), ("cm", 100.0), ("m", 1.0)])
def test_units_frames_and_gaps(tmp_path, units, per_m):
    trial = read_c3d(_write_c3d(tmp_path / "t.c3d", units=units, first_frame=9))
    assert trial.labels == ("A", "B")
    np.testing.assert_array_equal(trial.frame_numbers, np.arange(10, 15))
    np.testing.assert_allclose(trial.time_s, np.arange(9, 14) / 100.0)
    np.testing.assert_allclose(trial.marker("B")[3], np.array([103, 113, 123]) / per_m)
    assert np.isnan(trial.marker("A")[2]).all()
    assert np.isfinite(np.delete(trial.positions_m, 2, axis=0)).all()


def test_negative_residual_is_a_gap(tmp_path, monkeypatch):
    path = _write_c3d(tmp_path / "t.c3d")
    real = ezc3d.c3d(str(path))
    residuals = np.zeros((1, 2, 5))
    residuals[0, 1, 4] = -1.0
    fake = {
        "header": real["header"],
        "parameters": real["parameters"],
        "data": {"points": np.nan_to_num(real["data"]["points"]), "meta_points": {"residuals": residuals}},
    }
    monkeypatch.setattr(c3d_module.ezc3d, "c3d", lambda _: fake)
    positions = read_c3d(path).positions_m
    assert np.isnan(positions[4, 1]).all()
    assert np.isnan(positions).any(axis=-1).sum() == 1


def test_labels_are_stripped(tmp_path):
    assert read_c3d(_write_c3d(tmp_path / "t.c3d", labels=(" RTH1  ", "RLFC"))).labels == ("RTH1", "RLFC")


def test_duplicate_labels_are_numbered_with_a_note(tmp_path):
    """BTS writes duplicate point labels (c3d.org sample28); the second of each gets '#2'."""
    trial = read_c3d(_write_c3d(tmp_path / "dup.c3d", labels=("RTH1", "RLFC", "RTH1")))
    assert trial.labels == ("RTH1", "RLFC", "RTH1#2")
    (note,) = trial.notes
    assert "dup.c3d has 1 duplicate point label(s) ('RTH1'); the second of each is read as '<label>#2'" in note


def test_one_subject_prefix_is_dropped_with_a_note(tmp_path):
    trial = read_c3d(_write_c3d(tmp_path / "s.c3d", labels=("Matt:RTH1", "Matt:R LFC")))
    assert trial.labels == ("RTH1", "R LFC")
    assert trial.notes == (f"{tmp_path / 's.c3d'} prefixes every label with the subject 'Matt'; read without it",)
    assert read_c3d(_write_c3d(tmp_path / "two.c3d", labels=("Matt:RTH1", "Ann:RTH1"))).labels == ("Matt:RTH1", "Ann:RTH1")


@pytest.mark.parametrize("units, per_m", [("millimeters", 1000.0), ("mete", 1.0), ("Metres", 1.0), ("CENTI", 100.0), (" MM ", 1000.0)])
def test_units_spelled_out_or_cut_short(tmp_path, units, per_m):
    trial = read_c3d(_write_c3d(tmp_path / "t.c3d", units=units))
    np.testing.assert_allclose(trial.marker("B")[3], np.array([103, 113, 123]) / per_m)
    assert len(trial.notes) == (units.strip().lower() not in ("mm", "cm", "m"))


def test_labels_continue_in_labels2(tmp_path):
    labels = tuple(f"M{k}" for k in range(300))
    path = _write_c3d(tmp_path / "many.c3d", labels=labels, n_frames=3)
    assert "LABELS2" in ezc3d.c3d(str(path))["parameters"]["POINT"]  # ezc3d splits at 255
    trial = read_c3d(path)
    assert trial.labels == labels
    np.testing.assert_allclose(trial.marker("M299")[1], (100 * 299 + np.array([0, 10, 20]) + 1) / 1000.0)


def _served(monkeypatch, path, points=None, analogs=None, rate=None):
    """Make ezc3d serve ``path`` with its points, analogs or POINT:RATE replaced (files ezc3d cannot write)."""
    real = ezc3d.c3d(str(path))
    parameters = {**real["parameters"], "POINT": dict(real["parameters"]["POINT"])}
    if rate is not None:
        parameters["POINT"]["RATE"] = {"value": [rate]}
    data = {"points": real["data"]["points"], "meta_points": real["data"]["meta_points"]}
    if points is not None:
        data = {"points": points, "meta_points": {"residuals": np.zeros((1, points.shape[1], points.shape[2]))}}
    data["analogs"] = analogs if analogs is not None else real["data"]["analogs"]
    monkeypatch.setattr(c3d_module.ezc3d, "c3d", lambda _: {"header": real["header"], "parameters": parameters, "data": data})


def test_analog_only_file_is_refused_naming_what_it_holds(tmp_path, monkeypatch):
    path = _write_c3d(tmp_path / "emg.c3d")
    _served(monkeypatch, path, points=np.zeros((4, 0, 5)), analogs=np.zeros((1, 8, 50)))
    with pytest.raises(ValueError, match=r"Expected 3D marker points in .*emg\.c3d, got only 8 analog channel\(s\); "
                                         r"export the trial with its markers"):
        read_c3d(path)
    _served(monkeypatch, path, points=np.zeros((4, 0, 0)), analogs=np.zeros((1, 0, 0)))
    with pytest.raises(ValueError, match=r"emg\.c3d, got neither points nor analog channels"):
        read_c3d(path)


@pytest.mark.parametrize("rate", [0.0, 1e-320, 1e9])
def test_implausible_rate_names_the_file(tmp_path, monkeypatch, rate):
    path = _write_c3d(tmp_path / "rate.c3d")
    _served(monkeypatch, path, rate=rate)
    with pytest.raises(ValueError, match=r"Expected POINT:RATE of .*rate\.c3d to be a sampling rate between 1 and 100000 Hz"):
        read_c3d(path)


def test_fifo_is_refused(tmp_path):
    os.mkfifo(tmp_path / "pipe.c3d")
    with pytest.raises(ValueError, match=r"Expected a C3D file at .*pipe\.c3d, got a named pipe"):
        read_c3d(tmp_path / "pipe.c3d")


def test_unsupported_units(tmp_path):
    path = _write_c3d(tmp_path / "t.c3d", units="in")
    with pytest.raises(ValueError, match=r"Expected length units mm, cm, m in POINT:UNITS of .*t\.c3d, got 'in'"):
        read_c3d(path)


def test_missing_units_read_as_millimetres_with_a_note(tmp_path):
    trial = read_c3d(_write_c3d(tmp_path / "t.c3d", units=""))
    np.testing.assert_allclose(trial.marker("B")[3], np.array([103, 113, 123]) / 1000.0)
    assert trial.notes == (f"{tmp_path / 't.c3d'} has no POINT:UNITS; read its points as millimetres, the C3D default",)


def _as_integer_c3d(src, dst, scale):
    """Rewrite an Intel float C3D as an integer one: POINT:SCALE and the header's scale set to
    ``scale`` (> 0 means integer data), each coordinate an int16 of ``scale`` file units, the
    fourth word 0 for a point and -1 for a gap (ezc3d writes float files only)."""
    data = bytearray(src.read_bytes())
    start = (data[0] - 1) * 512
    assert data[start + 3] == 84  # Intel byte order
    at, groups, scale_at = start + 4, {}, None
    while scale_at is None:  # the parameter records: name length, group id, name, offset to the next
        n_chars, group = struct.unpack_from("bb", data, at)
        name = data[at + 2 : at + 2 + abs(n_chars)].decode()
        (offset,) = struct.unpack_from("<h", data, at + 2 + abs(n_chars))
        body = at + 4 + abs(n_chars)
        if group < 0:
            groups[-group] = name
        elif groups.get(group) == "POINT" and name == "SCALE":
            scale_at = body + 2 + data[body + 1]  # after the type and the dimensions
        at += 2 + abs(n_chars) + offset
    struct.pack_into("<f", data, scale_at, scale)
    struct.pack_into("<f", data, 12, scale)
    (data_block,) = struct.unpack_from("<H", data, 16)
    points = ezc3d.c3d(str(src))["data"]["points"]
    words = []
    for f in range(points.shape[2]):
        for j in range(points.shape[1]):
            xyz = points[:3, j, f]
            words += [0, 0, 0, -1] if np.isnan(xyz).any() else [*np.round(xyz / scale).astype(int), 0]
    body = struct.pack(f"<{len(words)}h", *words)
    dst.write_bytes(bytes(data[: (data_block - 1) * 512]) + body + b"\0" * (-len(body) % 512))
    return dst


def test_integer_file_reads_like_the_float_one_within_its_scale_and_marks_gaps(tmp_path):
    floats = _write_c3d(tmp_path / "float.c3d", labels=("RTH1", "RLFC", "RMFC"), n_frames=6)
    ints = _as_integer_c3d(floats, tmp_path / "int.c3d", scale=0.3)
    assert ezc3d.c3d(str(ints))["parameters"]["POINT"]["SCALE"]["value"][0] == pytest.approx(0.3)
    a, b = read_c3d(floats), read_c3d(ints)
    assert b.labels == a.labels and b.n_frames == 6
    np.testing.assert_array_equal(np.isnan(b.positions_m), np.isnan(a.positions_m))  # the -1 word is a gap
    assert np.isnan(b.marker("RTH1")[2]).all()
    error = np.nanmax(np.abs(b.positions_m - a.positions_m))
    assert 0.0 < error <= 0.15e-3 + 1e-9  # rounded to 0.3 mm steps: off by at most half a step


@pytest.mark.parametrize("drop", [1000, 6000])
def test_truncated_file_is_refused(tmp_path, drop):
    whole = _write_c3d(tmp_path / "whole.c3d", n_frames=400).read_bytes()
    assert read_c3d(tmp_path / "whole.c3d").n_frames == 400  # the check passes complete files
    (tmp_path / "padding.c3d").write_bytes(whole[:-100])  # the last block's padding is not data
    assert read_c3d(tmp_path / "padding.c3d").n_frames == 400
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(whole[:-drop])
    with pytest.raises(ValueError, match=r"Expected 400 frames in .*cut\.c3d .*got a file that ends after \d+; "
                                         r"the file is truncated"):
        read_c3d(cut)


@real_file(WALKING)
def test_real_walking_c3d_cut_short_is_refused(tmp_path):
    data = (real_path(WALKING)).read_bytes()
    (tmp_path / "w.c3d").write_bytes(data[: int(0.9 * len(data))])
    with pytest.raises(ValueError, match="Expected 1249 frames .* ends after 112[0-9]; the file is truncated"):
        read_c3d(tmp_path / "w.c3d")


def test_garbage_file(tmp_path):
    path = tmp_path / "garbage.c3d"
    path.write_bytes(bytes([2, 0x50]) + np.random.default_rng(0).integers(0, 256, 2000, dtype=np.uint8).tobytes())
    with pytest.raises(ValueError, match=r"Expected a C3D file at .*garbage\.c3d, got a file ezc3d cannot read \(.+\)"):
        read_c3d(path)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.c3d"
    path.write_bytes(b"")
    with pytest.raises(ValueError, match=r"ezc3d cannot read"):
        read_c3d(path)


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"Expected a C3D file at .*nothere\.c3d, got no such file"):
        read_c3d(tmp_path / "nothere.c3d")


def _with_unlisted_analogs(src, dst, per_frame=2):
    """Rewrite an Intel float C3D as BTS writes sample28: the header (word 3) counts
    ``per_frame`` analog samples per frame, present after each frame's points, that ANALOG:USED
    (0) does not list."""
    data = bytearray(src.read_bytes())
    n_points, analogs, first, last = struct.unpack_from("<4H", data, 2)
    assert analogs == 0
    struct.pack_into("<H", data, 4, per_frame)
    (data_block,) = struct.unpack_from("<H", data, 16)
    start, frame = (data_block - 1) * 512, 16 * n_points
    body = b"".join(data[start + f * frame: start + (f + 1) * frame] + struct.pack(f"<{per_frame}f", *[7.0] * per_frame)
                    for f in range(last - first + 1))
    dst.write_bytes(bytes(data[:start]) + body + b"\0" * (-len(body) % 512))
    return dst


def test_analog_samples_the_parameters_do_not_list_are_stepped_over(tmp_path):
    floats = _write_c3d(tmp_path / "float.c3d", n_frames=40)
    bts = _with_unlisted_analogs(floats, tmp_path / "bts.c3d")
    assert ezc3d.c3d(str(bts))["data"]["points"][0, 0, 1] != ezc3d.c3d(str(floats))["data"]["points"][0, 0, 1]
    a, b = read_c3d(floats), read_c3d(bts)
    np.testing.assert_array_equal(b.positions_m, a.positions_m)  # the gap at frame 2 included
    (note,) = b.notes
    assert note == (f"{bts}'s header counts 2 analog sample(s) per frame, its ANALOG parameters 0; the data fill "
                    "the file at the header's frame size, so the points were read at it")


def test_a_file_cut_in_its_parameter_section_is_refused_at_once(tmp_path):
    """ezc3d never returned on a file cut 700 bytes in (the parameters' second block): the
    header's block pointers are checked before ezc3d is called."""
    import subprocess
    import sys

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [50.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ("A", "B", "C")
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["data"]["points"] = np.ones((4, 3, 20))
    c3d.write(str(tmp_path / "whole.c3d"))
    (tmp_path / "cut.c3d").write_bytes((tmp_path / "whole.c3d").read_bytes()[:700])
    code = f"from probskin.readers.c3d import read_c3d\nread_c3d({str(tmp_path / 'cut.c3d')!r})"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert re.search(r"InputError: Expected .*cut\.c3d to hold its parameter section \(through byte 1536, as its "
                     r"header says\), got a file that ends after 700 bytes; the file is truncated", proc.stderr)
