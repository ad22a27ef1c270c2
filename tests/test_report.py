"""Report figures and the HTML report from finished results; the compare and report commands."""

import re

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from probskin import conventions as cv
from probskin.normalised import normalise_curve
from probskin.calibration import calibrate, read_trial
from probskin.cli import main
from probskin.comparison import compare
from probskin.config.model import load_model
from probskin.estimation import estimate
from probskin.inference import SamplerSettings, sample
from probskin.readers.trc import write_trc
from probskin.report import figures as fg
from probskin.report import html, mcmc, text
from probskin.report import truth as truth_module
from probskin.results import folder_kind, layout, load_result

#: Runs for several seconds (every figure and whole reports of sampled folders): left out by ``pytest -m 'not slow'``.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """One simulated subject; estimates, a posterior and a comparison of flexion_2s, saved."""
    root = tmp_path_factory.mktemp("report")
    assert main(["simulate", str(root / "sim"), "--subjects", "1", "--seed", "2"]) == 0
    subject = root / "sim" / "subject_01"
    model = load_model(subject / "model.toml")
    cals = calibrate(model, ["extended", "flexed"])
    trial = read_trial(subject / "flexion_2s.trc", model)
    out = {"subject": subject, "model": model, "cals": cals, "trial": trial, "root": root}
    for method, names in (("local", ["extended"]), ("lu", ["extended"]), ("proposed", ["extended", "flexed"])):
        result = estimate(trial, [cals[n] for n in names], method=method)
        result.save(root / method)
        out[method] = result
    out["posterior"] = sample(trial, list(cals.values()), SamplerSettings(seed=1))
    out["posterior"].save(root / "sample")
    out["compare"] = compare(trial.window(1, 20), {"two": list(cals.values()), "rigid": [cals["extended"]]},
                             SamplerSettings(seed=1))
    out["compare"].save(root / "compare")
    return out


# --------------------------------------------------------------------------- folders
def test_folder_kinds_are_recognised(study):
    root = study["root"]
    assert [folder_kind(root / n) for n in ("lu", "sample", "compare")] == ["estimate", "sample", "compare"]
    with pytest.raises(ValueError, match="Expected a result folder at .*no such folder"):
        folder_kind(root / "missing")
    with pytest.raises(ValueError, match="Expected a result folder written by probskin"):
        folder_kind(study["subject"])
    # a file inside a result folder (report out/lu/result.json) had been called "no such folder"
    with pytest.raises(ValueError, match=r"Expected a result folder at .*result.json, got a file; give the folder "
                                         r"that holds it \(.*lu\)"):
        folder_kind(root / "lu" / "result.json")


def test_loaded_folders_mirror_the_results_they_were_saved_from(study):
    root = study["root"]
    est, post, cmp = (load_result(root / n) for n in ("proposed", "sample", "compare"))
    for loaded, result in ((est, study["proposed"]), (post, study["posterior"])):
        for name, column in result.columns().items():
            if np.asarray(column).dtype.kind == "U":
                assert list(loaded.columns()[name]) == list(column)
            else:
                np.testing.assert_allclose(loaded.columns()[name], column, atol=1e-6, equal_nan=True)
    np.testing.assert_allclose(est.residual_columns()["thigh_rms_mm"],
                               study["proposed"].residual_columns()["thigh_rms_mm"], atol=1e-6)
    assert post.ci == 0.9 and post.shape == "linear" and post.calibrations == ("extended", "flexed")
    assert cmp.best == study["compare"].best and set(cmp.posteriors) == {"two", "rigid"}
    assert est.label == "proposed (linear: extended, flexed)"


def test_estimates_of_one_trial_share_a_trial_key(study):
    root = study["root"]
    lu, local = load_result(root / "lu"), load_result(root / "local")
    assert layout.trial_key(lu) == layout.trial_key(local) and layout.trial_key(lu)[0]
    other = estimate(study["trial"].window(1, 30), [study["cals"]["extended"]], method="lu")
    assert layout.trial_key(other) != layout.trial_key(lu)


# --------------------------------------------------------------------------- figures
def test_angle_figure_draws_band_median_map_and_baselines(study):
    for result in (study["posterior"], load_result(study["root"] / "sample")):
        axes = fg.plot_angles(result, {"local": study["local"], "lu": study["lu"]}, title="flexion_2s")
        post = study["posterior"]
        for j, ax in enumerate(axes):
            median, mapped, local, lu = ax.lines
            np.testing.assert_allclose(median.get_ydata(), np.rad2deg(post.median[:, j]), atol=1e-5)
            np.testing.assert_allclose(mapped.get_ydata(), np.rad2deg(post.map_angles[:, j]), atol=1e-5)
            np.testing.assert_allclose(lu.get_ydata(), np.rad2deg(study["lu"].angles[:, j]), atol=1e-5)
            (band,) = [c for c in ax.collections if isinstance(c, PolyCollection)]
            edge = np.concatenate([path.vertices[:, 1] for path in band.get_paths()])  # NaN frames split it
            np.testing.assert_allclose([np.nanmin(edge), np.nanmax(edge)], np.rad2deg(
                [np.nanmin(post.lower[:, j]), np.nanmax(post.upper[:, j])]), atol=1e-5)
    assert plt.get_fignums() == []  # nothing left in pyplot's state


def _truth_line(ax):
    (line,) = [ln for ln in ax.lines if ln.get_label() == "truth"]
    return line


def test_angle_figure_draws_the_truth_at_the_results_frames(study):
    from probskin.storage.tables import read_csv

    path = study["subject"] / "truth_flexion_2s.csv"
    truth = read_csv(path)
    window = estimate(study["trial"].window(5, 30), [study["cals"]["extended"]], method="lu")  # frames 5-30
    for result, rows in ((study["posterior"], slice(None)), (window, slice(4, 30))):
        cols = result.columns()
        for given in (path, str(path), truth, {a: truth[a][rows] for a in cv.ANGLE_NAMES}):  # the last: no frames
            for ax, angle in zip(fg.plot_angles(result, truth=given), cv.ANGLE_NAMES):
                line = _truth_line(ax)
                np.testing.assert_allclose(line.get_xdata(), cols["time"])
                np.testing.assert_allclose(line.get_ydata(), truth[angle][rows])
                assert line.get_color() == "black" and line.get_linestyle() == "-"
    # the posterior's MAP is dashed black: the truth is told apart from it by its solid line
    lines = fg.plot_angles(study["posterior"], truth=path)[0].lines
    styles = {ln.get_label(): ln.get_linestyle() for ln in lines}
    assert styles["MAP (deterministic fit)"] == "--" and styles["truth"] == "-"
    assert "truth" not in [ln.get_label() for ln in fg.plot_angles(study["posterior"])[0].lines]
    axes = fg.plot_compare(study["compare"], truth=path)  # the comparison's 20 frames, in its right panels
    for ax, angle in zip(axes[1:], cv.ANGLE_NAMES):
        np.testing.assert_allclose(_truth_line(ax).get_ydata(), truth[angle][:20])


