"""probskin init: marker sets recognised from labels, the commented model file, and the lab guide's acceptance."""

import csv
import tomllib
from pathlib import Path

import numpy as np
import pytest
from _paths import STATICS, real_file, real_path

from probskin.calibration import calibrate
from probskin.cli import main
from probskin.config.model import load_model
from probskin.init_model import propose_model
from probskin.init_text import INIT_SIGNATURE
from probskin.readers.markers import read_markers
from probskin.readers.markersets import recognise, split_side
from probskin.readers.trc import write_trc
from probskin.readers.trial import MarkerTrial


@pytest.mark.parametrize("label, side, stem", [
    ("RKNE", "right", "KNE"), ("LASI", "left", "ASI"), ("R.Knee.Lat", "right", "Knee.Lat"), ("r knee 1", "right", "knee 1"),
    ("KNE_R", "right", "KNE"), ("RightHipCenter", "right", "HipCenter"), ("L_FLE", "left", "FLE"),
    ("RT01", "right", "T01"), ("LE", None, "LE"), ("LM", None, "LM"), ("Lateral", None, "Lateral"),
    ("SACR", None, "SACR"), ("thigh_M01", None, "thigh_M01"),
])
def test_a_label_reads_as_a_side_and_a_stem(label, side, stem):
    assert split_side(label) == (side, stem)


@pytest.mark.parametrize("label, role", [
    ("RKNE", "lateral_epicondyle"), ("RKNM", "medial_epicondyle"), ("LKNEin", "medial_epicondyle"),
    ("RANK", "lateral_malleolus"), ("RMED", "medial_malleolus"), ("RTHI", "thigh_wand"), ("RTIB", "shank_wand"),
    ("RTHAP", "thigh_cluster"), ("LHTAD", "thigh_cluster"), ("RTIAD", "shank_cluster"), ("RF03", "thigh_cluster"),
    ("RT05", "shank_cluster"), ("RTH2", "thigh_cluster"), ("RTB1", "shank_cluster"), ("R.Thigh.Front", "thigh_cluster"),
    ("R.Knee.Med", "medial_epicondyle"), ("R.MKnee", "medial_epicondyle"), ("R.Ankle", "lateral_malleolus"),
    ("R_FTC", "greater_trochanter"), ("R_FAX", "fibula_head"), ("R_WAND2", "shank_wand"), ("RLFC", "lateral_epicondyle"),
    ("RMMAL", "medial_malleolus"), ("V.Sacral", "sacrum"), ("S2", "sacrum"), ("RKAX", "kad_axis"),
    ("thigh_M07", "thigh_cluster"), ("ME", "medial_epicondyle"), ("HJC", "hip_centre"), ("RKJC", "output"),
    ("R_HJC", "output"), ("RKneeAngles", "output"), ("RFEO", "output"), ("*113", "output"), ("RTOE", "toe"),
])
def test_labels_of_the_known_sets_get_their_roles(label, role):
    assert recognise([label]).roles[label][1] == role


def test_labels_of_no_role_are_unknown():
    assert recognise(["C7", "R.Midfoot.Sup", "Leftover"]).unknown == ("C7", "R.Midfoot.Sup", "Leftover")


# --- the five committed statics ----------------------------------------------------------------

