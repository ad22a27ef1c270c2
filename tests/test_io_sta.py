"""Tests of probskin.readers.sta_data on the ISB soft-tissue-artefact open data (Cereatti et al. 2017).

Numbers written as literals were read by hand from the XML files (and from the MATLAB export
with ``scipy.io.loadmat``). Frames, Euler angles and lab positions are recomputed here
independently, with ``scipy.spatial.transform.Rotation`` and the recipes of
probskin.conventions' docstring. The samples live in the shared data folder beside the
repository (``tests/_paths.py``); tests that need them skip without it, the crafted files
of the bad-input tests do not.
"""

import math

import numpy as np
import pytest
from _paths import SHARED_DATA
from scipy.spatial.transform import Rotation

from probskin.calibration import Calibration
from probskin.cli import main as cli
from probskin.config.model import load_model
from probskin.readers.sta_data import (LANDMARK_LABELS, nominal_landmarks, parse_rate, read_sta, shank_origin_at_ankle,
                                       write_lab)
from probskin.readers.trc import read_trc
from probskin.readers.trial import MarkerTrial
from probskin.storage.tables import read_csv

STA = SHARED_DATA / "sta_opendata"
#: Regression values (holding at 8350cbb, checked with ``pytest tests/test_io_sta.py``, from
#: dataSample_FOROIT_hipKneeFlex.xml): the bone truth's knee flexion, deg, at its least and most
#: flexed frames, and the largest flexion gap between the tibia-fixed and the femoral truth. The
#: truth itself is checked against an independent Grood & Suntay in the same tests; these say what
#: the sample holds, so a change means the reader or the landmarks' use changed what it reads.
FOROIT_FLEXION_RANGE_DEG = (-3.49, 93.63)
FOROIT_TIBIA_FIXED_GAP_DEG = 4.51


def _xml_numbers(path, *tags) -> np.ndarray:
    """The ``[a b c;d e f;…]`` matrix of element ``tags`` (a path below subj01/trial01) of an ISB
    STA XML file, parsed with ElementTree: one row per ``;``, independently of probskin's reader."""
    import xml.etree.ElementTree as ET

    text = ET.parse(path).getroot().find("/".join(("subj01", "trial01", *tags))).text
    return np.array([[float(v) for v in row.split()] for row in text.strip().strip("[]").split(";")])
#: The nominal segment dimensions (m) used for samples without landmarks: OTTAWA's subject
#: notes give these (knee to trochanter 38.2 cm, malleolus to plateau 41 cm, femur width
#: 9.4 cm, malleoli 7 cm); the LMAM subject gets round values.
OTTAWA_DIMENSIONS = dict(thigh_length_m=0.382, shank_length_m=0.41, epicondylar_width_m=0.094, malleolar_width_m=0.07)
LMAM_DIMENSIONS = dict(thigh_length_m=0.40, shank_length_m=0.40, epicondylar_width_m=0.09, malleolar_width_m=0.07)


@pytest.fixture(scope="module")
def sta():
    """``sta("OTTAWA_walking.xml")``: that sample, read once per module; skips without the data."""
    cache = {}

    def read(name, **kwargs):
        key = (name, tuple(sorted(kwargs.items())))
        if key not in cache:
            path = STA / f"dataSample_{name}"
            if not path.is_file():
                pytest.skip(f"dataSample_{name} not in {STA} (the ISB STA open data)")
            cache[key] = read_sta(path, **kwargs)
        return cache[key]

    return read


@pytest.fixture(scope="module")
def foroit(sta):
    return sta("FOROIT_hipKneeFlex.xml")


@pytest.fixture(scope="module")
def ottawa(sta):
    return sta("OTTAWA_walking.xml")


@pytest.fixture(scope="module")
def lmam(sta):
    return sta("LMAM_treadmillWalking.mat")


# --- independent computations ----------------------------------------------------------------


def _to_lab(segment, points_bone_m):
    """Bone-frame points in the lab through scipy's Rotation: R_lab_bone p + origin."""
    return Rotation.from_matrix(segment.R_lab_bone).apply(points_bone_m) + segment.origin_lab_m


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _frame(y_raw, lateral, s):
    y = _unit(y_raw)
    x = _unit(s * np.cross(y, lateral))
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def _own_angles(sample, bone_landmarks, proximal, knee_in_tibia_at=None):
    """Grood & Suntay angles (flexion, adduction, internal rotation), rad, built here from the
    landmarks in their bone frames: thigh through KJC = (LE + ME)/2, shank through KJC (or, with
    ``knee_in_tibia_at=k``, through the KJC of frame k carried by the tibia)."""
    th, sh = sample.segments["thigh"], sample.segments["shank"]
    le, me, hip = (_to_lab(th, bone_landmarks[k]) for k in ("lateral_epicondyle", "medial_epicondyle", proximal))
    lm, mm = (_to_lab(sh, bone_landmarks[k]) for k in ("lateral_malleolus", "medial_malleolus"))
    s = 1.0 if sample.side == "right" else -1.0
    kjc = (le + me) / 2
    R_thigh = _frame(hip - kjc, le - me, s)
    knee = kjc
    if knee_in_tibia_at is not None:
        k = knee_in_tibia_at
        in_tibia = Rotation.from_matrix(sh.R_lab_bone[k]).inv().apply(kjc[k] - sh.origin_lab_m[k])
        knee = _to_lab(sh, in_tibia)
    R_shank = _frame(knee - (lm + mm) / 2, lm - mm, s)
    a, b, c = Rotation.from_matrix(np.swapaxes(R_thigh, -1, -2) @ R_shank).as_euler("ZXY").T
    return np.stack([-a, s * b, s * c], axis=-1)


