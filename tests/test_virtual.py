"""Virtual points: the regressions' known answers, gaps, and their use by calibration and the CLI."""


import numpy as np
import pytest
from _helpers import model_from_text
from scipy.spatial.transform import Rotation

from probskin.calibration import Calibration, read_trial, with_virtual_points
from probskin.cli import main
from probskin.config.model import VIRTUAL_METHODS
from probskin.kinematics.virtual import HIP_REGRESSIONS, hip_joint_centre, midpoint, pelvic_frame
from probskin.readers.trc import write_trc
from probskin.readers.trial import MarkerTrial

PW, PD = 0.26, 0.16  # m
#: Pelvis markers with the pelvic frame equal to the lab frame, origin at mid-ASIS = 0.
PELVIS = {"RASI": [0.0, 0.0, PW / 2], "LASI": [0.0, 0.0, -PW / 2], "SACR": [-PD, 0.0, 0.0]}
#: The published equations, written out independently of the module's coefficient table (m).
EXPECTED = {
    ("harrington2007", "right"): [-0.24 * PD - 0.0099, -0.30 * PW - 0.0109, 0.33 * PW + 0.0073],
    ("harrington2007", "left"): [-0.24 * PD - 0.0099, -0.30 * PW - 0.0109, -(0.33 * PW + 0.0073)],
    ("bell1990", "right"): [-0.19 * PW, -0.30 * PW, 0.36 * PW],
    ("bell1990", "left"): [-0.19 * PW, -0.30 * PW, -0.36 * PW],
}


def _posed(rng, n_frames=6):
    """The pelvis markers moved by a random rigid motion per frame."""
    R = Rotation.random(n_frames, random_state=rng.integers(1 << 30)).as_matrix()
    t = rng.uniform(-1, 1, (n_frames, 3))
    moved = {k: np.einsum("fij,j->fi", R, np.array(v)) + t for k, v in PELVIS.items()}
    return moved, R, t


def test_model_file_and_kinematics_know_the_same_methods():
    assert set(VIRTUAL_METHODS) == set(HIP_REGRESSIONS)


@pytest.mark.parametrize("method, side", list(EXPECTED))
def test_hip_centre_is_the_published_equation_in_the_pelvic_frame(method, side):
    rng = np.random.default_rng(1)
    m, R, t = _posed(rng)
    hjc = hip_joint_centre(method, m["RASI"], m["LASI"], m["SACR"], side)
    local = np.einsum("fji,fj->fi", R, hjc - t)
    np.testing.assert_allclose(local, np.broadcast_to(EXPECTED[method, side], local.shape), atol=1e-12)


def test_pelvic_frame_is_right_handed_with_the_project_axis_names():
    rng = np.random.default_rng(2)
    m, R, t = _posed(rng)
    R_pelvis, origin = pelvic_frame(m["RASI"], m["LASI"], m["SACR"])
    np.testing.assert_allclose(R_pelvis, R, atol=1e-12)  # x anterior, y superior, z right
    np.testing.assert_allclose(np.linalg.det(R_pelvis), 1.0)
    np.testing.assert_allclose(origin, t, atol=1e-12)


