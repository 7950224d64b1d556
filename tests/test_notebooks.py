"""Every notebook of notebooks/ runs top to bottom (nbclient), in its small-budget
configuration (EDMO_NOTEBOOK_SMOKE=1), within NOTEBOOK_TIMEOUT seconds.

A notebook that raises fails its test; the notebooks assert their own claims.
One test per notebook, so pytest-xdist spreads them over the workers.

The kernel is this interpreter (a temporary kernel spec, so a `python3` kernel
installed elsewhere cannot substitute another Python). Compilation dominates the
notebooks' time, so the kernel compiles as fast_compile.py does (`XLA_FLAGS`: XLA's
lowest backend optimisation level and its elemental emitters; slower but still tiny
runs); results may differ from a default run in the last digits, and the notebooks'
checks hold either way. EDMO_NOTEBOOK_TIMEOUT overrides the
limit (seconds per notebook, default 120).
"""

import glob
import json
import os
import sys
import time

import pytest

import fast_compile

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOKS = sorted(glob.glob(os.path.join(ROOT, "notebooks", "*.ipynb")))
NOTEBOOK_TIMEOUT = float(os.environ.get("EDMO_NOTEBOOK_TIMEOUT", "120"))
KERNEL = "edmo-notebook-test"


@pytest.fixture
def kernel_env(tmp_path, monkeypatch):
    spec_dir = tmp_path / "jupyter" / "kernels" / KERNEL
    spec_dir.mkdir(parents=True)
    (spec_dir / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "edmo-jax notebook test", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("EDMO_NOTEBOOK_SMOKE", "1")
    # the notebooks' result folders (tempfile.mkdtemp) go with the test's, not /tmp
    (tmp_path / "tmp").mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_backend_optimization_level" not in flags:
        monkeypatch.setenv("XLA_FLAGS", (flags + " " + fast_compile.xla_flags()).strip())
    monkeypatch.setenv("PYTHONPATH", ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return tmp_path


def test_notebooks_exist():
    names = {os.path.basename(p) for p in NOTEBOOKS}
    assert {"01_quickstart.ipynb", "02_cec_benchmark.ipynb", "03_ablation.ipynb",
            "04_engineering.ipynb", "05_uav.ipynb", "06_custom_problem.ipynb"} <= names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[os.path.basename(p) for p in NOTEBOOKS])
def test_notebook_stored_clean(path):
    """Committed without outputs, so the repository stays small and diffs readable."""
    with open(path, encoding="utf-8") as f:
        stored = json.load(f)
    assert all("id" in c for c in stored["cells"]), (
        f"{os.path.basename(path)}: every cell needs an id (nbformat 4.5)")
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, (
                f"{os.path.basename(path)}: strip the outputs before committing")
    first = next(c.source for c in nb.cells if c.cell_type == "code")
    assert 'jax.config.update("jax_enable_x64", True)' in first
    assert 'os.environ.get("EDMO_NOTEBOOK_SMOKE") == "1"' in "".join(
        c.source for c in nb.cells if c.cell_type == "code")
    assert nb.cells[0].cell_type == "markdown" and "Adapt it" in nb.cells[0].source


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[os.path.basename(p) for p in NOTEBOOKS])
def test_notebook_runs(path, kernel_env):
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb, kernel_name=KERNEL, timeout=int(NOTEBOOK_TIMEOUT),
        resources={"metadata": {"path": str(kernel_env)}})  # cwd: a temporary folder
    t0 = time.perf_counter()
    client.execute()
    elapsed = time.perf_counter() - t0
    print(f"{os.path.basename(path)}: {elapsed:.1f} s")
    assert elapsed <= NOTEBOOK_TIMEOUT, (
        f"{os.path.basename(path)} took {elapsed:.0f} s (limit {NOTEBOOK_TIMEOUT:.0f} s)")
