"""The results archive: a report rebuilt from it alone is the report made from the
cells, byte for byte; every committed report rebuilds from its archive (a sweep's
tables, a study's report, the readings study's report: by the archive's kind); a
damaged archive is named; the equal-evaluations verdict compares at one
evaluation count."""

import glob
import importlib.util
import io
import os
import re
import shutil
import zipfile

import numpy as np
import pytest

from edmo_jax import cli
from edmo_jax.experiments import archive, coco_results, report, sweep as ex
from test_experiment_helpers import fake_results, tiny_sweep

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COMMITTED = sorted(os.path.dirname(p) for p in
                   glob.glob(os.path.join(REPO, "docs", "results", "**", archive.FILE),
                             recursive=True))
#: The files of each kind of archive's report, compared byte for byte.
REPORT_FILES = {"sweep": ("tables/**/*",),
                "engineering": ("engineering.md", "engineering.json"),
                "uav": ("uav.md", "uav_*.json"),
                "readings": ("report.md", "runs.csv", "details.csv")}


def readings_study():
    """scripts/results/readings_study.py as a module (scripts/ is not a package)."""
    spec = importlib.util.spec_from_file_location(
        "readings_study", os.path.join(REPO, "scripts", "results", "readings_study.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def report_files(folder, kind):
    return {os.path.relpath(p, folder): open(p, "rb").read() for pattern in REPORT_FILES[kind]
            for p in glob.glob(os.path.join(folder, pattern), recursive=True)
            if os.path.isfile(p)}


def rebuild(folder, out):
    """The report of `folder`'s archive rebuilt into `out` from the archive alone,
    by the command of its kind: (kind, the files in `folder`, the rebuilt ones)."""
    arc = archive.load(os.path.join(folder, archive.FILE))
    if arc.kind == "sweep":  # a committed partial report rebuilds as one, and says so
        partial = arc.missing() != []
        if partial:
            assert "## Incomplete sweep" in open(os.path.join(folder, "report.md")).read()
        report.build(arc.root, out=out, plots=False, partial=partial)
    elif arc.kind == "readings":
        readings_study().main(["--from-archive", folder, "--out", out])
        out = os.path.join(out, arc.extra["part"])
    else:  # a study's: `edmo report` dispatches on the kind
        assert cli.main(["report", folder, "--out", out, "--no-plots"]) == 0
    return arc.kind, report_files(folder, arc.kind), report_files(out, arc.kind)


def _files(folder, sub="tables"):
    root = os.path.join(folder, sub)
    return {os.path.relpath(p, root): open(p, "rb").read()
            for p in glob.glob(os.path.join(root, "**", "*"), recursive=True)
            if os.path.isfile(p)}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A tiny real sweep (two algorithms, six paired runs) and its report."""
    root = str(tmp_path_factory.mktemp("tiny") / "sweep")
    ex.run(tiny_sweep(algorithms=("PSO", "DE"), runs=6), root, progress=False)
    report.build(root, formats=("png",))
    return root


def test_report_from_the_archive_alone_is_identical(tiny, tmp_path, capsys):
    root = str(tmp_path / "sweep")
    shutil.copytree(tiny, root)
    tables, md = _files(root), open(os.path.join(root, "report.md")).read()
    assert {"summary_D3.md", "summary_D3.csv", "summary_D3.tex", "details_D3.csv",
            "runs_D3.csv", "equal_evals_D3.csv"} <= set(tables)
    shutil.rmtree(os.path.join(root, "cells"))
    shutil.rmtree(os.path.join(root, "tables"))
    os.remove(os.path.join(root, "report.md"))
    written = report.build(root, formats=("png",))  # the folder holds only the archive
    assert written["archive"] == [os.path.join(root, archive.FILE)]
    assert _files(root) == tables
    assert open(os.path.join(root, "report.md")).read() == md
    assert {os.path.basename(p) for p in written["plots"]} >= {
        "convergence_iterations_D3.png", "convergence_evaluations_D3.png", "box_D3.png"}
    # the command line, from the archive file into another folder
    out = str(tmp_path / "elsewhere")
    assert cli.main(["report", os.path.join(root, archive.FILE), "--out", out,
                     "--no-plots"]) == 0, capsys.readouterr().err
    assert _files(out) == tables
    assert open(os.path.join(out, archive.FILE), "rb").read() == \
        open(os.path.join(tiny, archive.FILE), "rb").read()


@pytest.fixture(scope="module")
def readings(tmp_path_factory):
    """A part of the readings study (its sweep, cells written without running: the
    reference and a variant, two functions) and its report, written from its archive."""
    rs = readings_study()
    sweep = rs.study("cec", 10, ["EDMO-v0.1", "EDMO"], runs=6, functions=(1, 3))
    root = str(tmp_path_factory.mktemp("readings") / "cells")
    store = ex.Store.open(root, sweep)
    rng = np.random.default_rng(0)
    for cell in sweep.cells():
        opt, runs = 100.0 * cell.function, sweep.runs
        curve = opt + np.geomspace(1e4, 1.0, 20)[None, :] * (1 + rng.random((runs, 1)))
        evals = np.tile(50 + 5000 * np.arange(1, 21), (runs, 1))
        by_phase = np.column_stack([np.full(runs, 50), evals[:, -1] - 50 - 80000,
                                    np.full(runs, 80000)])
        store.write_cell(cell, {
            "best_fitness": curve[:, -1], "best_position": rng.random((runs, 10)),
            "curve": curve, "evals": evals, "n_evals": evals[:, -1],
            "evals_by_phase": by_phase, "initial_best": curve[:, 0],
            "n_nonfinite": np.zeros(runs, int), "key_data": ex.run_keys(0, "cec2017",
                                                                         cell.function, 10, runs)},
            {"cell": cell.id, "label": cell.label, "suite": "cec2017",
             "function": cell.function, "dim": 10, "optimum": opt, "runs": runs,
             "phases": ["init", "dmo", "bdfss"], "n_evals": {"mean": float(evals[0, -1])},
             "evals_by_phase": {"init": 50, "dmo": 20000, "bdfss": 80000},
             "compile_s": 1.0, "run_s": 0.5})
    out = tmp_path_factory.mktemp("readings_out") / "cec-d10"
    arc = archive.pack(ex.load(root), extra=dict(kind="readings", part="cec-d10", wall_s=83.25,
                                                 command="python scripts/results/readings_study.py"))
    rs.write_part(arc, out)
    return root, str(out)


def test_readings_report_from_its_archive_is_the_one_from_the_cells(readings, tmp_path):
    root, part = readings
    files = report_files(part, "readings")
    assert sorted(files) == ["details.csv", "report.md", "runs.csv"]
    assert b"wall time 1.4 min" in files["report.md"] and b"| EDMO | EDMO-guided | " in files["report.md"]
    # written from the cells directly (no archive file): the same bytes
    readings_study().write_report(ex.load(root), 10, tmp_path / "cells", 83.25,
                                  "python scripts/results/readings_study.py")
    assert report_files(str(tmp_path / "cells"), "readings") == files
    # a readings archive is not a sweep's report: `edmo report` names its command
    assert cli.main(["report", part, "--no-plots"]) == 2
    assert report_files(part, "readings") == files and not os.path.exists(
        os.path.join(part, "tables"))


@pytest.mark.parametrize("folder", ["tiny sweep", "tiny readings"] + COMMITTED)
def test_committed_report_rebuilds_identically(folder, tiny, readings, tmp_path):
    """Every report in docs/results with an archive (and a tiny sweep's and a
    readings part's, so that the test always runs): rebuilt from the archive alone
    by the command its kind names, its files byte for byte."""
    folder = {"tiny sweep": tiny, "tiny readings": readings[1]}.get(folder, folder)
    kind, committed, rebuilt = rebuild(folder, str(tmp_path / "rebuilt"))
    assert committed, f"{folder} has a {kind} archive but no report files"
    assert sorted(rebuilt) == sorted(committed)
    for name in committed:
        assert rebuilt[name] == committed[name], f"{folder}/{name} differs"


BBOB_PAGES = sorted(os.path.dirname(p) for p in glob.glob(
    os.path.join(REPO, "docs", "results", "**", coco_results.FILE), recursive=True))


@pytest.mark.parametrize("folder", BBOB_PAGES)
def test_committed_bbob_page_rebuilds_identically(folder, tmp_path):
    """A bbob page's tables (`edmo report PAGE`, from runtimes.npz alone; the
    mechanism on a planted page: tests/test_coco_results.py), byte for byte."""
    out = str(tmp_path / "rebuilt")
    assert cli.main(["report", folder, "--out", out]) == 0
    for name in ("report.md", os.path.join("tables", "bbob_cells.csv")):
        with open(os.path.join(folder, name), "rb") as a, open(os.path.join(out, name), "rb") as b:
            assert a.read() == b.read(), f"{folder}/{name} differs"


BESIDE = sorted(glob.glob(os.path.join(REPO, "docs", "results", "**", "printed", "beside.md"),
                          recursive=True))


@pytest.mark.parametrize("path", BESIDE)
def test_printed_edmo_beside_a_page_rebuilds_from_the_archives(path):
    """scripts/results/printed_beside.py, by the command the file names, from the
    page's and the printed EDMO's archives alone (it also checks that the runs are
    paired)."""
    spec = importlib.util.spec_from_file_location(
        "printed_beside", os.path.join(REPO, "scripts", "results", "printed_beside.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    text = open(path).read()
    command = re.search(r"Written by `python scripts/results/printed_beside.py ([^`]*)`", text)
    args = module.parse(command.group(1).split())
    assert os.path.dirname(path) in (os.path.join(REPO, args.printed),
                                     os.path.join(REPO, args.page, "printed"))
    assert module.beside(os.path.join(REPO, args.page), os.path.join(REPO, args.printed),
                         args.against) == text


def test_archive_holds_what_the_cells_hold(tiny):
    res, arc = ex.load(tiny), archive.load(os.path.join(tiny, archive.FILE))
    for a in res.labels:
        for f in res.functions:
            arrays, meta = res.cell(a, f, 3)
            np.testing.assert_array_equal(arc.errors(a, f, 3), res.errors(a, f, 3))
            np.testing.assert_array_equal(arc.fitness(a, f, 3), arrays["best_fitness"])
            kept = arc.cell(a, f, 3)[0]
            for name in ("n_evals", "evals_by_phase", "n_nonfinite", "initial_best"):
                np.testing.assert_array_equal(kept[name], arrays[name])
            it, evals, q25, q50, q75 = arc.band(a, f, 3)
            np.testing.assert_array_equal(it, np.arange(1, 5))  # T = 4 < BAND_POINTS
            err = arrays["curve"] - res.optimum(a, f, 3)
            np.testing.assert_allclose(q50, np.median(err, axis=0), rtol=1e-6)
            np.testing.assert_allclose(q25, np.percentile(err, 25, axis=0), rtol=1e-6)
            np.testing.assert_array_equal(evals, np.median(arrays["evals"], axis=0))
            # best so far at each grid count: after the last step that spent <= g
            init = arrays["evals_by_phase"][:, meta["phases"].index("init")]
            counts = np.column_stack([init, arrays["evals"]])
            errs = np.column_stack([arrays["initial_best"], arrays["curve"]]) - \
                res.optimum(a, f, 3)
            for k, g in enumerate(arc.grid(3)):
                for r in range(res.runs):
                    done = np.flatnonzero(counts[r] <= g)
                    want = errs[r, done[-1]] if done.size else np.nan
                    got = arc.arrays["grid_error"][arc._row[ex.Cell(a, "tiny", f, 3).id], r, k]
                    np.testing.assert_allclose(got, np.float32(want), equal_nan=True)
    # the grid: 10 ** (k / 4) between the first count and the most evaluations
    grid = arc.grid(3)
    assert set(grid) <= {round(10 ** (k / 4)) for k in range(40)}
    first = min(int(res.cell(a, f, 3)[0]["evals_by_phase"][:, 0].min())
                for a in res.labels for f in res.functions)
    last = max(int(res.cell(a, f, 3)[0]["n_evals"].max())
               for a in res.labels for f in res.functions)
    assert grid[0] >= first and grid[-1] <= last and len(grid) >= 2
    # the same results, the same bytes; np.load reads it as an npz
    again = archive.save(archive.pack(res), os.path.join(os.path.dirname(tiny), "again.npz"))
    assert open(again, "rb").read() == open(os.path.join(tiny, archive.FILE), "rb").read()
    with np.load(again) as z:
        assert {"best_fitness", "grid_error", "band", "meta", "sha256"} <= set(z.files)


def test_evaluation_budget_is_on_the_grid():
    assert 300000 in archive.evaluation_grid(47, 300000, 300000)
    assert list(archive.evaluation_grid(10, 100)) == [10, 18, 32, 56, 100]


def _write(root, evals_per_iter, finals, iters=8, runs=8, seed=0):
    """Cells of a two-algorithm sweep: label -> evaluations per iteration, and
    final errors; each curve falls geometrically from 1e3 to its final error."""
    labels = tuple(finals)
    sweep = ex.Sweep(suite="tiny", algorithms=labels, dims=(3,), functions=(1, 2), runs=runs,
                     budget=ex.Budget(pop_size=10, max_iters=iters), seed=seed)
    store = ex.Store.open(str(root), sweep)
    rng = np.random.default_rng(seed)
    for cell in sweep.cells():
        opt, k = 100.0 * cell.function, evals_per_iter[cell.label]
        final = finals[cell.label] * (1 + 0.1 * rng.random(runs))
        curve = opt + np.geomspace(1e3, 1.0, iters)[None, :] * final[:, None]
        evals = np.tile(10 + k * np.arange(1, iters + 1), (runs, 1))
        store.write_cell(cell, {
            "best_fitness": curve[:, -1], "best_position": rng.random((runs, 3)),
            "curve": curve, "evals": evals, "n_evals": evals[:, -1],
            "evals_by_phase": np.column_stack([np.full(runs, 10), evals[:, -1] - 10]),
            "initial_best": opt + 2e3 * final, "n_nonfinite": np.zeros(runs, int),
            "key_data": ex.run_keys(seed, "tiny", cell.function, 3, runs)},
            {"cell": cell.id, "label": cell.label, "suite": "tiny", "function": cell.function,
             "dim": 3, "optimum": opt, "runs": runs, "phases": ["init", "move"],
             "n_evals": {"mean": float(evals[0, -1])}, "compile_s": 1.0, "run_s": 0.5})
    return str(root)


def test_equal_evaluations_can_reverse_the_equal_iterations_verdict(tmp_path):
    # B ends 10x lower than A, but spends 100x the evaluations per iteration: at
    # equal iterations A loses, at A's evaluations (where B is still early) A wins.
    root = _write(tmp_path / "r", {"A": 10, "B": 1000}, {"A": 1.0, "B": 0.1})
    report.build(root, plots=False)
    arc = archive.load(os.path.join(root, archive.FILE))
    s = report.summaries(arc, 3)
    assert s["reference"] == "A" and s["tally"]["B"] == "0/0/2"
    assert s["tally_evals"]["B"] == "2/0/0"
    x = s["equal_evals"]["B"][1]
    assert x.budget == 90  # A's median n_evals, the smaller
    assert x.at == 56  # the last grid count <= 90
    assert arc.at_evaluations("A", 1, 3, 100)[0] == 100  # a count on the grid is its own
    # at 56 evaluations A has done 4 iterations (50 evals), B only its initial population
    np.testing.assert_allclose(x.other, arc.cell("B", 1, 3)[0]["initial_best"] - 100.0,
                               rtol=1e-6)
    t = report.main_table(arc, 3, s)
    rows = {(r[0], r[1]): r[2] for r in t.rows}
    assert rows[("+/=/- (signed-rank)", "equal iterations (T = 8)")] == ["—", "0/0/2"]
    assert rows[("+/=/- (signed-rank)", "equal evaluations")] == ["—", "2/0/0"]
    assert rows[("Evaluations per run", "median")] == ["90", "8010"]
    assert rows[("Evaluations compared", "equal evaluations, median")] == ["—", "56"]
    md = open(os.path.join(root, "report.md")).read()
    assert "At equal iterations (T = 8): B 0/0/2 (A 90, B 8010 evaluations per run)" in md
    assert "At equal evaluations" in md and "B 2/0/0 (both at a median of 56" in md


def test_partial_report_rebuilds_from_the_archive(tmp_path):
    root = fake_results(tmp_path / "p", functions=(1, 2, 3))
    gone = ex.Cell("DMO", "tiny", 2, 3)
    os.remove(os.path.join(root, "cells", gone.id + ".json"))
    report.build(root, plots=False, partial=True)
    tables, md = _files(root), open(os.path.join(root, "report.md")).read()
    assert f"missing: `{gone.id}`" in md
    shutil.rmtree(os.path.join(root, "cells"))
    path = os.path.join(root, archive.FILE)
    with pytest.raises(ValueError, match=f"{path}: the sweep is incomplete.*{gone.id}"):
        report.build(root, plots=False)
    report.build(root, out=str(tmp_path / "again"), plots=False, partial=True)
    assert _files(str(tmp_path / "again")) == tables
    assert open(str(tmp_path / "again" / "report.md")).read() == md


def _members(path):
    with zipfile.ZipFile(path) as z:
        return {i.filename: z.read(i.filename) for i in z.infolist()}


def test_damaged_archive_is_named(tiny, tmp_path, capsys):
    good = os.path.join(tiny, archive.FILE)
    data = open(good, "rb").read()
    cut = str(tmp_path / "cut.npz")
    open(cut, "wb").write(data[: len(data) // 2])
    with pytest.raises(ValueError, match=f"^{cut}: not a readable archive") as e:
        archive.load(cut)
    assert "\n" not in str(e.value)
    # one array edited, the recorded checksum kept
    members = _members(good)
    fitness = np.lib.format.read_array(io.BytesIO(members["best_fitness.npy"]))
    fitness[0, 0] -= 1.0
    buf = io.BytesIO()
    np.lib.format.write_array(buf, fitness)
    members["best_fitness.npy"] = buf.getvalue()
    edited = str(tmp_path / "edited.npz")
    with zipfile.ZipFile(edited, "w") as z:
        for name, blob in members.items():
            z.writestr(name, blob)
    with pytest.raises(ValueError, match=f"^{edited}: its contents do not match the checksum"):
        archive.load(edited)
    assert cli.main(["report", edited, "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and edited in err[0] and "checksum" in err[0]
    assert not (tmp_path / "o").exists()
    open(str(tmp_path / "text.npz"), "w").write("not a zip")
    with pytest.raises(ValueError, match="text.npz: not a readable archive"):
        archive.load(str(tmp_path / "text.npz"))


def test_a_sweep_report_never_replaces_a_study_archive(tiny, tmp_path):
    """`report.build` on a folder whose archive.npz is a study's (engineering, UAV,
    readings) refuses, naming the file, instead of overwriting it with a sweep's."""
    src = str(tmp_path / "sweep")
    shutil.copytree(tiny, src)
    arc = archive.pack(ex.load(src), extra={"kind": "engineering"})
    archive.save(arc, os.path.join(src, archive.FILE))
    before = open(os.path.join(src, archive.FILE), "rb").read()
    with pytest.raises(ValueError, match="engineering archive"):
        report.build(src, plots=False)
    assert open(os.path.join(src, archive.FILE), "rb").read() == before
    shutil.rmtree(os.path.join(src, "cells"))
    with pytest.raises(ValueError, match="engineering archive"):
        report.build(src, plots=False)


def _same_archive(merged, whole, timings=True):
    """Equal arrays (NaN equal), cells, grids, status and cell metadata (but for
    the times of a computation, without `timings`; their results' sha256 agree)."""
    assert sorted(merged.arrays) == sorted(whole.arrays)
    for k in whole.arrays:
        assert merged.arrays[k].dtype == whole.arrays[k].dtype, k
        np.testing.assert_array_equal(merged.arrays[k], whole.arrays[k], err_msg=k)
    for k in ("cells", "grids", "status", "reference", "band_points", "grid_per_decade"):
        assert merged.meta[k] == whole.meta[k], k
    drop = set() if timings else {"compile_s", "run_s", "compile_wait_s", "compiled_by"}
    assert ({c: {k: v for k, v in m.items() if k not in drop}
             for c, m in merged.manifest["cells"].items()} ==
            {c: {k: v for k, v in m.items() if k not in drop}
             for c, m in whole.manifest["cells"].items()})
    assert all(m["sha256"] for m in merged.manifest["cells"].values())
    assert merged.manifest["spec"] == whole.manifest["spec"]


def test_merged_parts_are_the_archive_of_the_whole(tmp_path):
    """Two directories holding parts of one sweep merge into the archive packed from
    one directory holding every cell, and its report is that report; the parts'
    evaluation grids differ (A spends 10 evaluations an iteration, B 1000), so A's
    runs are read past their own grid (at their final error)."""
    whole = _write(tmp_path / "whole", {"A": 10, "B": 1000}, {"A": 1.0, "B": 0.1})
    parts = []
    for drop in ("B", "A"):
        root = str(tmp_path / f"without_{drop}")
        shutil.copytree(whole, root)
        for f in (1, 2):
            for ext in (".json", ".npz"):
                os.remove(os.path.join(root, "cells", ex.Cell(drop, "tiny", f, 3).id + ext))
        parts.append(archive.pack(ex.load(root)))
    assert len(parts[0].grid(3)) < len(parts[1].grid(3))
    assert parts[0].missing() and parts[1].missing()
    merged = archive.merge(parts)
    _same_archive(merged, archive.pack(ex.load(whole)))
    assert merged.missing() == [] and len(merged.manifest["merged_from"]) == 2
    # saved and loaded, the merged archive gives the whole sweep's report
    report.build(whole, plots=False)
    out = str(tmp_path / "merged")
    archive.save(merged, os.path.join(out, archive.FILE))
    report.build(out, plots=False)
    assert _files(out) == _files(whole)
    # the command line, from a results directory and an archive file
    saved = archive.save(parts[1], str(tmp_path / "part_B.npz"))
    again = str(tmp_path / "cli")
    assert cli.main(["merge", str(tmp_path / "without_B"), saved, "--out", again]) == 0
    _same_archive(archive.load(os.path.join(again, archive.FILE)), merged)
    # a part of another sweep, or another computation of one cell, is refused
    other = archive.pack(ex.load(fake_results(tmp_path / "other")))
    with pytest.raises(ValueError, match="is of another sweep"):
        archive.merge([parts[0], other])
    twin = archive.pack(ex.load(_write(tmp_path / "again", {"A": 10, "B": 1000},
                                       {"A": 2.0, "B": 0.1})))
    with pytest.raises(ValueError, match="differs between"):
        archive.merge([parts[0], twin])


def test_functions_of_a_sweep_in_two_directories_merge_into_the_whole(tiny, tmp_path):
    """`sweep.run(functions=...)`: the parts of a real sweep computed in two
    directories (a job array split by functions) merge into the archive of the
    uninterrupted sweep, bit for bit."""
    parts = []
    for i, functions in enumerate(([1], [2, 3])):
        root = str(tmp_path / f"part{i}")
        done = []
        ex.run(tiny_sweep(algorithms=("PSO", "DE"), runs=6), root, progress=False,
               functions=functions, callback=lambda c, m: done.append(c.function))
        assert sorted(set(done)) == functions
        parts.append(archive.pack(ex.load(root)))
    _same_archive(archive.merge(parts), archive.load(os.path.join(tiny, archive.FILE)),
                  timings=False)
    with pytest.raises(ValueError, match=r"functions \[4\] are not in the sweep; valid "
                                         r"functions: \[1, 2, 3\]"):
        ex.run(tiny_sweep(), str(tmp_path / "bad"), progress=False, functions=[4])
