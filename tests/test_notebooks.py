"""The example notebooks run top to bottom on the venv's own Python (nbclient), outputs stripped.

The kernel is a ``python3`` kernelspec written to a temporary folder that heads
``JUPYTER_PATH``, pointing at ``sys.executable``: the notebooks run on the interpreter (and
the probskin) under test, whatever other kernels the machine has.
"""

import json
import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NOTEBOOKS = sorted(p.stem for p in EXAMPLES.glob("*.ipynb"))
#: The notebooks the documentation promises.
REQUIRED = ("quickstart", "two_vs_four", "diagnostics", "real_recording")
#: Seconds a notebook may take (each runs in well under this on two cores).
TIMEOUT_S = 120


@pytest.fixture(scope="module")
def kernel(tmp_path_factory):
    """A ``python3`` kernelspec running ``sys.executable``, first on the Jupyter path."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "probskin test kernel", "language": "python",
    }))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JUPYTER_PATH", str(root))
        mp.setenv("JUPYTER_PLATFORM_DIRS", "1")  # no migration warning from jupyter_core
        mp.setenv("MPLBACKEND", "Agg")
        yield "python3"


def test_every_example_notebook_is_present_and_stripped():
    assert set(REQUIRED) <= set(NOTEBOOKS)
    for name in NOTEBOOKS:
        book = nbformat.read(EXAMPLES / f"{name}.ipynb", as_version=4)
        nbformat.validate(book)
        assert book.metadata.kernelspec.name == "python3"
        for cell in book.cells:
            if cell.cell_type == "code":
                assert cell.outputs == [] and cell.execution_count is None, f"{name}: outputs not stripped"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_top_to_bottom(name, kernel):
    book = nbformat.read(EXAMPLES / f"{name}.ipynb", as_version=4)
    book.cells.append(nbformat.v4.new_code_cell("import sys; print(sys.executable)"))  # which Python ran it
    client = nbclient.NotebookClient(book, kernel_name=kernel, timeout=TIMEOUT_S,
                                     resources={"metadata": {"path": str(EXAMPLES)}})
    start = time.perf_counter()
    client.execute()
    elapsed = time.perf_counter() - start
    stderr = [out.get("text", "") for cell in book.cells if cell.cell_type == "code"
              for out in cell.outputs if out.get("name") == "stderr"]
    assert not any("Warning" in text for text in stderr), stderr
    assert elapsed < TIMEOUT_S
    assert book.cells[-1].outputs[0]["text"].strip() == sys.executable


def test_real_recording_notebook_stops_gracefully_without_the_shared_data(kernel, tmp_path):
    book = nbformat.read(EXAMPLES / "real_recording.ipynb", as_version=4)
    nbclient.NotebookClient(book, kernel_name=kernel, timeout=TIMEOUT_S,
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    printed = "".join(out.get("text", "") for cell in book.cells if cell.cell_type == "code" for out in cell.outputs)
    assert "is absent" in printed and "Nothing else will run." in printed
    assert "bands for" not in printed
