"""The example notebooks: committed executed (small outputs, probskin's figures shown), and
re-executed top to bottom here in a real Jupyter kernel on the venv's own Python (nbclient).

The kernel is a ``python3`` kernelspec written to a temporary folder that heads
``JUPYTER_PATH``, pointing at ``sys.executable``: the notebooks run on the interpreter (and
the probskin) under test, whatever other kernels the machine has. ``MPLBACKEND`` is removed
from the kernel's environment, so matplotlib picks what a fresh Jupyter kernel picks (the
inline backend): a figure that only shows under a backend override fails here.

After changing a notebook, execute it into the repository with
``python tests/test_notebooks.py [NAME ...]`` (all notebooks without names).
"""

import json
import re
import shutil
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

import pytest
from _paths import SHARED_DATA, real_path

from probskin.datasets.examples import EXAMPLES as FETCHABLE

#: Runs for several seconds (every notebook in a real Jupyter kernel): left out by ``pytest -m 'not slow'``.
pytestmark = pytest.mark.slow

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
#: Each notebook (examples/NAME.ipynb, or examples/FOLDER/NAME.ipynb) by name -> its path.
PATHS = {p.stem: p for p in sorted([*EXAMPLES.glob("*.ipynb"), *EXAMPLES.glob("*/*.ipynb")])}
NOTEBOOKS = sorted(PATHS)
#: What a user may have put beside the examples that a fresh clone does not have: the recordings
#: 'probskin fetch-example NAME --to examples/…' writes (and its manifest), simulated subjects,
#: caches. The notebooks run in a copy of the examples without them, so the tests see what a clone sees.
NOT_IN_A_CLONE = {f.name for e in FETCHABLE.values() for f in e.files} | {
    ".probskin-manifest.json", "subjects", "__pycache__", ".ipynb_checkpoints"}
#: The notebooks the documentation promises.
REQUIRED = ("quickstart", "two_vs_four", "diagnostics", "real_recording", "gait_report")
#: Seconds a cell may run before nbclient stops it as hung (each notebook runs in well under this
#: on two cores; benchmarks/bench_notebooks.py prints how long each takes).
TIMEOUT_S = 120
#: Largest committed notebook, bytes: outputs are kept small (PNGs at a low resolution).
MAX_BYTES = 500_000
#: Whether the real recording notebook's data is here (the shared folder or the fetch cache).
HAVE_GAIT2354 = real_path("gait2354_subject01/subject01_walk1.trc").is_file()
#: The same for the bone-truth notebook's samples.
HAVE_BONE_TRUTH = real_path("sta_opendata/dataSample_FOROIT_hipKneeFlex.xml").is_file()
#: A proxy that refuses every connection: a download fails at once, online or not.
NO_NETWORK = "http://127.0.0.1:9"
#: A cell that calls one of probskin's figure functions.
PLOT_CALL = re.compile(r"\bplot_(angles|compare|diagnostics|residuals|normalised|trace|rank|pair|cycles|key_values_forest)\(")


@contextmanager
def _kernel_environment(root: Path):
    """A ``python3`` kernelspec running ``sys.executable`` first on the Jupyter path, no backend override."""
    spec = root / "kernels" / "python3"
    spec.mkdir(parents=True, exist_ok=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "probskin test kernel", "language": "python",
    }))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JUPYTER_PATH", str(root))
        mp.setenv("JUPYTER_PLATFORM_DIRS", "1")  # no migration warning from jupyter_core
        mp.delenv("MPLBACKEND", raising=False)  # .ci/run exports Agg; a user's fresh kernel has none
        yield "python3"


@pytest.fixture(scope="module")
def kernel(tmp_path_factory):
    with _kernel_environment(tmp_path_factory.mktemp("jupyter")) as name:
        yield name


def clean_copy(target: Path, source: Path = EXAMPLES) -> Path:
    """The examples in ``source`` as a fresh clone has them, under ``target`` (with the files that make
    it a checkout for the notebooks' ``repository_root``); returns the copy's examples folder."""
    shutil.copy2(ROOT / "pyproject.toml", target / "pyproject.toml")
    (target / "probskin").mkdir()
    shutil.copytree(source, target / "examples", ignore=lambda folder, names: NOT_IN_A_CLONE & set(names))
    return target / "examples"


@pytest.fixture(scope="module")
def examples(tmp_path_factory):
    """A clean copy of the examples: a test passes whatever a user fetched or simulated beside them."""
    return clean_copy(tmp_path_factory.mktemp("clone"))


@pytest.fixture(autouse=True)
def shared_data(monkeypatch):
    """The kernels look for the shared data where the tests do (the copy has no checkout beside it)."""
    monkeypatch.setenv("PROBSKIN_SHARED_DATA", str(SHARED_DATA))


def _execute(book, kernel: str, cwd: Path, record_timing: bool = True):
    nbclient.NotebookClient(book, kernel_name=kernel, timeout=TIMEOUT_S, record_timing=record_timing,
                            resources={"metadata": {"path": str(cwd)}}).execute()
    return book


def _figure_cells(book) -> list:
    return [c for c in book.cells if c.cell_type == "code" and PLOT_CALL.search(c.source)]


