"""Report figures and the HTML report from finished results; the compare and report commands."""

import re

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from probskin import conventions as cv
from probskin import curves
from probskin.calibration import calibrate, read_trial
from probskin.cli import main
from probskin.compare import compare
from probskin.estimation import estimate
from probskin.inference import SamplerSettings, sample
from probskin.io.model import load_model
from probskin.report import figures as fg
from probskin.report import folders, html, mcmc, text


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
    assert [folders.folder_kind(root / n) for n in ("lu", "sample", "compare")] == ["estimate", "sample", "compare"]
    with pytest.raises(ValueError, match="Expected a result folder at .*no such folder"):
        folders.folder_kind(root / "missing")
    with pytest.raises(ValueError, match="Expected a result folder written by probskin"):
        folders.folder_kind(study["subject"])


def test_loaded_folders_mirror_the_results_they_were_saved_from(study):
    root = study["root"]
    est, post, cmp = (folders.load_folder(root / n) for n in ("proposed", "sample", "compare"))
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
    lu, local = folders.load_folder(root / "lu"), folders.load_folder(root / "local")
    assert folders.trial_key(lu) == folders.trial_key(local) and folders.trial_key(lu)[0]
    other = estimate(study["trial"].window(1, 30), [study["cals"]["extended"]], method="lu")
    assert folders.trial_key(other) != folders.trial_key(lu)


# --------------------------------------------------------------------------- figures
def test_angle_figure_draws_band_median_map_and_baselines(study):
    for result in (study["posterior"], folders.load_folder(study["root"] / "sample")):
        fig = fg.plot_angles(result, {"local": study["local"], "lu": study["lu"]}, title="flexion_2s")
        axes = fig.axes
        assert len(axes) == 3
        assert all(sum(isinstance(c, PolyCollection) for c in ax.collections) == 1 for ax in axes)  # one band
        assert [len(ax.lines) for ax in axes] == [4, 4, 4]  # median, MAP, two baselines
        median = axes[0].lines[0].get_ydata()
        np.testing.assert_allclose(median, np.rad2deg(study["posterior"].median[:, 0]), atol=1e-5)
    assert plt.get_fignums() == []  # nothing left in pyplot's state


def test_residual_and_diagnostics_figures(study):
    fig = fg.plot_residuals(folders.load_folder(study["root"] / "proposed"))
    assert len(fig.axes) == 3  # RMS, knee mismatch, λ
    assert len(fg.plot_residuals(study["local"]).axes) == 2
    fig = fg.plot_diagnostics(study["posterior"].diagnostics)
    assert len(fig.axes) == 4
    with pytest.raises(ValueError, match="Expected per-frame diagnostics"):
        fg.plot_diagnostics({"per_frame": {}})


def test_compare_figure_from_memory_and_folder(study):
    for result in (study["compare"], folders.load_folder(study["root"] / "compare")):
        fig = fg.plot_compare(result)
        elpd_ax = fig.axes[0]
        assert [t.get_text() for t in elpd_ax.get_yticklabels()] == [r["candidate"] for r in result.table]
        assert len(fig.axes[1].lines) == 2  # one median curve per candidate


def test_normalised_curve_recovers_the_turning_point_and_extremes():
    t = np.linspace(0.0, 3.0, 301)
    turn = 1.0  # the turning point at one third of the trial: normalised time 0.5 must land on it
    phase = np.where(t <= turn, t / turn, 1 + (t - turn) / (t[-1] - turn))
    angle = 5 + 95 * (0.5 + 0.5 * np.cos(np.pi * phase))  # flexed (100) -> extended (5) -> flexed
    u, y = curves.normalise_curve(t, angle, 5.0, 100.0)
    assert u[0] == 0 and u[-1] == 1 and u.size == 101
    np.testing.assert_allclose(y[[0, 50, 100]], [1.0, 0.0, 1.0], atol=1e-3)
    np.testing.assert_allclose(y, 0.5 + 0.5 * np.cos(2 * np.pi * u), atol=2e-3)
    gappy = angle.copy()
    gappy[200:210] = np.nan
    assert np.isnan(curves.normalise_curve(t, gappy, 5.0, 100.0)[1]).any()
    with pytest.raises(ValueError, match="Expected two different calibrated extremes"):
        curves.normalise_curve(t, angle, 5.0, 5.0)
    with pytest.raises(ValueError, match="Expected a turning point inside the trial"):
        curves.normalise_curve(t, t, 0.0, 3.0)


