"""Real recordings: the OpenSim MOT reader, and the two examples against their references.

The example tests need the recordings, from the shared data folder or from where ``probskin
fetch-example NAME`` put them (``tests/_paths.py``), and skip without them; they never download.
The MOT reader tests need none.
"""

import importlib.util
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from _paths import real_file, real_path

from probskin.calibration import QuasiStaticWarning
from probskin.cli import main as cli
from probskin.normalised import agreement
from probskin.readers.mot import read_mot
from probskin.storage.tables import write_mot

#: Runs for several seconds (the examples on the real recordings): left out by ``pytest -m 'not slow'``.
pytestmark = pytest.mark.slow

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: Regression values (holding at 8350cbb, checked with ``pytest tests/test_real_data.py`` on the Gait2354
#: walk, examples/gait2354/model.toml): the flexion-axis check of the epicondylar axis, deg. No
#: oracle exists for a real recording; these are what docs/real-data.md ("Correcting the flexion
#: axis") reports, so a change means the estimate, the axis fit or the variance check changed,
#: and the document needs the new figures.
GAIT_AXIS_CHECK = {"fitted_tilt_deg": -1.93, "correlation": -0.29, "adduction_sd_deg": 1.19,
                   "adduction_range_deg": 5.39, "tilted_adduction_range_deg": 6.40, "tilted_adduction_sd_deg": 1.46}
#: Regression values, checked as :data:`GAIT_AXIS_CHECK`, of the functional axis (SARA) on the same
#: walk: its tilts (deg), adduction's range once applied (deg), and flexion's agreement with
#: OpenSim's IK (r, RMSE after the mean offset and the offset, deg).
GAIT_SARA = {"proximal_tilt_deg": 0.99, "anterior_tilt_deg": 1.75, "adduction_range_deg": 5.21,
             "r": 0.9954, "centred_rmse_deg": 2.48, "offset_deg": -5.82}


def _example(folder: str):
    """Import ``examples/<folder>/run.py`` as a module."""
    name = f"example_{folder}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, EXAMPLES / folder / "run.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up while the file executes
        spec.loader.exec_module(module)
    return sys.modules[name]


gait = _example("gait2354")
walking2 = _example("walking2_c3d")
bone_truth = _example("bone_truth")
#: The folders holding the recordings (the shared data's, or the fetch cache's).
GAIT_DATA = real_path("gait2354_subject01")
WALKING2_DATA = real_path("opensim_walking2")
needs_gait = real_file(f"gait2354_subject01/{gait.WALK}")
needs_walking2 = real_file(f"opensim_walking2/{walking2.TRIAL}")
#: A proxy that refuses every connection: a download fails at once, online or not.
NO_NETWORK = "http://127.0.0.1:9"


# --- the MOT reader ------------------------------------------------------------------------


def test_read_mot_reads_what_write_mot_writes(tmp_path):
    time = np.arange(5) / 60 + 0.4
    columns = {"knee_angle_r": np.linspace(-60, 0, 5), "pelvis_tx": np.linspace(0.5, 0.7, 5)}
    write_mot(tmp_path / "a.mot", time, columns, name="test")
    names, time_s, data, in_degrees = read_mot(tmp_path / "a.mot")
    assert names == ("knee_angle_r", "pelvis_tx") and in_degrees
    np.testing.assert_allclose(time_s, time, atol=1e-8)
    np.testing.assert_allclose(data["knee_angle_r"], columns["knee_angle_r"], atol=1e-8)
    assert not time_s.flags.writeable and not data["pelvis_tx"].flags.writeable
    with pytest.raises(TypeError):
        data["new"] = time_s


def test_read_mot_header_variants(tmp_path):
    path = tmp_path / "b.sto"
    path.write_text("Coordinates\nversion=1\ninDegrees=no\nfree text\nendheader\ntime q1 q2\n0 1 2\n0.5 3 4\n\n")
    table = read_mot(path)
    assert table.names == ("q1", "q2") and table.in_degrees is False
    np.testing.assert_array_equal(table.columns["q2"], [2.0, 4.0])


BAD_MOT = [
    ("version=1\n0 1\n", r"Expected a header closed by an 'endheader' line in .*bad\.mot, got none"),
    ("endheader\n", r"Expected a line of column names after line 1 of .*bad\.mot"),
    ("endheader\nt\tq\n0\t1\n", r"Expected the first column of .*bad\.mot \(line 2\) to be 'time', got 't'"),
    ("endheader\ntime\tq\tq\n0\t1\t2\n", r"Expected unique column names in .*, got 'q' twice"),
    ("endheader\ntime\tq\n0\t1\t2\n", r"Expected 2 values at line 3 of .*bad\.mot \(one per column\), got 3"),
    ("endheader\ntime\tq\n0\tx\n", r"Expected numbers at line 3 of .*bad\.mot, got '0\\tx'"),
    ("nRows=3\nendheader\ntime\tq\n0\t1\n1\t2\n", r"Expected 3 data rows in .*bad\.mot \(nRows in the header\), got 2"),
    ("endheader\ntime\tq\n0\t1\n0\t2\n", r"Expected increasing time stamps in .*bad\.mot"),
]


@pytest.mark.parametrize("text, message", BAD_MOT)
def test_read_mot_refuses_bad_files(tmp_path, text, message):
    path = tmp_path / "bad.mot"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        read_mot(path)


def test_read_mot_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"Expected an OpenSim motion file at .*none\.mot, got no such file"):
        read_mot(tmp_path / "none.mot")
    os.mkfifo(tmp_path / "pipe.mot")
    with pytest.raises(ValueError, match=r"Expected an OpenSim motion file at .*pipe\.mot, got a named pipe"):
        read_mot(tmp_path / "pipe.mot")
    with pytest.raises(ValueError, match=r"motion file at .*, got a folder; give the \.mot or \.sto file"):
        read_mot(tmp_path)


