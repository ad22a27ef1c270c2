"""Only the result types open the files of a result folder, and a folder of the previous layout
is refused in one sentence.

The file names come from :data:`probskin.results.layout.FILES`. A module names one in its code
(a string constant outside docstrings) only if it is a result type's module, a low-level
writer those types call, or one of the few places in :data:`LISTS` that name files without
opening them (to check an ``--out`` folder before any work).
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

import probskin
from probskin.results.layout import FILES, LAYOUT

ROOT = Path(probskin.__file__).parent
#: The result types' modules and the low-level writers they call.
OWNERS = {"results/layout.py", "results/sample.py", "results/compare.py", "results/contrast.py",
          "results/batch.py", "results/read.py", "estimation/result.py",
          "quantities/export.py",  # write_exports: the sample's OpenSim and tidy tables
          "inference/validate.py"}  # the checks of diagnostics.json and posterior.nc the sample's load calls
#: Module -> file names it may name without opening them, and why.
LISTS = {
    # what each command writes, checked before any work (folders in the way, files the user owns);
    # the streamed draws' path in the staging folder, and the comparison figure beside compare.json
    "cli/common.py": {"angles.csv", "residuals.csv", "result.json", "angles.mot", "posterior.nc", "diagnostics.json",
                      "quantities.csv", "angles_long.csv", "cycles_long.csv"},
    "cli/fit.py": {"angles.mot", "posterior.nc", "quantities.csv"},  # the staged draws' path; what it wrote, by name
    "cli/comparisons.py": {"compare.png", "quantities.csv"},  # the figure beside compare.json; a sentence naming it
    "cli/demo.py": {"compare.png"},
    # which command's results a folder holds (a save refuses to mix two)
    "storage/atomic.py": {name for kind in ("estimate", "sample", "compare", "contrast") for name in FILES[kind]}
    - {"angles.csv", "angles.mot"},
    # what a batch writes into its output folder, checked before any work
    "batch/runner.py": set(FILES["batch"]),
}
NAMES = {name for names in FILES.values() for name in names}


def _docstrings(tree) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def named_files(path: Path) -> set[str]:
    """The result files a module names in its code: string constants (and f-string parts) that
    are a file name of :data:`NAMES` or end with ``/<name>``, docstrings left out."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _docstrings(tree)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            text = node.value.strip()
            found |= {name for name in NAMES if text == name or text.endswith(f"/{name}")}
    return found


def test_the_check_sees_a_file_name_in_code(tmp_path):
    module = tmp_path / "m.py"
    module.write_text('"""Reads angles.csv."""\n\ndef f(folder):\n    return open(folder / "posterior.nc")\n')
    assert named_files(module) == {"posterior.nc"}


def test_only_the_result_types_open_the_files_of_a_result_folder():
    offenders = {}
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel in OWNERS:
            continue
        extra = named_files(path) - LISTS.get(rel, set())
        if extra:
            offenders[rel] = sorted(extra)
    assert not offenders, f"result files named outside the result types: {offenders}"


def test_every_record_carries_the_layout():
    from probskin.results.layout import FOLDER_KINDS, RECORDS

    assert LAYOUT == 2 and set(RECORDS) == set(FILES)
    recognised = dict(FOLDER_KINDS)
    for kind, record in RECORDS.items():
        assert record in FILES[kind] and record in recognised[kind]


# ---- a folder of the previous layout, as main wrote it before issue 35 (no "layout")
#: The files of an estimate folder of layout 1: result.json as EstimateResult.save wrote it.
_OLD_SUMMARY = {"method": "lu", "shape": "rigid", "calibrations": ["extended"], "delta": [], "side": "right",
                "n_frames": 2, "n_frames_estimated": 2, "status_counts": {"converged": 2},
                "median_rms_mm": {"thigh": 1.0, "shank": 1.0}, "max_knee_mismatch_mm": 0.0, "notes": []}


def _old_estimate(folder: Path) -> Path:
    folder.mkdir()
    (folder / "angles.csv").write_text("frame,time,flexion,adduction,internal_rotation\n"
                                       "1,0.000000,10.000000,1.000000,2.000000\n2,0.010000,11.000000,1.000000,2.000000\n")
    (folder / "residuals.csv").write_text("frame,time,thigh_rms_mm,shank_rms_mm,knee_mismatch_mm,thigh_markers,"
                                          "shank_markers,status\n1,0.000000,1.0,1.0,0.0,4,4,converged\n"
                                          "2,0.010000,1.0,1.0,0.0,4,4,converged\n")
    (folder / "result.json").write_text(json.dumps({"summary": _OLD_SUMMARY, "provenance": {}}))
    return folder