def test_angle_figure_refuses_a_truth_that_is_not_the_results(study):
    from probskin.storage.tables import read_csv

    truth = read_csv(study["subject"] / "truth_flexion_2s.csv")
    n = study["trial"].n_frames
    short = {k: v[:10] for k, v in truth.items()}
    with pytest.raises(ValueError, match=rf"^Expected a truth that covers every frame of the result \(1-{n}\), "
                                         rf"got one without {n - 10} of them \(11, 12, 13, …\); give the truth of "
                                         r"the same trial\.$"):
        fg.plot_angles(study["lu"], truth=short)
    with pytest.raises(ValueError, match=rf"^Expected a truth of one value per frame of the result \({n}\), got 10 "
                                         "values and no frame column"):
        fg.plot_angles(study["lu"], truth={a: short[a] for a in cv.ANGLE_NAMES})
    with pytest.raises(ValueError, match="^Expected a truth with the angles flexion, adduction, internal_rotation, "
                                         "got one without adduction"):
        fg.plot_angles(study["lu"], truth={k: v for k, v in truth.items() if k != "adduction"})
    with pytest.raises(ValueError, match=r"^Expected a truth table \(truth_<trial>.csv\) at .*missing.csv, but there"):
        fg.plot_angles(study["lu"], truth=study["subject"] / "missing.csv")


def test_residual_and_diagnostics_figures_of_real_results(study):
    proposed = study["proposed"].residual_columns()
    axes = fg.plot_residuals(load_result(study["root"] / "proposed"))
    lam = [k for k in proposed if k.startswith("lambda_")]
    assert axes[2].get_ylabel() == "interpolation weight λ" and lam  # the shape interpolates: its λ drawn
    np.testing.assert_allclose(axes[2].lines[0].get_ydata(), proposed[lam[0]], atol=1e-6)
    np.testing.assert_allclose(axes[1].lines[0].get_ydata(), proposed["knee_mismatch_mm"], atol=1e-6)
    assert [ax.get_ylabel() for ax in fg.plot_residuals(study["local"])] == [  # rigid: no λ
        "marker RMS residual (mm)", "knee-centre mismatch (mm)"]
    per_frame = study["posterior"].diagnostics["per_frame"]
    axes = fg.plot_diagnostics(study["posterior"].diagnostics)
    np.testing.assert_allclose(axes[0].lines[0].get_ydata(), np.asarray(per_frame["rhat_flexion"], float))
    np.testing.assert_allclose(axes[3].lines[0].get_ydata(), np.asarray(per_frame["acceptance"], float))
    with pytest.raises(ValueError, match="Expected per-frame diagnostics"):
        fg.plot_diagnostics({"per_frame": {}})


def test_band_parts_figure_draws_each_part_and_their_sum_as_saved(study):
    import json

    saved = json.loads((study["root"] / "sample" / "diagnostics.json").read_text(encoding="utf-8"))
    per_frame = saved["per_frame"]
    for ax, angle in zip(fg.plot_band_parts(saved), ("flexion", "adduction", "internal_rotation")):
        total, markers, landmarks, shape = (line.get_ydata() for line in ax.lines)
        np.testing.assert_allclose(landmarks, np.asarray(per_frame[f"band_sd_landmarks_{angle}"], float))
        np.testing.assert_allclose(total, np.sqrt(markers**2 + landmarks**2 + shape**2))
        # medians over the frames with bands are diagnostics.json's band_parts_sd_deg
        assert np.nanmedian(shape) == pytest.approx(saved["band_parts_sd_deg"]["shape"][["flexion", "adduction",
                                                    "internal_rotation"].index(angle)])
    with pytest.raises(ValueError, match="Expected per-frame band parts"):
        fg.plot_band_parts({"per_frame": {"frame": [1]}})


def test_every_figure_takes_a_result_or_the_path_of_its_folder(study):
    # plot_band_parts(posterior) and plot_diagnostics(posterior) were AttributeErrors
    # ('PosteriorResult' object has no attribute 'get'): they took only posterior.diagnostics
    root, posterior = study["root"], study["posterior"]
    frame = mcmc.worst_frame(posterior.diagnostics)
    expected = fg.plot_band_parts(posterior.diagnostics)[0].lines[0].get_ydata()
    rhat = np.asarray(posterior.diagnostics["per_frame"]["rhat_flexion"], float)
    for given in (posterior, root / "sample", str(root / "sample"), load_result(root / "sample")):
        np.testing.assert_allclose(fg.plot_band_parts(given)[0].lines[0].get_ydata(), expected)
        np.testing.assert_allclose(fg.plot_diagnostics(given)[0].lines[0].get_ydata(), rhat)
        assert mcmc.worst_frame(given) == frame
    lines = fg.plot_angles(root / "sample", {"lu": root / "lu"})[0].lines
    assert [ln.get_label() for ln in lines] == ["posterior median", "MAP (deterministic fit)", "lu"]
    assert fg.plot_residuals(root / "proposed")[2].get_ylabel() == "interpolation weight λ"
    assert [t.get_text() for t in fg.plot_compare(root / "compare")[0].get_yticklabels()] == [
        r["candidate"] for r in study["compare"].table]
    for plot in (mcmc.plot_trace, mcmc.plot_pair):
        assert f"frame {frame}" in plot(posterior, frame).figure.get_suptitle()
        assert f"frame {frame}" in plot(root / "sample", frame).figure.get_suptitle()
    assert plt.get_fignums() == []


def test_figures_refuse_a_result_of_another_kind_in_one_sentence(study):
    root = study["root"]
    with pytest.raises(ValueError, match=r"^Expected a PosteriorResult, a sample folder or their diagnostics for "
                                         r"plot_band_parts, got the estimate folder .*lu; pass one of those\.$"):
        fg.plot_band_parts(root / "lu")
    with pytest.raises(ValueError, match=r"^Expected a PosteriorResult, a sample folder or their diagnostics for "
                                         r"plot_diagnostics, got an object of type EstimateResult; pass one of those"):
        fg.plot_diagnostics(study["lu"])
    with pytest.raises(ValueError, match=r"^Expected a posterior \(DataTree, PosteriorResult or sample folder\) for "
                                         r"plot_trace, got an object of type EstimateResult"):
        mcmc.plot_trace(study["lu"], 1)
    with pytest.raises(ValueError, match=r"^Expected a batch folder for plot_study_curves, got the sample folder "):
        fg.plot_study_curves(root / "sample", "flexion", "flexion_2s")
    with pytest.raises(ValueError, match="^Expected a result folder at .*missing, but there is no such folder"):
        fg.plot_angles(root / "missing")


