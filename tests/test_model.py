"""Tests of probskin.config.model: reading, writing back, and every refused model file."""

import re
import textwrap
from pathlib import Path

import pytest

from probskin.config.model import CalibrationSource, KneeModel, VirtualPoint, load_model, parse_model, write_model

VALID = """\
side = "right"

[landmarks]
lateral_epicondyle = "RLE"
medial_epicondyle  = "RME"
lateral_malleolus  = "RLM"
medial_malleolus   = "RMM"
greater_trochanter = "RGT"

[segments]
thigh = ["RGT", "RLE", "RME", "RTH1", "RTH2", "RTH3"]
shank = ["RFH", "RTT", "RLM", "RMM", "RSH1", "RSH2"]

[calibrations]
extended = "static_extended.trc"
flexed   = { file = "../motion/walk.c3d", frames = [1, 40] }
"""


def _model_file(tmp_path: Path, text: str = VALID, name="subject/model.toml") -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def _with(old: str, new: str) -> str:
    assert old in VALID
    return VALID.replace(old, new)


def test_load_valid_model(tmp_path):
    path = _model_file(tmp_path)
    model = load_model(path)
    assert model.side == "right"
    assert model.path == path.resolve()
    assert model.proximal_landmark == "greater_trochanter"
    assert list(model.landmark_labels.items()) == [
        ("lateral_epicondyle", "RLE"),
        ("medial_epicondyle", "RME"),
        ("lateral_malleolus", "RLM"),
        ("medial_malleolus", "RMM"),
        ("greater_trochanter", "RGT"),
    ]
    assert model.segments["shank"] == ("RFH", "RTT", "RLM", "RMM", "RSH1", "RSH2")
    assert model.calibration_names == ("extended", "flexed")
    assert model.calibration("extended") == CalibrationSource(
        "extended", (tmp_path / "subject" / "static_extended.trc").resolve(), None
    )
    flexed = model.calibration("flexed")
    assert flexed.file == (tmp_path / "motion" / "walk.c3d").resolve() and flexed.file.is_absolute()
    assert flexed.frames == (1, 40)


def test_model_is_read_only(tmp_path):
    model = load_model(_model_file(tmp_path))
    with pytest.raises(TypeError):
        model.landmarks["lateral_epicondyle"] = "X"
    with pytest.raises(TypeError):
        model.segments["thigh"] = ("A", "B", "C")
    with pytest.raises(TypeError):
        model.calibrations["new"] = model.calibration("flexed")


def test_hip_centre_is_the_proximal_landmark_when_given(tmp_path):
    model = load_model(_model_file(tmp_path, _with('greater_trochanter = "RGT"', 'hip_centre = "RHJC"')))
    assert model.proximal_landmark == "hip_centre"
    assert model.landmark_labels["hip_centre"] == "RHJC"


@pytest.mark.parametrize("destination", ["subject/model.toml", "elsewhere/deeper/copy.toml"])
def test_write_and_load_give_an_equal_model(tmp_path, destination):
    model = load_model(_model_file(tmp_path))
    out = tmp_path / destination
    out.parent.mkdir(parents=True, exist_ok=True)
    write_model(out, model)
    again = load_model(out)
    assert again == model
    assert again.path == out.resolve()
    assert "\\" not in out.read_text()
    assert [p.name for p in out.parent.iterdir() if p.name.startswith(".")] == []


def test_write_quotes_keys_and_strings(tmp_path):
    text = _with('extended = "static_extended.trc"', '"knee at 30°" = "static \\"A\\".trc"')
    text = text.replace('"RTH1"', '"R\\\\TH1"')
    model = load_model(_model_file(tmp_path, text))
    out = tmp_path / "copy.toml"
    write_model(out, model)
    assert load_model(out) == model
    assert "R\\TH1" in model.segments["thigh"]
    assert model.calibration("knee at 30°").file.name == 'static "A".trc'


