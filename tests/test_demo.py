"""``probskin demo``: the README's main job, on trials cut short (hidden ``--frames``)."""

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from probskin import conventions as cv
from probskin.cli import main
from probskin.inference.ensemble import SamplingWarning
from probskin.results.layout import folder_kind
from probskin.storage.tables import read_csv

#: Runs for several seconds (the whole demo): left out by ``pytest -m 'not slow'``.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """One demo run in a fresh current folder: its output folder and what it printed."""
    import contextlib
    import io

    folder = tmp_path_factory.mktemp("demo")
    printed, said = io.StringIO(), io.StringIO()
    with (pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(printed), contextlib.redirect_stderr(said),
          warnings.catch_warnings()):
        warnings.simplefilter("always", SamplingWarning)  # printed for the user, checked below
        mp.chdir(folder)
        assert main(["demo", "--frames", "24"]) == 0
    return folder / "probskin-demo", printed.getvalue().strip().splitlines(), said.getvalue()


def test_demo_says_which_frames_missed_their_convergence_target_and_they_are_few(demo):
    # the bilinear candidate of the demo's subject has a frame or two whose weights' posterior does not
    # reach the ESS target within the step cap (at twice the cap neither): said, those frames left
    # without a band, the rest of the demo unchanged
    said = [line for line in demo[2].splitlines() if "Warning" in line]
    for line in said:
        missed = re.search(r"^SamplingWarning: Sampling stopped at \d+ steps before (\d+) of (\d+) frames", line)
        assert missed and int(missed[1]) <= 0.1 * int(missed[2]), line


def test_demo_writes_every_stage_and_the_report_in_the_current_folder(demo):
    out, printed, _ = demo
    assert Path(printed[-1]) == (out / "report.html").resolve()  # absolute: ready to open
    assert (out / "subject" / "subject_01" / "model.toml").is_file()
    kinds = {name: folder_kind(out / "estimate" / name) for name in ("local", "lu", "proposed_2", "proposed_4")}
    assert set(kinds.values()) == {"estimate"}
    assert folder_kind(out / "sample") == "sample" and folder_kind(out / "compare") == "compare"
    assert (out / "compare" / "compare.png").stat().st_size > 0
    assert any(" is best; " in line for line in printed)
    page = (out / "report.html").read_text(encoding="utf-8")
    for heading in ("1. Truth: flexion_4s against the simulated bone truth", "2. Estimate: local",
                    "5. Estimate: proposed (bilinear", "6. Posterior: linear (extended, flexed)", "7. Comparison: ",
                    "8. Truth: combined_6s against the simulated bone truth"):
        assert heading in page
    # every angle figure of both trials draws the truth: the overview, four estimates, the posterior, the
    # comparison and its two candidates
    assert page.count("Thin solid black: the true angles (") == 1 + 4 + 1 + 1 + 2


def test_demo_subject_is_palpated_with_the_literatures_errors(demo):
    from probskin.simulate.subject import PALPATION_SD_MM
    from probskin.storage.tables import read_json

    out, _, _ = demo
    subject = read_json(out / "subject" / "subject_01" / "subject.json")
    assert subject["options"]["palpation"] is True
    offsets = subject["palpation_m"]
    assert set(offsets) == set(PALPATION_SD_MM) and all(np.any(np.asarray(v) != 0) for v in offsets.values())


def _truth_rows(printed: list[str]) -> dict[str, list[str]]:
    start = next(i for i, line in enumerate(printed) if line.startswith("flexion_4s against the simulated bone truth"))
    rows = {}
    for line in printed[start + 3:]:  # the title, the groups' titles, the column names
        name, _, rest = line.strip().rpartition(")")
        if not name or not line.startswith("  "):  # the table's rows are indented
            break
        rows[name + ")"] = rest.split()
    return rows


