"""Plug-in Gait's virtual landmarks: the chord function, mirrors, a KAD's apex, and their uncertainty."""

import dataclasses
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
from _helpers import model_from_text
from scipy.spatial.transform import Rotation

from probskin.calibration import Calibration, PlausibilityWarning
from probskin.config.model import load_model, write_model
from probskin.kinematics.virtual import chord_centre, chord_offset_m, kad_apex, mirror
from probskin.landmark_sources import STEP_M, WAND_SD_MM, WIDTH_SD_MM
from probskin.readers.trc import write_trc
from probskin.readers.trial import MarkerTrial


def test_the_chord_reproduces_pycgms_published_example():
    # pyCGM's findJointC docstring (cadop/pyCGM, pyCGM_Single/pyCGM.py): wand a, hip b, knee marker c,
    # delta 59.5 mm give the knee centre [396.25, 347.92, 518.63] mm; an independent implementation
    a, b, c = [468.14, 325.09, 673.12], [355.90, 365.38, 940.69], [452.35, 329.06, 524.77]
    centre = chord_centre(np.array(b) / 1000, np.array(c) / 1000, np.array(a) / 1000, 0.0595) * 1000
    np.testing.assert_allclose(centre, [396.25, 347.92, 518.63], atol=0.006)


def test_the_chord_centre_is_in_the_plane_at_the_offset_perpendicular_and_away_from_the_wand():
    rng = np.random.default_rng(4)
    n = 200
    lateral = rng.normal(0, 0.2, (n, 3))
    proximal = lateral + rng.normal(0, 1, (n, 3)) * 0.3 + [0, 0.4, 0]
    wand = lateral + 0.5 * (proximal - lateral) + rng.normal(0, 0.08, (n, 3))
    d = rng.uniform(0.03, 0.08, n)
    J = chord_centre(proximal, lateral, wand, d)
    np.testing.assert_allclose(np.linalg.norm(J - lateral, axis=1), d, rtol=1e-10)
    np.testing.assert_allclose(np.sum((J - lateral) * (proximal - J), axis=1), 0.0, atol=1e-12)
    normal = np.cross(proximal - lateral, wand - lateral)
    np.testing.assert_allclose(np.sum((J - lateral) * normal, axis=1), 0.0, atol=1e-12)  # coplanar
    side = lambda p: np.sum(np.cross(proximal - lateral, p - lateral) * normal, axis=1)  # noqa: E731
    assert np.all(side(J) * side(wand) < 0)


