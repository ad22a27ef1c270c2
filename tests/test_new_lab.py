"""Defects a new lab met on its first files: each input made small, each fixed behaviour checked."""

import textwrap

import numpy as np
import pytest
from _helpers import model_from_text

from probskin.calibration import Calibration, QuasiStaticWarning
from probskin.config.model import load_model
from probskin.readers.trc import write_trc
from probskin.readers.trial import MarkerTrial

RATE_HZ = 100.0
WALK_M_S = np.array([1.2, 0.0, 0.0])
LANDMARKS = ("RGT", "RLE", "RME", "RLM", "RMM")

MODEL = """\
side = "right"
[landmarks]
lateral_epicondyle = "RLE"
medial_epicondyle  = "RME"
lateral_malleolus  = "RLM"
medial_malleolus   = "RMM"
greater_trochanter = "RGT"
[segments]
thigh = ["T1", "T2", "T3"]
shank = ["S1", "S2", "S3"]
[calibrations]
standing = "static.trc"
"""


def _leg(n_frames: int = 60, speed=WALK_M_S) -> MarkerTrial:
    """A straight right leg carried forward at ``speed`` (m/s) for ``n_frames`` frames."""
    kjc, ajc, gt = np.array([0, 0.5, 0]), np.array([0, 0.1, 0]), np.array([0, 0.92, 0])
    points = {
        "RGT": gt, "RLE": kjc + [0, 0, 0.05], "RME": kjc - [0, 0, 0.05],
        "RLM": ajc + [0, 0, 0.035], "RMM": ajc - [0, 0, 0.035],
        "T1": kjc + [0.06, 0.20, 0.03], "T2": kjc + [0.07, 0.12, -0.02], "T3": kjc + [0.02, 0.15, 0.07],
        "S1": kjc + [0.05, -0.10, 0.03], "S2": kjc + [0.06, -0.20, -0.01], "S3": kjc + [0.01, -0.15, 0.06],
    }
    labels = list(points)
    shift = (np.arange(n_frames) / RATE_HZ)[:, None] * np.asarray(speed)
    positions = np.stack([points[k] for k in labels])[None] + shift[:, None, :]
    return MarkerTrial.from_arrays(labels, positions, RATE_HZ, source="static.trc")


def _with_gaps(trial: MarkerTrial, labels, frames: slice) -> MarkerTrial:
    positions = np.array(trial.positions_m)
    for label in labels:
        positions[frames, trial.index(label)] = np.nan
    return MarkerTrial.from_arrays(trial.labels, positions, trial.rate_hz, source=trial.source)


@pytest.fixture
def model(tmp_path):
    return model_from_text(tmp_path, MODEL)


# --------------------------------------------------------------------------- calibration windows
def test_landmarks_seen_in_part_of_a_moving_window_are_averaged_with_the_same_frames(model):
    # walking2.c3d's landmarks exist in frames 424-837 only; a window reaching past 837 averaged
    # the clusters over all its frames and the landmarks over two, which put the knee 25 deg of
    # flexion off (RMSE over the walk) with no error
    leg = _leg()
    gappy = _with_gaps(leg, LANDMARKS, slice(20, None))
    with pytest.warns(QuasiStaticWarning):
        cal = Calibration.from_static(gappy, model, "standing")
    with pytest.warns(QuasiStaticWarning):
        first = Calibration.from_static(leg.window(1, 20), model, "standing")
    assert cal.n_frames == 20
    for segment in ("thigh", "shank"):
        np.testing.assert_allclose(cal.local[segment], first.local[segment], atol=1e-9)
    np.testing.assert_allclose(cal.angles, first.angles, atol=1e-9)


def test_a_window_where_the_markers_are_never_seen_together_is_refused_in_one_sentence(model):
    leg = _with_gaps(_with_gaps(_leg(speed=[0, 0, 0]), ["RLE"], slice(30, None)), ["T1"], slice(0, 30))
    with pytest.raises(ValueError) as err:
        Calibration.from_static(leg, model, "standing")
    message = str(err.value)
    assert message.startswith("Expected frames in calibration 'standing' (static.trc) in which every landmark "
                              "and cluster marker is visible, got none"), message
    assert "'RLE' is seen in only 30 of 60" in message and "\n" not in message