def test_normalised_view_across_subjects(study):
    cals = study["cals"]
    extremes = [(float(np.rad2deg(cals["extended"].angles[0])), float(np.rad2deg(cals["flexed"].angles[0])))] * 2
    fig = fg.plot_normalised({"proposed": [study["proposed"], study["posterior"]], "lu": [study["lu"]] * 2},
                             extremes, angle="flexion")
    assert len(fig.axes) == 2
    proposed = fig.axes[0]
    # two dotted subjects, the mean, mean ± SD and the two calibrated extremes
    assert [ln.get_linestyle() for ln in proposed.lines[:2]] == [":", ":"] and len(proposed.lines) == 7
    mean = proposed.lines[2].get_ydata()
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
    dt = folders.load_folder(study["root"] / "sample").datatree()
    try:
        for plot in (mcmc.plot_trace, mcmc.plot_rank, mcmc.plot_pair):
            fig = plot(dt, frame)
            assert f"frame {frame}" in fig.get_suptitle() and len(fig.axes) >= 3
        with pytest.raises(ValueError, match="Expected a sampled frame"):
            mcmc.plot_trace(dt, 10_000)
    finally:
        dt.close()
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
    assert text.describe_comparison([{"candidate": "a", "elpd_diff": 0.0, "dse": 0.0},
                                     {"candidate": "b", "elpd_diff": 0.0, "dse": 0.0}]) == (
        "a is best; b scores the same (identical pointwise log-likelihoods).")
    assert text.pareto_warnings([{"candidate": "a", "warning": ""}, {"candidate": "b", "warning": "3 of 9"}]) == [
        "b: 3 of 9"]


def test_html_report_is_self_contained_with_provenance(study, tmp_path):
    root = study["root"]
    out = html.write_report([root / "local", root / "lu", root / "proposed", root / "sample", root / "compare"],
                            tmp_path / "report.html")
    page = out.read_text(encoding="utf-8")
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
    assert f"MCMC plots of frame {frame} (the frame asked for)" in (tmp_path / "r.html").read_text()
    capsys.readouterr()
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
    study["trial"].window(1, 16).to_trc(short)
    model = str(study["subject"] / "model.toml")
    assert main(["compare", model, str(short), "--candidate", "two=extended,flexed", "--candidate",
                 "rigid=extended", "--seed", "3", "--tau", "0.05", "--out", str(tmp_path / "cmp")]) == 0
    stdout = capsys.readouterr().out
    lines = (tmp_path / "cmp" / "compare.csv").read_text().splitlines()
    assert lines[0] == "candidate,elpd,se,elpd_diff,dse,p_loo,warning,n_refit,dse_blocks"
    best, other = (line.split(",")[0] for line in lines[1:3])
    assert re.search(rf"{best} is best; {other} is worse by [\d.]+ ± [\d.]+ \(", stdout)
    refits = re.search(r"refitted exactly where Pareto k > 0.7: (\w+) (\d+), (\w+) (\d+)", stdout)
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
    (["a/b=extended", "c=flexed"], "Expected a candidate name usable as a folder name"),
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
    from probskin.io.study import load_study
    from probskin.simulate import SimOptions, simulate_study

    simulate_study(tmp_path / "subjects", 2, 3, SimOptions())
    study_file = tmp_path / "study.toml"
    study_file.write_text(
        'name = "tiny"\nsubjects = ["subjects/subject_*/model.toml"]\ntrials = ["flexion_2s.trc"]\n'
        'methods = ["lu", "proposed"]\n[models]\nextended = ["extended"]\nflexion = ["extended", "flexed"]\n'
        '[curves.flexion]\ntrials = ["flexion_*"]\nangle = "flexion"\nzero = "extended"\none = "flexed"\n'
    )
    run_study(load_study(study_file), tmp_path / "out", progress=False)
    assert folders.folder_kind(tmp_path / "out") == "batch"
    result = folders.load_folder(tmp_path / "out")
    assert result.label == "tiny (4 units, 0 failed)"
    page = html.render_report([result])
    assert "Study: tiny" in page and "Normalised curves across subjects" in page
    assert page.count("<img") == 1 and "subject_02/flexion_2s/proposed-flexion" in page