def test_the_chord_refuses_an_offset_too_long_and_a_wand_on_the_line_and_keeps_gaps_to_their_frames():
    P, L = np.array([0.0, 0.4, 0.0]), np.array([0.05, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"Expected the chord function's offset .* to be shorter than the distance "
                                         r"from the lateral marker to the proximal joint centre"):
        chord_centre(P, L, np.array([0.1, 0.2, 0.0]), 0.5)
    with pytest.raises(ValueError, match=r"Expected the wand marker of the chord function off the line"):
        chord_centre(P, L, 0.5 * (P + L), 0.05)
    wand = np.array([[0.12, 0.2, 0.0], [np.nan, 0.2, 0.0], [0.12, 0.2, 0.0]])
    J = chord_centre(np.tile(P, (3, 1)), np.tile(L, (3, 1)), wand, 0.05)
    assert np.isnan(J[1]).all() and np.isfinite(J[[0, 2]]).all()
    np.testing.assert_allclose(mirror(L, J[0]), [-0.05, 0.0, 0.0], atol=1e-12)
    assert chord_offset_m(100.0) == pytest.approx(0.057) and chord_offset_m(100.0, 0.0) == pytest.approx(0.05)


def test_the_kad_apex_is_the_corner_of_its_three_arms_on_the_limbs_side():
    for seed in range(5):
        R = Rotation.random(random_state=seed).as_matrix()
        apex, arm = np.array([0.1, 0.5, 0.2]), 0.1016  # the MLS KAD: markers 5.66 in (143.8 mm) apart
        kax, kd1, kd2 = apex + arm * R.T
        inside = apex - 0.06 * R.T.sum(axis=0) / np.sqrt(3)  # the knee centre, behind the apex
        for first, second in ((kd1, kd2), (kd2, kd1)):
            np.testing.assert_allclose(kad_apex(kax, first, second, inside), apex, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(kax - kd1), 0.1437, atol=1e-4)
    with pytest.raises(ValueError, match=r"Expected the three knee alignment device markers to be apart"):
        kad_apex(kax, kax + 1e-4, kd2, inside)


# --- a standing leg with Plug-in Gait's markers, whose chord gives the true knee centre -----------

PIG = """\
side = "right"
[landmarks]
hip_centre = "RHJC"
lateral_epicondyle = "RKNE"
medial_epicondyle  = "R_medial_epicondyle"
lateral_malleolus  = "RANK"
medial_malleolus   = "R_medial_malleolus"
[segments]
thigh = ["RHJC", "RTHI", "RKNE"]
shank = ["R_knee_centre", "RTIB", "RANK"]
[calibrations]
standing = "static.trc"
[virtual.R_knee_centre]
chord = ["RHJC", "RKNE", "RTHI"]
width_mm = 86.0
[virtual.R_medial_epicondyle]
mirror = ["RKNE", "R_knee_centre"]
[virtual.R_ankle_centre]
chord = ["R_knee_centre", "RANK", "RTIB"]
width_mm = 56.0
marker_diameter_mm = 14.0
[virtual.R_medial_malleolus]
mirror = ["RANK", "R_ankle_centre"]
"""


def _leg(R=np.eye(3)):
    """A right leg in a pose ``R``: hip, knee and ankle centres on one line, the medial markers
    where the chord puts them (knee width 86 + 14 mm, ankle 56 + 14 mm), wands lateral."""
    kjc, ajc, hjc = np.zeros(3), np.array([0, -0.40, 0.0]), np.array([0, 0.42, 0.0])
    lateral = np.array([0.0, 0.0, 1.0])
    points = {"RHJC": hjc, "RKNE": kjc + 0.05 * lateral, "RME": kjc - 0.05 * lateral, "RANK": ajc + 0.035 * lateral,
              "RMM": ajc - 0.035 * lateral, "RTHI": np.array([0.0, 0.22, 0.11]), "RTIB": np.array([0.0, -0.2, 0.1]),
              "RTC1": np.array([0.06, 0.2, 0.03]), "RTC2": np.array([0.07, 0.12, -0.02]),
              "RTC3": np.array([0.02, 0.15, 0.07])}
    labels = list(points)
    positions = np.stack([R @ points[k] for k in labels]) + [0.3, 0.9, 0.1]
    return MarkerTrial.from_arrays(labels, np.broadcast_to(positions, (20, len(labels), 3)), 100.0, source="static.trc")


def _pig(tmp_path, trial=None, text=PIG):
    return model_from_text(tmp_path, text, {"static.trc": trial or _leg()})


def test_chord_landmarks_give_the_frames_the_medial_markers_give(tmp_path):
    R = Rotation.from_euler("yxz", [25, 4, -3], degrees=True).as_matrix()
    trial = _leg(R)
    pig = _pig(tmp_path, trial)
    medial = dataclasses.replace(pig, landmarks={**pig.landmarks, "medial_epicondyle": "RME", "medial_malleolus": "RMM"},
                                 virtual={}, segments={"thigh": ("RTC1", "RTC2", "RTC3"), "shank": ("RTIB", "RANK", "RMM")})
    a, b = Calibration.from_static(trial, pig, "standing"), Calibration.from_static(trial, medial, "standing")
    np.testing.assert_allclose(a.R_lab_thigh, b.R_lab_thigh, atol=1e-9)
    np.testing.assert_allclose(a.R_lab_shank, b.R_lab_shank, atol=1e-9)
    np.testing.assert_allclose(a.kjc_lab, b.kjc_lab, atol=1e-9)
    np.testing.assert_allclose(a.angles, 0.0, atol=1e-9)
    for key in b.landmarks_local:  # the mirrored points stand where the medial markers are: the axis keeps its length
        np.testing.assert_allclose(a.landmarks_local[key], b.landmarks_local[key], atol=1e-9)


def test_the_model_file_round_trips_chords_mirrors_and_kads(tmp_path):
    text = PIG + textwrap.dedent("""\
        [virtual.R_kad_apex]
        kad = ["RKAX", "RKD1", "RKD2"]
        toward = ["RHJC", "RANK"]
        [virtual.R_kad_centre]
        chord = ["RHJC", "R_kad_apex", "RKAX"]
        width_mm = 86.0
        width_sd_mm = 3.0
        wand_sd_mm = 4.0
        """)
    model = _pig(tmp_path, text=text)
    kad = model.virtual["R_kad_apex"]
    assert kad.kind == "kad" and kad.inputs == ("RKAX", "RKD1", "RKD2", "RHJC", "RANK")
    chord = model.virtual["R_kad_centre"]
    assert (chord.width_mm, chord.marker_diameter_mm, chord.width_sd_mm, chord.wand_sd_mm) == (86.0, None, 3.0, 4.0)
    write_model(tmp_path / "again.toml", model)
    assert load_model(tmp_path / "again.toml") == model


def test_chord_landmarks_move_with_their_sources_as_their_sensitivities_say(tmp_path):
    # each source moved in the static: the re-calibrated landmarks move by the sensitivity times the move
    trial = _leg(Rotation.from_euler("yx", [30, 5], degrees=True).as_matrix())
    model = _pig(tmp_path, trial)
    cal = Calibration.from_static(trial, model, "standing")
    sources = cal.landmark_sources
    assert set(sources.jacobians) == set(cal.landmarks_local)
    assert set(sources.jacobians["medial_epicondyle"]) == {"lateral_epicondyle", "hip_centre", "R_knee_centre:wand",
                                                           "R_knee_centre:width"}
    assert dict(sources.sd_mm) == {"R_knee_centre:wand": WAND_SD_MM, "R_knee_centre:width": WIDTH_SD_MM,
                                   "R_ankle_centre:wand": WAND_SD_MM, "R_ankle_centre:width": WIDTH_SD_MM}
    move = np.array([1.0, -0.6, 0.8]) * 1e-3
    for label, source in (("RKNE", "lateral_epicondyle"), ("RTHI", "R_knee_centre:wand"), ("RHJC", "hip_centre")):
        positions = np.array(trial.positions_m)
        positions[:, trial.index(label)] += move
        moved = Calibration.from_static(MarkerTrial.from_arrays(trial.labels, positions, 100.0), model, "standing")
        # the re-calibration also moves the frame; the sensitivity holds the landmark in the static's frame
        expected = cal.R_lab_thigh.T @ (moved.R_lab_thigh @ moved.landmarks_local["medial_epicondyle"] + moved.kjc_lab
                                        - cal.R_lab_thigh @ cal.landmarks_local["medial_epicondyle"] - cal.kjc_lab)
        np.testing.assert_allclose(sources.jacobians["medial_epicondyle"][source] @ move, expected, rtol=0.02, atol=2e-6)
        assert np.abs(expected).max() > 2e-4  # the move matters
    wider = dataclasses.replace(model.virtual["R_knee_centre"], width_mm=86.0 + 1.0)
    moved = Calibration.from_static(trial, dataclasses.replace(model, virtual={**model.virtual, "R_knee_centre": wider}),
                                    "standing")
    me = lambda c: c.R_lab_thigh @ c.landmarks_local["medial_epicondyle"] + c.kjc_lab  # noqa: E731
    np.testing.assert_allclose(sources.jacobians["medial_epicondyle"]["R_knee_centre:width"][:, 0] * 1e-3,
                               cal.R_lab_thigh.T @ (me(moved) - me(cal)), atol=2e-6)
    assert STEP_M < 1e-3


def test_drawn_offsets_share_their_sources_between_landmarks(tmp_path):
    trial = _leg()
    cal = Calibration.from_static(trial, _pig(tmp_path, trial), "standing")
    draws = cal.landmark_sources.draw({"lateral_epicondyle": 6.0, "hip_centre": 10.0, "lateral_malleolus": 4.0},
                                      40000, np.random.default_rng(0))
    np.testing.assert_allclose(draws["lateral_epicondyle"].std(axis=0), 6e-3, rtol=0.03)
    lateral, medial = draws["lateral_epicondyle"], draws["medial_epicondyle"]
    # KNE's error moves the chord's centre with it: the mirrored epicondyle follows along the thigh's axis
    assert np.corrcoef(lateral[:, 1], medial[:, 1])[0, 1] > 0.6
    # the axis's length changes only by the width's error (the chord keeps KNE at the offset from the centre)
    width = np.linalg.norm(cal.landmarks_local["lateral_epicondyle"] + lateral - cal.landmarks_local["medial_epicondyle"]
                           - medial, axis=1)
    assert abs(np.std(width) * 1000 - WIDTH_SD_MM) < 1.5


# --- the landmark part of the band: chord landmarks against real medial markers -------------------------

@pytest.fixture(scope="module")
def simulated_pig():
    """A simulated subject (no artefact, no noise) whose statics also carry Plug-in Gait's wands: the thigh
    wand 11 cm lateral of the trochanter-knee line (a lever of the pyCGM and BTK statics' 58-112 mm), the
    shank wand 8 cm lateral of the knee-ankle line."""
    from probskin.simulate import SimOptions, Subject

    rng = np.random.default_rng(11)
    subject = Subject.random(rng, SimOptions(sta="zero", noise_mm=0.0))
    medial = subject.model(Path("memory"))
    L = medial.landmarks

    def with_wands(trial):
        P = {k: trial.marker(L[k]) for k in L}
        unit = lambda v: v / np.linalg.norm(v, axis=1, keepdims=True)  # noqa: E731
        lat_knee = unit(P["lateral_epicondyle"] - P["medial_epicondyle"])
        lat_ankle = unit(P["lateral_malleolus"] - P["medial_malleolus"])
        kjc = 0.5 * (P["lateral_epicondyle"] + P["medial_epicondyle"])
        thi = 0.5 * (P["greater_trochanter"] + P["lateral_epicondyle"]) + 0.11 * lat_knee
        tib = 0.5 * (kjc + P["lateral_malleolus"]) + 0.08 * lat_ankle
        return trial.with_markers(["RTHI", "RTIB"], np.stack([thi, tib], axis=1))

    statics = {p: with_wands(subject.static(p, rng)) for p in ("extended", "flexed")}
    motion, _ = subject.motion("flexion_2s", rng)
    return medial, statics, motion.window(30, 55)


def _pig_model(medial, statics, wand_sd_mm):
    from probskin.config.model import VirtualPoint

    L, ext = medial.landmarks, statics["extended"]
    width = lambda a, b: 1000 * float(np.linalg.norm(np.mean(ext.marker(L[a]) - ext.marker(L[b]), axis=0)))  # noqa: E731
    chord = dict(marker_diameter_mm=0.0, wand_sd_mm=wand_sd_mm)  # the widths between the markers' centres
    virtual = {
        "KJC": VirtualPoint("KJC", "chord", (L["greater_trochanter"], L["lateral_epicondyle"], "RTHI"),
                            width_mm=width("lateral_epicondyle", "medial_epicondyle"), **chord),
        "ME_v": VirtualPoint("ME_v", "mirror", (L["lateral_epicondyle"], "KJC")),
        "AJC": VirtualPoint("AJC", "chord", ("KJC", L["lateral_malleolus"], "RTIB"),
                            width_mm=width("lateral_malleolus", "medial_malleolus"), **chord),
        "MM_v": VirtualPoint("MM_v", "mirror", (L["lateral_malleolus"], "AJC")),
    }
    return dataclasses.replace(medial, landmarks={**L, "medial_epicondyle": "ME_v", "medial_malleolus": "MM_v"},
                               virtual=virtual)


def _knee_centre_output(medial):
    """The workaround the chord replaces: the medial landmarks mapped on the lab's joint centres."""
    from probskin.config.model import VirtualPoint

    L = medial.landmarks
    virtual = {"KJC": VirtualPoint("KJC", "midpoint", (L["lateral_epicondyle"], L["medial_epicondyle"])),
               "AJC": VirtualPoint("AJC", "midpoint", (L["lateral_malleolus"], L["medial_malleolus"]))}
    return dataclasses.replace(medial, landmarks={**L, "medial_epicondyle": "KJC", "medial_malleolus": "AJC"},
                               virtual=virtual)


def _landmark_band_sd(model, statics, motion):
    """The landmark part's SD (deg, median over frames) of the MAP of ``motion`` with ``model``'s two postures."""
    from probskin.estimation import estimate
    from probskin.inference import DEFAULT_TAU
    from probskin.inference.discrepancy import DiscrepancyPrior, Perturbations, part_sds, prior_landmark_offsets
    from probskin.inference.posterior import build_posterior, knee_centre_sensitivity, noise_sigma
    from probskin.shapes import ShapeModel

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlausibilityWarning)  # the workaround's halved epicondylar axis
        cals = [Calibration.from_static(statics[n], model, n) for n in ("extended", "flexed")]
    shape = ShapeModel.from_calibrations(cals)
    est = estimate(motion, cals, method="proposed")
    observed = motion.select([*shape.labels["thigh"], *shape.labels["shank"]])
    post = build_posterior(est, observed, shape, noise_sigma(est, cals), DEFAULT_TAU)
    angles = post.evaluate(post.center[None], outputs=("angles",))["angles"][0]
    S = knee_centre_sensitivity(post, shape, DEFAULT_TAU)
    n_draws, n = 3000, angles.shape[0]
    offsets = prior_landmark_offsets(DiscrepancyPrior(), cals, n_draws, np.random.default_rng(3))
    zero = np.zeros((n_draws, n, 2, 3))
    sd = part_sds(np.broadcast_to(angles, (n_draws, n, 3)), angles, S, shape, cals,
                  Perturbations(zero, zero, offsets))["landmarks"]
    return np.rad2deg(np.median(sd, axis=0))


