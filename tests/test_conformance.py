"""Conformance: public lab files from several systems, as they are shipped (tests/data/conformance).

Each TRC excerpt reads with its expected frames and labels (or is refused in one stated
sentence); OpenSim's TRC reader (the ``opensim`` package) is the oracle: every file OpenSim
reads, probskin reads with the same labels, times and coordinates. Where OpenSim refuses a file
a lab really writes, probskin reads it with a note. The C3D part reads public C3D files, whole or
as format-preserving excerpts written by ``make_c3d_excerpts.py``. Sources and cuts:
tests/data/conformance/README.md.
"""

from __future__ import annotations

import importlib.util
import json
import struct
import subprocess
import sys
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from _paths import real_path

from probskin.conventions import UNITS_PER_M
from probskin.readers.c3d import read_c3d
from probskin.readers.trc import read_trc

CORPUS = Path(__file__).resolve().parent / "data" / "conformance"

#: file -> (frames, markers, first labels, a note's words or None); None for a refused file.
TRC = {
    # Moco's example: header keys and values separated by runs of tabs, counts as floats
    "opensim_moco_walking.trc": (5, 41, ("R.Shoulder", "L.Shoulder", "R.Clavicle"), None),
    # OpenSim's E-format test: metres, 119.88 Hz, header lines ending in tab runs, no blank line
    # before the data, a typo on the X/Y/Z line (OpenSim refuses it; probskin does not read that line)
    "opensim_eformat.trc": (5, 14, ("RFAsuperior", "RUA1", "RACR"), None),
    # written by Mokka: blank fields for missing markers, a space as the last field, first frame 56
    "opensim_mokka_blanks.trc": (6, 40, ("LTH3", "T10", "LTB2"), None),
    # BTK's sprint static (Motion Analysis): 65 labels, 70 triplets per row, trailing tab, CRLF
    "btk_sprint_calib.trc": (3, 65, ("C7", "T8", "T12"), "ignored up to 5 unlabelled marker(s) per row in 3 of 3 rows"),
    # Cortex "Unnamed" export: no labels at all, rows of unidentified triplets
    "btk_cortex_unnamed.trc": None,
}
REFUSED = {"btk_cortex_unnamed.trc": "got none; the file holds only unlabelled markers"}
#: The real recordings (not in the repository: the shared data or the fetch cache) join the oracle comparison.
REAL_TRC = [real_path(f"gait2354_subject01/{name}") for name in ("subject01_static.trc", "subject01_walk1.trc")]


@pytest.mark.parametrize("name", sorted(TRC))
def test_each_file_reads_with_its_frames_and_labels(name):
    path = CORPUS / name
    expected = TRC[name]
    if expected is None:
        with pytest.raises(ValueError, match=rf"{name}, {REFUSED[name]}"):
            read_trc(path)
        return
    frames, markers, first, note = expected
    trial = read_trc(path)
    assert (trial.n_frames, trial.n_markers) == (frames, markers)
    assert trial.labels[:3] == first
    assert all(label == label.strip() and label for label in trial.labels)
    assert (len(trial.notes) == 1 and note in trial.notes[0]) if note else trial.notes == ()
    assert np.isfinite(trial.time_s).all() and (np.diff(trial.time_s) > 0).all()


def test_the_two_failure_modes_of_issue_13_are_read():
    # 1. "Expected a NumMarkers field on lines 2-3 …, got none": the header's runs of tabs
    moco = read_trc(CORPUS / "opensim_moco_walking.trc")
    assert moco.rate_hz == 100.0 and moco.n_markers == 41
    np.testing.assert_allclose(moco.marker("R.Shoulder")[0], [-0.652630, 1.529542, -0.094520], rtol=0, atol=1e-12)
    # 2. "Expected 197 tab-separated fields … got 213": five unlabelled markers and a trailing tab
    sprint = read_trc(CORPUS / "btk_sprint_calib.trc")
    assert sprint.labels[-1] == "StartArr" and sprint.rate_hz == 250.0
    np.testing.assert_allclose(sprint.marker("StartArr")[0], [-1.11992188, 0.07732641, 0.05542524], rtol=0, atol=1e-12)
    (note,) = sprint.notes
    assert "coordinate columns from 198 on, after the 65 labelled markers; line 4 names none of them" in note


def test_gaps_in_the_mokka_file():
    trial = read_trc(CORPUS / "opensim_mokka_blanks.trc")
    assert list(trial.frame_numbers) == [56, 57, 58, 59, 60, 61]
    assert np.isnan(trial.positions_m[:2]).all()
    assert np.isfinite(trial.marker("LTH3")[2:]).all() and np.isnan(trial.positions_m[2:, 1:]).all()


def _oracle_files():
    files = [CORPUS / name for name, expected in sorted(TRC.items()) if expected is not None]
    return files + [path for path in REAL_TRC if path.is_file()]


