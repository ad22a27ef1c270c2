"""The bone-level benchmark's own machinery: what the artefact prior is fitted with must be right.

The defaults of :mod:`probskin.inference.discrepancy` are fitted on linearised bands, so the
linearisation is tested against the sampler's bands on a real sample, and the benchmark's
guard of the blind test (no NTU sample is ever read) is tested on a folder that holds one.
"""

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_bonetruth as bt  # noqa: E402
from _paths import SHARED_DATA  # noqa: E402

from probskin.inference import discrepancy as dsc  # noqa: E402

STA = SHARED_DATA / "sta_opendata"
needs_data = pytest.mark.skipif(not (STA / "dataSample_OTTAWA_cutting.xml").is_file(),
                                reason=f"the ISB STA development samples are not in {STA}")

#: Regression value, deg (holding at 8350cbb, checked with ``pytest tests/test_bench_bonetruth.py`` on the ISB
#: STA open data's dataSample_OTTAWA_cutting.xml): the RMSE of the two-posture MAP's flexion,
#: adduction and internal rotation against the bone truth, the errors the discrepancy prior's
#: defaults were fitted to. A bone-pin recording has no closed form for it; a change beyond 0.05
#: deg means the estimate or the linearisation changed, and the defaults would need refitting
#: (benchmarks/bonetruth_fit.py).
OTTAWA_CUTTING_MAP_RMSE_DEG = (1.52, 2.25, 1.02)


def test_the_benchmark_refuses_a_folder_that_holds_an_ntu_sample(tmp_path):
    (tmp_path / "dataSample_NTU_walking.xml").write_text("<data/>")
    with pytest.raises(SystemExit, match="NTU sample, kept for the blind test"):
        bt.cases(tmp_path)


def test_calibrated_scales_each_axis_and_the_translations_with_z():
    prior = dsc.DiscrepancyPrior()
    out = bt.calibrated(prior, (2.0, 3.0, 4.0))
    np.testing.assert_allclose(np.asarray(out.rotation_rate), np.asarray(prior.rotation_rate) * [2.0, 3.0, 4.0])
    np.testing.assert_allclose(np.asarray(out.floor_rotation), np.asarray(prior.floor_rotation) * [2.0, 3.0, 4.0])
    np.testing.assert_allclose(np.asarray(out.translation_rate), 4.0 * np.asarray(prior.translation_rate))


def test_prior_from_the_fit_parameters_rebuilds_the_literature_at_zero():
    x = np.full(bt.N_PARAMS, bt.OFF)
    x[0], x[1], x[10:12], x[12] = 0.0, np.log(0.1), 0.0, 0.0
    prior = bt.prior_from(x)
    np.testing.assert_allclose(np.asarray(prior.rotation_rate), np.asarray(dsc.LITERATURE_ROTATION_RATE))
    np.testing.assert_allclose(np.asarray(prior.translation_rate), np.asarray(dsc.LITERATURE_TRANSLATION_RATE))
    assert prior.lag_s == pytest.approx(0.1) and prior.length_scale == (1.0, dsc.LENGTH_SCALE[1])
    assert np.asarray(prior.floor_rotation).max() < 1e-8


@needs_data
def test_the_linearised_band_is_the_sampled_band():
    # what the defaults were fitted with: the sampler's band, to first order in the perturbations
    case = next(c for c in bt.cases(STA)[0] if c.name == "OTTAWA_cutting")
    d = bt.linearise(case, 2, jobs=1)
    prior = replace(dsc.DiscrepancyPrior(), landmarks=False)
    # the scale mixture over the trial's amplitude posterior, as the sampler draws it
    linear = np.rad2deg(bt.band_width(d, prior)).mean(axis=0)
    sampled = bt.score(case, 2, prior, jobs=1)["width"]
    np.testing.assert_allclose(linear, sampled, rtol=0.08)
    # with one amplitude the mixture is the plain linearised band
    one = replace(prior, amplitude_sd=0.0)
    np.testing.assert_allclose(bt.band_width(d, one), 2 * bt.Z * np.sqrt(bt.band_variance(d, one)), rtol=1e-6)
    # the errors it was fitted to are the MAP's against the bone truth
    assert np.rad2deg(np.sqrt(np.mean(d.err**2, axis=0))) == pytest.approx(OTTAWA_CUTTING_MAP_RMSE_DEG, abs=0.05)


def test_the_mismatch_fit_recovers_the_ratio_it_was_simulated_with_under_the_samplers_split():
    # the fit of κ reads the mismatch as the sampler does: κ² (a² A + B), A the part the amplitude
    # scales and B the rest, so a trial whose mismatch is mostly B says little of its amplitude
    import bonetruth_fit as fit
    from scipy.optimize import minimize

    from probskin.inference.amplitude import MismatchEvidence

    rng = np.random.default_rng(3)
    kappa, s, nu, n = np.array([1.6, 0.7]), 0.3, 3.0, 400
    A = rng.uniform(0.5, 2.0, (n, 1, 2, 6)) * 1e-4
    B = rng.uniform(0.0, 1.0, (n, 1, 2, 6)) * A
    a2 = np.exp(2 * s * rng.standard_t(nu, (n, 1, 2, 1)))
    squares = (kappa[None, None, :, None] ** 2 * (a2 * A + B)) * rng.standard_normal((n, 1, 2, 6)) ** 2
    evidence = [MismatchEvidence(squares[i], A[i], B[i]) for i in range(n)]
    found = np.exp(minimize(fit._mismatch_nll, np.zeros(2), args=(s, evidence, nu), method="Nelder-Mead").x)
    np.testing.assert_allclose(found, kappa, rtol=0.08)
    # the same mismatches read as if all of the variance were scaled by the amplitude give another κ
    lumped = [MismatchEvidence(e.squares, e.scaled + e.fixed, 0 * e.fixed) for e in evidence]
    split = fit._mismatch_nll(np.log(kappa), s, evidence, nu)
    assert fit._mismatch_nll(np.log(kappa), s, lumped, nu) != pytest.approx(split)
