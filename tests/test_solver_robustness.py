"""A frame the solver cannot solve is retried from other starts, then flagged; it never
disturbs the other frames. Frames whose sampler diagnostics fail get no bands, with a reason.
"""

import importlib
import json
from pathlib import Path

import numpy as np
import pytest
from _helpers import simulated_case

from probskin.calibration import Calibration
from probskin.estimation import estimate, solve
from probskin.inference import SamplerSettings, SamplingWarning, sample
from probskin.readers.trial import MarkerTrial
from probskin.simulate import SimOptions, Subject

#: The module estimate() looks its helpers up in (``probskin.estimation.estimate`` as an
#: attribute is the function, which shares the module's name).
estimation = importlib.import_module("probskin.estimation.estimate")

BAD = 7  # the frame that is made to fail


@pytest.fixture(scope="module")
def case():
    _, cals, motion, truth, _ = simulated_case(5, options=SimOptions(sta="zero", noise_mm=0.0))
    trial = MarkerTrial.from_arrays(motion.labels, motion.positions_m[:16], motion.rate_hz, source="short.trc")
    clean = {m: estimate(trial, cals, method=m) for m in ("lu", "proposed")}
    return cals, trial, truth[:16], clean


def _others_unaffected(result, clean):
    others = np.arange(result.n_frames) != BAD
    assert np.all(result.status[others] == "converged")
    np.testing.assert_allclose(result.angles[others], clean.angles[others], atol=1e-10)


def _lm_fails_on_frame(monkeypatch, frame):
    """Levenberg-Marquardt reports ``frame`` as not converged, with a useless point."""
    real = solve.levenberg_marquardt

    def failing(layout, x0, pf, ps):
        x, cost, converged, iterations = real(layout, x0, pf, ps)
        x, converged = x.copy(), converged.copy()
        x[frame] = 1e3
        converged[frame] = False
        return x, cost, converged, iterations

    monkeypatch.setattr(solve, "levenberg_marquardt", failing)


@pytest.mark.parametrize("method", ["lu", "proposed"])
def test_a_frame_lm_cannot_solve_is_retried_with_ipopt(case, method, monkeypatch):
    cals, trial, truth, clean = case
    _lm_fails_on_frame(monkeypatch, BAD)
    starts = []
    real_ipopt = solve.ipopt_frame

    def counting(layout, x0, pf, ps):
        starts.append(x0)
        return real_ipopt(layout, x0, pf, ps)

    monkeypatch.setattr(solve, "ipopt_frame", counting)
    result = estimate(trial, cals, method=method)
    assert result.status[BAD] == "converged_after_retry"
    assert len(starts) == 2  # the previous frame's solution, then the frame's own initial guess
    np.testing.assert_allclose(result.angles[BAD], clean[method].angles[BAD], atol=np.deg2rad(1e-4))
    _others_unaffected(result, clean[method])


@pytest.mark.parametrize("method", ["lu", "proposed"])
def test_a_frame_no_start_can_solve_is_flagged(case, method, monkeypatch):
    cals, trial, truth, clean = case
    _lm_fails_on_frame(monkeypatch, BAD)
    monkeypatch.setattr(solve, "ipopt_frame", lambda layout, x0, pf, ps: (x0, np.inf, "Maximum_Iterations_Exceeded"))
    result = estimate(trial, cals, method=method)
    assert result.status[BAD] == "failed: Maximum_Iterations_Exceeded"
    assert np.all(np.isnan(result.angles[BAD])) and not result.ok[BAD]
    assert np.all(np.isnan(result.rms_mm[BAD]))
    _others_unaffected(result, clean[method])
    assert result.summary()["status_counts"] == {"converged": 15, "failed: Maximum_Iterations_Exceeded": 1}


@pytest.mark.parametrize("method", ["lu", "proposed"])
def test_a_nan_producing_frame_fails_in_both_solvers_and_is_flagged(case, method, monkeypatch, capfd):
    """An infinite observation that reaches the solver (estimate itself reads such values as
    gaps) makes the objective infinite: LM drops the frame, both Ipopt starts fail."""
    cals, trial, truth, clean = case
    real = estimation.frame_parameters

    def poisoned(observed, weights, R0_thigh, R0_shank):
        pf = real(observed, weights, R0_thigh, R0_shank)
        pf[BAD, 0] = np.inf  # x of the first thigh marker, still marked visible
        return pf

    monkeypatch.setattr(estimation, "frame_parameters", poisoned)
    result = estimate(trial, cals, method=method)
    capfd.readouterr()  # CasADi reports the invalid numbers on the C++ streams
    assert result.status[BAD].startswith("failed: ")
    assert np.all(np.isnan(result.angles[BAD]))
    _others_unaffected(result, clean[method])


def test_sentinel_coordinates_are_gaps_with_a_note(case):
    cals, trial, truth, clean = case
    pos = np.array(trial.positions_m)
    label = cals[0].labels["thigh"][0]
    pos[BAD, trial.index(label)] = 1e300  # an exporter's "missing", far beyond any lab
    odd = MarkerTrial.from_arrays(trial.labels, pos, trial.rate_hz, source="odd.trc")
    result = estimate(odd, cals, method="proposed")
    assert np.all(result.status == "converged")
    assert result.n_visible[BAD, 0] == len(cals[0].labels["thigh"]) - 1
    np.testing.assert_allclose(result.angles, truth, atol=np.deg2rad(0.01))
    assert result.notes[:1] == (f"marker {label!r} has coordinates beyond 1e+06 m in 1 frame(s) of odd.trc, read as gaps",)


