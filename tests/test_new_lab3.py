"""A third new lab's inputs: what probskin handled badly (silently wrong, or a confusing failure)."""

import pytest

from probskin.cli import main
from probskin.config.model import load_model
from probskin.readers.trc import write_trc

LEFT_MODEL = """\
side = "left"

[landmarks]
lateral_epicondyle = "L.Knee.Lat"
medial_epicondyle  = "L.Knee.Med"
lateral_malleolus  = "L.Ankle.Lat"
medial_malleolus   = "L.Ankle.Med"
hip_centre         = "{hip}"

[segments]
thigh = ["L.Thigh.Upper", "L.Thigh.Front", "L.Thigh.Rear"]
shank = ["L.Shank.Upper", "L.Shank.Front", "L.Shank.Rear"]

[calibrations]
standing = "static.trc"

[virtual.LHJC]
method     = "harrington2007"
right_asis = "R.ASIS"
left_asis  = "L.ASIS"
sacrum     = "V.Sacral"
{side}
[virtual.HJC]
marker = "LHJC"
"""


@pytest.mark.parametrize("hip", ["LHJC", "HJC"])
def test_a_hip_centre_regressed_for_the_other_hip_is_refused(tmp_path, hip, capsys):
    # copied from a right-knee model, side = "right" put the left knee's hip centre at the right
    # hip: the Gait2354 standing static then read 20.5 deg of adduction (-0.3 with the left hip)
    # and the walk's adduction followed flexion, with no error
    path = tmp_path / "model.toml"
    path.write_text(LEFT_MODEL.format(hip=hip, side='side = "right"'))
    with pytest.raises(ValueError, match=r"virtual\.LHJC\.side") as err:
        load_model(path)
    assert "'right'" in str(err.value) and "left" in str(err.value)
    assert main(["info", str(path)]) == 2
    message = capsys.readouterr().err.strip()
    assert len(message.splitlines()) == 1 and "Traceback" not in message


@pytest.mark.parametrize("side", ["", 'side = "left"'])
def test_a_hip_centre_regressed_for_the_models_own_hip_is_accepted(tmp_path, side):
    path = tmp_path / "model.toml"
    path.write_text(LEFT_MODEL.format(hip="HJC", side=side))
    assert load_model(path).virtual["LHJC"].side == "left"


FOUR = "flexed_internal,flexed_external,extended_internal,extended_external"


@pytest.fixture(scope="module")
def subject(simulated_subject):
    return simulated_subject(3)


@pytest.mark.parametrize("command", ["estimate", "sample"])
def test_a_delta_given_with_four_postures_is_refused_not_ignored(subject, tmp_path, command, capsys):
    # --delta adduction with four postures ran the bilinear shape over flexion x internal rotation
    # and said nothing: the user asked for a coordinate the bilinear model does not use
    out = tmp_path / "out"
    extra = ["--method", "proposed"] if command == "estimate" else ["--jobs", "1"]
    code = main([command, str(subject / "model.toml"), str(subject / "flexion_2s.trc"), *extra,
                 "--calibrations", FOUR, "--delta", "adduction", "--out", str(out)])
    message = capsys.readouterr().err.strip()
    assert code == 2, message
    assert "four postures" in message and "'adduction'" in message and len(message.splitlines()) == 1
    assert not out.exists()


def test_compare_refuses_a_delta_for_a_four_posture_candidate_before_sampling(subject):
    import probskin
    from probskin.comparison import compare
    from probskin.inference import SamplerSettings

    model = probskin.load_model(subject / "model.toml")
    cals = probskin.calibrate(model, ["extended", "flexed", *FOUR.split(",")])
    candidates = {"two": [cals["extended"], cals["flexed"]], "four": [cals[p] for p in FOUR.split(",")]}
    trial = probskin.read_trial(subject / "flexion_2s.trc", model)
    with pytest.raises(ValueError, match="four postures"):
        compare(trial, candidates, SamplerSettings(seed=1), deltas={"four": "flexion"})


def test_output_read_by_a_pipe_that_closes_early_ends_quietly(subject):
    # `probskin info MODEL | head -5` printed "Expected a readable and writable path, got : Broken pipe."
    # and exited 2, as for bad input; now it ends as a program whose pipe closed (128 + SIGPIPE)
    import subprocess
    import sys

    code = "import sys; from probskin.cli import main; sys.exit(main())"
    proc = subprocess.Popen([sys.executable, "-c", code, "info", str(subject / "model.toml")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # before the interpreter has even imported probskin: every write finds no reader
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=300) == 141, err
    assert err == ""


@pytest.mark.parametrize("written, per_m", [("millimeters", 1000.0), ("Millimetres", 1000.0), ("centimeters", 100.0),
                                           ("meters", 1.0)])
def test_a_trc_whose_units_are_spelled_out_is_read_with_a_note(subject, tmp_path, written, per_m):
    # OpenSim reads Units "millimeters" or "meters" in a TRC (and probskin's C3D reader did too), but
    # read_trc refused them: "Expected length units mm, cm, m in the Units field ..., got 'millimeters'"
    from probskin.readers.markers import read_markers

    original = read_markers(subject / "flexion_2s.trc")
    short = {1000.0: "mm", 100.0: "cm", 1.0: "m"}[per_m]
    path = tmp_path / "spelled.trc"
    write_trc(path, original, units=short)
    lines = path.read_text().split("\n")
    lines[2] = lines[2].replace(f"\t{short}\t", f"\t{written}\t")
    path.write_text("\n".join(lines))
    trial = read_markers(path)
    assert trial.positions_m == pytest.approx(original.positions_m, abs=1e-9)
    assert any(repr(written) in note and f"read as {short}" in note for note in trial.notes), trial.notes


def test_a_trc_in_inches_is_still_refused(subject, tmp_path):
    from probskin.readers.markers import read_markers

    path = tmp_path / "inches.trc"
    lines = (subject / "flexion_2s.trc").read_text().split("\n")
    lines[2] = lines[2].replace("\tmm\t", "\tinches\t")
    path.write_text("\n".join(lines))
    with pytest.raises(ValueError, match="got 'inches'"):
        read_markers(path)
