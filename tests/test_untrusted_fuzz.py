"""Random damage to the files of a results directory and of an archive: one
mutation of a manifest, a cell's json or an archive's metadata (a value of
another type or range, a key removed or added, a path with `..` or `/`, a name
of another cell), or a file or folder replaced by a symbolic link to a copy, a
missing file or a folder outside. After each, `edmo report`, `edmo merge` and
`edmo bench` (the resume) either succeed with the undamaged results (the same
cells with the same arrays, the same tables) or exit 2 with one `edmo: error:`
line; and nothing outside the output directories changes, which the test checks
by listing the whole tree around them before and after.

The values of the mutations are not the sweep's own algorithm labels: a manifest
whose `reference` names another of its algorithms is a report of the same
results against another reference, not damage."""

import json
import os
import shutil
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from edmo_jax.experiments import archive
from untrusted_helpers import (BENCH, CELLS, assert_same_cells, cell_arrays, copy, edmo,
                               members, meta_of, one_error, sweep, tables, tree,
                               write_archive)

OUTSIDE = "<outside>"  # a value replaced by an absolute path outside the directories
VALUES = [None, True, False, 0, 1, -1, 3, 2 ** 31, 2 ** 32, 2 ** 63, 2 ** 70, 0.5, 1e300,
          float("nan"), float("inf"), "", "x", "tiny", "..", "../../PWNED",
          "5/../../../../PWNED", "/", OUTSIDE, CELLS[1], [], {}, [1], ["x"], {"a": 1},
          [[1, 2]]]
FUZZ = settings(max_examples=12, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
MORE = settings(FUZZ, max_examples=30)  # where an example costs no recomputed cell


class _Undamaged(tuple):
    """(the sweep's directory, its cells' arrays, its tables, its archive's cells and
    arrays), shown by the directory alone in a failing example."""

    def __repr__(self):
        return f"<the sweep in {self[0]}>"


@pytest.fixture(scope="module")
def computed(tmp_path_factory):
    """The tiny sweep, and what its undamaged files give."""
    root = sweep(tmp_path_factory)
    return _Undamaged((root, cell_arrays(root), tables(root),
                       _archived(os.path.join(root, archive.FILE))))


def _archived(path: str) -> dict:
    """The cells of an archive and their arrays (not the metadata, which records
    the damaged files' own fields)."""
    arc = archive.load(path)
    return {"cells": list(arc.meta["cells"]),
            "arrays": {k: np.asarray(v) for k, v in arc.arrays.items()}}


def _nodes(doc, at=()):
    """The path (keys and indices) of every value in a JSON document."""
    yield at
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) \
        if isinstance(doc, list) else ()
    for k, v in items:
        yield from _nodes(v, at + (k,))


def _mutate(doc, data, outside: str):
    """`doc` with one mutation drawn from `data` (the document itself may be replaced)."""
    paths = list(_nodes(doc))
    at = data.draw(st.sampled_from(paths), label="path")
    op = data.draw(st.sampled_from(["set", "delete", "add", "wrap", "climb"]), label="op")
    value = data.draw(st.sampled_from(VALUES), label="value")
    value = outside if value == OUTSIDE else value
    parent = doc
    for k in at[:-1]:
        parent = parent[k]
    node = parent[at[-1]] if at else doc
    if op == "add" and isinstance(node, (dict, list)):
        key = data.draw(st.sampled_from(["extra", "budget", "..", "/x", "cells", "0"]))
        node.append(value) if isinstance(node, list) else node.__setitem__(key, value)
        return doc
    new = ([node] if op == "wrap" else f"{node}/../../../../PWNED" if op == "climb"
           and isinstance(node, str) else value)
    if not at:
        return new
    if op == "delete":
        del parent[at[-1]]
    else:
        parent[at[-1]] = new
    return doc


def _check(rc: int, capsys, same) -> None:
    """Exit 0 with the undamaged results (`same()` asserts them), or 2 with one line."""
    if rc == 0:
        capsys.readouterr()
        same()
    else:
        assert rc == 2, capsys.readouterr().err
        one_error(capsys)


def _same_report(folder: str, base) -> None:
    assert tables(folder) == base[2]
    _same_archive(os.path.join(folder, archive.FILE), base)


def _same_archive(path: str, base) -> None:
    got, want = _archived(path), base[3]
    assert got["cells"] == want["cells"]
    assert_same_cells({"a": got["arrays"]}, {"a": want["arrays"]})


def _same_cells(root: str, base) -> None:
    assert_same_cells(cell_arrays(root), base[1])
    assert tables(root) == base[2]


