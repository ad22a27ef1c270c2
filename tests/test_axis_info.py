"""probskin info with a model file's flexion_axis: the correction and its cross-talk, in words and JSON."""

import json
from dataclasses import replace

import numpy as np

from probskin.cli import main
from probskin.config.model import write_model
from probskin.readers.trc import write_trc
from probskin.simulate import SimOptions, Subject


def test_info_shows_the_correction_and_its_cross_talk(tmp_path, capsys):
    rng = np.random.default_rng(2)
    subject = Subject.random(rng, SimOptions(sta="zero", noise_mm=0.0))
    write_trc(tmp_path / "static.trc", subject.static("extended", rng))
    write_trc(tmp_path / "flexion.trc", subject.motion("flexion_2s", rng)[0])
    model = subject.model(tmp_path / "model.toml")
    model = replace(model, calibrations={"extended": replace(model.calibrations["extended"], file=tmp_path / "static.trc")},
                    flexion_axis=replace(model.calibrations["extended"], name="flexion_axis", file=tmp_path / "flexion.trc"))
    write_model(tmp_path / "model.toml", model)
    assert main(["info", str(tmp_path / "model.toml"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)["flexion_axis"]
    assert info["source"] == str((tmp_path / "flexion.trc").resolve()) and abs(info["tilt_deg"][1]) < 1.0
    assert info["before"]["flexion_range_deg"] > 20 and set(info["after"]) == set(info["before"])
    # zero artefact, the axis right: the fit finds a few hundredths of a degree, which lower adduction's SD
    assert info["applied"] is True and abs(info["fitted_tilt_deg"]) < 0.1 and info["tilt_deg"][1] == info["fitted_tilt_deg"]
    assert info["after"]["adduction_sd_deg"] < info["before"]["adduction_sd_deg"]
    assert main(["info", str(tmp_path / "model.toml")]) == 0
    assert "flexion axis corrected on" in capsys.readouterr().out