@pytest.mark.parametrize("corrupt", ["one_marker_1km_away", "cluster_1km_away", "cluster_coincident"])
def test_absurd_frame_is_solved_alone_and_its_residual_shows_it(case, corrupt):
    """Data the model cannot explain still has a least-squares optimum: the solver reaches it,
    the residual or knee mismatch (residuals.csv) shows that the frame is nonsense, and no other
    frame moves."""
    cals, trial, truth, clean = case
    pos = np.array(trial.positions_m)
    cols = [trial.index(label) for label in cals[0].labels["thigh"]]
    if corrupt == "one_marker_1km_away":
        pos[BAD, cols[0]] += 1000.0
    elif corrupt == "cluster_1km_away":
        pos[BAD, cols] += 1000.0
    else:
        pos[BAD, cols] = pos[BAD, cols[0]]
    odd = MarkerTrial.from_arrays(trial.labels, pos, trial.rate_hz, source="odd.trc")
    for method in ("local", "lu", "proposed"):
        result = estimate(odd, cals, method=method)
        reference = clean["lu"] if method == "local" else clean[method]
        others = np.arange(result.n_frames) != BAD
        tol = np.deg2rad(0.01) if method == "local" else 1e-10
        np.testing.assert_allclose(result.angles[others], (truth if method == "local" else reference.angles)[others],
                                   atol=tol)
        assert np.all(result.status[others] == "converged")
        # local fits each segment alone: a cluster moved as a whole shows in the knee mismatch
        assert max(np.nanmax(result.rms_mm[BAD]), result.knee_mismatch_mm[BAD]) > 10.0, method
        assert np.nanmax(result.rms_mm[others]) < 0.01


# --------------------------------------------------------------------------- the sampler
def test_frames_whose_chains_are_too_short_get_no_bands_and_a_reason(case, tmp_path, monkeypatch):
    import probskin.inference.ensemble as ensemble

    cals, trial, truth, clean = case
    short = MarkerTrial.from_arrays(trial.labels, trial.positions_m[:6], trial.rate_hz, source="s.trc")
    # chains that mix ten times worse than these, and a cap below the first check: the fewest draws
    # lower the targets (86 bulk, 43 tail of 108 kept draws) and the checks (43 bulk), which these miss
    real = ensemble.ess_bulk
    monkeypatch.setattr(ensemble, "ess_bulk", lambda x: real(x) / 10.0)
    settings = SamplerSettings(seed=0, max_steps=1, draws=100)
    with pytest.warns(SamplingWarning, match="before 6 of 6 frames reached a bulk ESS of 86, a tail ESS of 43"):
        result = sample(short, cals, settings)
    assert not result.frame_ok.any()
    for band in (result.median, result.lower, result.upper, result.hdi_lower, result.hdi_upper):
        assert np.all(np.isnan(band))
    assert np.all(np.isfinite(result.map_angles))  # the deterministic estimate is still there
    status = result.columns()["status"]
    assert all("bulk ESS" in s and "< 43" in s for s in status)
    paths = result.save(tmp_path)
    diag = json.loads(Path(paths["diagnostics"]).read_text())
    assert diag["n_ok"] == 0 and diag["n_failed"] == 6
    assert [f["frame"] for f in diag["failed_frames"]] == list(range(1, 7))
    assert all(any(r.startswith("bulk ESS") for r in f["reasons"]) for f in diag["failed_frames"])
    rows = Path(paths["angles"]).read_text().splitlines()
    header = rows[0].split(",")
    lower = header.index("flexion_lower")
    assert all(row.split(",")[lower] == "" for row in rows[1:])
    assert all("bulk ESS" in row.split(",")[header.index("status")] for row in rows[1:])


def test_frames_far_from_their_markers_are_flagged_not_reported():
    rng = np.random.default_rng(3)
    subject = Subject.random(rng, SimOptions(sta="zero", noise_mm=0.0))
    cal = Calibration.from_static(subject.static("extended", rng), subject.model(Path("unused")), "extended")
    motion, truth = subject.motion("flexion_2s", rng)
    pos = np.array(motion.positions_m)
    thigh = [motion.index(lab) for lab in cal.labels["thigh"]]
    pos[5, thigh[0]] += [0.0, 2.0, 0.0]  # one marker 2 m away from its cluster
    trial = MarkerTrial.from_arrays(motion.labels, pos, motion.rate_hz, source="wild.trc")
    for method in ("local", "lu"):
        result = estimate(trial, [cal], method=method)
        assert np.all(np.isnan(result.angles[5])) and result.status[5].startswith("failed: marker residual")
        assert result.rms_mm[5].max() > estimation.MAX_FRAME_RMS_MM
        others = np.arange(trial.n_frames) != 5
        assert np.rad2deg(np.nanmax(np.abs(result.angles[others] - truth[others]))) < 0.01
        assert any("worse than" in note for note in result.notes)