# --------------------------------------------------------------------------- result folders
@pytest.fixture
def lab(tmp_path, model):
    """The model above with a still static, and a 5-frame walk of the same leg."""
    write_trc(tmp_path / "static.trc", _leg(20, speed=[0, 0, 0]))
    write_trc(tmp_path / "walk.trc", _leg(5, speed=[0.01, 0, 0]))
    return tmp_path


def _estimate(lab, out, *extra, trial="walk.trc"):
    from probskin.cli import main

    return main(["estimate", str(lab / "model.toml"), str(lab / trial), "--method", "lu", "--out", str(out), *extra])


def test_estimate_into_a_folder_of_sample_results_is_refused_before_any_work(lab, capsys):
    # a sample folder with estimate's angles.csv, result.json and residuals.csv written into it
    # was read back by report as a posterior without bands: a KeyError traceback
    out = lab / "out"
    out.mkdir()
    for name in ("diagnostics.json", "posterior.nc", "angles.csv"):
        (out / name).write_text("earlier\n")
    capsys.readouterr()
    assert _estimate(lab, out) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"Expected an --out folder without the results of another command, got probskin sample's "
                   f"posterior.nc, diagnostics.json in {out}; choose another --out folder for estimate, or remove "
                   "them."), err
    assert sorted(p.name for p in out.iterdir()) == ["angles.csv", "diagnostics.json", "posterior.nc"]
    assert (out / "angles.csv").read_text() == "earlier\n"


def test_estimate_again_without_mot_leaves_no_stale_mot_beside_the_new_results(lab, capsys):
    out = lab / "out"
    assert _estimate(lab, out, "--format", "mot") == 0
    assert (out / "angles.mot").is_file()
    assert _estimate(lab, out, trial="static.trc") == 0  # the same command again: its results are replaced
    assert sorted(p.name for p in out.iterdir()) == [".probskin-manifest.json", "angles.csv", "residuals.csv",
                                                     "result.json", "static.json"]
    assert "angles.mot" not in (out / ".probskin-manifest.json").read_text()  # what probskin wrote there now


