"""Tests of probskin.io.c3d: the real walking C3D, files written by ezc3d, and refused files."""

import ezc3d
import numpy as np
import pytest
from _paths import REAL_DATA, real_file

from probskin.io import c3d as c3d_module
from probskin.io.c3d import read_c3d
from probskin.io.markers import MarkerTrial, read_markers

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
    trial = read_c3d(REAL_DATA / WALKING)
    assert (trial.rate_hz, trial.n_frames, trial.n_markers) == (250.0, 1249, 44)
    assert {"RTH1", "RLFC", "RMFC", "RMMAL", "RLMAL", "RHJC"} <= set(trial.labels)
    assert all(label == label.strip() for label in trial.labels)
    np.testing.assert_array_equal(trial.frame_numbers, np.arange(1, 1250))
    assert trial.time_s[1] - trial.time_s[0] == pytest.approx(1 / 250, abs=1e-12)
    gaps = np.isnan(trial.positions_m)
    assert (gaps.any(axis=-1) == gaps.all(axis=-1)).all()  # a gap takes all three coordinates
    assert 0 < gaps.any(axis=-1).mean() < 1
    assert 1.0 < np.nanmax(np.abs(trial.positions_m)) < 10.0  # metres, not millimetres
    assert read_markers(REAL_DATA / WALKING).labels == trial.labels


@pytest.mark.parametrize("units, per_m", [("mm", 1000.0), ("cm", 100.0), ("m", 1.0)])
def test_units_frames_and_gaps(tmp_path, units, per_m):
    trial = MarkerTrial.from_c3d(_write_c3d(tmp_path / "t.c3d", units=units, first_frame=9))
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


def test_duplicate_labels_are_refused(tmp_path):
    path = _write_c3d(tmp_path / "dup.c3d", labels=("RTH1", "RLFC", "RTH1"))
    with pytest.raises(ValueError, match=r"unique marker labels in .*dup\.c3d, got 'RTH1' twice"):
        read_c3d(path)


def test_unsupported_units(tmp_path):
    path = _write_c3d(tmp_path / "t.c3d", units="in")
    with pytest.raises(ValueError, match=r"Expected length units mm, cm, m in POINT:UNITS of .*t\.c3d, got 'in'"):
        read_c3d(path)


def test_missing_units(tmp_path):
    path = _write_c3d(tmp_path / "t.c3d", units="")
    with pytest.raises(ValueError, match=r"Expected a length unit in POINT:UNITS of .*t\.c3d, got none"):
        read_c3d(path)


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
    data = (REAL_DATA / WALKING).read_bytes()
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
