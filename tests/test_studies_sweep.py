"""The engineering and UAV studies on the sweep engine (tiny sizes): a killed study
resumes to the arrays of an uninterrupted one, runs are paired across algorithms,
a directory of other problem options is refused, a study cell equals a direct
`jax.jit(jax.vmap(run))` on the keys of `sweep.run_keys` bit for bit,
`edmo engineering` / `edmo uav` write their reports from the results directory, and
`edmo report` rebuilds them from the study's archive alone, byte for byte.

Two PSO configurations stand in for the study's algorithms: they compile fastest,
and differ only in their update, so they draw the same initial population when
their keys are the same."""

import json
import os
import shutil

import jax
import numpy as np
import pytest

import problems
from edmo_jax import algorithms, cli
from edmo_jax.experiments import archive, sweep as ex
from edmo_jax.studies import engineering, uav
from test_archive import rebuild, report_files
from test_experiment_helpers import cell_arrays as _arrays

ALGOS = ("PSO", "P2=PSO[c1=1.5]")
BUDGET = ex.Budget(pop_size=6, max_iters=4)
RUNS = 3


def eng_sweep(**kw):
    base = dict(functions=("spring", "cantilever"), algorithms=ALGOS, runs=RUNS,
                budget=BUDGET, seed=2)
    return engineering.sweep(**{**base, **kw})


def uav_sweep(**kw):
    base = dict(scenarios=("paper",), algorithms=ALGOS, runs=RUNS, budget=BUDGET, seed=2,
                n_waypoints=2)
    return uav.sweep(**{**base, **kw})


SWEEPS = {"engineering": eng_sweep, "uav": uav_sweep}


class Stop(Exception):
    pass


@pytest.fixture(scope="module", params=sorted(SWEEPS))
def uninterrupted(request, tmp_path_factory):
    root = str(tmp_path_factory.mktemp(request.param))
    ex.run(SWEEPS[request.param](), root, progress=False)
    return request.param, root


def test_killed_study_resumes_to_identical_results(uninterrupted, tmp_path):
    name, full = uninterrupted
    make = SWEEPS[name]
    root = str(tmp_path / "resumed")
    seen = []

    def kill_after_one(cell, meta):
        seen.append(cell.id)
        raise Stop

    with pytest.raises(Stop):
        ex.run(make(), root, progress=False, callback=kill_after_one)
    cells = make().cells()
    # a kill during the next write leaves at most a temporary file or an npz
    # without its json; neither counts as done
    nxt = cells[1]
    open(os.path.join(root, "cells", nxt.id + ".npz"), "wb").write(b"partial")
    open(os.path.join(root, "cells", nxt.id + ".npz.tmp-1"), "wb").write(b"partial")
    rerun = []
    ex.run(make(), root, progress=False, callback=lambda c, m: rerun.append(c.id))
    assert len(seen) == 1 and sorted(rerun) == sorted(c.id for c in cells[1:])
    a, b = _arrays(full), _arrays(root)
    assert sorted(a) == sorted(b) == sorted(f"{c.id}.npz" for c in cells)
    for cell in a:
        for k in a[cell]:
            np.testing.assert_array_equal(a[cell][k], b[cell][k], err_msg=f"{cell}:{k}")
    again = []
    ex.run(make(), root, progress=False, callback=lambda c, m: again.append(c))
    assert again == []


@pytest.mark.parametrize("change", ["option", "new_option", "seed"])
def test_other_problem_options_are_refused(uninterrupted, change):
    name, full = uninterrupted
    manifest = open(os.path.join(full, "manifest.json")).read()
    other = {("engineering", "option"): dict(handling="penalty"),
             ("engineering", "new_option"): dict(f_bounds=[0.0, 1e3]),
             ("uav", "option"): dict(encoding="spherical"),
             ("uav", "new_option"): dict(n_waypoints=3),
             }.get((name, change), dict(seed=3))
    with pytest.raises(ex.SpecMismatch, match="different sweep") as info:
        ex.run(SWEEPS[name](**other), full, progress=False)
    assert ("seed" if change == "seed" else "problem_options") in str(info.value)
    assert open(os.path.join(full, "manifest.json")).read() == manifest