def _foroit_landmarks(sample):
    th, sh = sample.segments["thigh"].landmarks_bone_m, sample.segments["shank"].landmarks_bone_m
    return {"lateral_epicondyle": th["LE"], "medial_epicondyle": th["ME"], "hip_centre": th["HJC"],
            "lateral_malleolus": sh["LM"], "medial_malleolus": sh["MM"]}


# --- what the files hold ---------------------------------------------------------------------


def test_ottawa_walking_first_thigh_pose_is_read_row_major_in_metres(ottawa):
    thigh = ottawa.segments["thigh"]
    # every frame, against the file parsed here: gRa's nine values row-major, gta in mm
    path = STA / "dataSample_OTTAWA_walking.xml"
    np.testing.assert_array_equal(thigh.R_lab_bone, _xml_numbers(path, "R_thigh", "gRa").reshape(-1, 3, 3))
    np.testing.assert_allclose(thigh.origin_lab_m, _xml_numbers(path, "R_thigh", "gta") / 1000.0, rtol=1e-15, atol=0)
    np.testing.assert_allclose(thigh.markers_bone_m["M01"], _xml_numbers(path, "R_thigh", "mrk", "M01") / 1000.0,
                               rtol=1e-15, atol=0)
    # <R_thigh><gRa> row 1 and <gta> row 1 of dataSample_OTTAWA_walking.xml
    gRa = [0.997888891689692, -0.0566481197890374, 0.0317608306989124,
           0.0312715373455575, -0.00950327438137477, -0.999465746650718,
           0.0569196872300213, 0.998348976210423, -0.00771173814631455]
    np.testing.assert_array_equal(thigh.R_lab_bone[0], np.reshape(gRa, (3, 3)))
    np.testing.assert_allclose(thigh.origin_lab_m[0], [-0.337576827653915, -0.119321646736225, 0.508550137826804],
                               rtol=0, atol=1e-15)
    # the columns are the bone's axes: its y (proximal) is the lab's vertical z
    np.testing.assert_allclose(thigh.R_lab_bone[0][:, 1], [-0.0566481197890374, -0.00950327438137477, 0.998348976210423])
    # last rows
    np.testing.assert_allclose(thigh.R_lab_bone[-1][2], [-0.501612791088062, 0.865091463159071, -0.00116969489318402])
    np.testing.assert_allclose(thigh.origin_lab_m[-1], [0.492871933725841, -0.134459718419659, 0.438350934458481],
                               rtol=0, atol=1e-15)
    assert thigh.warning == ""  # "none" in the file


def test_markers_are_read_in_the_bone_frame_in_metres(ottawa):
    m03 = ottawa.segments["thigh"].markers_bone_m["M03"]
    assert m03.shape == (120, 3)
    np.testing.assert_allclose(m03[0], [-0.00708740552397199, 0.216515416265268, 0.0464239159212507], rtol=0, atol=1e-15)
    np.testing.assert_allclose(m03[59], [-0.00726777278575271, 0.221387819987231, 0.0606029182596621], rtol=0, atol=1e-15)
    assert tuple(ottawa.segments["shank"].markers_bone_m) == ("M01", "M02", "M03", "M04")


@pytest.mark.parametrize("name, n_frames, rate_hz, n_thigh, n_shank, side", [
    ("OTTAWA_walking.xml", 120, 120.0, 4, 4, "right"),
    ("OTTAWA_cutting.xml", 66, 120.0, 4, 4, "right"),
    ("OTTAWA_hopping.xml", 375, 120.0, 4, 4, "right"),
    ("CSUOHIO_running.xml", 115, 200.0, 5, 6, "right"),
    ("FOROIT_hipKneeFlex.xml", 1328, 120.0, 12, 4, "right"),
    ("LMAM_treadmillWalking.mat", 929, 240.0, 35, 26, "left"),
    ("UNIBO_kneeAgainstGravity.xml", 15, 6.0, 19, 10, "right"),
    ("UNIBO_sit2stand.xml", 18, 6.0, 19, 10, "right"),
    ("UNIBO_stepUp.xml", 13, 6.0, 19, 10, "right"),
])
def test_frame_counts_rates_clusters_and_side(sta, name, n_frames, rate_hz, n_thigh, n_shank, side):
    sample = sta(name)
    assert sample.n_frames == n_frames and sample.rate_hz == rate_hz and sample.side == side
    assert len(sample.cluster_labels("thigh")) == n_thigh and len(sample.cluster_labels("shank")) == n_shank
    assert sample.name == name.split(".")[0] and (sample.subject, sample.trial) == ("subj01", "trial01")
    assert sample.time_s[-1] == pytest.approx((n_frames - 1) / rate_hz)


