"""Sweeps: seeds, resume after a kill, refusal of a foreign directory, bad input,
shared programs."""

import json
import os

import numpy as np
import pytest

from edmo_jax.experiments import sweep as ex
from test_experiment_helpers import cell_arrays as _arrays, tiny_sweep

ALGOS = ("PSO", "P2=PSO[c1=1.5,w_max=0.8]")


def _assert_same(a, b):
    assert sorted(a) == sorted(b)
    for cell in a:
        assert sorted(a[cell]) == sorted(b[cell])
        for k in a[cell]:
            np.testing.assert_array_equal(a[cell][k], b[cell][k], err_msg=f"{cell}:{k}")


class Stop(Exception):
    pass


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    root = str(tmp_path_factory.mktemp("full"))
    ex.run(tiny_sweep(algorithms=ALGOS), root, progress=False)
    return root


def test_parse_algorithms():
    assert ex.AlgoSpec.parse("EDMO") == ex.AlgoSpec("EDMO", "EDMO")
    s = ex.AlgoSpec.parse("EDMO[peep=1, gradient=autodiff,olobl=false]")
    assert s.label == "EDMO[peep=1, gradient=autodiff,olobl=false]" and s.algorithm == "EDMO"
    assert dict(s.options) == {"peep": 1, "gradient": "autodiff", "olobl": False}
    s = ex.AlgoSpec.parse("mine=DMO[peep=3.5]")
    assert (s.label, s.algorithm, s.options) == ("mine", "DMO", (("peep", 3.5),))
    with pytest.raises(ValueError, match="key=value"):
        ex.AlgoSpec.parse("EDMO[peep]")
    with pytest.raises(ValueError, match="unique"):
        ex.algorithms_from(["EDMO", "EDMO"])


def test_seeds_depend_on_seed_problem_and_run_only():
    k5 = ex.run_keys(0, "cec2017", 1, 30, 5)
    assert k5.shape == (5, 2) and k5.dtype == np.uint32
    np.testing.assert_array_equal(ex.run_keys(0, "cec2017", 1, 30, 3), k5[:3])
    assert len({tuple(k) for k in k5}) == 5
    assert not np.array_equal(ex.run_keys(0, "cec2017", 3, 30, 5), k5)
    assert not np.array_equal(ex.run_keys(0, "cec2017", 1, 10, 5), k5)
    assert not np.array_equal(ex.run_keys(1, "cec2017", 1, 30, 5), k5)


def test_cells_are_paired_and_complete(uninterrupted):
    res = ex.load(uninterrupted)
    assert res.labels == ("PSO", "P2")
    assert res.functions == (1, 2, 3)
    for f in res.functions:
        a, meta = res.cell("PSO", f, 3)
        b, _ = res.cell(res.labels[1], f, 3)
        np.testing.assert_array_equal(a["key_data"], b["key_data"])  # paired runs
        np.testing.assert_array_equal(a["key_data"], ex.run_keys(7, "tiny", f, 3, 3))
        assert a["curve"].shape == (3, 4) and a["best_position"].shape == (3, 3)
        assert meta["optimum"] == 100.0 * f and meta["runs"] == 3
        assert meta["n_evals"]["mean"] == a["n_evals"].mean() > 0
        assert sum(meta["evals_by_phase"].values()) == a["n_evals"].sum()
        np.testing.assert_allclose(res.errors("PSO", f, 3), a["best_fitness"] - 100.0 * f)
    man = json.load(open(os.path.join(uninterrupted, "manifest.json")))
    assert set(man["versions"]) >= {"jax", "jaxlib", "numpy", "scipy", "python"}
    assert len(man["cells"]) == 6 and man["spec"]["seed"] == 7
    assert {c["shared_program"] for c in man["cells"].values()} == {True}
    assert sum(c["compile_s"] > 0 for c in man["cells"].values()) <= 2  # one per algorithm


def test_code_state_is_the_loaded_codes_not_the_checkouts(monkeypatch):
    # A commit made while a sweep runs must not relabel the cells the old code computes.
    from edmo_jax.experiments import provenance
    loaded = provenance.versions()
    monkeypatch.setattr(provenance, "_git", lambda *a: "f" * 40 + "\n")
    assert provenance.versions() == loaded
    assert provenance.git_state(provenance.versions()) == provenance.git_state(loaded)
    provenance.versions()["git_commit"] = "changed by a caller"
    assert provenance.versions() == loaded


def test_killed_sweep_resumes_to_identical_results(uninterrupted, tmp_path):
    root = str(tmp_path / "resumed")
    seen = []

    def kill_after_two(cell, meta):
        seen.append(cell.id)
        if len(seen) == 2:
            raise Stop

    with pytest.raises(Stop):
        ex.run(tiny_sweep(algorithms=ALGOS), root, progress=False, callback=kill_after_two)
    assert len([n for n in os.listdir(os.path.join(root, "cells")) if n.endswith(".json")]) == 2
    # a kill during a write leaves at most a temporary file or an npz without its json
    first = ex.Cell("PSO", "tiny", 2, 3)  # the third cell: function-major order
    open(os.path.join(root, "cells", first.id + ".npz"), "wb").write(b"partial")
    open(os.path.join(root, "cells", first.id + ".npz.tmp-1"), "wb").write(b"partial")
    rerun = []
    ex.run(tiny_sweep(algorithms=ALGOS), root, progress=False,
           callback=lambda c, m: rerun.append(c.id))
    assert len(rerun) == 4 and not set(rerun) & set(seen)
    _assert_same(_arrays(uninterrupted), _arrays(root))
    again = []
    ex.run(tiny_sweep(algorithms=ALGOS), root, progress=False,
           callback=lambda c, m: again.append(c))
    assert again == []  # complete: nothing reruns