def test_runs_are_paired_across_algorithms(uninterrupted):
    name, root = uninterrupted
    res = ex.load(root)
    assert res.labels == ("PSO", "P2") and res.runs == RUNS
    suite = {"engineering": "engineering", "uav": "uav"}[name]
    for f, d in res.problems:
        assert res.problem(f).dim == d
        a, b = res.cell("PSO", f, d)[0], res.cell("P2", f, d)[0]
        np.testing.assert_array_equal(a["key_data"], ex.run_keys(2, suite, f, d, RUNS))
        np.testing.assert_array_equal(a["key_data"], b["key_data"])
        # same keys, same initial population: the same best after initialisation
        np.testing.assert_array_equal(a["initial_best"], b["initial_best"])
    man = res.manifest
    assert {c["shared_program"] for c in man["cells"].values()} == {False}
    if name == "engineering":
        assert res.problems == ((2, 3), (3, 5))
        assert man["spec"]["problem_options"] == {"handling": "feasibility"}
    else:
        assert res.problems == ((1, 6),)
        assert man["spec"]["problem_options"] == {"encoding": "cartesian", "n_waypoints": 2}


def test_cell_equals_direct_vmapped_run(uninterrupted):
    """Bit for bit: the stored cell and `jax.jit(jax.vmap(algo.run, in_axes=(0,
    None, None)))` on the keys of `sweep.run_keys` and the same problem."""
    name, root = uninterrupted
    res = ex.load(root)
    f, d = res.problems[0]
    arrays, meta = res.cell("P2", f, d)
    algo = algorithms.get("PSO")
    config = algo.config(pop_size=BUDGET.pop_size, max_iters=BUDGET.max_iters, c1=1.5)
    problem = {"engineering": lambda: problems.make("engineering", f, handling="feasibility"),
               "uav": lambda: problems.make("uav", f, n_waypoints=2)}[name]()
    keys = jax.random.wrap_key_data(ex.run_keys(2, res.suite, f, d, RUNS))
    direct = jax.jit(jax.vmap(algo.run, in_axes=(0, None, None)))(keys, problem, config)
    for k in ex.ARRAYS:
        np.testing.assert_array_equal(arrays[k], np.asarray(getattr(direct, k)), err_msg=k)


def test_reports_from_the_results(uninterrupted):
    name, root = uninterrupted
    res = ex.load(root)
    if name == "engineering":
        data = engineering.study(res)
        assert [p["name"] for p in data["problems"]] == ["spring", "cantilever"]
        for prob in data["problems"]:
            for r in prob["results"]:
                assert r["fitness_mismatch"] < 1e-9  # stored best_fitness = re-evaluation
            assert {r["algorithm"] for r in prob["stats"]} == {"PSO", "P2"}
        text = engineering.markdown(data)
        assert "| Ave |" in text and "4/4 cells done" in text
    else:
        (data,) = uav.studies(res)
        assert data["settings"]["scenario"] == "paper" and data["problem"].dim == 6
        for r in data["results"]:
            assert r["fitness_mismatch"] < 1e-9 and r["cost"].shape == (RUNS,)
        assert "Table 13" in uav.markdown([data])


def test_cli_writes_the_report(uninterrupted, tmp_path, capsys):
    """`edmo engineering` / `edmo uav` with the shared flags: the same sweep as the
    fixture (the spec equals), the cells equal, the report written."""
    name, root = uninterrupted
    out = str(tmp_path / "cli")
    flags = ["--algorithms", *ALGOS, "--runs", str(RUNS), "--pop", str(BUDGET.pop_size),
             "--iters", str(BUDGET.max_iters), "--seed", "2", "--out", out,
             "--no-compile-cache", "-q", "--no-plots"]
    extra = {"engineering": ["--problems", "spring", "cantilever"],
             "uav": ["--scenario", "paper", "--n-waypoints", "2"]}[name]
    assert cli.main([name, *extra, *flags]) == 0
    assert ex.load(out).spec == ex.load(root).spec
    a, b = _arrays(out), _arrays(root)
    assert sorted(a) == sorted(b)
    for cell in a:
        for k in ex.ARRAYS:
            np.testing.assert_array_equal(a[cell][k], b[cell][k])
    if name == "engineering":
        text = open(os.path.join(out, "engineering.md")).read()
        assert "edmo engineering --problems 2 3 --runs 3 --pop 6 --iters 4 --seed 2" in text
        assert os.path.exists(os.path.join(out, "engineering.json"))
    else:
        text = open(os.path.join(out, "uav.md")).read()
        assert "edmo uav --scenario paper --runs 3 --pop 6 --iters 4 --seed 2 --n-waypoints 2" \
            in text
        assert os.path.exists(os.path.join(out, "uav_paper.json"))