def test_sacrum_off_the_pelvic_plane_only_orients_x():
    right, left = np.array([0.0, 0.0, PW / 2]), np.array([0.0, 0.0, -PW / 2])
    sacrum = np.array([-PD, 0.05, 0.02])  # above the ASIS line's plane, off-centre
    R, _ = pelvic_frame(right, left, sacrum)
    np.testing.assert_allclose(R[:, 2], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(R[:, 0], [PD, -0.05, 0] / np.hypot(PD, 0.05), atol=1e-12)
    hjc = hip_joint_centre("harrington2007", right, left, sacrum, "right")
    depth = np.linalg.norm(sacrum)  # PD is the full distance to the mid-PSIS point
    np.testing.assert_allclose(hjc @ R[:, 0], -0.24 * depth - 0.0099, atol=1e-12)


def test_gaps_give_nan_only_in_their_frames():
    rng = np.random.default_rng(3)
    m, _, _ = _posed(rng)
    m["SACR"][2] = np.nan
    m["RASI"][4, 1] = np.nan
    hjc = hip_joint_centre("harrington2007", m["RASI"], m["LASI"], m["SACR"], "right")
    assert np.isnan(hjc[[2, 4]]).all() and np.isfinite(hjc[[0, 1, 3, 5]]).all()
    points = np.stack([m["RASI"], m["LASI"]], axis=1)
    mid = midpoint(points)
    assert np.isnan(mid[4]).all() and np.isfinite(np.delete(mid, 4, axis=0)).all()
    np.testing.assert_allclose(mid[0], 0.5 * (m["RASI"][0] + m["LASI"][0]))


def test_degenerate_pelvis_markers_are_refused():
    right, left = np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.0, 0.1])
    with pytest.raises(ValueError, match=r"Expected distinct pelvis markers for the pelvis medio-lateral axis"):
        pelvic_frame(right, left, np.array([-0.1, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"for the pelvis anterior axis"):
        pelvic_frame(right, -right, np.array([0.0, 0.0, 0.3]))
    with pytest.raises(ValueError, match=r"Expected a hip joint centre regression among harrington2007, bell1990, got 'davis'"):
        hip_joint_centre("davis", right, -right, np.array([-0.1, 0.0, 0.0]), "right")


# --- MarkerTrial.with_markers ----------------------------------------------------------


def test_with_markers_appends_columns_and_leaves_the_trial_alone():
    trial = MarkerTrial.from_arrays(["A", "B"], np.zeros((4, 2, 3)), 100.0, first_frame=3, source="t.trc")
    extra = np.arange(24.0).reshape(4, 2, 3)
    new = trial.with_markers(["C", "D"], extra)
    assert new.labels == ("A", "B", "C", "D") and trial.labels == ("A", "B")
    np.testing.assert_array_equal(new.select(["C", "D"]), extra)
    np.testing.assert_array_equal(new.frame_numbers, trial.frame_numbers)
    assert new.source == "t.trc" and new.rate_hz == 100.0
    assert not new.positions_m.flags.writeable
    with pytest.raises(ValueError, match=r"Expected new marker labels for t\.trc, got 'B', which it already has"):
        trial.with_markers(["B"], extra[:, :1])
    with pytest.raises(ValueError, match=r"Expected positions of shape \(4, 1, 3\) for the new markers of t\.trc, got \(3, 1, 3\)"):
        trial.with_markers(["C"], extra[:3, :1])


# --- a synthetic standing subject with a regressed hip centre ----------------------------

MODEL = """\
side = "right"
[landmarks]
lateral_epicondyle = "RLE"
medial_epicondyle  = "RME"
lateral_malleolus  = "RLM"
medial_malleolus   = "RMM"
hip_centre         = "RHJC"
[segments]
thigh = ["T1", "T2", "T3"]
shank = ["S1", "S2", "S3"]
[calibrations]
standing = "static.trc"
[virtual.RHJC]
method = "harrington2007"
right_asis = "RASI"
left_asis = "LASI"
sacrum = "SACR"
[virtual.KNEE]
midpoint = ["RLE", "RME"]
"""


def _standing_subject():
    """Markers of a subject standing in the lab frame's axes: zero knee angles by construction."""
    hjc = np.array(EXPECTED["harrington2007", "right"]) + [0.0, 1.0, 0.0]
    kjc, ajc = hjc - [0.0, 0.42, 0.0], hjc - [0.0, 0.82, 0.0]
    points = {k: np.array(v) + [0.0, 1.0, 0.0] for k, v in PELVIS.items()}
    points |= {
        "RLE": kjc + [0, 0, 0.05], "RME": kjc - [0, 0, 0.05], "RLM": ajc + [0, 0, 0.035], "RMM": ajc - [0, 0, 0.035],
        "T1": kjc + [0.06, 0.20, 0.03], "T2": kjc + [0.07, 0.12, -0.02], "T3": kjc + [0.02, 0.15, 0.07],
        "S1": kjc + [0.05, -0.10, 0.03], "S2": kjc + [0.06, -0.20, -0.01], "S3": kjc + [0.01, -0.15, 0.06],
    }
    labels = list(points)
    positions = np.broadcast_to(np.stack([points[k] for k in labels]), (30, len(labels), 3))
    return MarkerTrial.from_arrays(labels, positions, 60.0, source="static.trc"), hjc


def _model(tmp_path, text=MODEL, trial=None):
    return model_from_text(tmp_path, text, {"static.trc": trial or _standing_subject()[0]})


def test_calibration_uses_the_regressed_hip_centre(tmp_path):
    model = _model(tmp_path)
    cal = Calibration.from_model(model, "standing")
    np.testing.assert_allclose(cal.angles, 0.0, atol=1e-9)
    np.testing.assert_allclose(cal.R_lab_thigh, np.eye(3), atol=1e-9)
    trial, _ = _standing_subject()
    direct = Calibration.from_static(trial, model, "standing")
    np.testing.assert_allclose(direct.R_lab_thigh, cal.R_lab_thigh, atol=1e-9)


def test_virtual_points_are_added_once_and_in_order(tmp_path):
    model = _model(tmp_path)
    trial, hjc = _standing_subject()
    full = with_virtual_points(trial, model)
    assert full.labels[-2:] == ("RHJC", "KNEE")
    np.testing.assert_allclose(full.marker("RHJC"), np.broadcast_to(hjc, (30, 3)), atol=1e-12)
    assert with_virtual_points(full, model).labels == full.labels  # already completed: unchanged
    read = read_trial(tmp_path / "static.trc", model)
    assert read.labels == full.labels
    np.testing.assert_allclose(read.marker("KNEE"), full.marker("KNEE"), atol=1e-9)


def test_points_whose_inputs_are_absent_are_left_out_unless_needed(tmp_path):
    model = _model(tmp_path)
    trial, _ = _standing_subject()
    walk = MarkerTrial.from_arrays(
        [label for label in trial.labels if label not in ("LASI", "RME")],
        np.delete(trial.positions_m, [trial.index("LASI"), trial.index("RME")], axis=1), 60.0, source="walk.trc",
    )
    assert "RHJC" not in with_virtual_points(walk, model).labels
    with pytest.raises(ValueError, match=r"Expected marker 'LASI', an input of virtual point 'RHJC', in walk\.trc, but it has no such label\. Closest labels: RASI"):
        with_virtual_points(walk, model, required=["RHJC"])
    with pytest.raises(ValueError, match=r"an input of virtual point 'RHJC', in walk\.trc"):
        Calibration.from_static(walk, model, "standing")


def test_a_virtual_point_may_not_shadow_a_different_marker(tmp_path):
    model = _model(tmp_path)
    trial, _ = _standing_subject()
    clash = trial.with_markers(["KNEE"], np.zeros((30, 1, 3)))
    with pytest.raises(ValueError, match=r"Expected virtual point 'KNEE' of .*model\.toml not to be a marker of static\.trc"):
        with_virtual_points(clash, model)


def test_cli_info_and_estimate_see_virtual_points(tmp_path, capsys):
    model = _model(tmp_path)
    assert main(["info", str(model.path)]) == 0
    assert "standing" in capsys.readouterr().out
    trial, _ = _standing_subject()
    write_trc(tmp_path / "walk.trc", trial)
    out = tmp_path / "out"
    assert main(["estimate", str(model.path), str(tmp_path / "walk.trc"), "--method", "local", "--out", str(out)]) == 0
    assert (out / "angles.csv").is_file()


def test_cli_info_names_a_missing_pelvis_marker(tmp_path, capsys):
    trial, _ = _standing_subject()
    keep = [label for label in trial.labels if label != "SACR"]
    no_sacrum = MarkerTrial.from_arrays(keep, trial.select(keep), 60.0)
    model = _model(tmp_path, trial=no_sacrum)
    assert main(["info", str(model.path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("Expected marker 'SACR', an input of virtual point 'RHJC', in ") and err.count("\n") == 0