def test_parse_model_resolves_against_base_dir(tmp_path):
    import tomllib

    model = parse_model(tomllib.loads(VALID), base_dir=tmp_path, source="in memory")
    assert isinstance(model, KneeModel) and model.path is None
    assert model.calibration("extended").file == (tmp_path / "static_extended.trc").resolve()


def test_unknown_calibration_name_suggests_the_closest(tmp_path):
    model = load_model(_model_file(tmp_path))
    with pytest.raises(ValueError, match=r"\(extended, flexed\), got 'flexd'; did you mean 'flexed'\?"):
        model.calibration("flexd")
    with pytest.raises(ValueError, match=r"got 'zzz'\.$"):
        model.calibration("zzz")


# --- refused files ---------------------------------------------------------------------


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"Expected a model file at .*none\.toml, got no such file"):
        load_model(tmp_path / "none.toml")


def test_not_utf8(tmp_path):
    path = tmp_path / "model.toml"
    path.write_bytes(b"side = \"\xff\"\n")
    with pytest.raises(ValueError, match=r"Expected a readable UTF-8 model file at .*model\.toml"):
        load_model(path)


def test_toml_syntax_error_gives_line_and_column(tmp_path):
    path = _model_file(tmp_path, _with('side = "right"', "side = right"))
    with pytest.raises(ValueError, match=r"Expected valid TOML in .*model\.toml, got a syntax error \(.*line 1, column 8\)"):
        load_model(path)


def test_top_level_not_a_table():
    with pytest.raises(ValueError, match=r"Expected the model in m\.toml to be a table"):
        parse_model(["side"], base_dir=Path("."), source="m.toml")


