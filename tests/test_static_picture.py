"""The picture of a static: its data round trip, info --figure and the report's section (what the figure
draws: test_figures.py)."""

import json

import numpy as np
import pytest
from _paths import STATICS

from probskin.calibration import calibrate
from probskin.cli import main
from probskin.cli.modelfile import STATIC_FIGURE_SIGNATURE
from probskin.config.model import load_model
from probskin.init_model import propose_model
from probskin.init_text import write_proposal
from probskin.static_picture import STATIC_FILE, StaticPicture, static_picture


@pytest.fixture
def pig(tmp_path):
    out = tmp_path / "model.toml"
    write_proposal(propose_model(STATICS / "pycgm_pig_static.c3d"), out)
    return load_model(out)


def test_the_picture_holds_the_markers_landmarks_and_frames_of_the_calibration(pig):
    cal = calibrate(pig)["standing"]
    picture = static_picture(pig, cal)
    assert picture.side == "right" and picture.posture == "standing"
    assert set(picture.virtual) == set(pig.virtual)  # every virtual point of the static drawn, and known as such
    np.testing.assert_allclose(picture.frames["thigh"][:, :3], cal.R_lab_thigh)
    np.testing.assert_allclose(picture.frames["thigh"][:, 3], cal.kjc_lab)
    lateral, medial = (picture.markers[pig.landmarks[k]] for k in ("lateral_epicondyle", "medial_epicondyle"))
    np.testing.assert_allclose(0.5 * (lateral + medial), cal.kjc_lab, atol=1e-9)  # the mirror: the centre between them
    # the thigh's z axis (the subject's right) points from the medial to the lateral marker on a right leg
    assert (lateral - medial) @ cal.R_lab_thigh[:, 2] > 0.99 * np.linalg.norm(lateral - medial)
    again = StaticPicture.from_dict(json.loads(json.dumps(picture.to_dict())))
    assert set(again.markers) == set(picture.markers) and again.virtual == picture.virtual
    np.testing.assert_allclose(again.markers["RKNE"], picture.markers["RKNE"], atol=1e-6)
    np.testing.assert_allclose(again.frames["shank"], picture.frames["shank"], atol=1e-6)
    with pytest.raises(ValueError, match=r"Expected a static picture record \(posture, markers, landmarks, frames …\)"):
        StaticPicture.from_dict({"posture": "x"})


def test_info_draws_the_figure_and_replaces_only_its_own(pig, tmp_path, capsys):
    figure = tmp_path / "static.png"
    assert main(["info", str(pig.path), "--figure", str(figure)]) == 0
    assert f"wrote {figure}: the markers, landmarks and frames of posture 'standing'" in capsys.readouterr().out
    head = figure.read_bytes()[:4096]
    assert head.startswith(b"\x89PNG") and STATIC_FIGURE_SIGNATURE in head
    assert main(["info", str(pig.path), "--figure", str(figure)]) == 0  # its own: replaced
    figure.write_bytes(b"\x89PNG my own picture")
    assert main(["info", str(pig.path), "--figure", str(figure)]) == 2
    assert "which probskin did not write" in capsys.readouterr().err
    assert figure.read_bytes() == b"\x89PNG my own picture"


def test_estimate_keeps_the_picture_and_the_report_draws_it(pig, tmp_path):
    out = tmp_path / "lu"
    assert main(["estimate", str(pig.path), str(STATICS / "pycgm_pig_static.c3d"), "--method", "local", "--out",
                 str(out)]) == 0
    assert (out / STATIC_FILE).is_file()
    assert StaticPicture.load(out).landmarks["medial_epicondyle"] == "R_medial_epicondyle"
    assert main(["report", str(out), "--out", str(tmp_path / "report.html")]) == 0
    page = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "<h4>The static</h4>" in page and "hollow diamonds: virtual" in page
    (out / STATIC_FILE).unlink()  # an older folder has none: no section, no error
    assert main(["report", str(out), "--out", str(tmp_path / "report.html")]) == 0
    assert "<h4>The static</h4>" not in (tmp_path / "report.html").read_text(encoding="utf-8")
