"""A lab's data scientist using probskin from Python and running studies with ``probskin batch``
on files probskin did not make: what the public API (docs/api.md) and the study file
(docs/batch.md) promise, checked on the inputs a lab really has."""

import textwrap

from probskin.batch import plan_study
from probskin.io.study import load_study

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
