"""Tests of probskin.batch and probskin.config.study: the study file, identical results on a local
process pool and a Dask cluster, resuming after a killed run, failures, and the summary."""

import hashlib
import json
import logging
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from _helpers import csv_rows

from probskin.batch import (CURVE_COLUMNS, KEY_VALUE_COLUMNS, SUMMARY_COLUMNS, plan_study, run_study, subject_ids,
                            unit_seed)
from probskin.batch.runner import lock
from probskin.cli import main
from probskin.config.study import load_study
from probskin.normalised import agreement, normalise_curve
from probskin.readers.trc import read_trc, write_trc
from probskin.readers.trial import MarkerTrial
from probskin.simulate import simulate_study

#: Runs for several seconds (batch on local processes and Dask clusters, whole studies): left out by ``pytest -m 'not slow'``.
pytestmark = pytest.mark.slow

#: Small sampler settings: the tests check plumbing and reproducibility, not band quality.
FAST_SAMPLER = "[sampler]\nmax_steps = 2000\ndraws = 300\ntarget_ess_bulk = 210\ntarget_ess_tail = 110\nseed = 11\n"

STUDY = """\
name = "test study"
subjects = ["subjects/*/model.toml"]
trials = ["flexion_2s.trc", "rotation_2s.trc"]
methods = ["lu", "proposed", "sample", "compare"]

[models]
extended = ["extended"]
flexion = { postures = ["extended", "flexed"], delta = "flexion", trials = ["flexion_*"] }
rotation = { postures = ["internal", "external"], trials = ["rotation_*"] }

""" + FAST_SAMPLER + """
[curves.flexion]
trials = ["flexion_*"]
angle = "flexion"
zero = "extended"
one = "flexed"

[curves.rotation]
trials = ["rotation_*"]
angle = "internal_rotation"
zero = "external"
one = "internal"
"""

#: Both schedulers run this one: estimation, sampling and comparison of one trial per subject.
DASK_STUDY = """\
subjects = ["subjects/*/model.toml"]
trials = ["flexion_2s.trc"]
methods = ["lu", "proposed", "sample", "compare"]

[models]
extended = ["extended"]
flexion = { postures = ["extended", "flexed"], delta = "flexion" }

""" + FAST_SAMPLER + """
[curves.flexion]
trials = ["flexion_*"]
angle = "flexion"
zero = "extended"
one = "flexed"
"""

#: Estimation only: many quick units, for interrupting and resuming.
QUICK = """\
subjects = ["subjects/*/model.toml"]
trials = ["flexion_*.trc", "rotation_*.trc", "combined_6s.trc"]
methods = ["local", "lu", "proposed"]

[models]
extended = ["extended"]
flexion = ["extended", "flexed"]
rotation = ["internal", "external"]
"""