def test_report_refuses_a_posterior_folder_whose_angles_have_no_bands_in_one_sentence(lab, capsys):
    # what a sample folder with an estimate written into it looked like (made by an earlier
    # version, or by copying files): report stopped with KeyError: 'flexion_upper'
    import json

    from probskin.cli import main

    out = lab / "out"
    assert _estimate(lab, out) == 0
    (out / "diagnostics.json").write_text(json.dumps({"layout": 2, "n_frames": 5, "ci": 0.9, "n_failed": 0, "settings": {}}))
    capsys.readouterr()
    assert main(["report", str(out), "--out", str(lab / "report.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"Expected a complete, consistent result folder at {out}, got angles.csv without the "
                          "columns flexion_lower, flexion_upper, flexion_map,"), err
    assert "\n" not in err and not (lab / "report.html").exists()


def test_a_warning_is_printed_as_one_line_without_the_library_source(lab, capsys):
    # a window of a walk warns; the command line printed the library's file, line number and
    # source line (`return cls.from_static(trial, model, name)`) around the sentence
    import warnings

    from probskin.cli import main

    write_trc(lab / "static.trc", _leg(20))
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        assert main(["info", str(lab / "model.toml")]) == 0
    err = capsys.readouterr().err
    assert err == (f"QuasiStaticWarning: Calibration 'standing' ({lab / 'static.trc'}) is not quasi-static: its "
                   "cluster markers move at 1200 mm/s (95th percentile), above 50 mm/s, so choose frames where the "
                   "subject holds still.\n"), err


# --------------------------------------------------------------------------- the side
def _walk(flexion_deg) -> MarkerTrial:
    """The leg of :func:`_leg`, its shank flexed about the knee's medio-lateral axis frame by frame."""
    from scipy.spatial.transform import Rotation

    leg = _leg(len(flexion_deg), speed=[0, 0, 0])
    kjc = np.array([0, 0.5, 0])
    turn = Rotation.from_euler("z", -np.deg2rad(flexion_deg)[:, None]).as_matrix()  # flexion turns the shank back
    positions = np.array(leg.positions_m)
    for label in ("S1", "S2", "S3", "RLM", "RMM"):
        j = leg.index(label)
        positions[:, j] = np.einsum("fij,fj->fi", turn, positions[:, j] - kjc) + kjc
    return MarkerTrial.from_arrays(leg.labels, positions, RATE_HZ, source="walk.trc")


def test_a_walk_with_the_side_swapped_is_refused_though_its_median_flexion_looks_plausible(lab, capsys):
    # a walk is near extension most of the time: with the side swapped, Gait2354's walk and
    # walking2's left leg had median flexions of -19 deg (the check's limit is -20) and swung
    # to -61 and -70 deg of "hyperextension" with no word
    flexion = np.r_[np.full(30, 5.0), np.linspace(5, 65, 10), np.linspace(65, 5, 10)]
    write_trc(lab / "walk.trc", _walk(flexion))
    assert _estimate(lab, lab / "right") == 0
    from probskin.storage.tables import read_csv

    np.testing.assert_allclose(read_csv(lab / "right" / "angles.csv")["flexion"], flexion, atol=0.1)
    (lab / "model.toml").write_text(textwrap.dedent(MODEL).replace('"right"', '"left"'), encoding="utf-8")
    capsys.readouterr()
    assert _estimate(lab, lab / "left") == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"Expected a knee flexion above -20 deg in most frames of {lab / 'walk.trc'}, got "), err
    assert err.endswith("the model's side (left) or the lateral/medial landmark labels are probably swapped.")
    assert "\n" not in err and not (lab / "left").exists()


# --------------------------------------------------------------------------- the other leg's markers
def _both_legs() -> MarkerTrial:
    """The right leg of :func:`_leg` and, beside it, a left leg labelled L… (mirrored across x-y)."""
    right = _leg(10, speed=np.zeros(3))
    mirrored = np.array(right.positions_m) * [1.0, 1.0, -1.0] + [0.0, 0.0, -0.2]
    left_labels = ["L" + label[1:] for label in LANDMARKS]
    labels = [*right.labels, *left_labels]
    positions = np.concatenate([right.positions_m, mirrored[:, [right.index(k) for k in LANDMARKS]]], axis=1)
    return MarkerTrial.from_arrays(labels, positions, RATE_HZ, source="static.trc")


def test_a_landmark_of_the_other_leg_is_refused_where_its_mirror_is_recorded(tmp_path):
    # a left model of walking2 with hip_centre = "RHJC" (the right hip's) calibrated to 18.9 deg
    # of adduction, under the swapped-label limit, with no error
    (tmp_path / "model.toml").write_text(MODEL.replace('lateral_epicondyle = "RLE"', 'lateral_epicondyle = "LLE"'))
    wrong = load_model(tmp_path / "model.toml")
    with pytest.raises(ValueError, match=r"Expected the right leg's markers in calibration 'standing' \(static.trc\), "
                                         r"got landmarks.lateral_epicondyle = 'LLE', which names the left side, while "
                                         r"the recording also has 'RLE'.*use 'RLE' in the model file"):
        Calibration.from_static(_both_legs(), wrong, "standing")


def test_both_legs_recorded_and_the_model_on_one_calibrates_as_the_leg_alone(model):
    alone = Calibration.from_static(_leg(10, speed=np.zeros(3)), model, "standing")
    both = Calibration.from_static(_both_legs(), model, "standing")
    np.testing.assert_allclose(both.angles, alone.angles, atol=1e-12)


@pytest.mark.parametrize("label, expected", [
    ("RLFC", ("right", "LLFC")), ("L.Knee.Lat", ("left", "R.Knee.Lat")), ("RightKnee", ("right", "LeftKnee")),
    ("left_knee", ("left", "right_knee")), ("T1", None), ("R", None),
])
def test_a_labels_side_prefix_and_its_mirror(label, expected):
    from probskin.calibration import other_side_label

    assert other_side_label(label) == expected