@pytest.mark.parametrize("kw, match", [
    (dict(handling="death"), "unknown handling 'death'"),
    (dict(weight=10.0), r"bad problem option\(s\) \['handling', 'weight'\]"),
    (dict(weight=np.ones(2)), "problem option 'weight'.*not a number"),
])
def test_bad_problem_options_fail_before_writing(tmp_path, kw, match):
    root = tmp_path / "never"
    with pytest.raises(ValueError, match=match):
        ex.run(eng_sweep(**kw), str(root), progress=False)
    assert not root.exists()


def test_fixed_dimension_suites_take_no_dims(tmp_path):
    with pytest.raises(ValueError, match="each function fixes its dimension"):
        ex.Sweep(suite="engineering", algorithms=("PSO",), dims=(4,)).cells()
    with pytest.raises(ValueError, match="needs at least one dimension; cec2020 supports"):
        ex.Sweep(suite="cec2020", algorithms=("PSO",)).cells()
    # The same problem named twice is one problem (issue 15: duplicates are merged).
    assert engineering.sweep(functions=("spring", 2)).functions == (2,)


def test_study_report_rebuilds_from_its_archive_alone(uninterrupted, tmp_path):
    """The study's report, written beside its archive: the same from the cells in
    memory; with the cells deleted, `edmo report` rebuilds it byte for byte (into
    another folder without figures, and in place with them)."""
    name, root = uninterrupted
    out = str(tmp_path / "study")
    shutil.copytree(root, out)  # every cell done: the command only writes the report
    flags = ["--algorithms", *ALGOS, "--runs", str(RUNS), "--pop", str(BUDGET.pop_size),
             "--iters", str(BUDGET.max_iters), "--seed", "2", "--out", out,
             "--no-compile-cache", "-q"]
    extra = {"engineering": ["--problems", "spring", "cantilever"],
             "uav": ["--scenario", "paper", "--n-waypoints", "2"]}[name]
    assert cli.main([name, *extra, *flags]) == 0
    files = report_files(out, name)
    assert sorted(files) == {"engineering": ["engineering.json", "engineering.md"],
                             "uav": ["uav.md", "uav_paper.json"]}[name]
    arc = archive.load(os.path.join(out, archive.FILE))
    assert arc.kind == name and arc.extra["results"] == out
    res = ex.load(out)
    for f, d in res.problems:  # what the study re-evaluates, kept exactly
        for a in res.labels:
            cells, kept = res.cell(a, f, d)[0], arc.cell(a, f, d)[0]
            for k in ("best_position", "best_fitness", "n_evals", "initial_best", "key_data"):
                np.testing.assert_array_equal(kept[k], cells[k], err_msg=k)
            np.testing.assert_array_equal(kept["curve_mean"], cells["curve"].mean(axis=0))
    # from the cells (packed in memory) the report data is the archive's
    module = {"engineering": engineering, "uav": uav}[name]
    data = engineering.study(res) if name == "engineering" else uav.study(res, "paper")
    js = files["engineering.json" if name == "engineering" else "uav_paper.json"]
    assert json.dumps(module.to_json(data), indent=1, default=float).encode() == js
    if name == "engineering":
        assert (engineering.markdown(data, command=arc.extra["command"]) + "\n").encode() \
            == files["engineering.md"]
    else:
        figures = [f"uav_paper_{n}.png" for n in uav.FIGURES]
        assert all(os.path.getsize(os.path.join(out, f)) > 1000 for f in figures)
        assert all(f"![{f}]({f})".encode() in files["uav.md"] for f in figures)
    # the cells deleted: from the archive alone
    shutil.rmtree(os.path.join(out, "cells"))
    os.remove(os.path.join(out, "manifest.json"))
    kind, kept, rebuilt = rebuild(out, str(tmp_path / "rebuilt"))  # --no-plots
    assert kind == name and rebuilt == kept == files
    assert not glob_png(str(tmp_path / "rebuilt"))
    for f in files:
        os.remove(os.path.join(out, f))
    for png in glob_png(out):
        os.remove(png)
    assert cli.main(["report", out]) == 0
    assert report_files(out, name) == files
    assert len(glob_png(out)) == (3 if name == "uav" else 0)
    # a sweep's report options do not apply to a study's archive
    assert cli.main(["report", out, "--reference", "P2"]) == 2


def glob_png(folder):
    return [os.path.join(folder, n) for n in os.listdir(folder) if n.endswith(".png")] \
        if os.path.isdir(folder) else []