def test_compare_figure_from_memory_and_folder(study):
    for result in (study["compare"], load_result(study["root"] / "compare")):
        axes = fg.plot_compare(result)
        names = [r["candidate"] for r in result.table]
        assert [t.get_text() for t in axes[0].get_yticklabels()] == names
        cols = result.angle_columns()
        for ax, angle in zip(axes[1:], cv.ANGLE_NAMES):  # each candidate's median and band
            assert [ln.get_label() for ln in ax.lines] == names
            for line, band, name in zip(ax.lines, ax.collections, names):
                np.testing.assert_allclose(line.get_ydata(), cols[f"{name}_{angle}"], atol=1e-9)
                bounds = result.posteriors[name].columns()
                edge = np.concatenate([path.vertices[:, 1] for path in band.get_paths()])
                np.testing.assert_allclose([np.nanmin(edge), np.nanmax(edge)], [
                    np.nanmin(bounds[f"{angle}_lower"]), np.nanmax(bounds[f"{angle}_upper"])], atol=1e-5)
        colours = fg.candidate_colours(result.table)
        assert colours == {"two": fg.method_colour("proposed (linear)"), "rigid": fg.method_colour("lu")}
        assert [ln.get_color() for ln in axes[1].lines] == [colours[n] for n in names]


def test_a_method_has_one_colour_in_every_figure(study):
    local = load_result(study["root"] / "local")
    posterior = fg.plot_angles(study["posterior"], {"local (rigid)": local, "lu (rigid)": study["lu"]})
    overview = fg.plot_angles(study["proposed"], {"lu (rigid)": study["lu"], "local (rigid)": local},
                              label="proposed (linear)")
    for axes in (posterior, overview):
        by_label = {ln.get_label(): ln.get_color() for ln in axes[0].lines}
        assert by_label["local (rigid)"] == fg.method_colour("local") == "tab:orange"
        assert by_label["lu (rigid)"] == fg.method_colour("lu") == "tab:green"
    assert {ln.get_label(): ln.get_color() for ln in overview[0].lines}["proposed (linear)"] == "tab:blue"
    assert fg.method_colour("proposed (bilinear: a, b, c, d)") == "tab:purple" and fg.method_colour("x") is None
    assert fg.plot_angles(study["lu"])._repr_png_()[:4] == b"\x89PNG"


def test_normalised_curve_recovers_the_turning_point_and_extremes():
    t = np.linspace(0.0, 3.0, 301)
    turn = 1.0  # the turning point at one third of the trial: normalised time 0.5 must land on it
    phase = np.where(t <= turn, t / turn, 1 + (t - turn) / (t[-1] - turn))
    angle = 5 + 95 * (0.5 + 0.5 * np.cos(np.pi * phase))  # flexed (100) -> extended (5) -> flexed
    u, y = normalise_curve(t, angle, 5.0, 100.0)
    assert u[0] == 0 and u[-1] == 1 and u.size == 101
    np.testing.assert_allclose(y[[0, 50, 100]], [1.0, 0.0, 1.0], atol=1e-3)
    np.testing.assert_allclose(y, 0.5 + 0.5 * np.cos(2 * np.pi * u), atol=2e-3)
    gappy = angle.copy()
    gappy[200:210] = np.nan
    assert np.isnan(normalise_curve(t, gappy, 5.0, 100.0)[1]).any()
    with pytest.raises(ValueError, match="Expected two different calibrated extremes"):
        normalise_curve(t, angle, 5.0, 5.0)
    with pytest.raises(ValueError, match="Expected a turning point inside the trial"):
        normalise_curve(t, t, 0.0, 3.0)


def test_normalised_view_across_subjects(study):
    cals = study["cals"]
    extremes = [(float(np.rad2deg(cals["extended"].angles[0])), float(np.rad2deg(cals["flexed"].angles[0])))] * 2
    axes = fg.plot_normalised({"proposed": [study["proposed"], study["posterior"]], "lu": [study["lu"]] * 2},
                              extremes, angle="flexion")
    proposed = axes[0]
    # two dotted subjects, the mean, mean ± SD and the two calibrated extremes
    assert [ln.get_linestyle() for ln in proposed.lines[:2]] == [":", ":"] and len(proposed.lines) == 7
    mean = proposed.lines[2].get_ydata()
    assert proposed.lines[2].get_color() == fg.method_colour("proposed") and axes[1].lines[2].get_color() == (
        fg.method_colour("lu"))  # each method in its colour
    assert abs(mean[0] - 1) < 0.1 and abs(mean[50]) < 0.1  # the proposed method reaches the calibrated extremes
    with pytest.raises(ValueError, match="Expected one result per subject"):
        fg.plot_normalised({"lu": [study["lu"]]}, extremes)


# --------------------------------------------------------------------------- ArviZ
def test_mcmc_plots_of_one_frame(study):
    d = study["posterior"].diagnostics
    frame = mcmc.worst_frame(d)
    per = d["per_frame"]
    worst = max(max(per[f"rhat_{a}"][i] for a in cv.ANGLE_NAMES) for i in range(len(per["frame"])))
    assert max(per[f"rhat_{a}"][per["frame"].index(frame)] for a in cv.ANGLE_NAMES) == worst
    loaded = load_result(study["root"] / "sample")
    dt = loaded.datatree  # an attribute, as on the in-memory result
    # the saved (compact) posterior keeps every angle's draws
    sizes = study["posterior"].datatree["posterior"]["flexion"].sizes
    assert loaded.datatree is dt and dt["posterior"]["flexion"].sizes == sizes
    for plot in (mcmc.plot_trace, mcmc.plot_rank, mcmc.plot_pair):
        axes = plot(dt, frame)
        assert f"frame {frame}" in axes.figure.get_suptitle() and list(axes) == axes.figure.axes
        named = " ".join(t.get_text() for ax in axes for t in (ax.title, ax.xaxis.label, ax.yaxis.label, *ax.texts))
        assert all(angle in named for angle in cv.ANGLE_NAMES)  # every angle drawn, and named
        assert isinstance(axes.figure, fg.Figure) and axes._repr_png_()[:4] == b"\x89PNG"  # shown inline in Jupyter
    with pytest.raises(ValueError, match="Expected a sampled frame"):
        mcmc.plot_trace(dt, 10_000)
    assert plt.get_fignums() == []


