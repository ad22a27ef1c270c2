"""``probskin demo``: the README's main job, on trials cut short (hidden ``--frames``)."""

from pathlib import Path

import numpy as np
import pytest

from probskin import conventions as cv
from probskin.cli import main
from probskin.io.tables import read_csv
from probskin.report.folders import folder_kind


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """One demo run in a fresh current folder: its output folder and what it printed."""
    import contextlib
    import io

    folder = tmp_path_factory.mktemp("demo")
    printed = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(printed):
        mp.chdir(folder)
        assert main(["demo", "--frames", "24"]) == 0
    return folder / "probskin-demo", printed.getvalue().strip().splitlines()


def test_demo_writes_every_stage_and_the_report_in_the_current_folder(demo):
    out, printed = demo
    assert Path(printed[-1]) == (out / "report.html").resolve()  # absolute: ready to open
    assert (out / "subject" / "subject_01" / "model.toml").is_file()
    kinds = {name: folder_kind(out / "estimate" / name) for name in ("local", "lu", "proposed_2", "proposed_4")}
    assert set(kinds.values()) == {"estimate"}
    assert folder_kind(out / "sample") == "sample" and folder_kind(out / "compare") == "compare"
    assert (out / "compare" / "compare.png").stat().st_size > 0
    assert any(" is best; " in line for line in printed)
    page = (out / "report.html").read_text(encoding="utf-8")
    for heading in ("1. Truth: flexion_4s against the simulated bone truth", "2. Estimate: local",
                    "5. Estimate: proposed (bilinear", "6. Posterior: linear (extended, flexed)", "7. Comparison: "):
        assert heading in page


def _truth_rows(printed: list[str]) -> dict[str, list[str]]:
    start = next(i for i, line in enumerate(printed) if line.startswith("flexion_4s against the simulated bone truth"))
    rows = {}
    for line in printed[start + 2:]:
        name, _, rest = line.strip().rpartition(")")
        if not name or not line.startswith("  "):  # the table's rows are indented
            break
        rows[name + ")"] = rest.split()
    return rows


def test_demo_prints_and_reports_each_methods_error_against_the_truth(demo):
    out, printed = demo
    rows = _truth_rows(printed)
    assert list(rows) == ["local (rigid)", "lu (rigid)", "proposed (linear)", "proposed (bilinear)",
                          "posterior median (linear)"]
    note = printed[printed.index(next(p for p in printed if p.startswith("  posterior median"))) + 1]
    assert note.startswith("(This subject's landmarks are exact") and "docs/uncertainty.md" in note
    # the printed RMSEs are the truth folder's, and they are the errors of the saved angles
    table = read_csv(out / "truth" / "truth_errors.csv")
    truth = read_csv(out / "subject" / "subject_01" / "truth_flexion_4s.csv")
    local = read_csv(out / "estimate" / "local" / "angles.csv")
    n = len(local["frame"])
    for i, angle in enumerate(cv.ANGLE_NAMES):
        rmse = np.sqrt(np.mean((local[angle] - truth[angle][:n]) ** 2))
        assert abs(table[f"rmse_{angle}"][0] - rmse) < 1e-5
        assert float(rows["local (rigid)"][1 + 2 * i]) == pytest.approx(rmse, abs=0.006)
    # proposed is closer to the bone than the rigid baselines on this simulated trial
    assert max(table["rmse_flexion"][2], table["rmse_internal_rotation"][2]) < min(
        table["rmse_flexion"][0], table["rmse_internal_rotation"][1])
    post = read_csv(out / "sample" / "angles.csv")
    inside = (post["flexion_lower"] <= truth["flexion"][:n]) & (truth["flexion"][:n] <= post["flexion_upper"])
    assert table["coverage_flexion"][-1] == pytest.approx(inside[np.isfinite(post["flexion_lower"])].mean())
    assert np.isnan(table["coverage_flexion"][:4]).all()  # estimates have no bands
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "<th>RMSE flexion (deg)</th>" in page and "posterior median (linear)" in page


def test_demo_refuses_bad_jobs(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "d"), "--jobs", "0"]) == 2
    assert "Expected --jobs of at least 1, got 0." in capsys.readouterr().err