def test_unibo_rate_is_the_last_rate_of_its_text(sta):
    sample = sta("UNIBO_kneeAgainstGravity.xml")
    text = sample.info["sampling_frequency"]
    assert text == ("stereophotogrammetric data were acquired at 50Hz and fluoroscopic data at 6Hz, "
                    "thus sinchronised data are all downsampled st 6Hz")
    assert parse_rate(text, "test") == 6.0 and sample.rate_hz == 6.0
    assert parse_rate("120 Hz", "test") == 120.0 and parse_rate("200", "test") == 200.0
    with pytest.raises(ValueError, match=r"Expected a sampling rate such as '120 Hz' in test, got 'fast'"):
        parse_rate("fast", "test")


def test_foroit_landmarks_are_read_in_the_bone_frame_in_metres(foroit):
    thigh, shank = foroit.segments["thigh"].landmarks_bone_m, foroit.segments["shank"].landmarks_bone_m
    assert tuple(thigh) == ("HJC", "LE", "ME", "KJC") and tuple(shank) == ("TT", "HF", "LM", "MM")
    np.testing.assert_allclose(thigh["LE"], [7.43799265820031e-19, -0.00244111744641174, 0.0598032679570547], rtol=0, atol=1e-16)
    np.testing.assert_allclose(thigh["HJC"], [0, 0.396244173193993, 0], rtol=0, atol=1e-16)
    np.testing.assert_allclose(shank["LM"], [0, -0.025415618339708, 0.0400728943261637], rtol=0, atol=1e-16)
    assert foroit.has_landmarks and set(foroit.given_landmarks()) == {
        "hip_centre", "lateral_epicondyle", "medial_epicondyle", "lateral_malleolus", "medial_malleolus"}
    assert "pelvis" in foroit.segments and foroit.segments["pelvis"].landmarks_bone_m["RHJC"][2] == pytest.approx(0.0922620513941037)


def test_events_are_kept_as_the_file_gives_them(ottawa, lmam):
    assert dict(lmam.events) == {"HeelStrike": (0, 303, 625, 928)}  # three cycles, last frame 928 of 929
    # OTTAWA's spelling, and its heel strike lies past the trial's 120 frames (another numbering)
    assert dict(ottawa.events) == {"HellStrike": (122,), "ToeOff": (20,)}


