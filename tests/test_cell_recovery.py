"""Cells are done only when they verify: truncated, replaced and foreign cells are
named, set aside and computed again; a kill between a cell's files and the
manifest's save loses nothing; SIGKILL at random points resumes to the same bits."""

import io
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from edmo_jax.experiments import report, sweep as ex
from test_experiment_helpers import tiny_sweep

F1, F2, F3 = (ex.Cell("PSO", "tiny", f, 3) for f in (1, 2, 3))


def _arrays(root):
    out = {}
    cells = os.path.join(root, "cells")
    for name in sorted(os.listdir(cells)):
        if name.endswith(".npz"):
            with np.load(os.path.join(cells, name)) as z:
                out[name] = {k: z[k] for k in z.files}
    return out


def _assert_same(a, b):
    assert sorted(a) == sorted(b)
    for cell in a:
        for k in a[cell]:
            np.testing.assert_array_equal(a[cell][k], b[cell][k], err_msg=f"{cell}:{k}")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    root = str(tmp_path_factory.mktemp("reference"))
    ex.run(tiny_sweep(), root, progress=False)
    return root


def _copy(reference, tmp_path):
    root = str(tmp_path / "copy")
    shutil.copytree(reference, root)
    return root


def _resume(root):
    stream, rerun = io.StringIO(), []
    ex.run(tiny_sweep(), root, progress=False, stream=stream,
           callback=lambda c, m: rerun.append(c.id))
    return stream.getvalue(), rerun


def _path(root, cell, ext):
    return os.path.join(root, "cells", f"{cell.id}.{ext}")


def test_truncated_cell_is_named_set_aside_and_recomputed(reference, tmp_path):
    root = _copy(reference, tmp_path)
    data = open(_path(root, F2, "npz"), "rb").read()
    open(_path(root, F2, "npz"), "wb").write(data[: len(data) // 2])
    with pytest.raises(ValueError, match=f"damaged.*{F2.id}"):
        report.build(root, plots=False)  # named, not a crash in np.load
    log, rerun = _resume(root)
    assert rerun == [F2.id]
    assert f"damaged cell {F2.id}" in log and "checksum" in log
    assert os.path.exists(os.path.join(root, "cells", "damaged", F2.id + ".npz"))
    _assert_same(_arrays(reference), _arrays(root))


@pytest.mark.parametrize("how", ["npz", "npz and json", "npz, json edited"])
def test_foreign_cell_is_named_set_aside_and_recomputed(reference, tmp_path, how):
    root = _copy(reference, tmp_path)
    shutil.copy(_path(root, F1, "npz"), _path(root, F2, "npz"))
    if how == "npz and json":  # both files of another cell copied over
        shutil.copy(_path(root, F1, "json"), _path(root, F2, "json"))
    elif how == "npz, json edited":  # a checksum that matches: only the run keys tell
        meta = json.load(open(_path(root, F2, "json")))
        meta["sha256"] = json.load(open(_path(root, F1, "json")))["sha256"]
        json.dump(meta, open(_path(root, F2, "json"), "w"))
        manifest = json.load(open(os.path.join(root, "manifest.json")))
        del manifest["cells"][F2.id]
        json.dump(manifest, open(os.path.join(root, "manifest.json"), "w"))
    expect = {"npz": "checksum", "npz and json": "another cell",
              "npz, json edited": "run keys differ"}[how]
    log, rerun = _resume(root)
    assert rerun == [F2.id], log
    assert f"damaged cell {F2.id}" in log and expect in log
    _assert_same(_arrays(reference), _arrays(root))


class Killed(Exception):
    pass


def test_kill_between_cell_and_manifest_loses_no_cell(reference, tmp_path, monkeypatch):
    root = str(tmp_path / "killed")
    save = ex.Store.save_manifest

    def dies_after_second_cell(self):
        if len(self.manifest["cells"]) == 2:  # the cell's npz and json are on disk
            raise Killed
        save(self)

    monkeypatch.setattr(ex.Store, "save_manifest", dies_after_second_cell)
    with pytest.raises(Killed):
        ex.run(tiny_sweep(), root, progress=False)
    monkeypatch.setattr(ex.Store, "save_manifest", save)
    assert len(json.load(open(os.path.join(root, "manifest.json")))["cells"]) == 1
    _, rerun = _resume(root)
    assert rerun == [F3.id]  # the second cell was done: not computed again
    manifest = json.load(open(os.path.join(root, "manifest.json")))
    assert sorted(manifest["cells"]) == sorted(c.id for c in (F1, F2, F3))
    assert manifest["cells"][F2.id]["sha256"] == json.load(open(_path(root, F2, "json")))[
        "sha256"]
    _assert_same(_arrays(reference), _arrays(root))


def test_sigkill_at_random_points_resumes_to_the_same_bits(tmp_path):
    """Two SIGKILLs in a row at random times, then a resume (scripts/results/kill_resume.py;
    its 20-kill run is in docs/reliability.md)."""
    script = os.path.join(os.path.dirname(__file__), "..", "scripts", "results", "kill_resume.py")
    out = tmp_path / "kill.json"
    proc = subprocess.run([sys.executable, script, "--kills", "2", "--small", "--seed", "5",
                           "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(out.read_text())
    assert summary["failed"] == 0 and summary["kills"] == 2 and summary["n_cells"] == 3
