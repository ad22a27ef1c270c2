"""The simulators' artefact size: each subject's rigid artefact scaled by an amplitude drawn from the
fitted prior's spread, about a constant per family that makes the calibration mismatch what the prior
predicts (``benchmarks/bench_sim_artefact.py`` measures it and prints the constants)."""

import copy
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from probskin import conventions as cv
from probskin.inference.discrepancy import DiscrepancyPrior
from probskin.simulate import SimOptions, Subject
from probskin.simulate.amplitude import RigidAmplitude
from probskin.simulate.modal import ModalSubject

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_sim_artefact import draw_subject, implied_ratio, mismatches, subject_amplitude, subject_seeds  # noqa: E402

FAMILIES = ("project", "modal")
#: How the constants are set again when the prior changes.
ADVICE = ("run python benchmarks/bench_sim_artefact.py --subjects 2000 and copy its last column into "
          "RIGID_AMPLITUDE_SCALE")


@pytest.mark.parametrize("family", FAMILIES)
def test_the_calibration_mismatch_implies_the_fitted_priors_amplitude(family):
    # other subjects than the constants were set on (seed 31); 3 standard errors per segment
    ratio, se = implied_ratio(mismatches(family, 400, seed=5), DiscrepancyPrior().amplitude_sd)
    assert np.all(se < 0.05)
    assert np.all(np.abs(ratio - 1.0) < 3 * se), (f"Expected the {family} family's implied amplitude ratio 1 "
                                                   f"(thigh, shank), got {ratio} ± {se}: {ADVICE}.")


@pytest.mark.parametrize("family", FAMILIES)
def test_amplitudes_spread_by_the_priors_log_sd_about_the_familys_constant(family):
    n = 1000
    amplitudes = [subject_amplitude(draw_subject(family, child)[0]) for child in subject_seeds(n, seed=3)]
    s = DiscrepancyPrior().amplitude_sd
    for seg in cv.SEGMENTS:
        logs = np.log([a[seg] / a.scale[seg] for a in amplitudes])
        assert abs(logs.mean()) < 3 * s / np.sqrt(n)
        assert abs(logs.std(ddof=1) - s) < 3 * s / np.sqrt(2 * (n - 1))
    thigh, shank = (np.log([a[seg] for a in amplitudes]) for seg in cv.SEGMENTS)
    assert abs(np.corrcoef(thigh, shank)[0, 1]) < 3 / np.sqrt(n)  # one draw per segment, independent


@pytest.mark.parametrize("family", FAMILIES)
def test_the_amplitude_draw_leaves_every_other_draw_as_it_was(family, monkeypatch):
    # the amplitude comes from a child generator: the subject's other parameters, and the stream its
    # recordings are drawn from afterwards, are those of a draw without it
    drawn, rng = draw_subject(family, subject_seeds(1, seed=6)[0], palpation=True)
    monkeypatch.setattr(RigidAmplitude, "draw", classmethod(lambda cls, rng, scale: cls(scale, 0.0, dict.fromkeys(
        cv.SEGMENTS, 0.0))))
    plain, plain_rng = draw_subject(family, subject_seeds(1, seed=6)[0], palpation=True)
    assert rng.bit_generator.state == plain_rng.bit_generator.state
    assert subject_amplitude(drawn) != subject_amplitude(plain)
    if family == "project":
        assert dataclasses.replace(drawn.sta, amplitude=None).to_dict() == dataclasses.replace(
            plain.sta, amplitude=None).to_dict()
        assert {k: list(v) for k, v in drawn.palpation_m.items()} == {k: list(v) for k, v in plain.palpation_m.items()}
    else:
        described = [{k: v for k, v in s.describe()["parameters"].items() if k != "rigid_amplitude"}
                     for s in (drawn, plain)]
        assert described[0] == described[1]
    assert Subject.random(np.random.default_rng(0), SimOptions(sta="zero")).sta.amplitude is None  # exact modes


