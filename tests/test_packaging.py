"""Packaging: the licence, the metadata setuptools reads, the documentation site's build
configuration, and the extras a user installs."""

import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _names(requirements) -> set[str]:
    return {re.match(r"[A-Za-z0-9_.-]+", r).group(0).lower() for r in requirements}


def test_the_licence_is_a_file_and_an_spdx_expression():
    # pyproject said BSD-3-Clause in a TOML table, which setuptools warns is deprecated, and no
    # LICENSE file was shipped
    meta = _pyproject()
    assert meta["project"]["license"] == "BSD-3-Clause"
    assert meta["project"]["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("BSD 3-Clause License\n") and "Copyright (c) 2026, probskin developers" in text
    assert "3. Neither the name of the copyright holder nor the names of its" in text
    (setuptools,) = [r for r in meta["build-system"]["requires"] if r.startswith("setuptools")]
    minimum = re.fullmatch(r"setuptools>=(\d+)(\.\d+)*", setuptools)
    assert minimum and int(minimum.group(1)) >= 77  # the first to read license-files and an SPDX license


def test_read_the_docs_builds_the_site_that_ci_builds():
    # the README and the report link to the site, and there was no .readthedocs.yaml
    yaml = pytest.importorskip("yaml")
    config = yaml.safe_load((ROOT / ".readthedocs.yaml").read_text(encoding="utf-8"))
    assert config["version"] == 2
    assert config["build"] == {"os": "ubuntu-22.04", "tools": {"python": "3.12"}}
    assert config["sphinx"]["configuration"] == "docs/conf.py" and (ROOT / "docs" / "conf.py").is_file()
    assert config["sphinx"]["fail_on_warning"] is True and '"-W"' in (ROOT / "tests" / "test_docs.py").read_text()
    assert config["python"]["install"] == [{"method": "pip", "path": ".", "extra_requirements": ["docs"]}]
    extras = _pyproject()["project"]["optional-dependencies"]
    assert set(extras["docs"]) <= set(extras["test"])  # CI (the test extra) builds it with the same tools


def test_the_notebooks_extra_installs_jupyter_and_what_runs_the_notebooks():
    # the notebooks needed jupyter, which no extra installed
    extras = _pyproject()["project"]["optional-dependencies"]
    assert {"jupyter", "nbclient", "nbformat", "ipykernel", "matplotlib"} <= _names(extras["notebooks"])
    assert '".[notebooks]"' in (ROOT / "README.md").read_text(encoding="utf-8")