def test_foreign_directory_is_refused_and_untouched(uninterrupted, tmp_path):
    before = _arrays(uninterrupted)
    manifest = open(os.path.join(uninterrupted, "manifest.json")).read()
    for change in (dict(runs=4), dict(seed=8), dict(algorithms=("PSO",)),
                   dict(budget=ex.Budget(pop_size=6, max_iters=5)), dict(functions=(1, 2))):
        with pytest.raises(ex.SpecMismatch, match="different sweep") as info:
            ex.run(tiny_sweep(**{"algorithms": ALGOS, **change}), uninterrupted,
                   progress=False)
        assert next(iter(change)) in str(info.value)
    assert open(os.path.join(uninterrupted, "manifest.json")).read() == manifest
    _assert_same(before, _arrays(uninterrupted))
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(ex.SpecMismatch, match="not an edmo results directory"):
        ex.run(tiny_sweep(), str(other), progress=False)


@pytest.mark.parametrize("kw, match", [
    (dict(algorithms=("NOPE",)), r"unknown algorithm 'NOPE'; valid: \[.*'EDMO'"),
    (dict(suite="nosuite"), r"unknown suite 'nosuite'; valid suites: \[.*'cec2017'"),
    (dict(functions=(9,)), r"unknown function\(s\) \[9\]; valid: \[1, 2, 3\]"),
    (dict(dims=(7,)), r"unsupported dimension 7; supported: \[2, 3, 4\]"),
    (dict(algorithms=("PSO[nope=1]",)), r"bad option"),
])
def test_bad_input_lists_valid_names_and_writes_nothing(tmp_path, kw, match):
    root = tmp_path / "never"
    with pytest.raises(ValueError, match=match):
        ex.run(tiny_sweep(**kw), str(root), progress=False)
    assert not root.exists()


def test_shared_program_equals_separate_programs(uninterrupted, tmp_path):
    root = str(tmp_path / "separate")
    ex.run(tiny_sweep(algorithms=("PSO",), functions=(1, 2), share_compiled=False), root,
           progress=False)
    sep = ex.load(root)
    shared = ex.load(uninterrupted)
    for f in (1, 2):
        a, ma = sep.cell("PSO", f, 3)
        b, mb = shared.cell("PSO", f, 3)
        assert not ma["shared_program"] and mb["shared_program"]
        for k in ex.ARRAYS:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_bundle_traces_each_member_once_per_program():
    """Every evaluation site of a step calls the bundle's switch; its members are
    traced once per program, not once per site (a third of EDMO's tracing)."""
    import jax
    import jax.numpy as jnp

    from problems import Problem

    traced = []

    def member(i):
        def objective(params, x):
            traced.append(i)
            return jnp.sum((x - params) ** 2)
        return Problem(objective=objective, params=jnp.full(3, float(i)), lower=-np.ones(3),
                       upper=np.ones(3), dim=3)

    first, second = ex.bundle([member(0), member(1)])
    x = jnp.linspace(-1.0, 1.0, 12).reshape(4, 3)
    two_sites = jax.jit(lambda p, x: p(x) + p(x[::-1]) + p(2.0 * x))
    got = [np.asarray(two_sites(p, x)) for p in (first, second)]
    assert sorted(traced) == [0, 1], traced
    for i, g in enumerate(got):
        f = np.sum((np.asarray(x) - i) ** 2, axis=1)
        np.testing.assert_allclose(g, f + f[::-1] + np.sum((2.0 * np.asarray(x) - i) ** 2, axis=1))


def test_cells_of_some_labels_first_then_the_rest(uninterrupted, tmp_path):
    """`labels=`: one call computes only the named algorithms' cells (the spec stays
    the whole sweep's), a later call the rest; the result equals one uninterrupted
    sweep, and each cell's json records the code that computed it."""
    root = str(tmp_path / "split")
    first = []
    ex.run(tiny_sweep(algorithms=ALGOS), root, progress=False, labels=["P2"],
           callback=lambda c, m: first.append(c.label))
    assert first and set(first) == {"P2"}
    rest = []
    ex.run(tiny_sweep(algorithms=ALGOS), root, progress=False,
           callback=lambda c, m: rest.append(c.label))
    assert rest and set(rest) == {"PSO"}
    _assert_same(_arrays(uninterrupted), _arrays(root))
    for name in os.listdir(os.path.join(root, "cells")):
        if name.endswith(".json"):
            assert json.load(open(os.path.join(root, "cells", name)))["code"]
    with pytest.raises(ValueError, match="valid labels"):
        ex.run(tiny_sweep(algorithms=ALGOS), root, progress=False, labels=["CMA-ES"])


def test_default_functions_are_each_dimensions_own():
    """CEC2020 F7 is not defined at D = 5 (problems.registry): a sweep over D = 10 and 5 with the
    default functions runs every function at 10 and the defined ones at 5, in either
    order of the dimensions, and its results directory lists exactly those problems."""
    for dims in ((10, 5), (5, 10)):
        s = ex.Sweep(suite="cec2020", dims=dims, algorithms=["DMO"])
        at5 = [f for f, d in s.problems() if d == 5]
        at10 = [f for f, d in s.problems() if d == 10]
        assert at10 == list(range(1, 11)) and at5 == [1, 2, 3, 4, 5, 6, 8, 9, 10]
        assert s.spec()["problem_dims"] == [list(p) for p in s.problems()]
    plain = ex.Sweep(suite="cec2020", dims=(10,), algorithms=["DMO"])
    assert "problem_dims" not in plain.spec()  # plain sweeps keep their spec