# --------------------------------------------------------------------------- words and HTML
def test_comparison_in_words():
    table = [{"candidate": "four", "elpd_diff": 0.0, "dse": 0.0},
             {"candidate": "two", "elpd_diff": -4632.0, "dse": 51.3},
             {"candidate": "one", "elpd_diff": -3.1, "dse": 2.4},
             {"candidate": "half", "elpd_diff": -40.0, "dse": 13.0}]
    assert text.describe_comparison(table) == (
        "four is best; two is worse by 4632 ± 51 (90 SE); one is worse by 3.1 ± 2.4 (1.3 SE), "
        "which the data do not separate from the best; half is worse by 40 ± 13 (3.1 SE), a weak difference."
    )
    assert text.describe_comparison([{"candidate": "four", "elpd_diff": 0.0, "dse": 0.0},
                                     {"candidate": "two", "elpd_diff": -283.0, "dse": 27.0, "dse_blocks": 150.0}]) == (
        "four is best; two is worse by 283 ± 27 (10 SE) — but only 1.9 SE over blocks of frames (± 150), "
        "the misfit being correlated in time.")
    assert text.describe_comparison([{"candidate": "four", "elpd_diff": 0.0, "dse": 0.0},
                                     {"candidate": "two", "elpd_diff": -3726.0, "dse": 46.0, "dse_blocks": 276.0}]) == (
        "four is best; two is worse by 3726 ± 46 (81 SE), 14 SE over blocks of frames (± 276).")
    # a 3-frame trial: no SE over blocks of frames, and the sentence says what that leaves
    assert text.describe_comparison([{"candidate": "four", "elpd_diff": 0.0, "dse": 0.0},
                                     {"candidate": "two", "elpd_diff": -95.0, "dse": 2.5,
                                      "dse_blocks": float("nan")}]) == (
        "four is best; two is worse by 95.0 ± 2.5 (38 SE) — too few frames for the SE over blocks of frames, "
        "which allows for a misfit correlated in time, so this SE is optimistic.")
    assert "optimistic" in text.describe_comparison([{"candidate": "four", "elpd_diff": 0.0, "dse": 0.0},
                                                     {"candidate": "two", "elpd_diff": -95.0, "dse": 2.5,
                                                      "dse_blocks": None}])  # NaN as compare.json holds it
    assert text.describe_comparison([{"candidate": "a", "elpd_diff": 0.0, "dse": 0.0},
                                     {"candidate": "b", "elpd_diff": 0.0, "dse": 0.0}]) == (
        "a is best; b scores the same (identical pointwise log-likelihoods).")
    assert text.pareto_warnings([{"candidate": "a", "warning": ""}, {"candidate": "b", "warning": "3 of 9"}]) == [
        "b: 3 of 9"]


@pytest.fixture(scope="module")
def report(study, tmp_path_factory):
    """The report of the study's estimates, posterior and comparison: its folder and page."""
    root, folder = study["root"], tmp_path_factory.mktemp("page")
    out = html.write_report([root / "local", root / "lu", root / "proposed", root / "sample", root / "compare"],
                            folder / "report.html")
    return folder, out.read_text(encoding="utf-8")


def test_html_report_is_self_contained_with_provenance(study, report):
    tmp_path, page = report
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    assert not re.search(r"<script|<link|src=\"http|url\(", page)  # offline: nothing fetched
    assert page.count('src="data:image/png;base64,') >= 5 + 2 + 5 + 1 + 4
    sha = study["lu"].provenance["inputs"]["trial"]["sha256"]
    assert sha[:16] in page and "flexion_2s.trc" in page
    for heading in ("Overview", "Estimate: lu (rigid: extended)", "Posterior: linear (extended, flexed)",
                    "Comparison:", "Candidate two", "MCMC plots of frame"):
        assert heading in page
    assert text.describe_comparison(study["compare"].table) in page.replace("&#x27;", "'")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]  # no temporary file left