def _old_sample(folder: Path) -> Path:
    folder.mkdir()
    (folder / "diagnostics.json").write_text(json.dumps({"n_frames": 0, "n_sampled": 0, "n_failed": 0, "ci": 0.9,
                                                         "settings": {}, "failed_frames": []}))
    header = "frame,time," + ",".join(f"{a}{s}" for s in ("", "_lower", "_upper") for a in
                                      ("flexion", "adduction", "internal_rotation"))
    (folder / "angles.csv").write_text(header + ",status\n")
    return folder


def test_a_folder_of_the_previous_layout_is_refused_in_one_sentence(tmp_path):
    from probskin.estimation.result import EstimateResult
    from probskin.inference.result import load_posterior
    from probskin.results.read import load_result

    estimate = _old_estimate(tmp_path / "est")
    for read in (EstimateResult.load, load_result):
        with pytest.raises(ValueError, match=r"^Expected a estimate folder of layout 2 at .*est, got layout 1, "
                                             r"written before result folders carried a version \(result\.json\); "
                                             r"run probskin estimate again to write it with this version\.$"):
            read(estimate)
    sample = _old_sample(tmp_path / "samp")
    with pytest.raises(ValueError, match=r"^Expected a sample folder of layout 2 .* got layout 1, .*run probskin "
                                         r"sample again"):
        load_posterior(sample)


def test_an_estimate_folder_saved_and_loaded_is_the_result_it_was(tmp_path):
    from probskin.estimation.result import EstimateResult
    from probskin.results.read import load_result

    n = 3
    result = EstimateResult(
        method="lu", shape_kind="linear", calibrations=("extended", "flexed"), delta=("flexion",), side="right",
        frame_numbers=np.arange(1, n + 1), time_s=np.arange(n) / 100, R_lab_thigh=np.tile(np.eye(3), (n, 1, 1)),
        R_lab_shank=np.tile(np.eye(3), (n, 1, 1)), t_thigh=np.zeros((n, 3)), t_shank=np.zeros((n, 3)),
        angles=np.deg2rad([[10.0, 1, 2], [11, 1, 2], [np.nan, np.nan, np.nan]]), lam=np.array([[0.1], [0.2], [np.nan]]),
        rms_mm=np.array([[1.0, 2], [1, 2], [np.nan, np.nan]]), knee_mismatch_mm=np.array([0.0, 0, np.nan]),
        n_visible=np.array([[4, 4], [4, 4], [1, 1]]), status=np.array(["converged", "converged", "too_few_markers"]),
        segment_weights=np.ones((n, 2)), provenance={"seed": 0}, notes=("a note",))
    result.save(tmp_path / "est")
    record = json.loads((tmp_path / "est" / "result.json").read_text())
    assert record["layout"] == LAYOUT
    loaded = load_result(tmp_path / "est")
    assert isinstance(loaded, EstimateResult) and loaded.path == tmp_path / "est"
    assert loaded.summary() == result.summary()
    np.testing.assert_allclose(loaded.angles, result.angles, atol=1e-7)
    np.testing.assert_array_equal(loaded.status, result.status)
    np.testing.assert_allclose(loaded.lam, result.lam)
    assert np.isnan(loaded.R_lab_thigh).all()  # poses are not saved
    assert loaded.columns().keys() == result.columns().keys()


def test_a_contrast_saved_and_loaded_is_the_result_it_was(tmp_path):
    from probskin.quantities.contrast import Contrast
    from probskin.results.contrast import ContrastResult
    from probskin.results.read import load_result

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(200, 2)), rng.normal(1.0, size=(200, 2))
    found = Contrast(("peak_flexion", "range_flexion"), ("deg", "deg"), a, b, b - a, (3, 4), "absolute")
    result = found.result(0.9)
    paths = result.save(tmp_path / "con")
    assert json.loads(Path(paths["record"]).read_text())["layout"] == LAYOUT
    loaded = load_result(tmp_path / "con")
    assert isinstance(loaded, ContrastResult) and (loaded.ci, loaded.band, loaded.cycles) == (0.9, "absolute", (3, 4))
    np.testing.assert_allclose(loaded.table["difference"], np.asarray(result.table["difference"], float), atol=1e-6)
    assert list(loaded.table["quantity"]) == ["peak_flexion", "range_flexion"]
