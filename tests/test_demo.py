"""``probskin demo``: the README's main job, on trials cut short (hidden ``--frames``)."""

from pathlib import Path

from probskin.cli import main
from probskin.report.folders import folder_kind


def test_demo_writes_every_stage_and_the_report_in_the_current_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--frames", "24"]) == 0
    out = tmp_path / "probskin-demo"
    printed = capsys.readouterr().out.strip().splitlines()
    assert Path(printed[-1]) == (out / "report.html").resolve()  # absolute: ready to open
    assert (out / "subject" / "subject_01" / "model.toml").is_file()
    kinds = {name: folder_kind(out / "estimate" / name) for name in ("local", "lu", "proposed_2", "proposed_4")}
    assert set(kinds.values()) == {"estimate"}
    assert folder_kind(out / "sample") == "sample" and folder_kind(out / "compare") == "compare"
    assert (out / "compare" / "compare.png").stat().st_size > 0
    assert any(" is best; " in line for line in printed)
    page = (out / "report.html").read_text(encoding="utf-8")
    for heading in ("1. Estimate: local", "4. Estimate: proposed (bilinear", "5. Posterior: linear (extended, flexed)",
                    "6. Comparison: "):
        assert heading in page


def test_demo_refuses_bad_jobs(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "d"), "--jobs", "0"]) == 2
    assert "Expected --jobs of at least 1, got 0." in capsys.readouterr().err