#: Reads each TRC with OpenSim in a fresh interpreter: OpenSim's Moco library and probskin's
#: CasADi clash on symbols when both are loaded in one process (whichever comes second fails).
_OPENSIM_READER = """
import json, sys
import numpy as np
import opensim
out = {}
for path in sys.argv[2:]:
    try:
        table = opensim.TimeSeriesTableVec3(path)
    except Exception as err:
        out[path] = {"error": str(err).strip().splitlines()[0]}
        continue
    flat = table.flatten()
    matrix = flat.getMatrix()
    data = np.array(matrix.to_numpy(), copy=True)
    out[path] = {"labels": list(table.getColumnLabels()), "times": list(table.getIndependentColumn()),
                 "units": table.getTableMetaDataAsString("Units"), "data": np.where(np.isnan(data), None, data).tolist()}
json.dump(out, open(sys.argv[1], "w"))
"""


@pytest.fixture(scope="module")
def opensim_tables(tmp_path_factory):
    if importlib.util.find_spec("opensim") is None:
        pytest.skip("the opensim package (the TRC oracle) is not installed; pip install opensim")
    out = tmp_path_factory.mktemp("opensim") / "tables.json"
    files = [str(path) for path in _oracle_files()]
    run = subprocess.run([sys.executable, "-c", _OPENSIM_READER, str(out), *files], capture_output=True, text=True,
                         timeout=120)
    if run.returncode != 0:
        pytest.skip(f"the opensim package does not import here: {run.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.read_text())


@pytest.mark.parametrize("path", _oracle_files(), ids=lambda p: p.name)
def test_probskin_reads_what_opensim_reads_with_the_same_labels_times_and_coordinates(path, opensim_tables):
    table = opensim_tables[str(path)]
    if "error" in table:
        # only the files OpenSim is known to refuse may be refused
        assert path.name in {"btk_sprint_calib.trc", "opensim_eformat.trc"}, f"OpenSim refuses {path.name}: {table}"
        assert read_trc(path).n_frames > 0  # probskin reads it all the same
        return
    trial = read_trc(path)
    assert trial.labels == tuple(table["labels"])
    # OpenSim keeps the Time column as written (rounded); probskin derives it from the frame
    # numbers and DataRate, which agree to half a frame plus the column's rounding
    assert np.max(np.abs(trial.time_s - np.array(table["times"]))) <= 0.5e-3 + 1e-9
    per_m = UNITS_PER_M[table["units"].strip().lower()]
    theirs = np.array(table["data"], dtype=float).reshape(trial.n_frames, trial.n_markers, 3)
    np.testing.assert_array_equal(np.isnan(trial.positions_m), np.isnan(theirs))
    np.testing.assert_allclose(trial.positions_m * per_m, theirs, rtol=0, atol=1e-9, equal_nan=True)


# --- C3D: public files and format-preserving excerpts (tests/data/conformance/c3d) -------

C3D_CORPUS = CORPUS / "c3d"

#: file -> (frames, points, rate Hz, first frame, a label, a note's words or None), or the
#: refusal's words. Excerpts: frames as cut by make_c3d_excerpts.py (the originals in brackets).
C3D = {
    "Qualisys.c3d": (20, 55, 200.0, 705, "L_IAS", None),  # (340)
    "Vicon.c3d": (20, 51, 100.0, 116, "boite:gauche_ext", None),  # (580, from frame 1)
    "pc_int.c3d": (89, 36, 50.0, 1, "RFT1", None),
    "pc_real.c3d": (89, 36, 50.0, 1, "RFT1", None),
    "DEC_INT.C3D": (89, 36, 50.0, 1, "RFT1", None),
    "Eb015pi.c3d": (150, 26, 50.0, 1, "RFT1", None),  # (450)
    "FP1.C3D": (60, 8, 60.0, 1, "PT00", "gives POINT:UNITS as 'mete'; read as m"),  # (480)
    "standing.C3D": (200, 38, 100.0, 1, "r should#2", "has no POINT:UNITS"),
    "MotionMonitorC3D.c3d": (60, 8, 140.0, 1, "point1", "point(s) without a label"),  # (840)
    "1123x01EMG.c3d": "got only 8 analog channel(s)",  # (4564 frames of 8 channels; 1000 kept)
    "Optotrak.c3d": "Expected 1149 frames in .* got a file that ends after 29; the file is truncated",  # whole
}


def _cutter():
    spec = importlib.util.spec_from_file_location("make_c3d_excerpts", CORPUS / "make_c3d_excerpts.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", sorted(C3D))
def test_public_c3d_files(name):
    path = C3D_CORPUS / name
    expected = C3D[name]
    if isinstance(expected, str):
        with pytest.raises(ValueError, match=expected.replace("(", r"\(").replace(")", r"\)")):
            read_c3d(path)
        return
    frames, points, rate, first, label, note = expected
    trial = read_c3d(path)
    assert (trial.n_frames, trial.n_markers, trial.rate_hz) == (frames, points, rate)
    np.testing.assert_array_equal(trial.frame_numbers, np.arange(first, first + frames))
    assert label in trial.labels
    assert any(note in n for n in trial.notes) if note else trial.notes == ()
    assert 0.05 < np.nanmax(np.abs(trial.positions_m)) < 20.0  # metres
    # points move smoothly from frame to frame: no frame read at the wrong offset
    steps = np.linalg.norm(np.diff(trial.positions_m, axis=0), axis=-1)
    assert np.nanmedian(steps) < 0.03 and np.nanmax(steps) < 0.1  # m per frame


def test_the_vicon_excerpt_keeps_its_residual_gaps():
    trial = read_c3d(C3D_CORPUS / "Vicon.c3d")
    gaps = np.isnan(trial.positions_m).any(axis=-1)
    assert gaps.sum() == 13 and not gaps[:3].any()  # the gaps begin at frame 119
    assert {trial.labels[j]: gaps[:, j].sum() for j in np.flatnonzero(gaps.any(axis=0))} == {
        "Daphnee:LARMl": 9, "Daphnee:LASTC": 4}
    residuals = ezc3d.c3d(str(C3D_CORPUS / "Vicon.c3d"))["data"]["meta_points"]["residuals"][0].T
    np.testing.assert_array_equal(residuals[gaps], -1.0)  # each gap is a residual of -1


def test_the_optotrak_file_announces_more_frames_than_it_holds():
    raw = (C3D_CORPUS / "Optotrak.c3d").read_bytes()
    assert struct.unpack_from("<4H", raw, 2) == (54, 0, 1, 1149)  # points, analogs, first and last frame
    assert ezc3d.c3d(str(C3D_CORPUS / "Optotrak.c3d"))["data"]["points"].shape == (4, 54, 29)  # read silently


def test_the_bts_file_is_read_at_its_header_frame_size():
    """standing.C3D (BTS): the header counts 6 analog samples per frame, ANALOG:USED 0; ezc3d
    steps 6 words short per frame, so its points drift by a frame's worth from frame 2 on."""
    trial = read_c3d(C3D_CORPUS / "standing.C3D")
    assert any("header counts 6 analog sample(s) per frame, its ANALOG parameters 0" in n for n in trial.notes)
    theirs = ezc3d.c3d(str(C3D_CORPUS / "standing.C3D"))["data"]["points"][:3].T / 1000.0  # (frames, points, 3)
    ok = np.isfinite(trial.positions_m[0])
    np.testing.assert_allclose(trial.positions_m[0][ok], theirs[0][ok], rtol=0, atol=1e-9)  # frame 1 agrees
    steps = np.linalg.norm(np.diff(trial.positions_m, axis=0), axis=-1)
    assert np.nanmedian(steps) < 0.5e-3  # standing still: under half a millimetre a frame
    assert np.nanmedian(np.linalg.norm(np.diff(theirs, axis=0), axis=-1)) > 0.1  # ezc3d's: 10 cm and more


def test_the_whole_files_are_the_published_ones():
    cutter = _cutter()
    for name, blob in cutter.WHOLE.items():
        assert cutter.git_blob_id((C3D_CORPUS / name).read_bytes()) == blob, name
    assert sum(path.stat().st_size for path in C3D_CORPUS.iterdir()) < 1_000_000


@pytest.mark.parametrize("name", ["pc_int.c3d", "pc_real.c3d", "DEC_INT.C3D"])
def test_an_excerpt_holds_the_same_frames_as_its_file(tmp_path, name):
    """The cutter on a whole file of each storage (Intel integer, Intel float, DEC integer)."""
    raw = (C3D_CORPUS / name).read_bytes()
    data, changed = _cutter().cut(raw, 10, 20)
    assert changed[0] == "header first/last frame 1/89 -> 11/30" and "POINT:FRAMES [89] -> [20]" in changed
    start = (raw[0] - 1) * 512  # the parameter section, as written but for POINT:FRAMES
    assert data[:6] == raw[:6] and data[start: start + 4] == raw[start: start + 4] and len(data) % 512 == 0
    (tmp_path / name).write_bytes(data)
    whole, part = ezc3d.c3d(str(C3D_CORPUS / name)), ezc3d.c3d(str(tmp_path / name))
    np.testing.assert_array_equal(part["data"]["points"], whole["data"]["points"][:, :, 10:30])
    np.testing.assert_array_equal(part["data"]["analogs"], whole["data"]["analogs"][:, :, 40:120])
    assert part["parameters"]["POINT"]["SCALE"]["value"][0] == whole["parameters"]["POINT"]["SCALE"]["value"][0]
    a, b = read_c3d(C3D_CORPUS / name), read_c3d(tmp_path / name)
    np.testing.assert_array_equal(b.frame_numbers, np.arange(11, 31))
    np.testing.assert_array_equal(b.positions_m, a.positions_m[10:30])


def test_integer_and_float_c3d_agree_to_the_integer_resolution():
    a, b = read_c3d(C3D_CORPUS / "pc_int.c3d"), read_c3d(C3D_CORPUS / "pc_real.c3d")
    assert a.labels == b.labels
    np.testing.assert_array_equal(np.isnan(a.positions_m), np.isnan(b.positions_m))
    # POINT:SCALE is 0.281 mm: integer coordinates are within one scale step of the floats
    assert np.nanmax(np.abs(a.positions_m - b.positions_m)) <= 0.2812e-3
