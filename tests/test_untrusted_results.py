"""Results directories and archives are untrusted input: nothing is written
outside the output directory or through a symbolic link, no other sweep's
archive or cell is replaced or adopted, seeds lie in [0, 2**32) and rebuild the
same keys without x64, options are checked before the first cell, malformed
files are one `edmo: error:` line naming the file and the field, a failed write
leaves no partial file and names it, `--out ""` is an error. One tiny computed
sweep (tests/untrusted_helpers.py) serves every test; tests/test_untrusted_fuzz.py
mutates its files at random."""

import builtins
import errno
import json
import os

import jax
import pytest

from edmo_jax.experiments import archive, files, report, sweep as ex
from test_experiment_helpers import fake_results
from untrusted_helpers import (BENCH, CELLS, assert_same_cells, cell_arrays, copy, edmo,
                               members, meta_of, one_error, sweep, tables, tree,
                               write_archive)

PSO = CELLS[0]


@pytest.fixture(scope="module")
def computed(tmp_path_factory):
    return sweep(tmp_path_factory)


@pytest.fixture()
def root(computed, tmp_path):
    """A copy of the sweep in tmp_path/a/b/sweep (two folders deep: a path that
    climbs out lands in tmp_path, which the tests list)."""
    return copy(computed, tmp_path / "a" / "b" / "sweep")


def _json(path, change):
    obj = json.load(open(path))
    change(obj)
    json.dump(obj, open(path, "w"))


# --------------------------------------------------------------- 1. path traversal
def test_archive_metadata_cannot_name_a_path_outside_out(root, tmp_path, capsys):
    """`spec.dims` of "5/../../../PWNED" (a valid checksum) made `edmo report` create
    PWNED.md, .csv, .tex outside --out; now the metadata is refused, one line naming
    the file and the field, and nothing is written anywhere."""
    good = os.path.join(root, archive.FILE)
    meta = meta_of(good)
    meta["manifest"]["spec"]["dims"] = ["5/../../../../PWNED"]
    evil = str(tmp_path / "evil.npz")
    write_archive(evil, meta, members(good))
    before = tree(str(tmp_path))
    out = tmp_path / "a" / "out"
    assert edmo("report", evil, "--out", out, "--no-plots") == 2
    line = one_error(capsys)
    assert evil in line and "'manifest.spec.dims[0]' must be an int" in line
    assert tree(str(tmp_path)) == before


