"""Conformance: public lab files from several systems, as they are shipped (tests/data/conformance).

Each TRC excerpt reads with its expected frames and labels (or is refused in one stated
sentence); OpenSim's TRC reader (the ``opensim`` package) is the oracle: every file OpenSim
reads, probskin reads with the same labels, times and coordinates. Where OpenSim refuses a file
a lab really writes, probskin reads it with a note. The C3D part reads public C3D files from the
shared data folder (``<shared data>/conformance/c3d``, listed in the corpus README) and skips
without them. Sources and cuts: tests/data/conformance/README.md.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _paths import REAL_DATA, SHARED_DATA

from probskin.conventions import UNITS_PER_M
from probskin.io.c3d import read_c3d
from probskin.io.trc import read_trc

CORPUS = Path(__file__).resolve().parent / "data" / "conformance"
C3D_CORPUS = SHARED_DATA / "conformance" / "c3d"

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
#: The shared real recordings (not copied into the repository) join the oracle comparison.
REAL_TRC = [REAL_DATA / "gait2354_subject01" / name for name in ("subject01_static.trc", "subject01_walk1.trc")]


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


# --- C3D: public files kept in the shared data folder ----------------------------------

#: file -> (frames, points, rate Hz, a label, a note's words or the refusal's words)
C3D = {
    "Qualisys.c3d": (340, 55, 200.0, "L_IAS", None),
    "Vicon.c3d": (580, 51, 100.0, "boite:gauche_ext", None),
    "pc_int.c3d": (89, 36, 50.0, "RFT1", None),
    "pc_real.c3d": (89, 36, 50.0, "RFT1", None),
    "DEC_INT.C3D": (89, 36, 50.0, "RFT1", None),
    "Eb015pi.c3d": (450, 26, 50.0, "RFT1", None),
    "FP1.C3D": (480, 8, 60.0, "PT00", "gives POINT:UNITS as 'mete'; read as m"),
    "standing.C3D": (200, 38, 100.0, "r should#2", "has no POINT:UNITS"),
    "MotionMonitorC3D.c3d": (840, 8, 140.0, "point1", "point(s) without a label"),
    "1123x01EMG.c3d": "got only 8 analog channel(s)",
    "Optotrak.c3d": "Expected 1149 frames",
}


@pytest.mark.parametrize("name", sorted(C3D))
def test_public_c3d_files(name):
    path = C3D_CORPUS / name
    if not path.is_file():
        pytest.skip(f"{name} not in {C3D_CORPUS} (see tests/data/conformance/README.md)")
    expected = C3D[name]
    if isinstance(expected, str):
        with pytest.raises(ValueError, match=expected.replace("(", r"\(").replace(")", r"\)")):
            read_c3d(path)
        return
    frames, points, rate, label, note = expected
    trial = read_c3d(path)
    assert (trial.n_frames, trial.n_markers, trial.rate_hz) == (frames, points, rate)
    assert label in trial.labels
    assert any(note in n for n in trial.notes) if note else trial.notes == ()
    assert 0.05 < np.nanmax(np.abs(trial.positions_m)) < 20.0  # metres


def test_integer_and_float_c3d_agree_to_the_integer_resolution():
    ints, reals = C3D_CORPUS / "pc_int.c3d", C3D_CORPUS / "pc_real.c3d"
    if not (ints.is_file() and reals.is_file()):
        pytest.skip(f"c3d.org sample02 not in {C3D_CORPUS}")
    a, b = read_c3d(ints), read_c3d(reals)
    assert a.labels == b.labels
    np.testing.assert_array_equal(np.isnan(a.positions_m), np.isnan(b.positions_m))
    # POINT:SCALE is 0.281 mm: integer coordinates are within one scale step of the floats
    assert np.nanmax(np.abs(a.positions_m - b.positions_m)) <= 0.2812e-3