def test_the_landmark_part_with_chord_landmarks_is_no_wider_than_with_medial_markers(simulated_pig):
    # the same SDs: every placed or palpated point 6 mm per coordinate as an epicondyle (the wand too), the
    # trochanter 10 mm, the malleoli 4 mm, the widths 5 mm
    medial, statics, motion = simulated_pig
    with_medial = _landmark_band_sd(medial, statics, motion)
    with_chord = _landmark_band_sd(_pig_model(medial, statics, wand_sd_mm=6.0), statics, motion)
    workaround = _landmark_band_sd(_knee_centre_output(medial), statics, motion)
    # internal rotation, where the landmark part is largest (and the workaround doubled it): no wider
    assert with_chord[2] <= with_medial[2]
    assert workaround[2] > 1.8 * with_medial[2]
    # flexion and adduction: the knee centre rests on KNE alone instead of the mean of two markers, so these
    # parts are up to a fifth wider (a third of a degree here), never the workaround's doubling
    assert np.all(with_chord[:2] <= 1.25 * with_medial[:2])


def test_init_reads_a_kad_static_whose_apex_stands_in_for_the_knee_marker(tmp_path):
    # a KAD static: the device's three markers instead of KNE; the walks have KNE where the apex was
    from probskin.cli import main
    from probskin.init_model import propose_model

    R = Rotation.from_euler("yx", [20, 3], degrees=True).as_matrix()
    leg = _leg(R)
    apex = leg.marker("RKNE")
    x, y, z = R[:, 0], R[:, 1], R[:, 2]
    arm = 0.1016
    kad = np.stack([apex + arm * z, apex + arm * (x + y) / np.sqrt(2), apex + arm * (x - y) / np.sqrt(2)], axis=1)
    keep = [label for label in leg.labels if label not in ("RKNE", "RME", "RMM", "RTC1", "RTC2", "RTC3")]
    static = MarkerTrial.from_arrays(keep, leg.select(keep), 100.0).with_markers(["RKAX", "RKD1", "RKD2"], kad)
    write_trc(tmp_path / "static.trc", static)
    walk = [label for label in leg.labels if label not in ("RME", "RMM")]
    write_trc(tmp_path / "walk.trc", MarkerTrial.from_arrays(walk, leg.select(walk), 100.0))
    proposal = propose_model(tmp_path / "static.trc", knee_width_mm=86.0, ankle_width_mm=56.0)
    model = proposal.model
    assert model.landmarks["lateral_epicondyle"] == "RKNE" and model.virtual["RKNE"].kind == "kad"
    assert model.virtual["R_knee_kad_centre"].inputs == ("RHJC", "RKNE", "RKAX")  # the device's axis as the wand
    assert model.virtual["R_knee_centre"].inputs == ("RHJC", "RKNE", "RTHI")  # the walks' knee centre
    assert model.segments == {"thigh": ("RTHI", "RKNE", "RHJC"), "shank": ("RTIB", "RANK", "R_knee_centre")}
    cal = Calibration.from_static(static, model, "standing")
    np.testing.assert_allclose(cal.angles, 0.0, atol=1e-9)  # the apex and the device's axis: the knee's
    np.testing.assert_allclose(cal.R_lab_thigh, R, atol=1e-9)
    out = tmp_path / "model.toml"
    assert main(["init", str(tmp_path / "static.trc"), "--knee-width", "86", "--ankle-width", "56", "--out",
                 str(out)]) == 0
    assert main(["estimate", str(out), str(tmp_path / "walk.trc"), "--method", "lu", "--out", str(tmp_path / "lu")]) == 0
