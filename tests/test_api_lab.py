"""A lab's data scientist using probskin from Python and running studies with ``probskin batch``
on files probskin did not make: what the public API (docs/api.md) and the study file
(docs/batch.md) promise, checked on the inputs a lab really has."""

import textwrap
import warnings

import numpy as np
import pytest

import probskin
from probskin.batch import plan_study
from probskin.comparison import compare
from probskin.config.study import load_study
from probskin.estimation import estimate
from probskin.inference import SamplerSettings, sample

MODEL = """\
side = "right"

[landmarks]
greater_trochanter = "RGT"
lateral_epicondyle = "RLE"
medial_epicondyle = "RME"
lateral_malleolus = "RLM"
medial_malleolus = "RMM"

[segments]
thigh = ["RTH1", "RTH2", "RTH3"]
shank = ["RSH1", "RSH2", "RSH3"]

[calibrations]
extended = "static.trc"
"""


def _linked_study(tmp_path, model_trials: str):
    """A study of one subject whose trial is a symbolic link to a recording kept elsewhere."""
    data = tmp_path / "data"
    data.mkdir()
    (data / "S01_walk_0003_export.trc").write_text("recording\n")
    subject = tmp_path / "study" / "subjects" / "s01"
    subject.mkdir(parents=True)
    (subject / "model.toml").write_text(MODEL)
    (subject / "static.trc").write_text("static\n")
    (subject / "walk.trc").symlink_to(data / "S01_walk_0003_export.trc")
    study = tmp_path / "study" / "study.toml"
    study.write_text(textwrap.dedent(f"""\
        subjects = ["subjects/*/model.toml"]
        trials = ["walk*"]
        methods = ["lu"]

        [models]
        extended = {{ postures = ["extended"], trials = [{model_trials}] }}
        """))
    return study


def test_a_linked_trial_is_named_and_matched_by_its_link(tmp_path):
    # a lab keeps its recordings on a data drive and links them into the study's folders: the
    # trial was named after the link's target, and a model's trials pattern matched against the
    # target's name, so a model for "walk*" silently skipped the linked walk (or was refused)
    plan = plan_study(load_study(_linked_study(tmp_path, '"walk"')), tmp_path / "out")
    assert [u.id for u in plan.units] == ["s01/walk/lu-extended"]
    assert plan.trials["s01"] == (("walk", "walk.trc"),)