def test_demo_prints_and_reports_each_methods_error_against_the_truth(demo):
    out, printed, _ = demo
    rows = _truth_rows(printed)
    assert list(rows) == ["local (rigid)", "lu (rigid)", "proposed (linear)", "proposed (bilinear)",
                          "posterior median (linear)"]
    after = printed.index(next(p for p in printed if p.startswith("  posterior median"))) + 1
    bones, palpated, band, coverage, note = printed[after:after + 5]
    assert bones.startswith("RMSE, bones: the error against the knee angles of the true bones")
    assert palpated.startswith("RMSE, palpated landmarks: the error against the true bone motion seen in the "
                               "anatomical frames this subject's palpated landmarks define, what compensating the "
                               "soft-tissue artefact alone can reach")
    assert band.startswith("Bands hold the bones: the share of frames whose 90% band holds")
    # the printed RMSEs and coverage are the truth folder's, and they are the errors of the saved angles
    table = read_csv(out / "truth" / "truth_errors.csv")
    assert coverage == ("The 90% bands hold this subject's truth in " + " / ".join(
        f"{table[f'coverage_{a}'][-1]:.0%}" for a in cv.ANGLE_NAMES) + " of the frames (flexion / adduction / internal "
        "rotation).")
    assert note.startswith("(Its landmarks were palpated with the literature's errors, which the bands' landmark "
                           "part assumes, and its artefact was drawn at the size the bands' artefact part was fitted "
                           "to on real bone motion.")
    assert "docs/validation.md" in note
    from probskin.cli.demo import DEMO_RMSE_SEEDS_0_9  # the several subjects' figures (benchmarks/bench_demo.py)

    lu, proposed = (" / ".join(f"{v:.2f}" for v in DEMO_RMSE_SEEDS_0_9[m]["palpated landmarks"])
                    for m in ("lu", "proposed"))
    assert (f"Over the subjects of seeds 0-9, RMSE against the palpated landmarks: lu {lu}°; proposed {proposed}°;"
            in note)
    truth = read_csv(out / "subject" / "subject_01" / "truth_flexion_4s.csv")
    palpated_truth = read_csv(out / "subject" / "subject_01" / "truth_palpated_flexion_4s.csv")
    local = read_csv(out / "estimate" / "local" / "angles.csv")
    n = len(local["frame"])
    for i, angle in enumerate(cv.ANGLE_NAMES):
        rmse = np.sqrt(np.mean((local[angle] - truth[angle][:n]) ** 2))
        assert abs(table[f"rmse_{angle}"][0] - rmse) < 1e-5
        assert float(rows["local (rigid)"][1 + i]) == pytest.approx(rmse, abs=0.006)
        rmse = np.sqrt(np.mean((local[angle] - palpated_truth[angle][:n]) ** 2))
        assert abs(table[f"rmse_palpated_{angle}"][0] - rmse) < 1e-5
        assert float(rows["local (rigid)"][4 + i]) == pytest.approx(rmse, abs=0.006)
    assert np.abs(palpated_truth["adduction"] - truth["adduction"]).max() > 0.1  # palpation error moves the truth
    post = read_csv(out / "sample" / "angles.csv")
    inside = (post["flexion_lower"] <= truth["flexion"][:n]) & (truth["flexion"][:n] <= post["flexion_upper"])
    assert table["coverage_flexion"][-1] == pytest.approx(inside[np.isfinite(post["flexion_lower"])].mean())
    assert np.isnan(table["coverage_flexion"][:4]).all()  # estimates have no bands
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "<th>RMSE flexion (deg)</th>" in page and "posterior median (linear)" in page
    assert "<th>RMSE against the palpated landmarks, internal rotation (deg)</th>" in page
    assert "what compensating the artefact alone can reach" in page


def test_demo_scores_each_candidate_against_the_truth_beside_its_elpd(demo):
    out, printed, _ = demo
    table = read_csv(out / "truth_compare" / "truth_errors.csv")
    truth = read_csv(out / "subject" / "subject_01" / "truth_combined_6s.csv")
    angles = read_csv(out / "compare" / "compare_angles.csv")
    rows = np.searchsorted(truth["frame"], angles["frame"])
    start = next(i for i, line in enumerate(printed) if line.startswith("  candidate ") and "RMSE int rot" in line)
    for i, name in enumerate(table["method"]):
        (line,) = [p for p in printed[start + 1:start + 3] if p.split()[0] == name]
        for j, angle in enumerate(cv.ANGLE_NAMES):  # the candidate's posterior median against the truth,
            error = angles[f"{name}_{angle}"] - truth[angle][rows]  # on the frames it has a median for
            assert np.isfinite(error).sum() >= 0.9 * error.size
            rmse = np.sqrt(np.nanmean(error**2))
            assert table[f"rmse_{angle}"][i] == pytest.approx(rmse, abs=1e-5)
            assert float(line.split()[-6 + 2 * j]) == pytest.approx(rmse, abs=0.006)
    assert printed[start + 4].startswith("Against the truth, the ELPD's pick ")
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "<th>RMSE against the truth, internal rotation (deg)</th>" in page and "the ELPD&#x27;s pick" in page


def test_demo_refuses_bad_jobs(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "d"), "--jobs", "0"]) == 2
    assert "Expected --jobs of at least 1, got 0." in capsys.readouterr().err
