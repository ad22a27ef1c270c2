"""The side check: a model whose side the static's geometry contradicts is refused, or warned about."""

import dataclasses
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from _paths import STATICS, real_file, real_path

from probskin.calibration import Calibration, calibrate
from probskin.config.model import CalibrationSource, KneeModel, parse_model
from probskin.init_model import propose_model
from probskin.init_text import model_text
from probskin.readers.trial import MarkerTrial
from probskin.sides import STANDING_ADDUCTION_DEG, SideWarning


def _standing(pelvis=True, feet=True, hip_shift=0.0):
    """A subject standing in the lab (x anterior, y up, z right): pelvis, feet and a marked right leg."""
    kjc, ajc = np.array([0.0, 0.5, 0.1]), np.array([0.0, 0.1, 0.1])
    points = {"RGT": kjc + [0.0, 0.42, hip_shift], "RLE": kjc + [0, 0, 0.05], "RME": kjc - [0, 0, 0.05],
              "RLM": ajc + [0, 0, 0.035], "RMM": ajc - [0, 0, 0.035],
              "T1": kjc + [0.06, 0.20, 0.03], "T2": kjc + [0.07, 0.12, -0.02], "T3": kjc + [0.02, 0.15, 0.07],
              "S1": kjc + [0.05, -0.10, 0.03], "S2": kjc + [0.06, -0.20, -0.01], "S3": kjc + [0.01, -0.15, 0.06]}
    if pelvis:
        points |= {"RASI": np.array([0.06, 1.0, 0.13]), "LASI": np.array([0.06, 1.0, -0.13]),
                   "SACR": np.array([-0.1, 1.02, 0.0])}
    if feet:
        points |= {"RHEE": ajc + [-0.05, -0.05, 0.0], "RTOE": ajc + [0.15, -0.07, 0.01]}
    labels = list(points)
    positions = np.broadcast_to(np.stack([points[k] for k in labels]), (20, len(labels), 3))
    return MarkerTrial.from_arrays(labels, positions, 100.0, source="static.trc")


def _model(side="right"):
    return KneeModel(side=side, landmarks={"lateral_epicondyle": "RLE", "medial_epicondyle": "RME",
                                           "lateral_malleolus": "RLM", "medial_malleolus": "RMM",
                                           "greater_trochanter": "RGT"},
                     segments={"thigh": ("T1", "T2", "T3"), "shank": ("S1", "S2", "S3")},
                     calibrations={"standing": CalibrationSource("standing", Path("static.trc"))})


def _calibrate(trial, model):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cal = Calibration.from_static(trial, model, "standing")
    return cal, [w for w in caught if issubclass(w.category, SideWarning)]


def test_the_right_side_passes_without_a_warning():
    cal, side_warnings = _calibrate(_standing(), _model())
    assert not side_warnings
    np.testing.assert_allclose(cal.angles[1:], 0.0, atol=1e-6)


def test_the_wrong_side_is_refused_where_the_pelvis_shows_it():
    # side = "left" on a right leg's markers: the frames turn half a turn about the long axis, which the
    # angles alone barely show (flexion and rotation change sign, adduction stays)
    with pytest.raises(ValueError, match=r"Expected the left leg's markers in calibration 'standing' \(static\.trc\), "
                                         r"got markers that look like a right leg's: the pelvis \(RASI, LASI, SACR\) "
                                         r"puts the lateral markers of the epicondyles and malleoli \('RLE', 'RLM'\) to "
                                         r"the subject's right of the medial ones, which on a left leg is the medial "
                                         r"side; set side = \"right\" in the model file, or swap its lateral and "
                                         r"medial labels\.$"):
        Calibration.from_static(_standing(), _model("left"), "standing")


def test_every_lateral_and_medial_label_swapped_is_refused_alike():
    swapped = dataclasses.replace(_model(), landmarks={"lateral_epicondyle": "RME", "medial_epicondyle": "RLE",
                                                      "lateral_malleolus": "RMM", "medial_malleolus": "RLM",
                                                      "greater_trochanter": "RGT"})
    with pytest.raises(ValueError, match=r"look like a left leg's: .*\('RME', 'RMM'\).*swap its lateral and medial"):
        Calibration.from_static(_standing(), swapped, "standing")


def test_the_foot_alone_is_weaker_evidence_and_warns():
    _, side_warnings = _calibrate(_standing(pelvis=False), _model("left"))
    assert len(side_warnings) == 1
    assert str(side_warnings[0].message).startswith(
        "The markers of calibration 'standing' (static.trc) may be a right leg's, not the model's left: the foot "
        "(RHEE to RTOE) puts the lateral markers")
    _, side_warnings = _calibrate(_standing(pelvis=False), _model("right"))
    assert not side_warnings


def test_without_pelvis_or_foot_there_is_no_evidence_and_no_check():
    cal, side_warnings = _calibrate(_standing(pelvis=False, feet=False), _model("left"))
    assert not side_warnings and cal.side == "left"


def test_a_standing_adduction_no_knee_shows_warns():
    # a proximal landmark 0.14 m medial of the knee tilts the thigh's axis by some 20 deg
    cal, side_warnings = _calibrate(_standing(hip_shift=-0.2), _model())
    assert abs(np.rad2deg(cal.angles[1])) > STANDING_ADDUCTION_DEG
    assert len(side_warnings) == 1 and "deg of knee adduction, more than the 15 deg a standing knee shows" in str(
        side_warnings[0].message)


# --- real statics: six marker sets, three vendors and tools -----------------------------------

REAL = [STATICS / name for name in ("pycgm_pig_static.c3d", "btk_pig_calibration.c3d", "btk_plates_static.c3d",
                                    "qualisys_cgm2_static.c3d", "rajagopal_static.trc")]


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("static", [*REAL, pytest.param(real_path("gait2354_subject01/subject01_static.trc"),
                                                        marks=real_file("gait2354_subject01/subject01_static.trc"))],
                         ids=lambda p: getattr(p, "name", str(p)))
def test_real_statics_pass_on_their_side_and_are_refused_on_the_other(static, side):
    proposal = propose_model(static, side)
    text = model_text(proposal, Path("/") / "model.toml")
    model = parse_model(tomllib.loads(text), base_dir=Path("/"), source="model.toml")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        calibrate(model)
    assert not [w for w in caught if issubclass(w.category, SideWarning)]
    other = "left" if side == "right" else "right"
    flipped = parse_model(tomllib.loads(text.replace(f'side = "{side}"', f'side = "{other}"', 1)), base_dir=Path("/"),
                          source="model.toml")
    with pytest.raises(ValueError, match=rf"Expected the {other} leg's markers in calibration .* got markers that look "
                                         rf"like a {side} leg's: the pelvis \(.*\) puts the lateral markers of the "
                                         rf"epicondyles and malleoli .* set side = \"{side}\""):
        calibrate(flipped)