def _commands(root: str, capsys, base) -> None:
    """report, merge, then the resume, of the results directory `root`."""
    _check(edmo("report", root, "--no-plots"), capsys, lambda: _same_report(root, base))
    merged = os.path.join(root, "merged")
    _check(edmo("merge", root, "--out", merged), capsys,
           lambda: _same_archive(os.path.join(merged, archive.FILE), base))
    _check(edmo(*BENCH, "--out", root), capsys, lambda: _same_cells(root, base))


class _Place:
    """A scratch tree: top/outside (what nothing may change) and the copy of the
    sweep three folders deep, so that a path climbing out lands in the listing."""

    def __init__(self, base):
        self.top = tempfile.mkdtemp(prefix="edmo-fuzz-")
        self.outside = os.path.join(self.top, "outside")
        os.makedirs(os.path.join(self.outside, "dir"))
        open(os.path.join(self.outside, "victim"), "w").write("mine")
        self.deep = os.path.join(self.top, "a", "b", "c")
        self.root = copy(base[0], os.path.join(self.deep, "sweep"))

    def listing(self, *skip):
        return tree(self.top, skip=skip)

    def close(self):
        shutil.rmtree(self.top, ignore_errors=True)


def _fuzz_json(base, capsys, data, name: str) -> None:
    place = _Place(base)
    try:
        path = os.path.join(place.root, name)
        doc = _mutate(json.load(open(path)), data, os.path.join(place.outside, "PWNED"))
        with open(path, "w") as fh:
            json.dump(doc, fh)
        before = place.listing(place.root)
        _commands(place.root, capsys, base)
        assert place.listing(place.root) == before
    finally:
        place.close()


@MORE
@given(data=st.data())
def test_a_damaged_manifest(computed, capsys, data):
    _fuzz_json(computed, capsys, data, "manifest.json")


@FUZZ
@given(data=st.data(), cell=st.sampled_from(CELLS))
def test_a_damaged_cell_json(computed, capsys, data, cell):
    _fuzz_json(computed, capsys, data, os.path.join("cells", cell + ".json"))


@FUZZ
@given(data=st.data())
def test_damaged_archive_metadata(computed, capsys, data):
    """The archive alone (report and merge of it), and beside the cells (where a
    report and the resume rewrite it from them)."""
    place = _Place(computed)
    try:
        good = os.path.join(place.root, archive.FILE)
        meta = _mutate(meta_of(good), data, os.path.join(place.outside, "PWNED"))
        alone = os.path.join(place.deep, "alone", archive.FILE)
        os.makedirs(os.path.dirname(alone))
        write_archive(alone, meta, members(good))
        write_archive(good, meta, members(good))
        outs = [os.path.join(place.deep, "alone", d) for d in ("report", "merged")]
        before = place.listing(place.root, *outs)
        _check(edmo("report", alone, "--out", outs[0], "--no-plots"), capsys,
               lambda: _same_report(outs[0], computed))
        _check(edmo("merge", alone, "--out", outs[1]), capsys,
               lambda: _same_archive(os.path.join(outs[1], archive.FILE), computed))
        _commands(place.root, capsys, computed)
        assert place.listing(place.root, *outs) == before
    finally:
        place.close()


ENTRIES = ["report.md", "tables", os.path.join("tables", "summary_D2.csv"), "plots",
           archive.FILE, "manifest.json", "cells", os.path.join("cells", "damaged"),
           os.path.join("cells", CELLS[0] + ".json"), os.path.join("cells", CELLS[0] + ".npz")]


@FUZZ
@given(entry=st.sampled_from(ENTRIES), target=st.sampled_from(["copy", "missing", "dir"]),
       damaged=st.booleans())
def test_a_planted_link(computed, capsys, entry, target, damaged):
    """`entry` replaced by a link to a copy of itself outside, to a missing file or
    to a folder outside; `damaged`: the DE cell's npz is damaged too, so that the
    resume sets it aside and writes a cell."""
    place = _Place(computed)
    try:
        path = os.path.join(place.root, entry)
        link = os.path.join(place.outside, target + "-" + os.path.basename(entry))
        if target == "copy" and os.path.isdir(path):
            shutil.copytree(path, link, symlinks=True)
        elif target == "copy" and os.path.exists(path):
            shutil.copy(path, link)
        elif target == "dir":
            os.mkdir(link)
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path)
        elif os.path.lexists(path):
            os.remove(path)
        os.symlink(link, path)
        if damaged and not os.path.islink(os.path.join(place.root, "cells")):
            open(os.path.join(place.root, "cells", CELLS[1] + ".npz"), "ab").write(b"x")
        before = place.listing(place.root)
        _commands(place.root, capsys, computed)
        assert place.listing(place.root) == before
    finally:
        place.close()