EXPECTED = {
    "pycgm_pig_static.c3d": ("Plug-in Gait / CGM 1.0", {"lateral_epicondyle": "RKNE", "medial_epicondyle": "R_medial_epicondyle",
                                                        "hip_centre": "R_hip_centre"},
                             ("RTHI", "RKNE", "R_hip_centre"), ("RTIB", "RANK", "R_knee_centre")),
    "btk_pig_calibration.c3d": ("Plug-in Gait / CGM 1.0", {"lateral_malleolus": "RANK", "medial_malleolus": "R_medial_malleolus"},
                                ("RTHI", "RKNE", "R_hip_centre"), ("RTIB", "RANK", "R_knee_centre")),
    "btk_plates_static.c3d": ("Plug-in Gait / CGM 1.0 with cluster plates", {"medial_epicondyle": "R_medial_epicondyle"},
                              ("RF01", "RF02", "RF03", "RF04", "RF05", "RTHI"), ("RT01", "RT02", "RT03", "RT04", "RT05", "RTIB")),
    "qualisys_cgm2_static.c3d": ("CGM 2.x with medial markers", {"lateral_epicondyle": "RKNE", "medial_epicondyle": "RKNM",
                                                                  "lateral_malleolus": "RANK", "medial_malleolus": "RMED"},
                                 ("RTHAP", "RTHAD", "RTHI"), ("RTIAP", "RTIAD", "RTIB")),
    "rajagopal_static.trc": ("OpenSim's Rajagopal labels", {"lateral_epicondyle": "R.Knee", "medial_epicondyle": "R.MKnee",
                                                             "hip_centre": "R_hip_centre"},
                             ("R.TH1", "R.TH2", "R.TH3"), ("R.SH1", "R.SH2", "R.SH3", "R.SH4")),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_init_maps_each_set_and_writes_a_model_that_calibrates(name, tmp_path, capsys):
    marker_set, landmarks, thigh, shank = EXPECTED[name]
    out = tmp_path / "lab" / "model.toml"
    assert main(["init", str(STATICS / name), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith(f"{STATICS / name}: {marker_set}; wrote the right leg's model to {out}")
    text = out.read_text(encoding="utf-8")
    assert text.startswith(INIT_SIGNATURE) and f"# Marker set: {marker_set}." in text
    model = load_model(out)
    assert {k: model.landmarks[k] for k in landmarks} == landmarks
    assert model.segments == {"thigh": thigh, "shank": shank}
    assert model.calibrations["standing"].file == (STATICS / name).resolve()
    cal = calibrate(model)["standing"]
    assert abs(np.rad2deg(cal.angles[1])) < 10 and cal.n_frames == 12
    # each landmark and segment line says where it came from
    for line in text.splitlines():
        if line.split(" = ")[0] in (*model.landmarks, "thigh", "shank"):
            assert "# " in line, line
    assert "# Not mapped (" in text and "LKNE" in text.split("# Not mapped")[1] or "L." in text.split("# Not mapped")[1]


def test_plug_in_gait_widths_come_from_the_processing_group_or_the_command_line(tmp_path, capsys):
    out = tmp_path / "model.toml"
    assert main(["init", str(STATICS / "pycgm_pig_static.c3d"), "--side", "left", "--out", str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    assert "width_mm = 144.0                            # LKneeWidth from the PROCESSING group" in text
    assert "width_mm = 85.0                             # LAnkleWidth from the PROCESSING group" in text
    assert "marker_diameter_mm = 14.0                   # Plug-in Gait's default (the static gives none)" in text
    assert main(["init", str(STATICS / "pycgm_pig_static.c3d"), "--knee-width", "120", "--out", str(out)]) == 0
    model = load_model(out)
    assert model.virtual["R_knee_centre"].width_mm == 120.0 and model.virtual["R_ankle_centre"].width_mm == 89.0
    assert "# given (120 mm)" in out.read_text(encoding="utf-8")
    # a TRC export of the same static has no PROCESSING group: the widths must be given
    write_trc(tmp_path / "static.trc", read_markers(STATICS / "pycgm_pig_static.c3d"))
    capsys.readouterr()
    assert main(["init", str(tmp_path / "static.trc"), "--out", str(tmp_path / "trc.toml")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"Expected a medial knee marker in {tmp_path / 'static.trc'}, or the knee width for Plug-in Gait's chord "
        "function, got neither; add the medial marker, or give the width (--knee-width MM, or RKneeWidth in the "
        "C3D's PROCESSING group).")
    assert main(["init", str(tmp_path / "static.trc"), "--knee-width", "139", "--ankle-width", "89", "--out",
                 str(tmp_path / "trc.toml")]) == 0


def test_init_replaces_only_a_file_it_wrote(tmp_path, capsys):
    out = tmp_path / "model.toml"
    out.write_text('side = "right"\n# my own model\n', encoding="utf-8")
    assert main(["init", str(STATICS / "rajagopal_static.trc"), "--out", str(out)]) == 2
    assert "which probskin did not write" in capsys.readouterr().err
    assert out.read_text(encoding="utf-8") == 'side = "right"\n# my own model\n'
    out.unlink()
    assert main(["init", str(STATICS / "rajagopal_static.trc"), "--out", str(out)]) == 0
    assert main(["init", str(STATICS / "rajagopal_static.trc"), "--side", "left", "--out", str(out)]) == 0  # its own
    assert load_model(out).side == "left"


def test_both_legs_marked_is_said_and_the_left_one_is_a_flag_away(tmp_path):
    proposal = propose_model(STATICS / "qualisys_cgm2_static.c3d")
    assert proposal.model.side == "right"
    assert proposal.undecided[0] == ("Both legs are marked: wrote the right leg's model; run again with --side left "
                                     "for the left one.")
    left = propose_model(STATICS / "qualisys_cgm2_static.c3d", "left").model
    assert left.landmarks["medial_malleolus"] == "LMED"
    assert left.segments["thigh"] == ("LTHAP", "LHTAD", "LTHI")  # the left THAD is labelled LHTAD in this file
    assert "RKJC" not in proposal.unmapped and all(x in proposal.unmapped for x in ("C7", "LKNE"))


def _unknown_lab(swap=False):
    """A right leg marked with names no set uses; with ``swap`` its knee labels say the opposite of the geometry."""
    kjc, ajc = np.array([0.0, 0.5, 0.1]), np.array([0.0, 0.1, 0.1])
    lat, med = ("R_knee_out", "R_knee_in") if not swap else ("R_knee_in", "R_knee_out")
    points = {"RASI": [0.06, 1.0, 0.13], "LASI": [0.06, 1.0, -0.13], "SACR": [-0.1, 1.02, 0.0],
              lat: kjc + [0, 0, 0.05], med: kjc - [0, 0, 0.05], "R_ankle_out": ajc + [0, 0, 0.035],
              "R_ankle_in": ajc - [0, 0, 0.035], "R_thigh_1": kjc + [0.06, 0.20, 0.03],
              "R_thigh_2": kjc + [0.07, 0.12, -0.02], "R_thigh_3": kjc + [0.02, 0.15, 0.07],
              "R_shank_1": kjc + [0.05, -0.10, 0.03], "R_shank_2": kjc + [0.06, -0.20, -0.01],
              "R_shank_3": kjc + [0.01, -0.15, 0.06], "L_knee_out": kjc + [0, 0, -0.25]}
    labels = list(points)
    return MarkerTrial.from_arrays(labels, np.broadcast_to(np.stack([np.asarray(points[k], float) for k in labels]),
                                                           (30, len(labels), 3)), 100.0, source="unknown.trc")


@pytest.mark.parametrize("swap", [False, True])
def test_an_unknown_set_is_guessed_from_names_and_geometry_and_flagged(tmp_path, swap):
    write_trc(tmp_path / "static.trc", _unknown_lab(swap))
    out = tmp_path / "model.toml"
    assert main(["init", str(tmp_path / "static.trc"), "--out", str(out)]) == 0
    model = load_model(out)
    assert model.landmarks["lateral_epicondyle"] == ("R_knee_in" if swap else "R_knee_out")  # the geometry decides
    assert model.landmarks["lateral_malleolus"] == "R_ankle_out"
    assert model.segments == {"thigh": ("R_thigh_1", "R_thigh_2", "R_thigh_3"),
                              "shank": ("R_shank_1", "R_shank_2", "R_shank_3")}
    text = out.read_text(encoding="utf-8")
    assert "an unknown marker set" in text and "CHECK:" in text
    if swap:
        assert ("The labels call R_knee_out lateral and R_knee_in medial, but R_knee_in lies farther from the body's "
                "midline: mapped R_knee_in as lateral; check the labels.") in propose_model(tmp_path / "static.trc").undecided
    assert np.all(np.abs(np.rad2deg(calibrate(model)["standing"].angles)) < 3.0)  # a standing leg


def test_a_static_without_landmarks_is_refused_in_one_sentence(tmp_path, capsys):
    trial = MarkerTrial.from_arrays(["A", "B", "C"], np.random.default_rng(0).normal(size=(5, 3, 3)), 100.0)
    write_trc(tmp_path / "s.trc", trial)
    assert main(["init", str(tmp_path / "s.trc"), "--out", str(tmp_path / "m.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("Expected a hip centre in ") and err.count("\n") == 1 and not (tmp_path / "m.toml").exists()


# --- acceptance on whole public recordings (fetch-examples; skipped without them) --------------------------

#: example -> static, trial, side
SESSIONS = {
    "pig": ("Static_trial.c3d", "Movement_trial.c3d"),
    "btk-pig": ("PiG_Calibration-FlatFoot-Full.c3d", "PiG_Motion-FlatFoot-Full.c3d"),
    "btk-plates": ("FunctionalStatic.c3d", "FunctionalWalk.c3d"),
    "qualisys-cgm2": ("Static - CGM2 1.c3d", "Gait - CGM2 1.c3d"),
    "gait2354_subject01": ("subject01_static.trc", "subject01_walk1.trc"),
    "rajagopal": ("static_walk_1.trc", "motion_capture_walk.trc"),
    "hamner": ("subject02_static.trc", "subject02_running.trc"),
}


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("example", [pytest.param(name, marks=real_file(f"{name}/{files[1]}")) for name, files in SESSIONS.items()])
def test_init_on_a_public_static_gives_a_model_that_estimates_the_session_trial(example, side, tmp_path, capsys):
    static, trial = (real_path(f"{example}/{name}") for name in SESSIONS[example])
    out = tmp_path / "model.toml"
    assert main(["init", str(static), "--side", side, "--out", str(out)]) == 0
    assert main(["estimate", str(out), str(trial), "--method", "lu", "--out", str(tmp_path / "lu")]) == 0
    printed = capsys.readouterr().out
    done, total = (int(x) for x in printed.split(" frames estimated")[0].rsplit(" ", 1)[1].split("/"))
    assert done == total


def _vicon_flexion(path, label):
    """The lab's knee flexion, deg: Vicon stores its angles as points (read as mm, so × 1000)."""
    trial = read_markers(path)
    return trial.frame_numbers, trial.marker(label)[:, 0] * 1000.0


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("example", [pytest.param(name, marks=real_file(f"{name}/{SESSIONS[name][1]}"))
                                     for name in ("pig", "btk-pig")])
def test_plug_in_gait_flexion_from_probskins_chord_landmarks_agrees_with_the_labs(example, side, tmp_path):
    # the lab's knee centres (RKJC …) are not used: probskin's chord function from KNE, THI and the widths
    static, trial = (real_path(f"{example}/{name}") for name in SESSIONS[example])
    out = tmp_path / "model.toml"
    assert main(["init", str(static), "--side", side, "--out", str(out)]) == 0
    assert all("KJC" not in label for label in load_model(out).landmarks.values())
    assert main(["estimate", str(out), str(trial), "--method", "local", "--out", str(tmp_path / "local")]) == 0
    with open(tmp_path / "local" / "angles.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    frames = np.array([int(r["frame"]) for r in rows])
    ours = np.array([float(r["flexion"]) for r in rows])
    lab_frames, lab = _vicon_flexion(trial, f"{side[0].upper()}KneeAngles")
    theirs = lab[np.searchsorted(lab_frames, frames)]
    ok = np.isfinite(ours) & np.isfinite(theirs)
    assert ok.mean() > 0.95
    a, b = ours[ok] - ours[ok].mean(), theirs[ok] - theirs[ok].mean()
    assert np.corrcoef(a, b)[0, 1] >= 0.99
    assert np.sqrt(np.mean((a - b) ** 2)) <= 3.0