def test_files_write_stays_inside_its_root_and_off_links(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(ValueError, match="outside the output directory"):
        files.write(str(out / "tables" / ".." / ".." / "x.md"), "x", str(out))
    (tmp_path / "elsewhere").mkdir()
    out.mkdir()
    os.symlink(tmp_path / "elsewhere", out / "tables")
    with pytest.raises(ValueError, match="tables is a symbolic link"):
        files.write(str(out / "tables" / "x.md"), "x", str(out))
    assert os.listdir(tmp_path / "elsewhere") == []
    assert files.write(str(out / "t2" / "x.md"), "x", str(out)) == str(out / "t2" / "x.md")
    assert sorted(os.listdir(out / "t2")) == ["x.md"]  # no temporary file left


# ------------------------------------------------------------- 2. links followed
def test_a_planted_link_is_refused_and_its_target_untouched(root, tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("mine")
    os.remove(os.path.join(root, "report.md"))
    os.symlink(victim, os.path.join(root, "report.md"))
    assert edmo("report", root, "--no-plots") == 2
    assert "report.md is a symbolic link" in one_error(capsys)
    assert victim.read_text() == "mine"
    # a table linked to a file that does not exist: not created
    os.remove(os.path.join(root, "report.md"))
    table = os.path.join(root, "tables", "summary_D2.csv")
    os.remove(table)
    os.symlink(tmp_path / "missing.csv", table)
    assert edmo("report", root, "--no-plots") == 2
    assert "summary_D2.csv is a symbolic link" in one_error(capsys)
    assert not (tmp_path / "missing.csv").exists()


def test_set_aside_never_moves_cells_through_a_linked_damaged_folder(root, tmp_path, capsys):
    outside = tmp_path / "outside"
    outside.mkdir()
    os.symlink(outside, os.path.join(root, "cells", "damaged"))
    npz = os.path.join(root, "cells", PSO + ".npz")
    open(npz, "ab").write(b"garbage")  # a damaged cell, to be set aside
    assert edmo(*BENCH, "--out", root) == 2
    assert "cells/damaged is a symbolic link" in one_error(capsys)
    assert os.listdir(outside) == [] and os.path.exists(npz)


# ------------------------------------------------------ 3. another sweep's archive
@pytest.mark.parametrize("command", ["report", "merge"])
def test_report_and_merge_refuse_an_out_holding_another_sweep(root, tmp_path, capsys,
                                                              command):
    other = fake_results(tmp_path / "other")  # D = 3: tables summary_D3
    report.build(other, plots=False)
    theirs = open(os.path.join(other, archive.FILE), "rb").read()
    argv = [command, root, "--out", other] + (["--no-plots"] if command == "report" else [])
    assert edmo(*argv) == 2
    line = one_error(capsys)
    assert "another sweep" in line and "--overwrite" in line
    assert open(os.path.join(other, archive.FILE), "rb").read() == theirs
    # an archive folder, not a results directory: its archive alone tells
    folder = tmp_path / "folder"
    folder.mkdir()
    os.replace(os.path.join(other, archive.FILE), folder / archive.FILE)
    assert edmo(*argv[:3], folder, *argv[4:]) == 2
    assert "is the archive of another sweep" in one_error(capsys)
    assert edmo(*argv[:3], folder, *argv[4:], "--overwrite") == 0, capsys.readouterr().err
    assert sorted(meta_of(str(folder / archive.FILE))["cells"]) == sorted(CELLS)


def test_bench_refuses_before_any_cell_a_report_it_could_not_write(root, tmp_path, capsys):
    other = fake_results(tmp_path / "other")
    report.build(other, plots=False)
    os.replace(os.path.join(other, archive.FILE), os.path.join(root, archive.FILE))
    for ext in ("json", "npz"):
        os.remove(os.path.join(root, "cells", f"{PSO}.{ext}"))
    assert edmo(*BENCH, "--out", root) == 2
    assert "is the archive of another sweep" in one_error(capsys)
    assert not os.path.exists(os.path.join(root, "cells", PSO + ".npz"))


def test_overwrite_leaves_no_table_of_the_replaced_sweep(root, tmp_path, capsys):
    other = fake_results(tmp_path / "other")
    report.build(other, plots=False)
    folder = tmp_path / "folder"
    folder.mkdir()
    os.replace(os.path.join(other, archive.FILE), folder / archive.FILE)
    os.replace(os.path.join(other, "tables"), folder / "tables")
    assert edmo("report", root, "--out", folder, "--no-plots", "--overwrite") == 0
    assert sorted(os.listdir(folder / "tables")) == sorted(os.listdir(
        os.path.join(root, "tables")))  # D = 2 only, no summary_D3


def test_overwrite_never_removes_files_through_a_link(root, tmp_path, capsys):
    other = fake_results(tmp_path / "other")
    report.build(other, plots=False)
    folder = tmp_path / "folder"
    folder.mkdir()
    os.replace(os.path.join(other, archive.FILE), folder / archive.FILE)
    os.replace(os.path.join(other, "tables"), tmp_path / "elsewhere")
    os.symlink(tmp_path / "elsewhere", folder / "tables")
    kept = sorted(os.listdir(tmp_path / "elsewhere"))
    assert edmo("merge", root, "--out", folder, "--overwrite") == 2
    assert "tables is a symbolic link" in one_error(capsys)
    assert sorted(os.listdir(tmp_path / "elsewhere")) == kept


def test_a_report_never_drops_cells_another_report_holds(root, tmp_path, capsys):
    """A partial report into a folder whose archive (same sweep) holds more cells."""
    whole = tmp_path / "whole"
    assert edmo("report", root, "--out", whole, "--no-plots") == 0
    part = copy(root, tmp_path / "part")
    for ext in ("json", "npz"):
        os.remove(os.path.join(part, "cells", f"{CELLS[1]}.{ext}"))
    assert edmo("report", part, "--out", whole, "--no-plots", "--partial") == 2
    assert "cells that the new archive lacks" in one_error(capsys)
    assert sorted(meta_of(str(whole / archive.FILE))["cells"]) == sorted(CELLS)


def test_merge_refuses_a_part_with_a_damaged_or_foreign_cell(root, tmp_path, capsys):
    """A part may lack cells, never hold a damaged one or one of another spec."""
    out = tmp_path / "merged"
    npz = os.path.join(root, "cells", PSO + ".npz")
    good = open(npz, "rb").read()
    open(npz, "ab").write(b"garbage")
    assert edmo("merge", root, "--out", out) == 2
    assert f"cell {PSO} is damaged" in one_error(capsys)
    open(npz, "wb").write(good)
    _json(os.path.join(root, "manifest.json"), lambda m: m["spec"].update(dims=[3]))
    assert edmo("merge", root, "--out", out) == 2
    assert f"{CELLS[1]}.json is not a cell of the sweep" in one_error(capsys)
    assert not out.exists()


# ------------------------------------------------------------ 4. a foreign cell
def test_a_cell_of_another_budget_is_named_set_aside_and_recomputed(root, tmp_path, capsys):
    """The PSO cell of a sweep with N = 5, T = 3 (the same seed: the same run keys)
    copied over this sweep's (N = 4, T = 2), its manifest entry dropped."""
    other = str(tmp_path / "other")
    ex.run(ex.Sweep(suite="tiny", algorithms=("PSO",), dims=(2,), functions=(1,), runs=2,
                    budget=ex.Budget(pop_size=5, max_iters=3), seed=3), other, progress=False)
    before = cell_arrays(root)
    for ext in ("json", "npz"):
        os.replace(os.path.join(other, "cells", f"{PSO}.{ext}"),
                   os.path.join(root, "cells", f"{PSO}.{ext}"))
    _json(os.path.join(root, "manifest.json"), lambda m: m["cells"].pop(PSO))
    assert edmo("report", root, "--no-plots") == 2
    line = one_error(capsys)
    assert "incomplete" in line and PSO in line and "records config" in line
    assert edmo(*BENCH, "--out", root) == 0
    err = capsys.readouterr().err
    assert f"damaged cell {PSO}" in err and "another sweep" in err
    assert os.path.exists(os.path.join(root, "cells", "damaged", PSO + ".json"))
    assert_same_cells(cell_arrays(root), before)


# ------------------------------------------------------------------- 5, 6. seeds
@pytest.mark.parametrize("seed", [2 ** 32, -1, 2 ** 63, 2 ** 70])
def test_seeds_outside_32_bits_are_refused_before_anything_is_written(tmp_path, capsys,
                                                                      seed):
    out = tmp_path / "out"
    argv = list(BENCH)
    argv[argv.index("--seed") + 1] = str(seed)
    assert edmo(*argv, "--out", out) == 2
    assert "seed must be an int in [0, 2**32)" in one_error(capsys)
    assert not out.exists()  # so the corrected command is not refused as another sweep
    with pytest.raises(ValueError, match=r"seed must be an int in \[0, 2\*\*32\)"):
        ex.Sweep(suite="tiny", algorithms=("PSO",), dims=(2,), seed=seed)


def test_run_keys_do_not_depend_on_x64(computed):
    """A report process without x64 rebuilds the keys the sweep saved (x64 on)."""
    with_x64 = {s: ex.run_keys(s, "tiny", 1, 2, 3) for s in (0, 3, 2 ** 31, 2 ** 32 - 1)}
    jax.config.update("jax_enable_x64", False)
    try:
        for s, keys in with_x64.items():
            assert (ex.run_keys(s, "tiny", 1, 2, 3) == keys).all(), s
        assert ex.load(computed).missing() == []
    finally:
        jax.config.update("jax_enable_x64", True)


# ------------------------------------------------------ 7. options checked first
def test_a_bad_reference_is_refused_before_any_cell(tmp_path, capsys):
    out = tmp_path / "out"
    assert edmo(*BENCH, "--reference", "NOPE", "--out", out) == 2
    line = one_error(capsys)
    assert "reference 'NOPE' is not among the algorithms ['PSO', 'DE']" in line
    assert not out.exists()


# ------------------------------------------------------- 11. malformed files
def _manifest_entry_list(m):
    m["cells"][PSO] = []


@pytest.mark.parametrize("damage, field", [
    (_manifest_entry_list, f"'cells.{PSO}' is not an object"),
    (lambda m: m["spec"]["budget"].update(budget=1), "'spec.budget.budget' is not a known key"),
    (lambda m: m["spec"].update(seed=2 ** 70), "'spec.seed' must be an int in [0, 4294967296)"),
    (lambda m: m["spec"].update(problem_options=[1]), "'spec.problem_options' is not an object"),
])
def test_a_malformed_manifest_is_one_line_naming_the_field(root, capsys, damage, field):
    path = os.path.join(root, "manifest.json")
    _json(path, damage)
    for argv in (("report", root, "--no-plots"), (*BENCH, "--out", root),
                 ("merge", root, "--out", os.path.join(root, "m"))):
        assert edmo(*argv) == 2
        line = one_error(capsys)
        assert path in line and field in line, line


def test_a_malformed_cell_json_is_set_aside_and_recomputed(root, capsys):
    """`n_evals: "x"` made `bench` crash in its report step every time without
    computing the cell again."""
    before = cell_arrays(root)
    _json(os.path.join(root, "cells", PSO + ".json"), lambda m: m.update(n_evals="x"))
    assert edmo("report", root, "--no-plots") == 2
    line = one_error(capsys)
    assert PSO in line and "'n_evals' is not an object" in line
    assert edmo(*BENCH, "--out", root) == 0
    assert f"damaged cell {PSO}" in capsys.readouterr().err
    assert_same_cells(cell_arrays(root), before)


def _grids(meta, change):
    return {**meta, "grids": {d: change(g) for d, g in meta["grids"].items()}}


@pytest.mark.parametrize("damage, field", [
    (lambda m: [m], "'' is not an object"),
    (lambda m: {k: v for k, v in m.items() if k != "grids"}, "'grids' is missing"),
    (lambda m: {**m, "cells": m["cells"][:1]}, "'manifest.cells' must hold exactly"),
    # a grid one point short at either end is still a grid, but not that of the errors
    (lambda m: _grids(m, lambda g: g[1:]), "'grids.2' does not fit the archived errors"),
    (lambda m: _grids(m, lambda g: g[:-1]), "'grids.2' must end where the longest run"),
    (lambda m: _grids(m, lambda g: archive.evaluation_grid(1, g[-1], 12).tolist()),
     "'arrays.grid_error' has the wrong shape"),
    # the cells named in another order: each row would report another cell's results
    (lambda m: {**m, "cells": m["cells"][::-1]}, "but row 0 of the arrays is not that cell's"),
    (lambda m: {**m, "rows_sha256": {}}, "'rows_sha256' must hold one digest per archived"),
])
def test_malformed_archive_metadata_is_one_line(root, tmp_path, capsys, damage, field):
    good = os.path.join(root, archive.FILE)
    path = str(tmp_path / "archive.npz")
    write_archive(path, damage(meta_of(good)), members(good))
    for argv in (("report", path, "--out", tmp_path / "o", "--no-plots"),
                 ("merge", path, "--out", tmp_path / "m")):
        assert edmo(*argv) == 2
        line = one_error(capsys)
        assert path in line and field in line, line
    assert not (tmp_path / "o").exists() and not (tmp_path / "m").exists()


@pytest.mark.parametrize("algorithm", ["L-SHADE[archive_rate=1e300]",
                                       "EDMO[exchange_factor=1e300]",
                                       "L-SHADE[archive_rate=1e10]"])
def test_an_option_whose_sizes_overflow_is_refused_on_the_host(tmp_path, capsys, algorithm):
    out = tmp_path / "out"
    argv = list(BENCH)
    argv[argv.index("PSO"):argv.index("DE") + 1] = [algorithm]
    argv[argv.index("--pop") + 1] = "10"
    assert edmo(*argv, "--out", out) == 2
    line = one_error(capsys)
    assert algorithm in line and "overflows" in line
    assert not out.exists()


# ------------------------------------------------------------------ 12. smaller
def test_a_full_disk_leaves_every_file_whole_and_names_the_file(root, monkeypatch, capsys):
    """A write that fails (ENOSPC) in tables/: the table keeps its old bytes (no
    0-byte file), no temporary file is left, the error names the file."""
    before = {n: open(os.path.join(root, "tables", n), "rb").read()
              for n in os.listdir(os.path.join(root, "tables"))}
    real_open, tables_dir = builtins.open, os.path.join(root, "tables")

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def __getattr__(self, name):
            return getattr(self.fh, name)

    def full_disk(path, mode="r", *a, **k):
        fh = real_open(path, mode, *a, **k)
        writing = isinstance(path, str) and path.startswith(tables_dir) and set(mode) & set("wxa")
        return Full(fh) if writing else fh

    monkeypatch.setattr(builtins, "open", full_disk)
    assert edmo("report", root, "--no-plots") == 2
    monkeypatch.setattr(builtins, "open", real_open)
    line = one_error(capsys)
    assert "No space left on device" in line and tables_dir in line
    after = {n: open(os.path.join(root, "tables", n), "rb").read()
             for n in os.listdir(os.path.join(root, "tables"))}
    assert after == before


@pytest.mark.parametrize("argv", [
    [*BENCH, "--out", ""], ["run", "--out", "", "--runs", "1"], ["report", "", "--no-plots"],
    ["report", "SWEEP", "--out", "", "--no-plots"], ["merge", "SWEEP", "--out", ""],
    ["engineering", "--out", "", "--runs", "1"]])
def test_an_empty_out_is_an_error(computed, tmp_path, monkeypatch, capsys, argv):
    """Never the current directory, the results directory or a default instead."""
    root = copy(computed, tmp_path / "sweep")
    before = tree(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    assert edmo(*[root if a == "SWEEP" else a for a in argv]) == 2
    assert "an empty path" in one_error(capsys)
    assert tree(str(tmp_path)) == before


def test_results_are_the_same_after_the_checks(computed, tmp_path, capsys):
    """The checks refuse nothing of an untouched sweep: its report rebuilds to the
    same tables from the cells and from the archive alone."""
    root = copy(computed, tmp_path / "sweep")
    assert edmo("report", root, "--no-plots") == 0
    assert tables(root) == tables(computed)
    assert edmo("report", os.path.join(root, archive.FILE), "--out", tmp_path / "o",
                "--no-plots") == 0
    assert tables(str(tmp_path / "o")) == tables(computed)