def _without_deformation(family, subject):
    """The subject with its non-rigid part removed, so the cluster moves on its bone as a rigid body."""
    if family == "project":
        segments = {seg: dataclasses.replace(art, deformation=np.zeros_like(art.deformation))
                    for seg, art in subject.sta.segments.items()}
        return dataclasses.replace(subject, sta=dataclasses.replace(subject.sta, segments=segments))
    params = copy.deepcopy(subject.params)
    for seg in cv.SEGMENTS:
        params[f"plate_{seg}"]["C"][6:9] = 0.0  # the plates' in-plane strain modes
    return ModalSubject(subject.options, params)


def _with_amplitude(family, subject, amplitude):
    if family == "project":
        return dataclasses.replace(subject, sta=dataclasses.replace(subject.sta, amplitude=amplitude))
    return ModalSubject(subject.options, {**subject.params, "rigid_amplitude": amplitude})


def _rigid_motion(family, subject, name, seed):
    """Per segment, each frame's rotation vector of the cluster on its bone, (n, 3) rad, in a recording."""
    rng = np.random.default_rng(seed)
    out = {}
    if family == "project":
        rec = subject.record(name, rng)
        for seg in cv.SEGMENTS:
            art = subject.sta.segments[seg]
            sites = np.array([subject.geometry.points(seg)[p] for p in art.markers])
            index = [rec.trial.index(label) for label in subject.cluster_labels(seg)]
            out[seg] = _kabsch(sites, sites + rec.sta_m[:, index])
        return out
    rec = subject.static_record(name, rng) if name == "flexed" else subject.motion_record(name, rng)
    for seg in cv.SEGMENTS:
        sites = subject.params[f"plate_{seg}"]["markers"]
        out[seg] = _kabsch(sites, sites + rec["sta_m"][seg])
    return out


def _kabsch(sites, moved):
    return np.array([Rotation.align_vectors(m - m.mean(axis=0), sites - sites.mean(axis=0))[0].as_rotvec()
                     for m in moved])


@pytest.mark.parametrize("family", FAMILIES)
def test_a_subjects_amplitude_is_the_same_in_its_statics_and_trials(family):
    subject = _without_deformation(family, draw_subject(family, subject_seeds(1, seed=8)[0])[0])
    drawn = subject_amplitude(subject)
    unit = _with_amplitude(family, subject, RigidAmplitude(dict.fromkeys(cv.SEGMENTS, 1.0), 0.0, drawn.z))
    for name in ("flexed", "flexion_4s"):  # a static and a trial: the cluster turns a times as far on its bone
        scaled, one = _rigid_motion(family, subject, name, 2), _rigid_motion(family, unit, name, 2)
        for seg in cv.SEGMENTS:
            assert np.abs(one[seg]).max() > np.deg2rad(0.5)
            np.testing.assert_allclose(scaled[seg], drawn[seg] * one[seg], atol=1e-9, err_msg=f"{name} {seg}")
    assert drawn["thigh"] != drawn["shank"]


def test_the_amplitude_is_recorded_with_the_subject():
    subject, _ = draw_subject("project", subject_seeds(1, seed=8)[0])
    record = subject.to_dict()["sta"]["rigid_amplitude"]
    a = subject.sta.amplitude
    assert record["amplitude"] == {seg: a[seg] for seg in cv.SEGMENTS}
    assert record["log_sd"] == DiscrepancyPrior().amplitude_sd and record["z"] == dict(a.z)
    modal, _ = draw_subject("modal", subject_seeds(1, seed=8)[0])
    described = modal.describe()["parameters"]["rigid_amplitude"]
    assert described["amplitude"]["shank"] == modal.params["rigid_amplitude"]["shank"]
    assert Subject.random(np.random.default_rng(0), SimOptions(sta="bilinear")).to_dict()["sta"]["rigid_amplitude"] \
        is None


def test_rigid_amplitude_refuses_a_missing_segment():
    with pytest.raises(ValueError, match=r"Expected scale for the thigh and the shank, got \['thigh'\]"):
        RigidAmplitude({"thigh": 1.0}, 0.4, {"thigh": 0.0, "shank": 0.0})
