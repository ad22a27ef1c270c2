"""The session as evidence: other trials of one marker placement inform its landmark offsets.

A flexion trial of the same placement shows the cross-talk and the functional axis a swing trial
shows only partly, so given as evidence it narrows the landmark part of the swing trial's bands;
a rotation trial at 90° of flexion shows neither and changes nothing.
"""

import json
import warnings
from dataclasses import replace

import numpy as np
import pytest
from _helpers import calibrate_postures

from probskin.cli import main
from probskin.config.model import CalibrationSource, load_model, write_model
from probskin.inference import SamplerSettings, sample
from probskin.readers.trc import read_trc, write_trc
from probskin.simulate import SimOptions, Subject


@pytest.fixture(scope="module")
def session():
    rng = np.random.default_rng(5)
    subject = Subject.random(rng, SimOptions(palpation=True))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cals = calibrate_postures(subject, rng)
        swing, truth = subject.motion("swing_4s", rng)
        flexion, _ = subject.motion("flexion_4s", rng)
        rotation, _ = subject.motion("rotation_2s", rng)
    runs = {}
    for name, others in (("alone", ()), ("flexion", (flexion,)), ("rotation", (rotation,))):
        runs[name] = sample(swing.window(1, 60), cals, SamplerSettings(seed=1, jobs=2), session=others)
    return runs, np.rad2deg(truth[:60])


def test_a_flexion_trial_of_the_placement_narrows_the_landmark_part_and_the_band_still_holds(session):
    runs, truth = session
    alone, flexion = runs["alone"], runs["flexion"]
    part = {k: np.asarray(r.diagnostics["band_parts_sd_deg"]["landmarks"]) for k, r in runs.items()}
    # adduction and internal rotation: the epicondyles' axial offset, which the flexion trial's
    # cross-talk and functional axis reveal (measured 0.85 and 0.94 of the part alone); internal
    # rotation's part narrows less, as about half of it is the malleoli's, which neither shows
    ratio = part["flexion"][1:] / part["alone"][1:]
    assert ratio[0] < 0.9 and ratio[1] < 0.97, ratio
    post = [r.diagnostics["landmark_posterior"] for r in (alone, flexion)]
    assert post[1]["ess"] < 0.7 * post[0]["ess"]
    assert [e["trial"] for e in post[1]["evidence"]][1:] == ["simulated flexion_4s"]
    assert isinstance(post[1]["evidence"][1]["axis"], dict)  # its functional axis counted
    ok = flexion.frame_ok
    held = (truth[ok] >= np.rad2deg(flexion.lower[ok])) & (truth[ok] <= np.rad2deg(flexion.upper[ok]))
    assert held.mean(axis=0).min() >= 0.9


def test_a_rotation_trial_of_the_placement_changes_nothing(session):
    runs, _ = session
    post = {k: runs[k].diagnostics["landmark_posterior"] for k in ("alone", "rotation")}
    assert post["rotation"]["ess"] == pytest.approx(post["alone"]["ess"], rel=0.05)
    note = post["rotation"]["evidence"][1]["axis"]
    assert isinstance(note, str) and "functional axis not used" in note
    width = {k: np.nanmedian(np.rad2deg(runs[k].upper - runs[k].lower), axis=0) for k in ("alone", "rotation")}
    np.testing.assert_allclose(width["rotation"], width["alone"], rtol=0.05)


def test_sample_with_and_the_functional_table_of_the_model_file(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "s"), "--seed", "4"]) == 0
    folder = tmp_path / "s" / "subject_01"
    model = load_model(folder / "model.toml")
    short = folder / "short.trc"
    write_trc(short, read_trc(folder / "swing_4s.trc").window(1, 30))
    write_model(folder / "functional.toml", replace(model, functional={
        "knee": CalibrationSource("knee", (folder / "flexion_4s.trc").resolve(), (1, 150)),
        "hip": CalibrationSource("hip", (folder / "rotation_2s.trc").resolve())}))
    again = load_model(folder / "functional.toml")
    assert again.functional["knee"].frames == (1, 150) and again.functional["knee"].file.name == "flexion_4s.trc"
    args = ["sample", str(folder / "functional.toml"), str(short), "--calibrations", "extended,flexed",
            "--with", str(folder / "combined_6s.trc"), "--jobs", "2", "--out", str(tmp_path / "out")]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(args) == 0
    out = capsys.readouterr().out
    assert "functional hip trial (rotation_2s.trc) is not used" in out and "Artefact amplitude" in out
    evidence = json.loads((tmp_path / "out" / "diagnostics.json").read_text())["landmark_posterior"]["evidence"]
    assert [e["trial"] for e in evidence] == ["short.trc", "combined_6s.trc", "flexion_4s.trc[1:150]"]
    assert evidence[2]["frames"] == 100  # the functional trial's window, fitted on up to 100 of its frames
    # a --with file that is not there: one sentence, exit 2
    bad = ["sample", str(folder / "functional.toml"), str(short), "--calibrations", "extended,flexed",
           "--with", str(folder / "missing.trc"), "--out", str(tmp_path / "bad")]
    assert main(bad) == 2
    err = capsys.readouterr().err
    assert "missing.trc" in err and err.count("\n") == 1