@pytest.fixture(scope="module")
def subjects(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    simulate_study(root / "subjects", 2, 5)
    return root


#: The pool-against-Dask test samples every this many frames of flexion_2s (25 of its 100, at
#: 25 Hz): the same movement, a quarter of the sampling.
DASK_FRAME_STEP = 4


@pytest.fixture(scope="module")
def thinned_subjects(subjects, tmp_path_factory):
    """A copy of the study's subjects whose flexion_2s.trc keeps every ``DASK_FRAME_STEP``-th frame
    (at the rate that keeps its duration), for the pool-against-Dask comparison."""
    root = tmp_path_factory.mktemp("thinned")
    shutil.copytree(subjects / "subjects", root / "subjects")
    for path in (root / "subjects").glob("*/flexion_2s.trc"):
        trial = read_trc(path)
        write_trc(path, MarkerTrial.from_arrays(trial.labels, trial.positions_m[::DASK_FRAME_STEP],
                                                trial.rate_hz / DASK_FRAME_STEP, source=path.name))
    return root


def _write(folder: Path, text: str, name="study.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def _angles(out: Path) -> dict[str, bytes]:
    return {p.parent.relative_to(out).as_posix(): p.read_bytes() for p in sorted((out / "units").rglob("angles.csv"))}


# --------------------------------------------------------------------------- the study file
def test_study_file_is_parsed(subjects):
    study = load_study(_write(subjects, STUDY))
    assert study.methods == ("lu", "proposed", "sample", "compare")
    assert study.models["flexion"].postures == ("extended", "flexed")
    assert study.models["flexion"].delta == "flexion"
    assert study.models["rotation"].applies_to("rotation_2s.trc")
    assert not study.models["rotation"].applies_to("flexion_2s.trc")
    assert study.models["extended"].applies_to("anything.c3d")
    assert dict(study.sampler) == {"max_steps": 2000, "draws": 300, "target_ess_bulk": 210.0, "target_ess_tail": 110.0,
                                   "seed": 11} and study.ci == 0.9
    assert study.curves["rotation"].zero == "external"
    assert [f.parent.name for f in study.subject_files()] == ["subject_01", "subject_02"]


@pytest.mark.parametrize("old, new, message", [
    ('methods = ["lu"', 'methds = ["lu"', r"unknown key 'methds'; did you mean 'methods'\?"),
    ('"sample", "compare"]', '"sampel", "compare"]', r"every entry of methods in .*bad.toml.*did you mean 'sample'"),
    ('extended = ["extended"]', 'extended = ["extended", "flexed", "internal"]',
     r"models.extended in .*bad.toml to be one \(rigid\), two \(linear\) or four \(bilinear\) postures, got 3"),
    ('delta = "flexion"', 'delta = "flex"', r"models.flexion.delta .*did you mean 'flexion'"),
    ('trials = ["flexion_*"] }', 'trial = ["flexion_*"] }', r"models.flexion of .*bad.toml, got unknown key 'trial'; did you mean 'trials'\?"),
    ("max_steps = 2000", "max_steps = 0", r"sampler.max_steps in .*bad.toml to be an integer >= 1, got 0"),
    ("seed = 11", "seed = 11\nci = 1.5", r"sampler.ci in .*bad.toml to be strictly between 0 and 1"),
    ('angle = "flexion"', 'angle = "flexon"', r"curves.flexion.angle .*did you mean 'flexion'"),
    ("[curves.flexion]", "[curves.compare]", r"Expected names in \[curves\] .* got 'compare', which is reserved"),
])
def test_bad_study_files_name_the_file_and_field(subjects, old, new, message):
    assert old in STUDY
    with pytest.raises(ValueError, match=message):
        load_study(_write(subjects, STUDY.replace(old, new), "bad.toml"))


def test_methods_need_a_suitable_model(subjects):
    text = STUDY.replace('extended = ["extended"]\n', "")
    with pytest.raises(ValueError, match=r"Expected a model of 1 posture in \[models\] .* for method 'lu'"):
        load_study(_write(subjects, text, "bad.toml"))
    text = QUICK.replace('rotation = ["internal", "external"]\n', "").replace('flexion = ["extended", "flexed"]\n', "")
    text = text.replace('["local", "lu", "proposed"]', '["lu", "compare"]')
    with pytest.raises(ValueError, match=r"at least two models .* for method 'compare', got 1"):
        load_study(_write(subjects, text, "bad.toml"))


@pytest.mark.parametrize("old, new, message", [
    ('"internal", "external"]', '"internal", "externl"]',
     r"posture 'externl' of models.rotation in .*bad.toml to be a calibration of .*model.toml .*did you mean 'external'"),
    ('"subjects/*/model.toml"', '"subject/*/model.toml"', r"subjects\[1\] .* to match at least one model file"),
    ('"rotation_2s.trc"]', '"rotation_3s.trc"]', r"trials\[2\] \('rotation_3s.trc'\) .* to name a file in"),
    ('trials = ["rotation_*"]', 'trials = ["rotaton_*"]', r"models.rotation.trials in .* to match a trial"),
])
def test_planning_checks_postures_and_files(subjects, old, new, message):
    assert old in STUDY
    with pytest.raises(ValueError, match=message):
        plan_study(load_study(_write(subjects, STUDY.replace(old, new), "bad.toml")), subjects / "out")


def test_plan_units_ids_and_seeds(subjects, tmp_path):
    plan = plan_study(load_study(_write(subjects, STUDY)), tmp_path)
    ids = [u.id for u in plan.units if u.subject == "subject_01"]
    assert ids == [
        "subject_01/flexion_2s/lu-extended", "subject_01/flexion_2s/sample-extended",
        "subject_01/flexion_2s/proposed-flexion", "subject_01/flexion_2s/sample-flexion",
        "subject_01/flexion_2s/compare",
        "subject_01/rotation_2s/lu-extended", "subject_01/rotation_2s/sample-extended",
        "subject_01/rotation_2s/proposed-rotation", "subject_01/rotation_2s/sample-rotation",
        "subject_01/rotation_2s/compare",
    ]
    compare = next(u for u in plan.units if u.method == "compare")
    assert [c[0] for c in compare.candidates] == ["extended", "flexion"]
    seeds = {u.id: u.seed for u in plan.units}
    assert len(set(seeds.values())) == len(seeds)
    assert seeds["subject_01/flexion_2s/compare"] == unit_seed(11, "subject_01/flexion_2s/compare")
    assert unit_seed(11, "a") != unit_seed(12, "a")
    # the same unit plans to the same key; the key follows the inputs
    again = plan_study(load_study(subjects / "study.toml"), tmp_path)
    assert [u.key for u in again.units] == [u.key for u in plan.units]


def test_a_session_study_gives_each_sample_unit_the_subjects_other_trials(subjects, tmp_path):
    from probskin.batch.units import _compute

    text = STUDY.replace("seed = 11\n", "seed = 11\nsession = true\n")
    plan = plan_study(load_study(_write(subjects, text, "session.toml")), tmp_path)
    plain = {u.id: u for u in plan_study(load_study(_write(subjects, STUDY)), tmp_path).units}
    unit = next(u for u in plan.units if u.id == "subject_01/flexion_2s/sample-flexion")
    assert [Path(p).name for p in unit.settings["session"]] == ["rotation_2s.trc"]
    assert unit.key != plain[unit.id].key  # the other trials' contents are inputs of the unit
    lu = next(u for u in plan.units if u.id == "subject_01/flexion_2s/lu-extended")
    assert "session" not in lu.settings and lu.key == plain[lu.id].key
    with pytest.raises(ValueError, match="sampler.session.*true or false"):
        load_study(_write(subjects, STUDY.replace("seed = 11\n", "seed = 11\nsession = 1\n"), "bad.toml"))
    # the unit runs with the other trial as evidence: its landmark posterior names both trials
    from probskin.config.model import load_model

    out = tmp_path / "unit"
    out.mkdir()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _compute(unit, load_model(unit.model_file), out)
    diagnostics = json.loads((out / "diagnostics.json").read_text())
    assert [e["trial"] for e in diagnostics["landmark_posterior"]["evidence"]] == ["flexion_2s.trc", "rotation_2s.trc"]


def test_subject_ids_drop_shared_parts():
    assert subject_ids([Path("/d/subjects/s1/model.toml"), Path("/d/subjects/s2/model.toml")]) == ["s1", "s2"]
    assert subject_ids([Path("/d/models/a.toml"), Path("/d/models/b.toml")]) == ["a", "b"]
    assert subject_ids([Path("/d/x/s1/model.toml"), Path("/d/y/s1/model.toml")]) == ["x-s1", "y-s1"]
    assert subject_ids([Path("/d/subjects/s1/model.toml")]) == ["s1"]


def test_normalised_curve_known_answer():
    t = np.linspace(0.0, 4.0, 201)
    flexion = 10 + 50 * (1 + np.cos(2 * np.pi * t / 4.0))  # 110 -> 10 at mid-time -> 110
    _, curve = normalise_curve(t, flexion, 10.0, 110.0, turn="midpoint")
    assert curve.shape == (101,)
    np.testing.assert_allclose(curve[[0, 50, 100]], [1.0, 0.0, 1.0], atol=1e-9)
    # a turn away from mid-time is found by "extremum" and mapped to 0.5
    u = np.where(t < 1.0, 0.5 * t, 0.5 + 0.5 * (t - 1.0) / 3.0)
    skewed = 10 + 50 * (1 + np.cos(2 * np.pi * u))
    _, curve = normalise_curve(t, skewed, 10.0, 110.0, turn="extremum")
    assert abs(curve[50]) < 1e-9 and abs(curve[0] - 1) < 1e-9
    gappy = flexion.copy()
    gappy[:20] = np.nan
    assert np.isnan(normalise_curve(t, gappy, 10.0, 110.0, turn="midpoint")[1][0])



def test_curve_agreement_known_answer():
    # a reference sampled at other times, a curve that is the reference plus 3 deg plus a
    # sine of amplitude 2 deg: offset 3, centred RMSE 2 / sqrt(2) over whole periods
    t_ref = np.linspace(0.0, 2.0, 81)
    ref = 40 + 30 * np.sin(2 * np.pi * t_ref / 2.0)
    t = np.linspace(-0.5, 2.5, 1201)
    curve = 43 + 30 * np.sin(2 * np.pi * t / 2.0) + 2 * np.sin(2 * np.pi * 5 * t)
    fit = agreement(t, curve, t_ref[:-1], ref[:-1])  # 80 samples: whole periods of both sines
    assert fit.n == 80
    assert fit.offset_deg == pytest.approx(3.0, abs=2e-3)
    assert fit.centred_rmse_deg == pytest.approx(2 / np.sqrt(2), abs=2e-3)
    assert fit.rmse_deg == pytest.approx(np.hypot(3.0, 2 / np.sqrt(2)), abs=2e-3)
    assert fit.r == pytest.approx(np.corrcoef(np.interp(t_ref[:-1], t, curve), ref[:-1])[0, 1])
    # frames without an estimate are left out, and so are reference samples outside their span
    gappy = curve.copy()
    gappy[t > 1.0] = np.nan
    assert agreement(t, gappy, t_ref, ref).n == int(np.sum(t_ref <= t[~np.isnan(gappy)].max()))
    with pytest.raises(ValueError, match="at least three reference samples"):
        agreement(t, np.full_like(t, np.nan), t_ref, ref)

# --------------------------------------------------------------------------- pool and dask
def test_local_pool_and_dask_cluster_give_identical_results(thinned_subjects, tmp_path):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as err:  # a required test dependency: fail, never skip
        pytest.fail(f"dask.distributed is needed for this test ({err}); install probskin with its test extra.")
    study = _write(thinned_subjects, DASK_STUDY, "dask.toml")
    pool = run_study(study, tmp_path / "pool", jobs=2)
    assert pool.n_failed == 0 and pool.n_ran == pool.n_units == 10
    # the cluster runs the first subject's units (the same code and seeds per unit; half the time)
    one = _write(thinned_subjects, DASK_STUDY.replace('"subjects/*/model.toml"', '"subjects/subject_01/model.toml"'),
                 "dask_one.toml")

    logging.getLogger("distributed").setLevel(logging.ERROR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # notices about ports and the dashboard while the cluster starts
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                               local_directory=str(tmp_path / "dask-scratch"))
        client = Client(cluster)
    try:
        on_dask = run_study(one, tmp_path / "dask", scheduler=client)
    finally:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            client.close()
            cluster.close()
    assert on_dask.n_failed == 0 and on_dask.n_ran == 5
    a, b = _angles(tmp_path / "pool"), _angles(tmp_path / "dask")
    assert len(a) == 2 * 6  # per subject: 2 estimate and 2 sample units, and compare's 2 candidates
    assert len(b) == 6 and b == {k: v for k, v in a.items() if k.startswith("units/subject_01/")}

    # the summary: one row per unit, per candidate for compare
    out = tmp_path / "pool"
    rows = csv_rows(out / "summary.csv")
    assert list(rows[0]) == list(SUMMARY_COLUMNS) and len(rows) == 2 * 6
    by_unit = {(r["unit"], r["model"]): r for r in rows}
    lu = by_unit[("subject_01/flexion_2s/lu-extended", "extended")]
    proposed = by_unit[("subject_01/flexion_2s/proposed-flexion", "flexion")]
    assert float(proposed["thigh_rms_mm"]) < float(lu["thigh_rms_mm"])
    sampled = by_unit[("subject_02/flexion_2s/sample-flexion", "flexion")]
    assert float(sampled["flexion_band"]) > 0 and sampled["n_frames"] == str(100 // DASK_FRAME_STEP)
    compared = [r for r in rows if r["unit"] == "subject_01/flexion_2s/compare"]
    assert {r["model"] for r in compared} == {"extended", "flexion"}
    assert sorted(r["rank"] for r in compared) == ["0", "1"] and all(r["elpd"] for r in compared)

    # the seed's Fig. 2: the proposed method reaches both calibrated extremes, at 0, 0.5 and 1
    curves = csv_rows(out / "curves.csv")
    assert list(curves[0]) == list(CURVE_COLUMNS)
    fig2 = {float(r["time"]): r for r in curves
            if (r["curve"], r["trial"], r["method"], r["model"]) == ("flexion", "flexion_2s", "proposed", "flexion")}
    assert len(fig2) == 101 and all(fig2[t]["n"] == "2" for t in fig2)
    assert abs(float(fig2[0.0]["mean"]) - 1) < 0.1 and abs(float(fig2[0.5]["mean"])) < 0.1
    assert abs(float(fig2[1.0]["mean"]) - 1) < 0.1
    per_subject = csv_rows(out / "curves_subjects.csv")
    assert {r["subject"] for r in per_subject} == {"subject_01", "subject_02"}

    # key values across subjects: the mean rows of each sample unit's quantities.csv; the
    # interval of a seated trial's flexion range (draw by draw) holds the range of its medians
    key_values = csv_rows(out / "key_values.csv")
    assert list(key_values[0]) == list(KEY_VALUE_COLUMNS)
    sample_units = sorted({r["unit"] for r in rows if "/sample-" in r["unit"]})
    assert sorted({r["unit"] for r in key_values}) == sample_units and len(sample_units) == 4
    for unit in sample_units:
        own = [r for r in csv_rows(out / "units" / unit / "quantities.csv") if r["cycle"] == "mean"]
        mine = [r for r in key_values if r["unit"] == unit]
        assert [(r["quantity"], r["median"], r["upper"]) for r in own] == [(r["quantity"], r["median"], r["upper"])
                                                                            for r in mine]
        rom = next(r for r in mine if r["quantity"] == "rom_flexion")
        summary = by_unit[(unit, unit.rpartition("-")[2])]
        assert float(rom["lower"]) < float(summary["flexion_max"]) - float(summary["flexion_min"]) < float(rom["upper"])
        assert {"angles.mot", "angles_long.csv", "cycles_long.csv"} <= {p.name for p in (out / "units" / unit).iterdir()}

    info = json.loads((out / "study.json").read_text())
    assert info["kind"] == "probskin-batch" and info["n_units"] == 10 and info["n_failed"] == 0
    assert info["files"] == {"summary": "summary.csv", "curves": "curves.csv", "curves_subjects": "curves_subjects.csv",
                             "key_values": "key_values.csv"}
    unit = json.loads((out / "units/subject_01/flexion_2s/sample-flexion/unit.json").read_text())
    assert set(unit["inputs"]) == {"model", "calibration:extended", "calibration:flexed", "trial"}
    assert all(len(v["sha256"]) == 64 for v in unit["inputs"].values())
    assert unit["seed"] == unit_seed(11, "subject_01/flexion_2s/sample-flexion")
    log = (out / "logs/subject_01/flexion_2s/sample-flexion.log").read_text()
    assert "finished in" in log and "warnings (" in log


# --------------------------------------------------------------------------- resuming
def _unit_files(out: Path) -> dict[str, float]:
    files = {}
    for path in (out / "units").glob("*/*/*/unit.json"):  # complete unit folders, not temporaries
        try:
            files[path.parent.relative_to(out / "units").as_posix()] = path.stat().st_mtime_ns
        except FileNotFoundError:  # replaced while we looked
            pass
    return files


def _start_and_stop(study: Path, out: Path, sig, at_least: int) -> tuple[int, str]:
    """Start ``probskin batch`` in a subprocess, send ``sig`` once ``at_least`` units exist;
    return its exit code and stderr."""
    proc = _popen_batch(study, out)
    _wait_for_units(proc, out, at_least)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    return proc.returncode, stderr


def test_killed_batch_resumes_without_redoing_finished_units(subjects, tmp_path):
    study = _write(subjects, QUICK, "quick.toml")
    out = tmp_path / "quick"
    n_units = len(plan_study(load_study(study), out).units)
    assert n_units == 2 * 7 * 4  # local and lu with extended, proposed with flexion and rotation

    code, stderr = _start_and_stop(study, out, signal.SIGINT, at_least=3)
    assert code == 130, stderr[-2000:]
    assert "Interrupted: the " in stderr and "units finished in this run are kept" in stderr
    assert "Traceback" not in stderr
    code, _ = _start_and_stop(study, out, signal.SIGKILL, at_least=len(_unit_files(out)) + 3)
    assert code == -signal.SIGKILL
    before = _unit_files(out)
    assert 6 <= len(before) < n_units
    # a unit folder exists only when complete: every one holds its unit.json
    folders = [p for p in (out / "units").glob("*/*/*") if not p.name.startswith(".")]
    assert len(folders) == len(before)

    time.sleep(0.01)
    result = run_study(study, out)
    assert (result.n_reused, result.n_ran, result.n_failed) == (len(before), n_units - len(before), 0)
    after = _unit_files(out)
    assert len(after) == n_units
    assert all(after[k] == v for k, v in before.items())  # finished units were not rewritten
    assert not [p for p in (out / "units").rglob(".*") if p.is_dir()]  # temporaries cleaned away
    log = (out / "batch.log").read_text().splitlines()
    assert log[0].split()[3] == "interrupted" and log[-1].split()[3] == "finished"
    assert f"{n_units - len(before)} run, {len(before)} reused" in log[-1]
    assert len(csv_rows(out / "summary.csv")) == n_units


def test_failed_unit_is_recorded_and_changed_inputs_are_redone(subjects, tmp_path, capsys):
    root = tmp_path / "copy"
    simulate_study(root / "subjects", 2, 5)
    study = _write(root, QUICK.replace('"flexion_*.trc", "rotation_*.trc", "combined_6s.trc"', '"flexion_2s.trc"'))
    broken = root / "subjects/subject_02/flexion_2s.trc"
    good = broken.read_bytes()
    broken.write_text("not a marker file\n")
    out = tmp_path / "out"
    assert main(["batch", str(study), "--out", str(out), "--jobs", "2"]) == 1
    err = capsys.readouterr().err
    assert "Unit subject_02/flexion_2s/" in err and "failed (and 3 more)" in err
    failed = sorted((out / "failed").rglob("*.json"))
    assert len(failed) == 4
    record = json.loads(failed[0].read_text())
    assert record["unit"].startswith("subject_02/flexion_2s/") and record["error"].startswith("Expected")
    assert "\n" not in record["error"] and "Traceback" in (out / record["log"]).read_text()
    rows = {r["unit"]: r for r in csv_rows(out / "summary.csv")}
    assert rows["subject_02/flexion_2s/lu-extended"]["status"] == "failed"
    assert rows["subject_02/flexion_2s/lu-extended"]["error"].startswith("Expected")
    assert rows["subject_01/flexion_2s/lu-extended"]["status"] == "ok"

    # repaired: the failed units run again, the others are reused
    broken.write_bytes(good)
    before = _unit_files(out)
    result = run_study(study, out)
    assert (result.n_ran, result.n_reused, result.n_failed) == (4, 4, 0)
    assert not list((out / "failed").rglob("*.json"))
    # a changed calibration file redoes exactly the units that use it
    static = root / "subjects/subject_01/static_flexed.trc"
    static.write_bytes(static.read_bytes() + b"\n")
    result = run_study(study, out)
    assert result.n_ran == 1 and result.n_reused == 7
    after = _unit_files(out)
    changed = {k for k in after if after[k] != before.get(k)}
    assert changed == {"subject_01/flexion_2s/proposed-flexion"} | {k for k in after if k.startswith("subject_02")}


def test_cli_batch_errors_are_one_sentence(subjects, tmp_path, capsys, monkeypatch):
    study = _write(subjects, STUDY.replace('methods = ["lu"', 'methds = ["lu"'), "bad.toml")
    assert main(["batch", str(study), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip().count("\n") == 0
    good = _write(subjects, QUICK, "quick.toml")
    assert main(["batch", str(good), "--out", str(tmp_path / "o"), "--jobs", "2", "--scheduler", "tcp://x:1"]) == 2
    assert "either --jobs" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if dask were not installed
    assert main(["batch", str(good), "--out", str(tmp_path / "o"), "--scheduler", "tcp://x:1"]) == 2
    assert 'pip install "probskin[dask]"' in capsys.readouterr().err


# --------------------------------------------------------------------------- interrupts, kills, tampering
def _popen_batch(study: Path, out: Path, *options):
    return subprocess.Popen([sys.executable, "-m", "probskin.cli", "batch", str(study), "--out", str(out), *options],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={**os.environ, "PYTHONWARNINGS": "ignore"})


def _wait_for_units(proc, out: Path, at_least: int) -> None:
    deadline = time.monotonic() + 120
    while len(_unit_files(out)) < at_least:
        if proc.poll() is not None:
            pytest.fail(f"the batch stopped early: {proc.communicate()[1][-2000:]}")
        assert time.monotonic() < deadline, "the batch wrote no units in time"
        time.sleep(0.005)
    assert proc.poll() is None, "the study finished before it could be interrupted; give it more units"


_INTERRUPTED = re.compile(r"(?:Interrupted|Terminated): the (\d+) units finished in this run are kept in (.*) \(with (\d+) from "
                          r"earlier runs\), the units running were stopped and discarded and no other unit was "
                          r"started \((\d+) not run\), so run the same command again to resume\.")


@pytest.mark.parametrize("stop", ["ctrl-c", "sigterm"])
def test_ctrl_c_stops_a_pool_and_says_exactly_what_it_kept(subjects, tmp_path, stop):
    study = _write(subjects, QUICK, "quick.toml")
    out = tmp_path / "quick"
    n_units = len(plan_study(load_study(study), out).units)
    proc = _popen_batch(study, out, "--jobs", "2")
    _wait_for_units(proc, out, at_least=2)
    stopped_at = time.time()
    if stop == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the main process and its workers
    else:
        proc.send_signal(signal.SIGTERM)  # as kill or a job scheduler's time limit: the main process only
    _, stderr = proc.communicate(timeout=60)  # only ends a hung run; benchmarks/bench_interrupt.py times the stop
    # SIGTERM is handled as Ctrl-C, and said apart from it: exit 143 (128 + SIGTERM), "Terminated"
    assert proc.returncode == (130 if stop == "ctrl-c" else 143), stderr[-2000:]
    assert ("Terminated: " in stderr) == (stop == "sigterm"), stderr[-2000:]
    assert "Traceback" not in stderr
    m = _INTERRUPTED.search(stderr)
    assert m, stderr[-2000:]
    n_finished, n_reused, n_not_run = int(m[1]), int(m[3]), int(m[4])
    kept = _unit_files(out)
    assert n_reused == 0 and len(kept) == n_finished >= 2 and n_finished + n_not_run == n_units
    # nothing was published after the stop (a queued unit would take far longer than this)
    assert max(kept.values()) <= (stopped_at + 0.5) * 1e9
    assert not [p for p in (out / "units").rglob(".*") if p.is_dir()]  # the stopped units' folders are gone
    assert (out / ".batch-stop").read_text().strip()  # the stopped run's id, for units still running elsewhere
    # the log and the summary say what finished
    line = (out / "batch.log").read_text().splitlines()[-1]
    assert line.split()[3] == "interrupted" and f"{n_finished} run, 0 reused, 0 failed, {n_not_run} not finished" in line
    statuses = [r["status"] for r in csv_rows(out / "summary.csv")]
    assert statuses.count("ok") == n_finished and statuses.count("not run") == n_not_run
    last = json.loads((out / "study.json").read_text())["last_run"]
    assert last["state"] == "interrupted" and last["n_ran"] == n_finished


def test_a_unit_the_stop_makes_fail_is_stopped_not_failed(subjects, tmp_path, monkeypatch):
    # Ctrl-C reaches a unit in ways other than its own signal: cleanup code that turns the
    # stop's SystemExit into another error, or an error the stop causes (a child process hit
    # by the same Ctrl-C). Neither is the unit's failure: no failure record, nothing kept.
    from dataclasses import replace

    from probskin.batch import units as batch_units

    out = tmp_path / "quick"
    out.mkdir()
    unit = replace(plan_study(load_study(_write(subjects, QUICK, "quick.toml")), out).units[0], run_id="run-1")

    def stop_turned_into_an_error(*args):
        try:
            raise SystemExit(143)  # the worker's SIGTERM
        finally:
            raise OSError("cannot close a file that is being written")  # cleanup failing on the way out

    monkeypatch.setattr(batch_units, "_compute", stop_turned_into_an_error)
    with pytest.raises(SystemExit):
        batch_units.run_unit(unit)
    assert not unit.failed_path.exists() and not unit.folder.exists()
    assert not [p for p in out.rglob(".*") if p.is_dir()]

    def fails_once_stopped(*args):
        (out / batch_units.STOP_FILE).write_text("run-1\n")
        raise RuntimeError("the compiler was interrupted")

    monkeypatch.setattr(batch_units, "_compute", fails_once_stopped)
    assert batch_units.run_unit(unit)["status"] == "stopped"
    assert not unit.failed_path.exists() and not unit.folder.exists()
    assert "stopped: the run was interrupted (the compiler was interrupted" in unit.log_path.read_text()
    # the same error without a stop is the unit's failure
    monkeypatch.setattr(batch_units, "stop_requested", lambda u: False)
    assert batch_units.run_unit(unit)["status"] == "failed"
    assert "the compiler was interrupted" in unit.failed_path.read_text()


def _children(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (Linux /proc)."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        kids = {c for c, parent in parents.items() if parent == p}
        todo += list(kids - found)
        found |= kids
    return found


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc")
def test_workers_die_with_a_killed_batch(subjects, tmp_path):
    study = _write(subjects, QUICK, "quick.toml")
    out = tmp_path / "quick"
    proc = _popen_batch(study, out, "--jobs", "2")
    _wait_for_units(proc, out, at_least=1)
    workers = _children(proc.pid)
    assert len(workers) >= 2, workers  # the fork server and its workers
    proc.kill()
    proc.communicate(timeout=30)
    deadline = time.monotonic() + 60  # only ends the wait for workers that never die
    while any(_running(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [p for p in workers if _running(p)], "orphaned workers outlived the batch"
    n = len(_unit_files(out))
    time.sleep(0.5)
    assert len(_unit_files(out)) == n  # nobody writes into --out any more
    with lock(out):  # a resumed run gets the folder's lock at once (no orphan holds it)
        pass


ONE_TRIAL = QUICK.replace('"flexion_*.trc", "rotation_*.trc", "combined_6s.trc"', '"flexion_2s.trc"').replace(
    '["local", "lu", "proposed"]', '["lu"]')


def test_resume_checks_the_hashes_of_reused_outputs(subjects, tmp_path, capsys):
    study = _write(subjects, ONE_TRIAL, "one.toml")
    out = tmp_path / "one"
    assert main(["batch", str(study), "--out", str(out), "--jobs", "1"]) == 0
    angles = out / "units/subject_01/flexion_2s/lu-extended/angles.csv"
    good = angles.read_bytes()
    angles.write_bytes(good.replace(b"\n1,", b"\n1,9", 1))  # a tampered first row
    unit = json.loads((out / "units/subject_01/flexion_2s/lu-extended/unit.json").read_text())
    assert unit["outputs"]["angles.csv"] != hashlib.sha256(angles.read_bytes()).hexdigest()
    capsys.readouterr()
    assert main(["batch", str(study), "--out", str(out), "--jobs", "1"]) == 0
    assert "2 units: 1 run, 1 reused" in capsys.readouterr().out
    assert angles.read_bytes() == good  # redone, not reused
    notes = json.loads((out / "study.json").read_text())["last_run"]["notes"]
    assert notes == ["unit subject_01/flexion_2s/lu-extended is run again: its outputs changed since it finished "
                     "(angles.csv)"]


def test_batch_replaces_no_file_it_did_not_write(subjects, tmp_path, capsys):
    # a user's own summary.csv in --out, or a note in a unit's folder (which a re-run of the
    # unit replaces whole), was replaced or deleted
    study = _write(subjects, ONE_TRIAL, "one.toml")
    out = tmp_path / "one"
    out.mkdir()
    (out / "summary.csv").write_text("my own summary\n")
    capsys.readouterr()
    assert main(["batch", str(study), "--out", str(out), "--jobs", "1"]) == 2
    assert f"got {out / 'summary.csv'}, which probskin did not write" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["summary.csv"]  # refused before any work
    (out / "summary.csv").unlink()
    assert main(["batch", str(study), "--out", str(out), "--jobs", "1"]) == 0
    note = out / "units/subject_01/flexion_2s/lu-extended/notes.txt"
    note.write_text("mine\n")
    capsys.readouterr()
    assert main(["batch", str(study), "--out", str(out), "--jobs", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"Expected a batch unit folder in which probskin replaces only files it wrote, got {note},"), err
    assert note.read_text() == "mine\n"
    note.unlink()
    assert main(["batch", str(study), "--out", str(out), "--jobs", "1"]) == 0  # its own files: reused or redone
    assert "2 units: 0 run, 2 reused" in capsys.readouterr().out


@pytest.mark.parametrize("key", ["rows", "warnings", "outputs", "status"])
def test_resume_redoes_a_unit_whose_unit_json_lacks_a_key(subjects, tmp_path, capsys, key):
    study = _write(subjects, ONE_TRIAL, "one.toml")
    out = tmp_path / "one"
    assert main(["batch", str(study), "--out", str(out), "--jobs", "1"]) == 0
    path = out / "units/subject_02/flexion_2s/lu-extended/unit.json"
    record = json.loads(path.read_text())
    del record[key]
    path.write_text(json.dumps(record))
    capsys.readouterr()
    assert main(["batch", str(study), "--out", str(out), "--jobs", "1"]) == 0
    captured = capsys.readouterr()
    assert "2 units: 1 run, 1 reused" in captured.out and captured.err.count("Traceback") == 0
    assert key in json.loads(path.read_text())


def _certificates(folder: Path) -> dict[str, str]:
    """A throw-away CA and one certificate it signed for 127.0.0.1 (openssl)."""
    def run(*args):
        subprocess.run(["openssl", *args], check=True, capture_output=True, cwd=folder)

    run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem", "-days", "1",
        "-subj", "/CN=probskin test CA")
    run("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "node.key", "-out", "node.csr", "-subj", "/CN=127.0.0.1")
    (folder / "san.txt").write_text("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    run("x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-out",
        "node.pem", "-days", "1", "-extfile", "san.txt")
    return {"ca": str(folder / "ca.pem"), "cert": str(folder / "node.pem"), "key": str(folder / "node.key")}


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl to make test certificates")
def test_batch_on_a_tls_cluster_with_certificates_from_the_dask_config(subjects, tmp_path):
    from dask.distributed import LocalCluster, Security

    certs = _certificates(tmp_path)
    security = Security(tls_ca_file=certs["ca"], tls_scheduler_cert=certs["cert"], tls_scheduler_key=certs["key"],
                        tls_worker_cert=certs["cert"], tls_worker_key=certs["key"], tls_client_cert=certs["cert"],
                        tls_client_key=certs["key"], require_encryption=True)
    study = _write(subjects, ONE_TRIAL, "one.toml")
    logging.getLogger("distributed").setLevel(logging.ERROR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, protocol="tls://",
                               security=security, dashboard_address=":0", host="127.0.0.1",
                               local_directory=str(tmp_path / "dask-scratch"))
    try:
        address = cluster.scheduler_address
        assert address.startswith("tls://")
        env = {**os.environ, "PYTHONWARNINGS": "ignore", "DASK_DISTRIBUTED__COMM__TLS__CA_FILE": certs["ca"],
               "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": certs["cert"],
               "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": certs["key"]}
        proc = subprocess.run([sys.executable, "-m", "probskin.cli", "batch", str(study), "--out",
                               str(tmp_path / "tls"), "--scheduler", address], capture_output=True, text=True,
                              env=env, timeout=180)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert "2 units: 2 run, 0 reused from an earlier run, 0 failed" in proc.stdout
        # without the certificates the same address is refused with one sentence
        bare = {k: v for k, v in env.items() if not k.startswith("DASK_DISTRIBUTED__COMM__TLS")}
        proc = subprocess.run([sys.executable, "-m", "probskin.cli", "batch", str(study), "--out",
                               str(tmp_path / "tls2"), "--scheduler", address], capture_output=True, text=True,
                              env=bare, timeout=120)
        assert proc.returncode == 2 and "Expected a CA certificate for a tls:// scheduler" in proc.stderr
        assert not (tmp_path / "tls2").exists()
    finally:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cluster.close()


def test_ctrl_c_on_a_dask_cluster_discards_the_units_still_running_there(subjects, tmp_path):
    """Dask cannot kill a running task: the stop file makes it discard its result instead."""
    from dask.distributed import LocalCluster

    study = _write(subjects, QUICK, "quick.toml")
    out = tmp_path / "quick"
    logging.getLogger("distributed").setLevel(logging.ERROR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                               host="127.0.0.1", local_directory=str(tmp_path / "dask-scratch"))
    try:
        proc = _popen_batch(study, out, "--scheduler", cluster.scheduler_address)
        _wait_for_units(proc, out, at_least=2)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
        assert proc.returncode == 130 and "Traceback" not in stderr, stderr[-2000:]
        m = _INTERRUPTED.search(stderr)
        assert m, stderr[-2000:]
        time.sleep(3.0)  # the units that were running on the workers end meanwhile
        assert len(_unit_files(out)) == int(m[1])  # ... and publish nothing
        assert not [p for p in (out / "units").rglob(".*") if p.is_dir()]
    finally:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cluster.close()
