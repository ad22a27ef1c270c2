"""The Examples in probskin's docstrings run and show what they claim (doctest).

Every module under probskin/ whose source holds a ``>>>`` is run, each docstring with its own
``# doctest:`` directives and nothing else, so that ``python -m doctest`` would agree. The ten
main public functions must have an Examples section (STYLE.md, 18: the Example is the shortest
true story of the function), and the examples leave nothing behind in the temp folder.
"""

import doctest
import gc
import importlib
import inspect
import re
import tempfile
import warnings
from pathlib import Path

import pytest

import probskin
from probskin.simulate import remove_example_subjects

PACKAGE = Path(probskin.__file__).resolve().parent

#: The main public functions, as a user reaches them; each needs a runnable Examples section.
MAIN_FUNCTIONS = (
    "probskin.simulate.simulate_study",
    "probskin.read_markers",
    "probskin.load_model",
    "probskin.calibrate",
    "probskin.read_trial",
    "probskin.estimate",
    "probskin.sample",
    "probskin.knee_angles",
    "probskin.MarkerTrial.window",
    "probskin.readers.trc.write_trc",
)

#: Modules known to hold doctests: the discovery below must find at least these.
KNOWN = ("probskin.errors", "probskin.frozen", "probskin.conventions")


def _modules_with_examples() -> list[str]:
    """Dotted names of the modules under probskin/ whose source holds a ``>>>``."""
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "__main__.py" or ">>>" not in path.read_text(encoding="utf-8"):
            continue
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _resolve(dotted: str):
    """The object a user reaches by ``dotted`` (lazy exports included)."""
    parts = dotted.split(".")
    obj = importlib.import_module(parts[0])
    for k, name in enumerate(parts[1:], start=1):
        try:
            obj = getattr(obj, name)
        except AttributeError:
            obj = importlib.import_module(".".join(parts[: k + 1]))
    return obj


MODULES = _modules_with_examples()


def test_discovery_finds_the_known_modules_and_those_of_the_main_functions():
    homes = {inspect.unwrap(_resolve(name)).__module__ for name in MAIN_FUNCTIONS}
    missing = (set(KNOWN) | homes) - set(MODULES)
    assert not missing, f"modules not doctested: {sorted(missing)}"


@pytest.mark.parametrize("name", MAIN_FUNCTIONS)
def test_main_function_has_a_runnable_examples_section(name):
    doc = inspect.getdoc(_resolve(name)) or ""
    match = re.search(r"^Examples\n-{8,}\n(.*?)(?=^\S[^\n]*\n-{3,}\n|\Z)", doc, re.M | re.S)
    assert match, f"{name} has no numpydoc Examples section"
    examples = [line for line in match.group(1).splitlines() if line.lstrip().startswith(">>>")]
    assert examples, f"the Examples section of {name} holds no >>> example"
    assert not all("doctest: +SKIP" in line for line in examples), f"every example of {name} is skipped"


@pytest.mark.parametrize("module_name", MODULES)
def test_docstring_examples_pass(module_name):
    module = importlib.import_module(module_name)
    tests = [t for t in doctest.DocTestFinder().find(module) if t.examples]
    temp = Path(tempfile.gettempdir())
    before = set(temp.iterdir())
    runner = doctest.DocTestRunner(optionflags=doctest.REPORT_NDIFF)
    report = []
    try:
        for test in sorted(tests, key=lambda t: t.name):
            runner.run(test, out=report.append, clear_globs=False)  # a forgotten folder is still there
        remove_example_subjects()  # the one folder examples share, removed as its docstring says
        left = sorted(p.name for p in set(temp.iterdir()) - before)
    finally:
        with warnings.catch_warnings():  # a TemporaryDirectory not cleaned up warns as it goes
            warnings.simplefilter("ignore", ResourceWarning)
            for test in tests:
                test.globs.clear()
            gc.collect()
    failed, attempted = runner.summarize(verbose=False)
    assert failed == 0, f"{failed} of {attempted} examples of {module_name} failed:\n" + "".join(report)
    assert not left, f"the examples of {module_name} left {left} in the temp folder; end them with tmp.cleanup()"
