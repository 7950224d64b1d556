"""One tiny computed sweep (PSO and DE on the tiny suite's F1 at D = 2, two runs,
N = 4, T = 2, seed 3) and its report, shared by tests/test_untrusted_results.py
and tests/test_untrusted_fuzz.py (computed once per test process), and what they
both use to run the CLI in-process and read what it wrote."""

import io
import json
import os
import shutil
import zipfile

import numpy as np

import test_experiment_helpers  # noqa: F401  (registers the "tiny" suite)
from edmo_jax import cli
from edmo_jax.experiments import archive

BENCH = ["bench", "--suite", "tiny", "--dims", "2", "--functions", "1", "--algorithms", "PSO",
         "DE", "--runs", "2", "--pop", "4", "--iters", "2", "--seed", "3", "--no-plots", "-q",
         "--no-compile-cache"]
CELLS = ("PSO__tiny-F01-D2", "DE__tiny-F01-D2")
_COMPUTED = {}


def sweep(tmp_path_factory) -> str:
    """The tiny sweep's results directory with its report (do not modify it: copy it)."""
    if "root" not in _COMPUTED:
        root = str(tmp_path_factory.mktemp("untrusted") / "sweep")
        assert cli.main(BENCH + ["--out", root]) == 0
        _COMPUTED["root"] = root
    return _COMPUTED["root"]


def copy(src: str, dst) -> str:
    shutil.copytree(src, str(dst), symlinks=True)
    return str(dst)


def edmo(*argv):
    """`edmo ARGV` in this process: its exit code (argparse's SystemExit included)."""
    try:
        return cli.main([str(a) for a in argv])
    except SystemExit as e:
        return e.code


def one_error(capsys) -> str:
    """The one `edmo: error:` line on stderr (asserted), no traceback."""
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("edmo: error: "), err
    return lines[0]


def tables(folder: str) -> dict:
    """The report's tables of results: every file of tables/ but details_*.csv (which
    also holds the recorded compile and run times)."""
    root = os.path.join(folder, "tables")
    return {n: open(os.path.join(root, n), "rb").read() for n in sorted(os.listdir(root))
            if not n.startswith("details_")}


def cell_arrays(root: str) -> dict:
    out = {}
    for cid in CELLS:
        with np.load(os.path.join(root, "cells", cid + ".npz")) as z:
            out[cid] = {k: z[k] for k in z.files}
    return out


def assert_same_cells(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for cid in a:
        assert sorted(a[cid]) == sorted(b[cid])
        for k in a[cid]:
            np.testing.assert_array_equal(a[cid][k], b[cid][k], err_msg=f"{cid}:{k}")


def members(path: str) -> dict:
    with zipfile.ZipFile(path) as z:
        return {i.filename: z.read(i.filename) for i in z.infolist()}


def meta_of(path: str) -> dict:
    return json.loads(bytes(np.lib.format.read_array(io.BytesIO(members(path)["meta.npy"]))))


def write_archive(path: str, meta, parts: dict) -> None:
    """The archive `parts` (its members) with the metadata `meta` and a checksum that
    matches (anyone can recompute it)."""
    parts = dict(parts)
    parts["meta.npy"] = archive._npy(np.frombuffer(json.dumps(meta).encode(), np.uint8))
    parts.pop("sha256.npy", None)
    parts["sha256.npy"] = archive._npy(np.frombuffer(archive._checksum(parts).encode(),
                                                     np.uint8))
    with zipfile.ZipFile(path, "w") as z:
        for name, blob in parts.items():
            z.writestr(name, blob)


def tree(top: str, skip=()) -> dict:
    """Every path under `top` (links not followed) with its kind, size and mtime or
    link target, but those under the folders `skip`."""
    out = {}
    skip = [os.path.abspath(s) for s in skip]
    for d, dirs, names in os.walk(top):
        if any(os.path.commonpath([d, s]) == s for s in skip):
            dirs[:] = []
            continue
        for n in dirs + names:
            p = os.path.join(d, n)
            if any(os.path.commonpath([p, s]) == s for s in skip):
                continue
            st = os.lstat(p)
            out[p] = (os.readlink(p) if os.path.islink(p) else
                      "dir" if os.path.isdir(p) else (st.st_size, st.st_mtime_ns))
    return out