def _pngs(cell) -> int:
    return sum("image/png" in out.get("data", {}) for out in cell.outputs)


def _stderr(book) -> list[str]:
    return [out.get("text", "") for cell in book.cells if cell.cell_type == "code"
            for out in cell.outputs if out.get("name") == "stderr"]


def test_every_example_notebook_is_committed_executed_with_small_outputs():
    assert set(REQUIRED) <= set(NOTEBOOKS)
    for name in NOTEBOOKS:
        path = PATHS[name]
        book = nbformat.read(path, as_version=4)
        nbformat.validate(book)
        assert book.metadata.kernelspec.name == "python3"
        counts = [c.execution_count for c in book.cells if c.cell_type == "code"]
        assert counts == list(range(1, len(counts) + 1)), f"{name}: not executed top to bottom in one kernel"
        assert _figure_cells(book) and all(_pngs(c) == 1 for c in _figure_cells(book)), f"{name}: figures missing"
        assert not any(out.get("output_type") == "error" for c in book.cells if c.cell_type == "code"
                       for out in c.outputs), name
        assert path.stat().st_size < MAX_BYTES, f"{name}: {path.stat().st_size} bytes"


def _offline(monkeypatch, cache: Path) -> None:
    """Kernels started from now on cannot download (and fetch into ``cache``)."""
    monkeypatch.setenv("PROBSKIN_DATA", str(cache))
    for name in ("https_proxy", "http_proxy"):
        monkeypatch.setenv(name, NO_NETWORK)
    for name in ("no_proxy", "NO_PROXY"):
        monkeypatch.delenv(name, raising=False)


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_top_to_bottom_and_shows_probskins_figures(name, kernel, examples, monkeypatch, tmp_path):
    have = HAVE_BONE_TRUTH if name == "bone_truth" else HAVE_GAIT2354
    if not have:  # the tests never download: the real recordings' cells then do nothing
        _offline(monkeypatch, tmp_path / "cache")
    path = examples / PATHS[name].relative_to(EXAMPLES)
    book = nbformat.read(path, as_version=4)
    book.cells.append(nbformat.v4.new_code_cell("import sys; print(sys.executable)"))  # which Python ran it
    _execute(book, kernel, path.parent)  # benchmarks/bench_notebooks.py times the notebooks
    assert not any("Warning" in text for text in _stderr(book)), _stderr(book)
    assert book.cells[-1].outputs[0]["text"].strip() == sys.executable
    figures = _figure_cells(book)
    assert figures
    for cell in figures:  # one PNG each: shown, and not twice (the real recordings' only with their data)
        expected = 0 if "HAVE_DATA" in cell.source and not have else 1
        assert _pngs(cell) == expected, cell.source


def test_real_recording_notebook_stops_gracefully_when_the_recordings_can_be_neither_found_nor_fetched(
        kernel, examples, tmp_path, monkeypatch):
    monkeypatch.setenv("PROBSKIN_SHARED_DATA", str(tmp_path / "absent"))
    _offline(monkeypatch, tmp_path / "cache")
    book = _execute(nbformat.read(examples / "real_recording.ipynb", as_version=4), kernel, examples)
    printed = "".join(out.get("text", "") for cell in book.cells if cell.cell_type == "code" for out in cell.outputs)
    assert "Expected to download gait2354's subject01_static.trc from https://" in printed
    assert "(from a shell: probskin fetch-example gait2354 --from DIR)" in printed
    assert "Nothing else will run." in printed
    assert "bands for" not in printed and not (tmp_path / "cache").exists()


def test_the_notebooks_run_in_a_copy_of_the_examples_as_a_clone_has_them(tmp_path):
    # what 'probskin fetch-example gait2354 --to examples/gait2354' and a simulated study leave there
    users = tmp_path / "users" / "examples"
    shutil.copytree(EXAMPLES, users, ignore=lambda folder, names: NOT_IN_A_CLONE & set(names))
    for name in ("subject01_static.trc", "subject01_walk1.trc", ".probskin-manifest.json"):
        (users / "gait2354" / name).write_text("fetched")
    (users / "study" / "subjects" / "subject_01").mkdir(parents=True)
    (tmp_path / "clone").mkdir()
    copy = clean_copy(tmp_path / "clone", users)
    assert all((copy / PATHS[name].relative_to(EXAMPLES)).is_file() for name in NOTEBOOKS)
    assert (copy / "gait2354" / "model.toml").is_file() and not (copy / "study" / "subjects").exists()
    assert not [p for p in copy.rglob("*") if p.name in NOT_IN_A_CLONE]


def _write_executed(names) -> None:
    """Execute notebooks in place, without per-cell timings (so a re-run changes only outputs)."""
    with tempfile.TemporaryDirectory() as root, _kernel_environment(Path(root)) as kernel:
        for name in names:
            path = PATHS[name]
            book = nbformat.read(path, as_version=4)
            for cell in book.cells:
                if cell.cell_type == "code":
                    cell.metadata.pop("execution", None)
            _execute(book, kernel, path.parent, record_timing=False)
            nbformat.write(book, path)
            print(f"{path}: {path.stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    _write_executed(sys.argv[1:] or NOTEBOOKS)