def test_lmam_matlab_export(lmam):
    thigh = lmam.segments["thigh"]
    # every frame, against the file read here with scipy.io.loadmat: gRa's nine values row-major, gta in mm
    import scipy.io

    mat = scipy.io.loadmat(STA / "dataSample_LMAM_treadmillWalking.mat", simplify_cells=True)
    own = mat["dataSample_LMAM_treadmillWalking"]["subj01"]["trial01"]["L_thigh"]
    np.testing.assert_array_equal(thigh.R_lab_bone, np.reshape(own["gRa"], (-1, 3, 3)))
    np.testing.assert_allclose(thigh.origin_lab_m, own["gta"] / 1000.0, rtol=1e-15, atol=0)
    # and the first frame as the file prints it: L_thigh.gRa[0], L_thigh.gta[0], L_thigh.mrk.M01[0]
    np.testing.assert_allclose(thigh.R_lab_bone[0][0], [-0.96875346858995681, 0.23830687346869761, 0.068749917472672728])
    np.testing.assert_allclose(thigh.R_lab_bone[0][:, 2], [0.068749917472672728, 0.99763385704763541, 0.00036894411017131333])
    np.testing.assert_allclose(thigh.origin_lab_m[0], [-0.0778904776779994, 0.10139574051163669, 0.4521781365360306],
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(thigh.markers_bone_m["M01"][0], [-0.007304452363032157, 0.03679791919819515, -0.06592714465912718],
                               rtol=0, atol=1e-15)
    # the export's numbers are text in info as the XML's are
    assert lmam.info["sampling_frequency"] == "240" and lmam.info["subject.age"] == "75"
    assert lmam.info["subject.sex"] == "F" and lmam.info["contact_person"] == "Arnaud Barré"
    assert set(lmam.segments) == {"thigh", "shank"}  # L_global_HEEL is not a segment


def test_raw_markers_keep_the_gaps_the_filled_ones_close(sta, lmam):
    raw = sta("LMAM_treadmillWalking.mat", raw=True)
    assert np.isnan(raw.segments["thigh"].markers_bone_m["M05"][:, 0]).sum() == 57
    assert np.isnan(raw.segments["shank"].markers_bone_m["M22"][:, 0]).sum() == 278
    assert not np.isnan(lmam.markers().positions_m).any()
    assert np.isnan(raw.markers().marker("thigh_M05")).any()


def test_gra_row_major_puts_the_pelvis_and_thigh_hip_centres_together(foroit):
    """The hip centre is given twice, in the pelvis frame and in the thigh frame: read row-major
    with columns the bone axes, the two agree to about a millimetre; read the other way they
    are over 20 cm apart."""
    pelvis, thigh = foroit.segments["pelvis"], foroit.segments["thigh"]
    from_pelvis = _to_lab(pelvis, pelvis.landmarks_bone_m["RHJC"])
    from_thigh = _to_lab(thigh, thigh.landmarks_bone_m["HJC"])
    assert np.linalg.norm(from_pelvis - from_thigh, axis=1).max() < 2e-3
    transposed = Rotation.from_matrix(np.swapaxes(pelvis.R_lab_bone, 1, 2)).apply(pelvis.landmarks_bone_m["RHJC"])
    transposed_thigh = Rotation.from_matrix(np.swapaxes(thigh.R_lab_bone, 1, 2)).apply(thigh.landmarks_bone_m["HJC"])
    wrong = (transposed + pelvis.origin_lab_m) - (transposed_thigh + thigh.origin_lab_m)
    assert np.linalg.norm(wrong, axis=1).max() > 0.2


@pytest.mark.parametrize("name", ["OTTAWA_walking.xml", "CSUOHIO_running.xml"])
def test_lab_positions_are_the_recorded_eight_digit_numbers(sta, name):
    """These samples were made from lab coordinates written with 8 significant digits (mm):
    the reader's lab positions give them back to 1e-9 mm; with gRa transposed they do not."""
    sample = sta(name)
    lab_mm = sample.markers().positions_m.ravel() * 1000
    assert max(abs(v - float(f"{v:.8g}")) for v in lab_mm) < 1e-9
    thigh = sample.segments["thigh"]
    local = np.stack(list(thigh.markers_bone_m.values()), axis=1)
    transposed_mm = (np.einsum("nji,nmj->nmi", thigh.R_lab_bone, local) + thigh.origin_lab_m[:, None]).ravel() * 1000
    assert max(abs(v - float(f"{v:.8g}")) for v in transposed_mm) > 1e-6


def test_sample_is_frozen(ottawa):
    with pytest.raises(ValueError):
        ottawa.segments["thigh"].R_lab_bone[0, 0, 0] = 1.0
    with pytest.raises(ValueError):
        ottawa.segments["thigh"].markers_bone_m["M01"][0, 0] = 1.0
    with pytest.raises(TypeError):
        ottawa.segments["pelvis"] = ottawa.segments["thigh"]


# --- skin markers in the lab -----------------------------------------------------------------


def test_markers_are_the_bone_frame_points_carried_into_the_lab(ottawa, lmam):
    trial = ottawa.markers()
    assert isinstance(trial, MarkerTrial) and trial.rate_hz == 120.0
    assert trial.labels == tuple(f"{s}_M0{i}" for s in ("thigh", "shank") for i in range(1, 5))
    np.testing.assert_array_equal(trial.frame_numbers, np.arange(1, 121))
    # by hand from the file's text: R_shank gRa, gta and mrk/M02 at row 60, R m + t (mm)
    np.testing.assert_allclose(trial.marker("shank_M02")[59], [0.074986671, -0.13813333, 0.25506667], rtol=0, atol=1e-12)
    for sample, segment, label in ((ottawa, "thigh", "M03"), (ottawa, "shank", "M02"), (lmam, "shank", "M17")):
        seg = sample.segments[segment]
        expected = Rotation.from_matrix(seg.R_lab_bone).apply(seg.markers_bone_m[label]) + seg.origin_lab_m
        np.testing.assert_allclose(sample.markers().marker(f"{segment}_{label}"), expected, rtol=0, atol=1e-12)


# --- true knee angles ------------------------------------------------------------------------


def test_truth_angles_match_an_independent_grood_suntay_on_foroit(foroit):
    truth = foroit.truth_angles()
    assert truth.shape == (1328, 3)
    np.testing.assert_allclose(truth, _own_angles(foroit, _foroit_landmarks(foroit), "hip_centre"), rtol=0, atol=1e-9)
    # passive flexion from about full extension to past 90 degrees (frame 688 the most flexed)
    flexion = np.rad2deg(truth[:, 0])
    assert (flexion.min(), flexion.max()) == pytest.approx(FOROIT_FLEXION_RANGE_DEG, abs=0.01)
    assert int(np.argmax(flexion)) == 687


def test_truth_angles_match_an_independent_grood_suntay_on_unibo(sta):
    sample = sta("UNIBO_kneeAgainstGravity.xml")  # gives both HJC and GT: the hip centre is used
    th, sh = sample.segments["thigh"].landmarks_bone_m, sample.segments["shank"].landmarks_bone_m
    bone = {"lateral_epicondyle": th["LE"], "medial_epicondyle": th["ME"], "hip_centre": th["HJC"],
            "lateral_malleolus": sh["LM"], "medial_malleolus": sh["MM"]}
    assert set(sample.landmarks()) == set(bone)
    # UNIBO's gRa are 5e-9 from orthogonal (determinant 1 + 4.8e-9), which scipy's Rotation
    # removes and the reader keeps: the two agree to 1e-8 rad here, not 1e-9
    R = sample.segments["thigh"].R_lab_bone
    assert 1e-9 < np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max() < 1e-8
    np.testing.assert_allclose(sample.truth_angles(), _own_angles(sample, bone, "hip_centre"), rtol=0, atol=1e-8)


@pytest.mark.parametrize("fixture, dimensions", [("ottawa", OTTAWA_DIMENSIONS), ("lmam", LMAM_DIMENSIONS)])
def test_truth_angles_with_nominal_landmarks_match_an_independent_grood_suntay(request, fixture, dimensions):
    sample = request.getfixturevalue(fixture)
    placed = nominal_landmarks(sample, **dimensions)
    np.testing.assert_allclose(sample.truth_angles(placed), _own_angles(sample, placed, "hip_centre"), rtol=0, atol=1e-9)


def test_tibia_fixed_truth_carries_the_reference_knee_centre_with_the_tibia(foroit):
    bone = _foroit_landmarks(foroit)
    default = foroit.truth_angles()
    for k in (0, 687):
        tibia = foroit.truth_angles(tibia_fixed=True, reference_frame=k)
        np.testing.assert_allclose(tibia[k], default[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(tibia, _own_angles(foroit, bone, "hip_centre", knee_in_tibia_at=k), rtol=0, atol=1e-9)
    # the femoral knee centre moves on the tibia as the knee flexes: the two truths part by degrees
    gap = np.rad2deg(np.abs(foroit.truth_angles(tibia_fixed=True) - default).max(axis=0))
    assert gap[0] == pytest.approx(FOROIT_TIBIA_FIXED_GAP_DEG, abs=0.01)
    with pytest.raises(ValueError, match=r"Expected a reference frame in 0-1327, got 1328\."):
        foroit.truth_angles(tibia_fixed=True, reference_frame=1328)


def test_truth_of_a_sample_without_landmarks_needs_placed_ones(ottawa):
    assert not ottawa.has_landmarks
    message = (r"Expected the landmarks probskin's frames need in .*dataSample_OTTAWA_walking\.xml, got none for "
               r"lateral_epicondyle, medial_epicondyle, lateral_malleolus, medial_malleolus, hip_centre or "
               r"greater_trochanter; place them in the bone frame with probskin\.readers\.sta_data\.nominal_landmarks")
    for call in (ottawa.truth_angles, lambda: ottawa.static([0]), ottawa.knee_model, ottawa.landmarks_lab):
        with pytest.raises(ValueError, match=message):
            call()


# --- statics and calibration -----------------------------------------------------------------


def test_static_holds_the_markers_and_true_landmarks_of_its_frames(foroit):
    frames = [100, 700]
    static = foroit.static(frames)
    trial = foroit.markers()
    assert static.labels == (*trial.labels, "LE", "ME", "LM", "MM", "HJC")
    np.testing.assert_array_equal(static.frame_numbers, [101, 701])
    np.testing.assert_allclose(static.time_s, np.array(frames) / 120.0)
    np.testing.assert_array_equal(static.positions_m[:, : len(trial.labels)], trial.positions_m[frames])
    for name, lab in foroit.landmarks_lab().items():
        np.testing.assert_array_equal(static.marker(LANDMARK_LABELS[name]), lab[frames])
    for name, bone in _foroit_landmarks(foroit).items():  # and those are the bone-fixed points
        segment = foroit.segments["shank" if "malleolus" in name else "thigh"]
        np.testing.assert_allclose(static.marker(LANDMARK_LABELS[name]), _to_lab(segment, bone)[frames], rtol=0, atol=1e-12)
    for bad in ([1328], [], [-1]):
        with pytest.raises(ValueError, match=r"Expected frames of FOROIT_hipKneeFlex in 0-1327, got"):
            foroit.static(bad)


def test_calibrating_a_static_gives_the_truth_of_its_frame(foroit, ottawa, lmam):
    cases = [(foroit, None, (0, 687)), (ottawa, nominal_landmarks(ottawa, **OTTAWA_DIMENSIONS), (30, 100)),
             (lmam, nominal_landmarks(lmam, **LMAM_DIMENSIONS), (0, 150))]
    for sample, placed, frames in cases:
        model = sample.knee_model(placed)
        assert model.side == sample.side and model.landmarks["lateral_epicondyle"] == "LE"
        assert tuple(model.segments["shank"]) == sample.cluster_labels("shank")
        truth = sample.truth_angles(placed)
        for k in frames:
            calibration = Calibration.from_static(sample.static([k], placed), model, f"frame{k}")
            np.testing.assert_allclose(calibration.angles, truth[k], rtol=0, atol=1e-6)


# --- nominal landmarks -----------------------------------------------------------------------


@pytest.mark.parametrize("name, at_ankle", [
    ("FOROIT_hipKneeFlex.xml", True), ("UNIBO_stepUp.xml", True), ("CSUOHIO_running.xml", True),
    ("OTTAWA_walking.xml", False), ("OTTAWA_hopping.xml", False), ("LMAM_treadmillWalking.mat", False),
])
def test_shank_origin_is_found_at_the_ankle_or_the_knee(sta, name, at_ankle):
    assert shank_origin_at_ankle(sta(name)) is at_ankle


def test_nominal_landmarks_lie_on_the_bone_axes(sta, ottawa, lmam):
    right = nominal_landmarks(ottawa, **OTTAWA_DIMENSIONS)  # shank origin at the knee
    np.testing.assert_allclose(right["lateral_epicondyle"], [0, 0, 0.047])
    np.testing.assert_allclose(right["medial_epicondyle"], [0, 0, -0.047])
    np.testing.assert_allclose(right["hip_centre"], [0, 0.382, 0])
    np.testing.assert_allclose(right["lateral_malleolus"], [0, -0.41, 0.035])
    np.testing.assert_allclose(right["medial_malleolus"], [0, -0.41, -0.035])
    left = nominal_landmarks(lmam, **LMAM_DIMENSIONS)  # z is the subject's right: lateral is -z
    np.testing.assert_allclose(left["lateral_epicondyle"], [0, 0, -0.045])
    np.testing.assert_allclose(left["lateral_malleolus"], [0, -0.40, -0.035])
    at_ankle = nominal_landmarks(sta("CSUOHIO_running.xml"), **OTTAWA_DIMENSIONS)
    np.testing.assert_allclose(at_ankle["lateral_malleolus"], [0, 0, 0.035])
    np.testing.assert_allclose(at_ankle["medial_malleolus"], [0, 0, -0.035])


@pytest.mark.parametrize("key, value, message", [
    ("thigh_length_m", 382.0, r"Expected a thigh length of 0\.2-0\.7 m, got 382\.0\."),
    ("shank_length_m", math.nan, r"Expected a shank length of 0\.2-0\.7 m, got nan\."),
    ("epicondylar_width_m", 0.0, r"Expected an epicondylar width of 0\.04-0\.16 m, got 0\.0\."),
    ("malleolar_width_m", "0.07", r"Expected a malleolar width of 0\.03-0\.12 m, got '0\.07'\."),
])
def test_nominal_landmarks_refuse_absurd_dimensions(ottawa, key, value, message):
    with pytest.raises(ValueError, match=message):
        nominal_landmarks(ottawa, **{**OTTAWA_DIMENSIONS, key: value})


# --- a lab's files ---------------------------------------------------------------------------


def test_write_lab_writes_files_the_command_line_calibrates(ottawa, tmp_path, capsys):
    placed = nominal_landmarks(ottawa, **OTTAWA_DIMENSIONS)
    keep = list(range(10, 110))
    out = write_lab(ottawa, tmp_path / "lab", {"stance": [30], "swing": [100]}, placed, frames=keep)
    names = {p.name for p in (tmp_path / "lab").iterdir()}
    assert names == {"trial.trc", "static_stance.trc", "static_swing.trc", "model.toml", "truth.csv", "SOURCE.txt",
                     ".probskin-manifest.json"}  # what probskin wrote there: written again, only those are replaced
    assert set(out) == {"trial", "static_stance", "static_swing", "model", "truth"}

    trial = read_trc(out["trial"])
    np.testing.assert_array_equal(trial.frame_numbers, np.array(keep) + 1)
    np.testing.assert_allclose(trial.positions_m, ottawa.markers().positions_m[keep], rtol=0, atol=1e-9)
    static = read_trc(out["static_stance"])
    np.testing.assert_array_equal(static.frame_numbers, [31])
    np.testing.assert_allclose(static.marker("LE"), ottawa.landmarks_lab(placed)["lateral_epicondyle"][[30]], atol=1e-9)

    model = load_model(out["model"])
    assert model.side == "right" and tuple(model.calibrations) == ("stance", "swing")
    assert dict(model.landmarks) == {"lateral_epicondyle": "LE", "medial_epicondyle": "ME", "lateral_malleolus": "LM",
                                     "medial_malleolus": "MM", "hip_centre": "HJC"}

    truth = np.rad2deg(ottawa.truth_angles(placed))
    table = read_csv(out["truth"])
    np.testing.assert_array_equal(table["frame"], np.array(keep) + 1)
    for i, angle in enumerate(("flexion", "adduction", "internal_rotation")):
        np.testing.assert_allclose(table[angle], truth[keep, i], rtol=0, atol=1e-6)
        np.testing.assert_allclose(table[f"{angle}_tibia_fixed"][20], truth[30, i], rtol=0, atol=1e-6)  # frame 31
    assert "doi:10.1016/j.jbiomech.2017.02.004" in (tmp_path / "lab" / "SOURCE.txt").read_text(encoding="utf-8")

    assert cli(["info", out["model"]]) == 0
    printed = capsys.readouterr().out
    assert "(right leg)" in printed
    for name, k in (("stance", 30), ("swing", 100)):
        row = next(line.split() for line in printed.splitlines() if line.split()[:1] == [name])
        np.testing.assert_allclose([float(v) for v in row[-3:]], truth[k], rtol=0, atol=0.051)


def test_write_lab_refuses_frames_outside_the_sample_before_writing(ottawa, tmp_path):
    placed = nominal_landmarks(ottawa, **OTTAWA_DIMENSIONS)
    folder = tmp_path / "lab"
    with pytest.raises(ValueError, match=r"Expected one or more postures \(name -> frames\) for the statics of OTTAWA_walking"):
        write_lab(ottawa, folder, {}, placed)
    with pytest.raises(ValueError, match=r"Expected trial frames of OTTAWA_walking in 0-119, got 120, -1\."):
        write_lab(ottawa, folder, {"stance": [30]}, placed, frames=[0, 120, -1])
    with pytest.raises(ValueError, match=r"Expected frames of OTTAWA_walking in 0-119, got \[200\]"):
        write_lab(ottawa, folder, {"stance": [30], "late": [200]}, placed)
    # a TRC file's frames follow one another: a trial or a static with a jump would not read back
    with pytest.raises(ValueError, match=r"Expected consecutive frames for the trial of OTTAWA_walking, got 0 then 2; "
                                         r"a TRC file's frames follow one another"):
        write_lab(ottawa, folder, {"stance": [30]}, placed, frames=range(0, 120, 2))
    with pytest.raises(ValueError, match=r"Expected consecutive frames for posture 'stance' of OTTAWA_walking, got 31 then 40"):
        write_lab(ottawa, folder, {"swing": [100, 101], "stance": [30, 31, 40]}, placed)
    assert not folder.exists()


# --- refused input ---------------------------------------------------------------------------


def _matrix(rows) -> str:
    return "[" + ";".join(" ".join(repr(float(v)) for v in row) for row in np.atleast_2d(rows)) + "]"


def _segment_xml(tag, gRa, gta, markers, landmarks=None):
    mrk = "".join(f"<{k}>{_matrix(v)}</{k}>" for k, v in markers.items())
    als = "".join(f"<{k}>{_matrix(np.reshape(v, (3, 1)))}</{k}>" for k, v in (landmarks or {}).items())
    return (f"<{tag}><warning>none</warning><gRa>{_matrix(gRa)}</gRa><gta>{_matrix(gta)}</gta><mrk>{mrk}</mrk>"
            + (f"<ALs>{als}</ALs>" if als else "") + f"</{tag}>")


#: A 90-degree turn about the lab's z: the bone's x axis is the lab's y (row-major, columns = axes).
TURN_Z = [0, -1, 0, 1, 0, 0, 0, 0, 1]


def _markers(n, count=3):
    return {f"M0{i}": np.tile([10.0 * i, 20.0, 30.0], (n, 1)) for i in range(1, count + 1)}


def _crafted(tmp_path, n=3, rate="100 Hz", thigh=None, shank=None, name="dataSample_TEST_task.xml"):
    """A small sample in the data set's format: n frames, three markers per segment at
    (10 i, 20, 30) mm, or the segments' XML given."""
    markers = _markers(n)
    thigh = thigh or _segment_xml("R_thigh", np.tile(TURN_Z, (n, 1)), np.tile([100.0, 200.0, 300.0], (n, 1)), markers)
    shank = shank or _segment_xml("R_shank", np.tile(np.eye(3).ravel(), (n, 1)), np.tile([0.0, 0.0, 0.0], (n, 1)), markers)
    info = f"<info><sampling_frequency>{rate}</sampling_frequency></info>" if rate is not None else "<info/>"
    path = tmp_path / name
    path.write_text(f'<?xml version="1.0"?><data>{info}<subj01><trial01>{thigh}{shank}</trial01></subj01></data>',
                    encoding="utf-8")
    return path


def test_a_crafted_sample_reads_row_major_with_columns_the_bone_axes(tmp_path):
    sample = read_sta(_crafted(tmp_path))
    assert (sample.lab, sample.task, sample.rate_hz, sample.n_frames) == ("TEST", "task", 100.0, 3)
    # M01 = (10, 20, 30) mm on a thigh turned 90 degrees about z, origin (100, 200, 300) mm:
    # bone x is lab y, bone y is lab -x
    np.testing.assert_allclose(sample.markers().marker("thigh_M01"), np.tile([0.080, 0.210, 0.330], (3, 1)), atol=1e-15)
    np.testing.assert_allclose(sample.markers().marker("shank_M03"), np.tile([0.030, 0.020, 0.030], (3, 1)), atol=1e-15)
    assert read_sta(_crafted(tmp_path, rate="fast"), rate_hz=50).rate_hz == 50.0


def test_missing_and_unreadable_files_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"Expected an STA open-data sample \(\.xml or \.mat\) at .*nowhere\.xml, got no such file"):
        read_sta(tmp_path / "nowhere.xml")
    with pytest.raises(ValueError, match=r"give one dataSample file"):
        read_sta(tmp_path)
    text = tmp_path / "notes.xml"
    text.write_text("gRa, gta and mrk, but not XML\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"Expected an XML file of the STA open data at .*notes\.xml, got invalid XML"):
        read_sta(text)
    fake = tmp_path / "sample.mat"
    fake.write_text("not a MATLAB file\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"Expected a MATLAB file of the STA open data at .*sample\.mat, got one scipy cannot read"):
        read_sta(fake)
    empty = tmp_path / "empty.xml"
    empty.write_text("<data/>", encoding="utf-8")
    with pytest.raises(ValueError, match=r"Expected a <data> tree with subjects in .*empty\.xml, got an empty document"):
        read_sta(empty)


def test_an_xml_without_subjects_is_refused(tmp_path):
    path = tmp_path / "dataSample_X_y.xml"
    path.write_text("<data><info><sampling_frequency>120 Hz</sampling_frequency></info></data>", encoding="utf-8")
    with pytest.raises(ValueError, match=r"Expected subject 'subj01' in .*dataSample_X_y\.xml, got no subjects\."):
        read_sta(path)


def test_an_absent_subject_or_trial_is_refused(ottawa):
    with pytest.raises(ValueError, match=r"Expected subject 'subj02' in .*dataSample_OTTAWA_walking\.xml, got subj01\."):
        read_sta(ottawa.source, subject="subj02")
    with pytest.raises(ValueError, match=r"Expected trial 'trial02' of subj01 in .*dataSample_OTTAWA_walking\.xml, got trial01\."):
        read_sta(ottawa.source, trial="trial02")


@pytest.mark.parametrize("task", ["kneeFlex", "hipAxialRot", "stepUp", "treadmillWalking"])
def test_unimelb_samples_give_angles_only_and_are_refused(task):
    path = STA / f"dataSample_UNIMELB_{task}.xml"
    if not path.is_file():
        pytest.skip(f"{path.name} not in {STA}")
    with pytest.raises(ValueError, match=r"Expected a bone pose \(gRa\) for .*/L_thigh, got none; this sample gives no "
                                         r"bone poses and cannot be read as markers with truth\."):
        read_sta(path)


def test_foroit_hip_funct_has_no_shank_markers_and_is_refused():
    path = STA / "dataSample_FOROIT_hipFunct.xml"
    if not path.is_file():
        pytest.skip(f"{path.name} not in {STA}")
    with pytest.raises(ValueError, match=r"Expected 3 or more skin markers on the shank in .*hipFunct\.xml:subj01/trial01, got 0; "
                                         r"this sample cannot be estimated\."):
        read_sta(path)


@pytest.mark.parametrize("thigh, message", [
    (_segment_xml("R_thigh", np.tile(2 * np.eye(3).ravel(), (3, 1)), np.zeros((3, 3)), _markers(3)),
     r"Expected rotation matrices in .*R_thigh/gRa, got matrices 3 from orthogonal or reflections"),
    (_segment_xml("R_thigh", np.tile(np.diag([1.0, 1.0, -1.0]).ravel(), (3, 1)), np.zeros((3, 3)), _markers(3)),
     r"Expected rotation matrices in .*R_thigh/gRa, got matrices 0 from orthogonal or reflections"),
    (_segment_xml("R_thigh", np.tile(np.eye(3).ravel()[:8], (3, 1)), np.zeros((3, 3)), _markers(3)),
     r"Expected 9 columns in .*R_thigh/gRa, got an array of shape \(3, 8\)"),
    (_segment_xml("R_thigh", np.tile(np.eye(3).ravel(), (3, 1)), np.zeros((2, 3)), _markers(3)),
     r"Expected as many origins as orientations in .*R_thigh, got 2 and 3"),
    (_segment_xml("R_thigh", np.tile(np.eye(3).ravel(), (3, 1)), np.zeros((3, 3)), {**_markers(3), "M04": np.zeros((4, 3))}),
     r"Expected 3 frames of marker M04 in .*R_thigh, got 4"),
    (_segment_xml("R_thigh", np.tile(np.eye(3).ravel(), (4, 1)), np.zeros((4, 3)), _markers(4)),
     r"Expected the same number of frames in every segment of .*, got \[3, 4\]"),
    (_segment_xml("R_thigh", np.tile(np.eye(3).ravel(), (3, 1)), np.zeros((3, 3)), _markers(3, count=2)),
     r"Expected 3 or more skin markers on the thigh in .*, got 2; this sample cannot be estimated"),
    (_segment_xml("L_thigh", np.tile(np.eye(3).ravel(), (3, 1)), np.zeros((3, 3)), _markers(3)),
     r"Expected thigh and shank of one side \(R_ or L_\) in .*, got tags L_thigh, R_shank"),
])
def test_malformed_segments_are_refused(tmp_path, thigh, message):
    with pytest.raises(ValueError, match=message):
        read_sta(_crafted(tmp_path, thigh=thigh))


def test_malformed_text_and_rates_are_refused(tmp_path):
    bad = "<R_thigh><gRa>[1 0 0 0 1 0 0 0 x]</gRa><gta>[0 0 0]</gta></R_thigh>"
    with pytest.raises(ValueError, match=r"Expected numbers in .*R_thigh/gRa, got 'x'"):
        read_sta(_crafted(tmp_path, n=1, thigh=bad))
    ragged = "<R_thigh><gRa>[1 0 0 0 1 0 0 0 1;1 0 0]</gRa><gta>[0 0 0]</gta></R_thigh>"
    with pytest.raises(ValueError, match=r"Expected rows of equal length in .*R_thigh/gRa, got lengths \[3, 9\]"):
        read_sta(_crafted(tmp_path, n=1, thigh=ragged))
    with pytest.raises(ValueError, match=r"Expected a sampling rate such as '120 Hz' in the sampling_frequency of .*, got 'fast'; "
                                         r"pass rate_hz= to read_sta"):
        read_sta(_crafted(tmp_path, rate="fast"))
    with pytest.raises(ValueError, match=r"Expected a sampling_frequency in the info of .*, got none; pass rate_hz="):
        read_sta(_crafted(tmp_path, rate=None))