BAD = [
    # unknown keys, with and without a close match
    (_with('side = "right"', 'side = "right"\nsid = "left"'), r"unknown key 'sid'; did you mean 'side'\?"),
    (_with('side = "right"', 'side = "right"\ncolour = 3'), r"in the top level of .*, got unknown key 'colour'; allowed keys are side, landmarks"),
    (_with('lateral_epicondyle = "RLE"', 'lateral_epicondil = "RLE"'), r"in landmarks of .*unknown key 'lateral_epicondil'; did you mean 'lateral_epicondyle'\?"),
    (_with('thigh = [', 'thigh2 = ["A", "B", "C"]\nthigh = ['), r"in segments of .*unknown key 'thigh2'; did you mean 'thigh'\?"),
    (_with("frames = [1, 40]", "frames = [1, 40], frame = 3"), r"in calibrations\.flexed of .*unknown key 'frame'; did you mean 'frames'\?"),
    # missing sections and keys
    (_with('side = "right"', ""), r"Expected side in .*model\.toml, got no such key"),
    (VALID.split("[landmarks]")[0] + "[segments]" + VALID.split("[segments]")[1], r"Expected landmarks in .*, got no such key"),
    (VALID.split("[calibrations]")[0], r"Expected calibrations in .*, got no such key"),
    (_with('medial_malleolus   = "RMM"\n', ""), r"Expected landmarks\.medial_malleolus in .*, got no such key"),
    (_with('greater_trochanter = "RGT"', ""), r"exactly one of landmarks\.hip_centre and landmarks\.greater_trochanter .*got neither"),
    (_with('greater_trochanter = "RGT"', 'greater_trochanter = "RGT"\nhip_centre = "RHJC"'), r"exactly one of .*got both"),
    (_with('shank = ["RFH", "RTT", "RLM", "RMM", "RSH1", "RSH2"]', ""), r"Expected segments\.shank in .*, got no such key"),
    (_with("flexed   = { file = \"../motion/walk.c3d\",", "flexed   = {"), r"Expected calibrations\.flexed\.file in .*, got no such key"),
    (VALID.split("[calibrations]")[0] + "[calibrations]\n", r"Expected calibrations in .* to be at least one static posture, got none"),
    # wrong types and values
    (_with('side = "right"', "side = 1"), r"Expected side in .* to be 'right' or 'left', got 1 \(int\)"),
    (_with('side = "right"', 'side = "Right"'), r"Expected side in .* to be 'right' or 'left', got 'Right'"),
    (_with('lateral_epicondyle = "RLE"', "lateral_epicondyle = 7"), r"Expected landmarks\.lateral_epicondyle in .* to be a marker label \(a non-empty string\), got 7"),
    (_with('lateral_epicondyle = "RLE"', 'lateral_epicondyle = "  "'), r"Expected landmarks\.lateral_epicondyle in .* to be a marker label"),
    (_with('thigh = ["RGT", "RLE", "RME", "RTH1", "RTH2", "RTH3"]', 'thigh = "RGT"'), r"Expected segments\.thigh in .* to be a list of marker labels, got 'RGT' \(str\)"),
    (_with('"RTH3"]', '3]'), r"Expected segments\.thigh in .* to be a marker label \(a non-empty string\), got 3 \(int\)"),
    (_with("extended = \"static_extended.trc\"", "extended = 5"), r"Expected calibrations\.extended in .* to be a file name or a table"),
    (_with("file = \"../motion/walk.c3d\"", "file = 5"), r"Expected calibrations\.flexed\.file in .* to be a file name"),
    (_with("frames = [1, 40]", "frames = [40, 1]"), r"Expected calibrations\.flexed\.frames in .* to be \[first, last\].*got \[40, 1\]"),
    (_with("frames = [1, 40]", "frames = [0, 40]"), r"calibrations\.flexed\.frames .*got \[0, 40\]"),
    (_with("frames = [1, 40]", "frames = [1]"), r"calibrations\.flexed\.frames .*got \[1\]"),
    (_with("frames = [1, 40]", "frames = [1.0, 40]"), r"calibrations\.flexed\.frames .*got \[1\.0, 40\]"),
    (_with("frames = [1, 40]", "frames = [true, 40]"), r"calibrations\.flexed\.frames .*got \[True, 40\]"),
    (_with("frames = [1, 40]", 'frames = "1-40"'), r"calibrations\.flexed\.frames .*got '1-40'"),
    (VALID.split("[calibrations]")[0].replace('side = "right"', 'side = "right"\ncalibrations = 3'), r"Expected calibrations in .* to be a table, got 3 \(int\); write it as \[calibrations\]"),
    # segment rules
    (_with('shank = ["RFH", "RTT", "RLM", "RMM", "RSH1", "RSH2"]', 'shank = ["RFH", "RTT"]'), r"Expected segments\.shank in .* to be 3 or more markers, got 2"),
    (_with('"RTH2", "RTH3"]', '"RTH2", "RTH1"]'), r"Expected segments\.thigh in .* to be distinct markers, got 'RTH1' twice"),
    (_with('"RSH1", "RSH2"]', '"RSH1", "RTH2"]'), r"Expected segments\.thigh and segments\.shank in .* to share no marker, got 'RTH2' in both"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_bad_model_names_the_file_and_field(tmp_path, text, message):
    path = _model_file(tmp_path, text)
    with pytest.raises(ValueError, match=message) as info:
        load_model(path)
    assert str(path) in str(info.value)
    assert re.match(r"Expected ", str(info.value))


# --- virtual points --------------------------------------------------------------------

VIRTUAL = """
[virtual.RHJC]
method = "harrington2007"
right_asis = "RASI"
left_asis = "LASI"
sacrum = "SACR"

[virtual.LHJC]
method = "bell1990"
right_asis = "RASI"
left_asis = "LASI"
right_psis = "RPSI"
left_psis = "LPSI"
side = "left"

[virtual.KNEE_MID]
midpoint = ["RLE", "RME"]

[virtual."R.Knee.Alias"]
marker = "KNEE_MID"
"""


def test_model_without_virtual_points_has_an_empty_table(tmp_path):
    model = load_model(_model_file(tmp_path))
    assert dict(model.virtual) == {}


def test_virtual_points_are_parsed_in_file_order(tmp_path):
    model = load_model(_model_file(tmp_path, VALID + VIRTUAL))
    assert list(model.virtual) == ["RHJC", "LHJC", "KNEE_MID", "R.Knee.Alias"]
    assert model.virtual["RHJC"] == VirtualPoint("RHJC", "regression", ("RASI", "LASI", "SACR"), "harrington2007", "right")
    lhjc = model.virtual["LHJC"]
    assert (lhjc.method, lhjc.side, lhjc.inputs) == ("bell1990", "left", ("RASI", "LASI", "RPSI", "LPSI"))
    assert lhjc.posterior_keys == ("right_psis", "left_psis")
    assert model.virtual["KNEE_MID"] == VirtualPoint("KNEE_MID", "midpoint", ("RLE", "RME"))
    assert model.virtual["R.Knee.Alias"] == VirtualPoint("R.Knee.Alias", "marker", ("KNEE_MID",))
    with pytest.raises(TypeError):
        model.virtual["X"] = model.virtual["RHJC"]


def test_regression_side_defaults_to_the_model_side(tmp_path):
    text = _with('side = "right"', 'side = "left"') + VIRTUAL
    model = load_model(_model_file(tmp_path, text))
    assert model.virtual["RHJC"].side == "left"
    assert model.virtual["LHJC"].side == "left"


@pytest.mark.parametrize("destination", ["subject/model.toml", "elsewhere/copy.toml"])
def test_write_and_load_keep_virtual_points(tmp_path, destination):
    model = load_model(_model_file(tmp_path, VALID + VIRTUAL))
    out = tmp_path / destination
    out.parent.mkdir(parents=True, exist_ok=True)
    write_model(out, model)
    again = load_model(out)
    assert again == model
    assert list(again.virtual) == list(model.virtual)
    assert '[virtual."R.Knee.Alias"]' in out.read_text()


def _virtual(body: str) -> str:
    return VALID + textwrap.dedent(body)


BAD_VIRTUAL = [
    ('[virtual.RHJC]\nmethd = "harrington2007"\n', r"in virtual\.RHJC of .*unknown key 'methd'; did you mean 'method'\?"),
    ('[virtual.RHJC]\nmethod = "harington2007"\nright_asis = "A"\nleft_asis = "B"\nsacrum = "C"\n',
     r"Expected virtual\.RHJC\.method in .* to be 'harrington2007' or 'bell1990', got 'harington2007' \(str\); did you mean 'harrington2007'"),
    ('[virtual.RHJC]\nmethod = "harrington2007"\nleft_asis = "B"\nsacrum = "C"\n', r"Expected virtual\.RHJC\.right_asis in .*, got no such key"),
    ('[virtual.RHJC]\nmethod = "harrington2007"\nright_asis = "A"\nleft_asis = "B"\n',
     r"Expected either virtual\.RHJC\.sacrum or both virtual\.RHJC\.right_psis and virtual\.RHJC\.left_psis in .*, got neither"),
    ('[virtual.RHJC]\nmethod = "harrington2007"\nright_asis = "A"\nleft_asis = "B"\nsacrum = "C"\nright_psis = "D"\n',
     r"Expected either virtual\.RHJC\.sacrum .*got both"),
    ('[virtual.RHJC]\nmethod = "harrington2007"\nright_asis = "A"\nleft_asis = "B"\nleft_psis = "D"\n',
     r"Expected either virtual\.RHJC\.sacrum .*got only virtual\.RHJC\.left_psis"),
    ('[virtual.RHJC]\nmethod = "bell1990"\nright_asis = "A"\nleft_asis = "B"\nsacrum = "C"\nside = "both"\n',
     r"Expected virtual\.RHJC\.side in .* to be 'right' or 'left', got 'both'"),
    ('[virtual.RHJC]\nmethod = "bell1990"\nright_asis = 3\nleft_asis = "B"\nsacrum = "C"\n',
     r"Expected virtual\.RHJC\.right_asis in .* to be a marker label \(a non-empty string\), got 3 \(int\)"),
    ('[virtual.M]\nmidpoint = ["A"]\n', r"Expected virtual\.M\.midpoint in .* to be 2 or more markers, got 1"),
    ('[virtual.M]\nmidpoint = "A"\n', r"Expected virtual\.M\.midpoint in .* to be a list of marker labels, got 'A' \(str\)"),
    ('[virtual.M]\nmidpoint = ["A", "A"]\n', r"Expected virtual\.M\.midpoint in .* to be distinct markers, got 'A' twice"),
    ('[virtual.M]\nmidpoint = ["A", "B"]\nsacrum = "C"\n', r"in virtual\.M of .*unknown key 'sacrum'; allowed keys are midpoint\."),
    ('[virtual.M]\nmidpoint = ["A", "B"]\nmarker = "C"\n', r"Expected exactly one of virtual\.M\.method, virtual\.M\.midpoint, virtual\.M\.marker, virtual\.M\.chord, "
     r"virtual\.M\.mirror, virtual\.M\.kad in .*, got virtual\.M\.midpoint and virtual\.M\.marker"),
    ('[virtual.M]\nchord = ["A", "B"]\nwidth_mm = 100\n', r"Expected virtual\.M\.chord in .* to be 3 marker labels "
     r"\(the proximal joint centre, the lateral marker, the wand marker\), got 2"),
    ('[virtual.M]\nchord = ["A", "B", "C"]\n', r"Expected virtual\.M\.width_mm in .*, got no such key"),
    ('[virtual.M]\nchord = ["A", "B", "C"]\nwidth_mm = 0\n', r"Expected virtual\.M\.width_mm in .* to be a positive "
     r"number of mm, got 0 \(int\)"),
    ('[virtual.M]\nchord = ["A", "B", "C"]\nwidth_mm = 90\nwand_sd_mm = -1\n', r"virtual\.M\.wand_sd_mm .* to be a "
     r"non-negative number of mm"),
    ('[virtual.M]\nmirror = ["A"]\n', r"Expected virtual\.M\.mirror in .* to be 2 marker labels"),
    ('[virtual.M]\nkad = ["A", "B", "C"]\n', r"Expected virtual\.M\.toward in .*, got no such key"),
    ('[virtual.M]\nkad = ["A", "B", "C"]\ntoward = []\n', r"Expected virtual\.M\.toward in .* to be a marker label or a "
     r"list of them, got \[\] \(list\)"),
    ('[virtual.M]\nside = "right"\n', r"Expected exactly one of virtual\.M\.method.*, got none"),
    ('[virtual.M]\nmarker = ""\n', r"Expected virtual\.M\.marker in .* to be a marker label"),
    ('[virtual]\nM = 3\n', r"Expected virtual\.M in .* to be a table, got 3 \(int\); write it as \[virtual\.M\]"),
    ('virtual = 3\n', r"Expected virtual in .* to be a table, got 3 \(int\)"),
    ('[virtual.R.HJC]\nmarker = "A"\n', r'got the table \'HJC\'; a virtual point whose name has a dot must be quoted, e\.g\. \[virtual\."R\.HJC"\]'),
    ('[virtual.M]\nmarker = "M"\n', r"Expected the inputs of virtual\.M in .* to be markers or earlier virtual points, got the point itself"),
    ('[virtual.A]\nmarker = "B"\n[virtual.B]\nmarker = "RLE"\n',
     r"Expected the inputs of virtual\.A in .*, got virtual point 'B', defined after it; move \[virtual\.B\] above it"),
]


@pytest.mark.parametrize("body, message", BAD_VIRTUAL)
def test_bad_virtual_table_names_the_file_and_field(tmp_path, body, message):
    text = VALID.replace('side = "right"', 'side = "right"\n' + body) if body.startswith("virtual =") else _virtual(body)
    path = _model_file(tmp_path, text)
    with pytest.raises(ValueError, match=message) as info:
        load_model(path)
    assert str(path) in str(info.value)
    assert re.match(r"Expected ", str(info.value))