@real_file("gait2354_subject01/subject01_walk1_ik.mot")
def test_read_mot_opensim_ik_reference():
    path = real_path("gait2354_subject01/subject01_walk1_ik.mot")
    table = read_mot(path)
    # against the file's own header (nRows, nColumns counting time, inDegrees) and its first and last rows
    lines = path.read_text().splitlines()
    header = dict(line.split("=", 1) for line in lines[: lines.index("endheader")] if "=" in line)
    rows = [line.split() for line in lines[lines.index("endheader") + 2:] if line.strip()]
    assert len(table.names) == int(header["nColumns"]) - 1 and table.in_degrees == (header["inDegrees"] == "yes")
    assert table.time_s.size == int(header["nRows"]) == len(rows)
    assert (table.time_s[0], table.time_s[-1]) == pytest.approx((float(rows[0][0]), float(rows[-1][0])), abs=1e-9)
    knee = table.columns["knee_angle_r"]
    assert knee.min() < -65 and knee.max() < 5  # negative in flexion


# --- gait2354: probskin against OpenSim's IK -------------------------------------------------


@needs_gait
def test_gait2354_model_resolves_and_info_works(tmp_path, capsys):
    # the command line's way (docs/real-data.md): the recordings fetched beside the model file
    model_file = tmp_path / "model.toml"
    model_file.write_bytes((EXAMPLES / "gait2354" / "model.toml").read_bytes())
    assert cli(["fetch-example", "gait2354", "--from", str(GAIT_DATA), "--to", str(tmp_path)]) == 0
    capsys.readouterr()
    assert cli(["info", str(model_file), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    standing = info["calibrations"]["standing"]
    assert Path(standing["source"]).resolve() == (tmp_path / "subject01_static.trc").resolve()
    assert standing["frames"] == 300 and standing["residual_mm"] < 2.0
    assert -8.0 < standing["flexion"] < 0.0  # standing slightly hyperextended (anatomical zero)


@needs_gait
def test_gait2354_flexion_agrees_with_opensim_ik():
    comparison = gait.compare(GAIT_DATA)
    assert comparison.time_s.size == 73 and np.isfinite(list(comparison.curves.values())).all()
    by = comparison.agreements
    for method in gait.METHODS:
        # the acceptance: flexion with the standing static as zero
        standing = by[method, "standing"]
        assert standing.n == 73 and standing.rmse_deg <= 5.0 and standing.r >= 0.98, standing
        # anatomical flexion has the same shape, shifted by the static's anatomical flexion
        # (-4.7 deg; docs/real-data.md traces it to the hip centre): its RMSE is above 5 deg
        anatomical = by[method, "anatomical"]
        assert anatomical.r >= 0.98 and anatomical.rmse_deg <= 7.5, anatomical
        assert anatomical.offset_deg == pytest.approx(standing.offset_deg + comparison.standing_flexion_deg)
        assert anatomical.centred_rmse_deg == pytest.approx(standing.centred_rmse_deg)


@needs_gait
def test_gait2354_example_prints_the_numbers_and_writes_the_figure(tmp_path, capsys):
    assert gait.main(["--data", str(GAIT_DATA), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "local   standing" in out and "lu      anatomical" in out
    assert (tmp_path / "flexion.png").stat().st_size > 10_000
    assert (tmp_path / "local" / "angles.csv").is_file() and (tmp_path / "lu" / "angles.csv").is_file()


def test_examples_exit_2_with_one_sentence_when_the_recordings_can_be_neither_found_nor_fetched(
        tmp_path, monkeypatch, capsys):
    # they said "place the shared data beside the repository", which a user cannot do
    monkeypatch.setenv("PROBSKIN_DATA", str(tmp_path / "cache"))
    monkeypatch.setenv("https_proxy", NO_NETWORK)
    monkeypatch.delenv("no_proxy", raising=False)
    for module in (gait, walking2):
        monkeypatch.setattr(module, "LOOK_IN", (tmp_path / "absent",))
        assert module.main(["--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"Expected to download {module.EXAMPLE}'s ") and err.count("\n") == 1
        assert f"check the network connection, or get the files another way and fetch again with --data set to " \
               f"the folder that holds them (from a shell: probskin fetch-example {module.EXAMPLE} --from DIR)" in err
        # a folder named with --data must hold them
        assert module.main(["--data", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
        assert capsys.readouterr().err.startswith(f"Expected {module.EXAMPLE}'s ")
    assert not (tmp_path / "out").exists() and not (tmp_path / "cache").exists()


def test_each_example_folder_has_a_readme_with_the_files_source_licence_citation_and_how_to_get_them():
    from probskin.datasets.examples import EXAMPLES

    for module in (gait, walking2, bone_truth):
        text = (module.HERE / "README.md").read_text(encoding="utf-8")
        name = module.EXAMPLE
        assert f"probskin fetch-example {name}" in text and "--from DIR" in text and "--data DIR" in text
        assert "**Licence:**" in text and "**Cite:**" in text
        assert ("Cereatti A" if module is bone_truth else "Seth A") in text
        for file in EXAMPLES[name].files:
            assert f"`{file.name}`" in text and file.sha256 in text and f"{file.size:,}" in text, file.name
            assert file.url.split("/")[5] in text  # the commit


# --- bone truth: the ISB STA open data ----------------------------------------------------


@pytest.mark.slow
@real_file("sta_opendata/dataSample_FOROIT_hipKneeFlex.xml")
def test_bone_truth_example_prints_each_methods_rmse_and_the_bands_coverage(capsys):
    data = real_path("sta_opendata")
    assert bone_truth.main(["--data", str(data), "--jobs", "1", "--trials", "FOROIT_hipKneeFlex",
                            "UNIBO_kneeAgainstGravity"]) == 0
    out = capsys.readouterr().out
    # the benchmark's MAP errors (docs: validation): on passive flexion the double calibration
    # removes most of Lu's flexion error, 2.7 -> 0.4 deg
    assert "  FOROIT_hipKneeFlex            664  4.0 / 1.1 / 1.9     2.7 / 0.8 / 1.9     0.4 / 0.7 / 1.7" in out
    assert "  UNIBO_kneeAgainstGravity       15  7.4 / 2.6 / 2.7     5.8 / 2.4 / 1.4     2.1 / 1.0 / 2.1" in out
    assert "proposed's flexion RMSE is below lu's on 2 of 2 trials" in out
    scored, results = bone_truth.score(data / "dataSample_UNIBO_kneeAgainstGravity.xml")
    assert scored.postures == {"extended": 7, "flexed": 12} and scored.n_frames == 15
    inside = (results["truth_deg"] >= np.rad2deg(results["posterior"].lower))
    assert np.all(scored.coverage >= 0.0) and np.all(scored.coverage <= 1.0) and inside.shape == (15, 3)
    assert scored.rmse_deg["proposed"][0] < scored.rmse_deg["lu"][0] < scored.rmse_deg["local"][0]


def test_the_bone_truth_example_exits_2_with_one_sentence_when_the_samples_are_nowhere(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PROBSKIN_DATA", str(tmp_path / "cache"))
    monkeypatch.setenv("https_proxy", NO_NETWORK)
    monkeypatch.delenv("no_proxy", raising=False)
    monkeypatch.setattr(bone_truth, "LOOK_IN", (tmp_path / "absent",))
    assert bone_truth.main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("Expected to download bone_truth's dataSample_CSUOHIO_running.xml from https://raw."
                          "githubusercontent.com/STAOpenData/Data/33dd5a4e6c0fe9ff0a0a5c32063f2cb518a3ba84/")
    assert err.count("\n") == 1 and not (tmp_path / "cache").exists()


# --- walking2: estimating through the gaps ------------------------------------------------


@needs_walking2
def test_walking2_example_runs_through_the_gaps(tmp_path, capsys):
    with pytest.warns(QuasiStaticWarning, match=r"Calibration 'midstance' .* is not quasi-static"):
        assert walking2.main(["--data", str(WALKING2_DATA), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "usable frames (>= 3 markers on thigh and shank): 607 of 1249 (377-983)" in out
    assert (tmp_path / "usable_frames.png").stat().st_size > 10_000
    with pytest.warns(QuasiStaticWarning):
        report = walking2.analyse(WALKING2_DATA)
    assert report.n_usable == 607 and report.trial.n_frames == 1249
    for result in report.results.values():
        np.testing.assert_array_equal(result.ok, report.usable)  # every usable frame estimated
        landmarks = np.isfinite(report.landmark_angles[:, 0])
        assert landmarks.sum() == 414 and np.all(result.ok[landmarks])
        error = result.angles_deg[landmarks, 0] - np.rad2deg(report.landmark_angles[landmarks, 0])
        assert np.sqrt(np.mean(error**2)) < 5.0


@needs_gait
def test_gait2354_flexion_axis_correction_keeps_flexion_and_says_what_it_did():
    """Issue 13's acceptance on the walk, as measured (out-of-sample: the method was chosen on the
    simulator): the walk shows no adduction that follows flexion (r = -0.29); the fitted tilt
    (-1.9 deg) would raise adduction's range (5.4 -> 6.4 deg for local) and SD (1.19 -> 1.46), so
    the variance check keeps the axis as calibrated: the range does not fall, it stays 5.4 deg.
    Flexion still agrees with OpenSim's IK."""
    from dataclasses import replace

    from probskin.calibration import calibrate, read_trial
    from probskin.config.model import FlexionAxisSource, load_model
    from probskin.estimation import estimate
    from probskin.kinematics.axis import AxisCorrection, CrossTalk
    from probskin.readers.mot import read_mot

    model = load_model(EXAMPLES / "gait2354" / "model.toml", data_dir=GAIT_DATA)
    (plain,) = calibrate(model).values()
    model = replace(model, flexion_axis=FlexionAxisSource("flexion_axis", (GAIT_DATA / gait.WALK).resolve()))
    (standing,) = calibrate(model).values()
    correction = standing.axis_correction
    assert correction is not None and not correction.applied and correction.tilt_deg == 0.0
    expected = GAIT_AXIS_CHECK
    assert np.rad2deg(correction.fitted_tilt_rad) == pytest.approx(expected["fitted_tilt_deg"], abs=0.01)
    assert not correction.before.follows_flexion
    assert correction.before.correlation == pytest.approx(expected["correlation"], abs=0.01)
    assert correction.before.adduction_sd_deg == pytest.approx(expected["adduction_sd_deg"], abs=0.01)
    trial = read_trial(GAIT_DATA / gait.WALK, model)
    mot = read_mot(GAIT_DATA / gait.REFERENCE)
    reference = -mot.columns["knee_angle_r"]
    result = estimate(trial, [standing], method="local")
    assert any(note.startswith("flexion axis kept as calibrated after a check on") for note in result.notes)
    ok = result.ok
    fit = agreement(result.time_s, result.angles_deg[:, 0], mot.time_s, reference)
    assert fit.n == mot.time_s.size and fit.r >= 0.98 and fit.centred_rmse_deg <= 3.0
    assert -7.0 < fit.offset_deg < -4.5  # the Harrington hip centre's offset (docs/real-data.md), not the correction's
    np.testing.assert_array_equal(result.angles, estimate(trial, [plain], method="local").angles)
    assert np.ptp(result.angles_deg[ok, 1]) == pytest.approx(expected["adduction_range_deg"], abs=0.01)
    # the fitted tilt, had it been applied (the method before the check)
    tilted = plain.with_axis_correction(AxisCorrection([0.0, correction.fitted_tilt_rad]))
    fitted = estimate(trial, [tilted], method="local")
    crosstalk = CrossTalk.from_angles(fitted.angles[fitted.ok])
    assert crosstalk.adduction_range_deg == pytest.approx(expected["tilted_adduction_range_deg"], abs=0.01)
    assert crosstalk.adduction_sd_deg == pytest.approx(expected["tilted_adduction_sd_deg"], abs=0.01)
    # the check's reason: the tilt would raise adduction's range and SD
    assert crosstalk.adduction_range_deg > np.ptp(result.angles_deg[ok, 1])
    assert crosstalk.adduction_sd_deg > correction.before.adduction_sd_deg


@needs_gait
def test_gait2354_functional_axis_lowers_adduction_range_and_keeps_flexion():
    """Issue 13's walk acceptance with ``method = "sara"``, the walk itself as the functional trial
    (out-of-sample: SARA was chosen on the simulator): the functional axis is +0.99 deg about the
    proximal axis from the anatomical one (+1.75 deg about the anterior axis, not applied), the turn
    lowers adduction's SD, so it is applied, and adduction's range falls a little, 5.39 -> 5.21 deg
    (local). Flexion still agrees with OpenSim's IK: r 0.9954, RMSE 2.48 deg after the -5.82 deg
    mean offset."""
    from dataclasses import replace

    from probskin.calibration import calibrate, read_trial
    from probskin.config.model import FlexionAxisSource, load_model
    from probskin.estimation import estimate
    from probskin.readers.mot import read_mot

    model = load_model(EXAMPLES / "gait2354" / "model.toml", data_dir=GAIT_DATA)
    model = replace(model, flexion_axis=FlexionAxisSource("flexion_axis", (GAIT_DATA / gait.WALK).resolve(),
                                                          method="sara"))
    (cal,) = calibrate(model).values()
    correction = cal.axis_correction
    assert correction.method == "sara" and correction.applied
    expected = GAIT_SARA
    assert np.rad2deg(correction.tilt_rad[1]) == pytest.approx(expected["proximal_tilt_deg"], abs=0.01)
    assert np.rad2deg(correction.functional_axis.tilts_rad[0]) == pytest.approx(expected["anterior_tilt_deg"], abs=0.01)
    assert correction.after.adduction_sd_deg < correction.before.adduction_sd_deg
    trial = read_trial(GAIT_DATA / gait.WALK, model)
    mot = read_mot(GAIT_DATA / gait.REFERENCE)
    reference = -mot.columns["knee_angle_r"]
    result = estimate(trial, [cal], method="local")
    assert any(note.startswith("flexion axis corrected on") and "onto the functional axis (SARA" in note
               for note in result.notes)
    ok = result.ok
    range_deg = np.ptp(result.angles_deg[ok, 1])
    assert range_deg == pytest.approx(expected["adduction_range_deg"], abs=0.01)
    assert range_deg < GAIT_AXIS_CHECK["adduction_range_deg"]  # the range without the correction
    fit = agreement(result.time_s, result.angles_deg[:, 0], mot.time_s, reference)
    assert fit.n == mot.time_s.size and fit.r == pytest.approx(expected["r"], abs=1e-4)
    assert fit.centred_rmse_deg == pytest.approx(expected["centred_rmse_deg"], abs=0.01)
    assert fit.offset_deg == pytest.approx(expected["offset_deg"], abs=0.01)