def test_report_command_and_its_errors(study, tmp_path, capsys):
    root = study["root"]
    frame = int(study["posterior"].frame_numbers[5])
    assert main(["report", str(root / "lu"), str(root / "sample"), "--frame", str(frame),
                 "--out", str(tmp_path / "r.html")]) == 0
    page = (tmp_path / "r.html").read_text()
    assert f"MCMC plots of frame {frame} (the frame asked for)" in page
    assert "<h4>What the band is made of</h4>" in page
    # the progress bar counts the figures as they are drawn, each one embedded in the page
    assert re.search(rf"report: {page.count('src=\"data:image/png')}figure \[", capsys.readouterr().err)
    for argv, message in (
        ([str(study["subject"]), "--out", str(tmp_path / "x.html")], "Expected a result folder written by probskin"),
        ([str(root / "lu"), "--out", str(tmp_path / "x.pdf")], "Expected --out to name an .html file"),
        ([str(root / "sample"), "--frame", "9999", "--out", str(tmp_path / "x.html")], "Expected a sampled frame"),
    ):
        assert main(["report", *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.html").exists()


# --------------------------------------------------------------------------- compare command
def test_compare_command_writes_tables_figure_and_words(study, tmp_path, capsys):
    short = tmp_path / "short.trc"
    write_trc(short, study["trial"].window(1, 16))
    model = str(study["subject"] / "model.toml")
    assert main(["compare", model, str(short), "--candidate", "two=extended,flexed", "--candidate",
                 "rigid=extended", "--seed", "3", "--tau", "0.05", "--out", str(tmp_path / "cmp")]) == 0
    stdout = capsys.readouterr().out
    cmp = tmp_path / "cmp"
    assert (f"wrote {cmp / 'compare.csv'}, {cmp / 'compare_angles.csv'}, {cmp / 'compare_pointwise.csv'}, "
            f"{cmp / 'compare.json'} and {cmp / 'compare.png'}, and each candidate's sample folder: {cmp / 'two'}, "
            f"{cmp / 'rigid'}") in stdout  # every file written, by name
    lines = (tmp_path / "cmp" / "compare.csv").read_text().splitlines()
    assert lines[0] == "candidate,elpd,se,elpd_diff,dse,p_loo,warning,n_refit,dse_blocks"
    best, other = (line.split(",")[0] for line in lines[1:3])
    assert re.search(rf"{best} is best; {other} is worse by [\d.]+ ± [\d.]+ \(", stdout)
    refits = re.search(r"refitted exactly where Pareto k > 0.7, or above ArviZ's lower limit for the draws kept: "
                       r"(\w+) (\d+), (\w+) (\d+)", stdout)
    import csv

    table = list(csv.DictReader(lines))
    assert refits and {refits[1]: refits[2], refits[3]: refits[4]} == {r["candidate"]: r["n_refit"] for r in table}
    pointwise = list(csv.DictReader((tmp_path / "cmp" / "compare_pointwise.csv").read_text().splitlines()))
    for row in table:  # the pointwise file adds up to the table's ELPDs
        total = sum(float(r[row["candidate"]]) for r in pointwise)
        assert abs(total - float(row["elpd"])) < 1e-6 * abs(total)
    assert (tmp_path / "cmp" / "compare.png").read_bytes()[:4] == b"\x89PNG"
    assert {"two", "rigid"} <= {p.name for p in (tmp_path / "cmp").iterdir()}


@pytest.mark.parametrize("candidates, message", [
    (["two=extended,flexed"], "Expected at least two --candidate options"),
    (["a=extended", "a=flexed"], "Expected distinct candidate names"),
    (["a/b=extended", "c=flexed"], "Expected --candidate names made of ASCII letters, digits"),
    (["a=extended,flexed,internal", "b=flexed"], "Expected a candidate as NAME=A"),
    (["a=extnded", "b=flexed"], "did you mean 'extended'"),
])
def test_compare_command_errors(study, tmp_path, capsys, candidates, message):
    argv = ["compare", str(study["subject"] / "model.toml"), str(study["subject"] / "flexion_2s.trc"),
            "--out", str(tmp_path / "o")]
    for c in candidates:
        argv += ["--candidate", c]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_report_reads_a_batch_folder(tmp_path):
    from probskin.batch import run_study
    from probskin.config.study import load_study
    from probskin.simulate import SimOptions, simulate_study

    simulate_study(tmp_path / "subjects", 2, 3, SimOptions())
    study_file = tmp_path / "study.toml"
    study_file.write_text(
        'name = "tiny"\nsubjects = ["subjects/subject_*/model.toml"]\ntrials = ["flexion_2s.trc"]\n'
        'methods = ["lu", "proposed"]\n[models]\nextended = ["extended"]\nflexion = ["extended", "flexed"]\n'
        '[curves.flexion]\ntrials = ["flexion_*"]\nangle = "flexion"\nzero = "extended"\none = "flexed"\n'
    )
    run_study(load_study(study_file), tmp_path / "out", progress=False)
    assert folder_kind(tmp_path / "out") == "batch"
    result = load_result(tmp_path / "out")
    assert result.label == "tiny (4 units, 0 failed)"
    page = html.render_report([result])
    assert "Study: tiny" in page and "Normalised curves across subjects" in page
    assert page.count("<img") == 1 and "subject_02/flexion_2s/proposed-flexion" in page


# --------------------------------------------------------------------------- cycles and key values
def _gait_tables(folder):
    """quantities.csv and cycles_long.csv of known gait draws in ``folder``: 3 cycles whose swing
    peaks are 60, 62, 64 deg, and a per-draw offset of ±2 deg that the session band leaves out."""
    from probskin.quantities import key_values, trial_cycles
    from probskin.quantities.curves import cycle_curves
    from probskin.readers.event_files import GaitEvents
    from probskin.storage.tables import write_csv

    t = np.arange(0, 3 + 1e-9, 0.01)
    percent = 100 * (t % 1.0)
    offsets = np.linspace(-2, 2, 41)
    flexion = 5 + 55 * np.exp(-0.5 * ((percent - 73) / 10) ** 2) + 2 * np.floor(t)
    base = np.stack([flexion, np.sin(2 * np.pi * percent / 100), 0 * t], axis=-1)
    draws = base[None] + offsets[:, None, None]
    cycles, method, _ = trial_cycles(GaitEvents({"right": [0, 1, 2, 3]}, {"right": [0.6, 1.6, 2.6]}, "known events"),
                                     "right", t)
    session = key_values(draws - offsets[:, None, None], t, cycles, method)
    key_values(draws, t, cycles, method).save(folder / "quantities.csv", 0.9, session)
    write_csv(folder / "cycles_long.csv", cycle_curves(draws, draws - offsets[:, None, None], t, cycles, 0.9).columns())


def test_cycle_figure_and_key_value_table_from_the_folders_files(study, tmp_path):
    import shutil

    shutil.copytree(study["root"] / "sample", tmp_path / "gait")
    _gait_tables(tmp_path / "gait")
    folder = load_result(tmp_path / "gait")
    assert folder.has_cycles and folder.cycle_curves.labels == ("1", "2", "3", "mean")
    flexion = fg.plot_cycles(tmp_path / "gait")[0]
    assert sum(isinstance(c, PolyCollection) for c in flexion.collections) == 2  # absolute and session bands
    cycles, mean, off = flexion.lines[:3], flexion.lines[3], flexion.lines[4]
    np.testing.assert_allclose([line.get_ydata()[73] for line in cycles], [60, 62, 64], atol=1e-5)
    np.testing.assert_allclose(mean.get_ydata()[73], 62.0, atol=1e-5)
    np.testing.assert_allclose(off.get_xdata(), [60, 60], atol=1e-5)
    absolute, session = (c.get_paths()[0].vertices[:, 1] for c in flexion.collections[:2])
    assert np.ptp(absolute) > np.ptp(session)  # the offset's ±1.8 deg widens only the absolute band
    page = html.render_report([folder, load_result(study["root"] / "sample")])
    # the mean cycle's swing peak: 62 deg, ±1.8 (90 % of offsets ±2), cycles 60, 62, 64 (SD 2); the
    # within-session draws have no offset: an interval of one value
    assert ("<td>peak flexion swing</td><td>mean</td><td>62.0 [60.2, 63.8] deg</td><td>[62.0, 62.0] deg</td>"
            "<td>2.0 deg</td>") in page
    assert "rom adduction" in page and "known events" in page and "Gait cycles" in page
    assert page.count("No gait cycles or key values: this folder has no quantities.csv") == 1  # the older folder
    assert plt.get_fignums() == []


def test_forest_plot_of_key_values_across_subjects(tmp_path):
    from probskin.batch import KEY_VALUE_COLUMNS, SUMMARY_COLUMNS
    from probskin.storage.tables import write_csv, write_json

    write_json(tmp_path / "study.json", {"layout": 2, "kind": "probskin-batch", "name": "gait", "units": [],
                                         "n_units": 2, "ci": 0.8})
    write_csv(tmp_path / "summary.csv", {c: np.array([], dtype=object) for c in SUMMARY_COLUMNS})
    write_csv(tmp_path / "curves.csv", {"curve": np.array([], dtype=object)})
    units = ["s1/walk/sample-two", "s2/walk/sample-two"]
    rows = [(u, q, m, m - 2, m + 3 + i) for i, u in enumerate(units)
            for q, m in (("peak_flexion_swing", 60.0 + i), ("rom_flexion", 55.0 - i), ("max_adduction", 4.0))]
    table = {c: np.array([""] * len(rows), dtype=object) for c in KEY_VALUE_COLUMNS}
    for k, column in enumerate(("unit", "quantity", "median", "lower", "upper")):
        table[column] = np.array([r[k] for r in rows], dtype=object)
    table["quantity_unit"] = np.array(["deg"] * len(rows), dtype=object)
    write_csv(tmp_path / "key_values.csv", table)
    study = load_result(tmp_path)
    axes = fg.plot_key_values_forest(tmp_path)
    assert [ax.get_title() for ax in axes] == ["peak flexion swing", "rom flexion"]  # only those it has
    swing = axes[0].lines  # per unit from the top: its interval, then its median
    assert swing[0].get_xdata().tolist() == [58.0, 63.0] and swing[1].get_xdata().tolist() == [60.0]
    assert swing[2].get_xdata().tolist() == [59.0, 65.0] and swing[0].get_ydata()[0] > swing[2].get_ydata()[0]
    assert [t.get_text() for t in axes[0].get_yticklabels()] == units  # at y 1 and 0: s1 on top
    assert "80% credible interval" in axes.figure.get_suptitle()  # the study's ci
    page = html.render_report([study])
    assert "Key values across subjects" in page and "Per sample unit (2)" in page
    with pytest.raises(ValueError, match="Expected key values peak_flexion_stance in the key_values.csv of"):
        fg.plot_key_values_forest(study, ["peak_flexion_stance"])
    assert plt.get_fignums() == []


# --------------------------------------------------------------------------- hostile folders
#: Strings a crafted result folder may hold; the folder names use the two without a '/'.
HOSTILE = ("<script>alert(1)</script>", '"><img src=x onerror=alert(1)>', "<svg onload=alert(1)>")
HOSTILE_NAMES = ('"><img src=x onerror=alert(2)>', "<svg onload=alert(2)>")
#: What the fields are filled with: the tags, and LaTeX that matplotlib would parse as mathtext.
POISON = (*HOSTILE, r"$\foo$ and $x_{$")
#: Every tag and attribute the report itself writes.
REPORT_TAGS = {"html", "head", "meta", "title", "style", "body", "h1", "h2", "h3", "h4", "p", "nav", "ol", "ul", "li",
               "a", "section", "table", "tr", "th", "td", "figure", "img", "figcaption", "div"}
REPORT_ATTRIBUTES = {"lang", "charset", "name", "content", "id", "href", "class", "alt", "src"}


def _poison(obj, keep=(), counter=None):
    """``obj`` with every string value hostile, and a hostile key added to every map of one value type."""
    counter = counter if counter is not None else [0]

    def hostile():
        counter[0] += 1
        return POISON[counter[0] % len(POISON)]

    if isinstance(obj, str):
        return hostile()
    if isinstance(obj, list):
        return [_poison(x, keep, counter) for x in obj]
    if isinstance(obj, dict):
        out = {k: (v if k in keep else _poison(v, keep, counter)) for k, v in obj.items()}
        kinds = {type(v) for v in obj.values()}
        if len(kinds) == 1 and not (kinds & {int, float, bool}) and obj:
            out[hostile()] = _poison(next(iter(obj.values())), keep, counter)
        return out
    return obj


def _rewrite_json(path, change):
    import json

    path.write_text(json.dumps(change(json.loads(path.read_text(encoding="utf-8")))), encoding="utf-8")


def _poison_csv(path, rename=lambda name: name):
    from probskin.storage.tables import read_csv, write_csv

    columns = read_csv(path)
    poisoned = lambda n: np.array([POISON[i % len(POISON)] for i in range(n)])  # noqa: E731
    write_csv(path, {rename(k): (poisoned(len(v)) if v.dtype.kind == "U" else v) for k, v in columns.items()})


def _poison_sample(folder):
    import xarray as xr

    from probskin.inference.store import open_datatree

    def diagnostics(d):
        d = _poison(d, keep=("ci",))
        # a frame is a whole number (a folder whose frame is text is refused): the reasons carry the text
        d["failed_frames"] = [*d.get("failed_frames", []), {"frame": 1, "reasons": list(HOSTILE)},
                              {"frame": 2, "reasons": [HOSTILE[2]]}]
        d["notes"] = list(HOSTILE)
        return d

    _rewrite_json(folder / "diagnostics.json", diagnostics)
    _poison_csv(folder / "angles.csv")
    tree = open_datatree(folder / "posterior.nc")
    tree = tree.load()
    tree.close()
    tree.attrs["probskin_shape"] = POISON[-1]
    tree.attrs["probskin_calibrations"] = list(HOSTILE)
    (folder / "posterior.nc").unlink()
    tree.to_netcdf(folder / "posterior.nc", engine="h5netcdf")
    assert isinstance(xr.open_datatree(folder / "posterior.nc", engine="h5netcdf").attrs["probskin_shape"], str)


def _hostile_batch(folder):
    from probskin.storage.tables import write_csv, write_json

    folder.mkdir()
    n = 3
    write_csv(folder / "summary.csv", {
        "unit": np.array(HOSTILE), "model": np.array(HOSTILE[::-1]), "status": np.array(["ok", "failed", HOSTILE[2]]),
        "n_frames_estimated": np.arange(n), "thigh_rms_mm": np.ones(n), "elpd_diff": np.zeros(n)})
    write_csv(folder / "curves.csv", {
        "curve": np.array([HOSTILE[0]] * n), "trial": np.array([POISON[-1]] * n), "model": np.array([HOSTILE[2]] * n),
        "method": np.array([HOSTILE[0]] * n), "angle": np.array(["flexion"] * n), "time": np.linspace(0, 1, n),
        "mean": np.zeros(n), "sd": np.ones(n), "n": np.full(n, 2)})
    write_json(folder / "study.json", _poison({
        "layout": 2, "name": "a study", "study": {"path": "study.toml", "sha256": "ab" * 32}, "versions": {"probskin": "0"},
        "methods": ["local"], "models": {"m": {"postures": ["extended"], "delta": "flexion"}},
        "sampler": {"tau": 0.07, "likelihood": "gaussian"}, "ci": 0.9, "solver": "lm", "seed": 1,
        "subjects": {"s": "model.toml"}, "n_units": n, "n_ok": 1, "n_failed": 1, "notes": ["a note"],
        "units": [{"id": "u", "status": "ok"}, {"id": "v", "status": "failed", "error": "an error"}]},
        keep=("status",)))


def _check_no_hostile_tag(page):
    from html.parser import HTMLParser

    tags, attributes, links = set(), set(), []

    class Collect(HTMLParser):
        def handle_starttag(self, tag, attrs):
            tags.add(tag)
            attributes.update(name for name, _ in attrs)
            links.extend(value for name, value in attrs if name in ("href", "src"))

    Collect().feed(page)
    assert tags <= REPORT_TAGS, tags - REPORT_TAGS
    assert attributes <= REPORT_ATTRIBUTES, attributes - REPORT_ATTRIBUTES
    assert all(v.startswith(("data:image/png;base64,", "#r", html.DOCS_URL)) for v in links)
    for hostile in (*HOSTILE, *HOSTILE_NAMES):
        assert hostile not in page


def test_hostile_strings_in_every_field_of_every_result_kind_reach_the_report_as_text(study, tmp_path):
    import shutil

    from probskin.report.truth import errors_against_truth, save_truth
    from probskin.storage.tables import read_csv, write_csv

    root = study["root"]
    estimate_dir, sample_dir, compare_dir = (tmp_path / f"{HOSTILE_NAMES[0]} {kind}" for kind in
                                             ("estimate", "sample", "compare"))
    shutil.copytree(root / "proposed", estimate_dir)
    shutil.copytree(root / "sample", sample_dir)
    shutil.copytree(root / "compare", compare_dir)
    _rewrite_json(estimate_dir / "result.json", _poison)
    _poison_csv(estimate_dir / "angles.csv")
    _poison_csv(estimate_dir / "residuals.csv")
    _poison_sample(sample_dir)
    # a compare candidate renamed everywhere it appears (to a plain name: compare writes no other, and
    # report refuses one that is not, test_corpus.report_compare_candidate_*)
    name = "two_renamed"
    (compare_dir / "two").rename(compare_dir / name)
    _poison_sample(compare_dir / name)

    def table(meta):
        for row in meta["table"]:
            row["candidate"] = name if row["candidate"] == "two" else row["candidate"]
        return _poison(meta, keep=("candidate", "n_observations"))

    _rewrite_json(compare_dir / "compare.json", table)
    _poison_csv(compare_dir / "compare_angles.csv",
                lambda col: col.replace("_minus_two_", f"_minus_{name}_").replace("two_", f"{name}_", 1)
                if col.startswith("two_") or "_minus_two_" in col else col)
    batch_dir = tmp_path / f"{HOSTILE_NAMES[0]} batch"
    _hostile_batch(batch_dir)
    truth_dir = tmp_path / f"{HOSTILE_NAMES[1]} truth"
    truth_file = tmp_path / "truth_trial.csv"
    write_csv(truth_file, {k: study["proposed"].columns()[k] for k in ("frame", "time", *cv.ANGLE_NAMES)})
    save_truth(truth_dir, errors_against_truth({"proposed": study["proposed"], "posterior": study["posterior"]},
                                               read_csv(truth_file)), truth_file, ci=0.9)
    _poison_csv(truth_dir / "truth_errors.csv")
    _rewrite_json(truth_dir / "truth.json", lambda meta: _poison(meta, keep=("ci",)))
    out = html.write_report([estimate_dir, sample_dir, compare_dir, batch_dir, truth_dir], tmp_path / "report.html")
    page = out.read_text(encoding="utf-8")
    _check_no_hostile_tag(page)
    assert html._e(HOSTILE[0]) in page and html._e(HOSTILE_NAMES[1]) in page  # shown, as text
    assert "frame 1: " + html._e("; ".join(HOSTILE)) in page  # a failed-frame entry's reasons, escaped
    assert "<th>candidate</th>" in page  # the study's units tell compare rows apart
    assert "Truth: " in page and "<th>RMSE flexion (deg)</th>" in page


def test_report_draws_the_truth_in_the_figures_of_its_trial_and_scores_the_candidates(study, tmp_path):
    import json

    from probskin.storage.tables import read_csv, write_csv

    root, subject = study["root"], study["subject"]
    path = subject / "truth_flexion_2s.csv"
    truth = read_csv(path)
    scored = truth_module.errors_against_truth({"lu": study["lu"]}, truth)
    paths = truth_module.save_truth(tmp_path / "truth", scored, path, ci=0.9, trial=subject / "flexion_2s.trc")
    assert paths["angles"].read_bytes() == path.read_bytes()  # the folder keeps the truth it was scored against
    meta = json.loads(paths["meta"].read_text(encoding="utf-8"))
    assert meta["provenance"]["inputs"]["trial"]["sha256"] == study["lu"].provenance["inputs"]["trial"]["sha256"]
    results = [load_result(root / n) for n in ("local", "lu", "proposed", "sample", "compare")]
    page = html.render_report([*results, load_result(tmp_path / "truth")])
    note = "Thin solid black: the true angles ("
    # the overview, three estimates, the posterior, the comparison's figure and its two candidates
    assert page.count(note) == 1 + 3 + 1 + 1 + 2
    assert "The true angles are drawn as a thin solid black line" in page  # the truth section says where
    table = study["compare"].table
    errors = truth_module.errors_against_truth({r["candidate"]: study["compare"].posteriors[r["candidate"]]
                                                for r in table}, truth)
    assert "<th>RMSE against the truth, internal rotation (deg)</th>" in page
    for i, row in enumerate(table):  # each candidate's row ends with its three RMSEs
        cells = "".join(f"<td>{errors[f'rmse_{a}'][i]:.2f}</td>" for a in cv.ANGLE_NAMES)
        assert re.search(rf"<tr><td>{row['candidate']}</td>[^\n]*{re.escape(cells)}</tr>", page)
    assert html._e(truth_module.describe_pick(table[0]["candidate"], errors)) in page
    # the truth of another trial file is drawn nowhere, and the comparison gets no RMSE
    truth_module.save_truth(tmp_path / "other", scored, path, trial=subject / "flexion_4s.trc")
    other = html.render_report([load_result(root / "lu"), load_result(root / "compare"),
                                load_result(tmp_path / "other")])
    assert note not in other and "RMSE against the truth" not in other
    # a truth that stops short of the result's frames is left out with a sentence; the report is still made
    write_csv(tmp_path / "truth_short.csv", {k: v[:10] for k, v in truth.items()})
    truth_module.save_truth(tmp_path / "short", scored, tmp_path / "truth_short.csv", trial=subject / "flexion_2s.trc")
    short = html.render_report([load_result(root / "lu"), load_result(tmp_path / "short")])
    assert note not in short and "is not drawn: Expected a truth that covers every frame of the result" in short


def test_report_links_to_the_documentation_site_and_alt_texts_keep_decimals(study, report):
    page = report[1]
    assert "docs/report.md" not in page and f'href="{html.DOCS_URL}report.html"' in page
    threshold = study["posterior"].diagnostics["thresholds"]["max_rhat"]
    assert f'alt="Per frame: R-hat over walkers (band reported below {threshold:.3g}), bulk' in page


def test_comparison_records_the_winners_options(study):
    for result in (study["compare"],  # the winner named first, and named last:
                   compare(study["trial"].window(1, 8), {"rigid": [study["cals"]["extended"]],
                                                         "two": list(study["cals"].values())},
                           SamplerSettings(seed=1), refit=False)):
        best = result.posteriors[result.best].provenance
        assert result.provenance["options"] == best["options"] and result.provenance["seed"] == best["seed"]
        assert result.provenance["options"]["shape"] == {"two": "linear", "rigid": "rigid"}[result.best]


def test_errors_against_truth_match_frames_and_count_the_bands():
    class Result:
        def __init__(self, cols):
            self.cols = cols

        def columns(self):
            return self.cols

    frames = np.arange(1, 11, dtype=float)
    truth = {"frame": frames, "time": frames / 50, **{a: np.zeros(10) for a in cv.ANGLE_NAMES}}
    errors = np.array([3.0, -4.0] * 5)  # RMSE sqrt((9 + 16) / 2)
    estimate = Result({"frame": frames[2:], **{a: errors[2:] for a in cv.ANGLE_NAMES}})  # a window of the trial
    banded = {"frame": frames, **{a: errors for a in cv.ANGLE_NAMES}}
    for a in cv.ANGLE_NAMES:  # bands of half-width 3.5 around the errors: they hold 0 where |error| is 3
        banded[f"{a}_lower"], banded[f"{a}_upper"] = errors - 3.5, errors + 3.5
    banded["flexion_lower"] = np.where(frames == 1, np.nan, banded["flexion_lower"])  # a frame without a band
    table = truth_module.errors_against_truth({"lu": estimate, "posterior": Result(banded)}, truth)
    assert list(table["method"]) == ["lu", "posterior"] and list(table["n_frames"]) == [8, 10]
    np.testing.assert_allclose(table["rmse_flexion"], [np.sqrt(12.5)] * 2)
    assert np.isnan(table["coverage_flexion"][0])
    assert table["coverage_adduction"][1] == 0.5 and table["coverage_flexion"][1] == 4 / 9
    np.testing.assert_allclose(table["band_width_internal_rotation"][1], 7.0)
    lines = truth_module.format_truth_table(table)
    assert lines[0].split() == ["RMSE,", "bones", "(°)", "bands", "hold", "the", "bones"]
    assert lines[2].split()[:3] == ["lu", "8", f"{np.sqrt(12.5):.2f}"] and "44%" in lines[3]
    # against the truth the palpated landmarks define, here 1 deg above the bones' in every angle
    palpated = {**truth, **{a: np.ones(10) for a in cv.ANGLE_NAMES}}
    both = truth_module.errors_against_truth({"lu": estimate, "posterior": Result(banded)}, truth, palpated)
    np.testing.assert_allclose(both["rmse_palpated_adduction"], [np.sqrt((4 + 25) / 2)] * 2)
    assert all(np.array_equal(both[k], table[k], equal_nan=True) for k in table if k != "method")
    lines = truth_module.format_truth_table(both)
    assert "RMSE, palpated landmarks (°)" in lines[0]
    assert lines[2].split()[:6] == ["lu", "8", *[f"{np.sqrt(12.5):.2f}"] * 3, f"{np.sqrt(14.5):.2f}"]
    with pytest.raises(ValueError, match="no frame number in common"):
        truth_module.errors_against_truth({"x": Result({**banded, "frame": frames + 100})}, truth)


# --------------------------------------------------------------------------- figures that explain themselves
def test_compare_note_gives_each_candidates_internal_rotation_band_by_part():
    d = {"four": {"band_parts_sd_deg": {"markers": [0.3, 0.4, 1.6], "shape": [1.9, 2.8, 7.6]},
                  "per_frame": {"band_sd_markers_internal_rotation": [1.0, 2.4], "band_sd_shape_internal_rotation":
                                [3.0, 47.4, None]}},
         "two": {"band_parts_sd_deg": {"markers": [0.3, 0.6, 0.9], "shape": [2.6, 4.2, 6.9]}}}
    note = text.compare_band_note(d)
    assert note.startswith("Band SD of internal rotation by part, median over frames (largest), deg — four: markers "
                           "1.6 (up to 2), shape 7.6 (up to 47); two: markers 0.9, shape 6.9. ELPD scores")
    assert note.endswith("so the best-scoring model need not have the narrowest band.")
    assert text.compare_band_note({"two": {}}) == "" and text.compare_band_note({}) == ""


def test_a_cycle_figure_with_nothing_to_draw_says_so_instead_of_empty_axes():
    from probskin.quantities.curves import CycleCurves

    empty = CycleCurves(("trial", "mean"), np.linspace(0, 100, 101), np.full((2, 3, 2, 101, 3), np.nan),
                        np.full(2, np.nan), 0.9)
    axes = fg.plot_cycles(empty, title="walking2")
    assert axes.figure.legends == [] and all(a.get_legend() is None for a in axes)
    assert all("no cycle has bands\nat every frame" in t.get_text() for a in axes for t in a.texts)
    assert [a.get_title() for a in axes] == ["flexion", "adduction", "internal rotation"]


def test_a_studys_normalised_curves_wrap_to_three_panels_a_row():
    class Study:
        path = "study"
        combos = [(m, "flexion") for m in ("local", "lu", "sample", "proposed")] + [("sample", "extended")]
        curves = {k: [] for k in ("curve", "trial", "method", "model", "angle", "time", "mean", "sd", "n")}
        for method, model in combos:
            for u in (0.0, 0.5, 1.0):
                for key, value in zip(curves, ("flexion", "flexion_2s", method, model, "flexion", u, 1 - u, 0.1, 3)):
                    curves[key].append(value)
        curves_subjects = {}

    shown = fg.plot_study_curves(Study(), "flexion", "flexion_2s")
    fig = shown.figure
    assert len(fig.axes) == 6 and all(a.get_visible() for a in shown) and not fig.axes[5].get_visible()
    assert list(shown) == fig.axes[:5] and fig.get_size_inches()[0] == pytest.approx(4.6 * 3)
    assert [a.get_title() for a in shown][:3] == ["local (flexion)", "lu (flexion)", "sample (flexion)"]
    # every column's lowest panel shows the time axis, the third column's in the first row
    assert shown[2].get_xlabel() == "normalised time" and shown[0].get_xlabel() == ""
    assert shown[3].get_xlabel() == "normalised time" and shown[3].get_ylabel().startswith("normalised flexion")