@pytest.fixture(scope="module")
def subject(simulated_subject):
    """A simulated subject: its model, two calibrations and a 10-frame flexion trial."""
    folder = simulated_subject(5)
    model = probskin.load_model(folder / "model.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cals = probskin.calibrate(model, ["extended", "flexed"])
    trial = probskin.read_trial(folder / "flexion_2s.trc", model).window(1, 10)
    return model, cals, trial


@pytest.mark.parametrize("call", [
    lambda cals, trial: estimate(trial, cals, method="proposed"),
    lambda cals, trial: sample(trial, cals, SamplerSettings(seed=1)),
    lambda cals, trial: compare(trial, {"two": cals, "one": [cals["extended"]]}, SamplerSettings(seed=1)),
], ids=["estimate", "sample", "compare"])
def test_the_dict_calibrate_returns_is_refused_in_one_sentence(subject, call):
    # calibrate() returns a dict; passed on as it is, list() of it gave the posture names and an
    # AttributeError ('str' object has no attribute 'angles') from deep in the shape model
    _, cals, trial = subject
    with pytest.raises(ValueError, match=r"got a mapping of extended, flexed; pass list\(calibrations.values\(\)\)"):
        call(cals, trial)


def test_calibrations_of_the_wrong_kind_are_refused_in_one_sentence(subject):
    _, cals, trial = subject
    with pytest.raises(ValueError, match=r"got one Calibration \('extended'\); pass it in a list"):
        estimate(trial, cals["extended"], method="lu")
    with pytest.raises(ValueError, match="got str 'extended' at position 1; calibrate the postures first"):
        estimate(trial, ["extended", "flexed"])
    with pytest.raises(ValueError, match="Expected settings as a SamplerSettings, got a dict"):
        sample(trial, list(cals.values()), {"seed": 1})
    with pytest.raises(ValueError, match="Expected candidates as a mapping of name to calibrations, got a list"):
        compare(trial, list(cals.values()))


@pytest.mark.parametrize("method", ["local", "lu", "proposed"])
def test_an_unknown_delta_is_refused_whatever_the_method(subject, method):
    # lu and local have no interpolation coordinate and used to ignore a misspelt one
    _, cals, trial = subject
    with pytest.raises(ValueError, match=r"^Expected delta to be one of flexion, adduction, internal_rotation, "
                                         r"got 'knee'\.$"):
        estimate(trial, list(cals.values()), method=method, delta="knee")


def test_compare_checks_candidate_names_and_deltas_before_sampling(subject, tmp_path):
    # a delta for a misspelt candidate was silently ignored (that candidate used the default
    # angle), a misspelt angle failed only after the first candidate had been sampled, and a
    # candidate named 'a/b' or '../b' was saved outside its folder
    _, cals, trial = subject
    candidates = {"two": list(cals.values()), "one": [cals["extended"]]}
    with pytest.raises(ValueError, match=r"Expected deltas for the candidates 'two', 'one', got 'tow'; name a"):
        compare(trial, candidates, deltas={"tow": "flexion"})
    with pytest.raises(ValueError, match="Expected the delta of candidate 'two' to be one of flexion, adduction"):
        compare(trial, {"one": [cals["extended"]], "two": list(cals.values())}, deltas={"two": "flexon"})
    with pytest.raises(ValueError, match=r"Expected candidate names made of ASCII letters.*got '\.\./b'"):
        compare(trial, {"two": list(cals.values()), "../b": [cals["extended"]]})


def test_figures_refuse_what_they_cannot_draw_in_one_sentence(subject, tmp_path):
    # plot_residuals of a posterior, plot_compare of an estimate and plot_angles of a folder's
    # path were AttributeErrors ('SampleFolder' object has no attribute 'residual_columns');
    # a folder's path is now read as its folder
    from probskin.report.figures import plot_angles, plot_compare, plot_residuals
    from probskin.results import load_result

    _, cals, trial = subject
    lu = estimate(trial, [cals["extended"]], method="lu")
    lu.save(tmp_path / "lu")
    drawn = plot_angles(str(tmp_path / "lu"))[0].lines[0].get_ydata()
    np.testing.assert_allclose(drawn, lu.angles_deg[:, 0], atol=1e-6)
    assert len(plot_angles(lu, {"lu folder": tmp_path / "lu"})[0].lines) == 2  # the estimate, the baseline
    with pytest.raises(ValueError, match=r"^Expected a CompareResult or compare folder for plot_compare, got the "
                                         r"estimate folder .*lu; pass one of those\.$"):
        plot_compare(tmp_path / "lu")
    with pytest.raises(ValueError, match="Expected a CompareResult or compare folder for plot_compare, got an object "
                                         "of type EstimateResult"):
        plot_compare(load_result(tmp_path / "lu"))
    with pytest.raises(ValueError, match="Expected an EstimateResult or estimate folder for plot_residuals, got an "
                                         "object of type dict"):
        plot_residuals(lu.columns())
    assert plot_residuals(load_result(tmp_path / "lu")) is not None


def test_agreement_refuses_curves_of_the_wrong_shape_or_order():
    # all three angles of a result against one reference angle gave numpy's 'operands could not
    # be broadcast together'; times out of order gave a silently wrong interpolation
    from probskin.normalised import agreement

    t = np.arange(20) / 10.0
    curve = np.sin(t)
    assert agreement(t, curve, t, curve).rmse_deg == pytest.approx(0.0)
    with pytest.raises(ValueError, match=r"curve as two 1-D arrays of one length, got shapes \(20,\) and \(20, 3\)"):
        agreement(t, np.c_[curve, curve, curve], t, curve)
    with pytest.raises(ValueError, match=r"reference as two 1-D arrays of one length, got shapes \(20,\) and \(10,\)"):
        agreement(t, curve, t, curve[:10])
    with pytest.raises(ValueError, match="Expected the times of the curve to increase"):
        agreement(t[::-1], curve, t, curve)


def test_a_marker_trial_refuses_a_rate_that_is_no_number_and_times_that_go_back():
    from probskin.readers.trial import MarkerTrial

    positions = np.zeros((3, 1, 3))
    message = r"^Expected a sampling rate in Hz as a number, got '100'; write e\.g\. 100\.0\.$"
    with pytest.raises(ValueError, match=message):
        MarkerTrial.from_arrays(["A"], positions, "100")
    good = MarkerTrial.from_arrays(["A"], positions, 100)
    assert good.rate_hz == 100.0 and isinstance(good.rate_hz, float)
    for time in ([0.0, np.nan, 0.02], [0.0, 0.02, 0.01]):
        with pytest.raises(ValueError, match="Expected (finite time stamps|time stamps and frame numbers that "
                                             "increase)"):
            MarkerTrial(("A",), 100.0, positions, np.array(time), np.arange(1, 4))
    with pytest.raises(ValueError, match="frame numbers that increase"):
        MarkerTrial(("A",), 100.0, positions, np.array([0.0, 0.01, 0.02]), np.array([1, 1, 2]))


def test_the_top_level_re_exports_what_a_notebook_needs():
    # STYLE.md: probskin re-exports load_model, read_markers, calibrate, estimate, sample, …;
    # estimate and sample had to be imported from their modules
    import subprocess
    import sys

    from probskin.estimation import estimate
    from probskin.inference import SamplerSettings, sample

    assert probskin.estimate is estimate and probskin.sample is sample and probskin.SamplerSettings is SamplerSettings
    assert {"estimate", "sample", "SamplerSettings", "load_model", "calibrate"} <= set(probskin.__all__)
    # and lazily: importing probskin alone loads neither CasADi nor emcee
    code = "import sys, probskin; print('casadi' in sys.modules, 'emcee' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.split() == ["False", "False"]


def test_saving_a_result_into_another_commands_folder_is_refused(subject, tmp_path):
    # the CLI refused an --out folder holding another command's results, but EstimateResult.save
    # into a sample folder mixed the two, and report then read the folder as neither
    from probskin.estimation import estimate
    from probskin.inference import SamplerSettings, sample

    _, cals, trial = subject
    cals = list(cals.values())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ten frames: the ESS targets need not be met to test saving
        posterior = sample(trial, cals, SamplerSettings(seed=1))
    posterior.save(tmp_path / "bands")
    result = estimate(trial, cals, method="proposed")
    before = sorted(p.name for p in (tmp_path / "bands").iterdir())
    with pytest.raises(ValueError, match=r"^Expected a folder without the results of another command, got probskin "
                                         r"sample's posterior.nc, diagnostics.json in .*bands; choose another folder "
                                         r"for estimate, or remove them.$"):
        result.save(tmp_path / "bands")
    assert sorted(p.name for p in (tmp_path / "bands").iterdir()) == before  # nothing written
    result.save(tmp_path / "fit")
    result.save(tmp_path / "fit")  # its own kind again: a re-run
    with pytest.raises(ValueError, match="got probskin estimate's result.json, residuals.csv in .*fit; choose another "
                                         "folder for sample"):
        posterior.save(tmp_path / "fit")
