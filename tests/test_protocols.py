"""The CEC-budget protocol presets: every algorithm given 10000 D evaluations, its
schedules read on evaluations, its runs paired with the paper presets' runs."""

import dataclasses

import jax
import numpy as np
import pytest

from edmo_jax import algorithms
from edmo_jax.experiments import protocols
from edmo_jax.experiments.spec import run_keys

def _config(sweep, label, dim):
    """The config a cell of `sweep` gets (its algorithm, options and budget)."""
    a = next(a for a in sweep.algorithms if a.label == label)
    b = sweep.budget
    return algorithms.get(a.algorithm).config(pop_size=b.pop_size, max_iters=b.max_iters,
                                              max_evals=b.max_evals_at(dim), **dict(a.options))


CASES = {"cec-budget-cec2017-d30": ("paper-cec2017-d30", "cec2017", 30),
         "cec-budget-cec2020-d10": ("paper-cec2020-d10", "cec2020", 10)}


@pytest.mark.parametrize("name", list(CASES))
def test_cec_budget_preset_gives_every_paper_algorithm_10000_d_evaluations(name):
    paper_name, suite, dim = CASES[name]
    s, paper = protocols.get(name), protocols.get(paper_name)
    labels = [a.label for a in s.algorithms]
    assert labels == list(protocols.PAPER_ALGORITHMS) + ["EDMO-guided"]
    assert [a.algorithm for a in s.algorithms] == labels  # no options: the presets as named
    assert (s.suite, s.dims, s.runs, s.seed) == (suite, (dim,), 30, 0)
    assert s.reference_label == "EDMO"
    assert s.resolved_functions() == paper.resolved_functions()
    assert s.budget.pop_size == 50 and s.budget.max_evals_at(dim) == 10000 * dim
    for a in labels:  # the config each cell gets: the budget in evaluations
        cfg = _config(s, a, dim)
        assert cfg.max_evals == 10000 * dim and cfg.pop_size == 50, a
    assert len(s.cells()) == len(labels) * len(paper.resolved_functions())


@pytest.mark.parametrize("name", list(CASES))
def test_cec_budget_runs_pair_with_the_paper_presets(name):
    """The same master seed, so run r of a problem has the key of the paper preset's
    run r (the keys depend on the problem and the run only)."""
    paper = protocols.get(CASES[name][0])
    s = protocols.get(name)
    f = s.resolved_functions()[0]
    np.testing.assert_array_equal(run_keys(s.seed, s.suite, f, s.dims[0], s.runs),
                                  run_keys(paper.seed, paper.suite, f, paper.dims[0],
                                           paper.runs))


def test_cec_budget_edmo_is_the_printed_one_and_guided_the_repaired_one():
    s = protocols.get("cec-budget-cec2020-d10")
    printed, guided = _config(s, "EDMO", 10), _config(s, "EDMO-guided", 10)
    assert (printed.gradient_term, printed.tunnel_energy) == ("literal", "fitness")
    assert (guided.gradient_term, guided.tunnel_energy) == ("scaled", "potential")
    differ = {f.name for f in dataclasses.fields(printed)
              if getattr(printed, f.name) != getattr(guided, f.name)}
    assert differ == {"gradient_term", "tunnel_energy"}
    assert "EDMO-guided" in algorithms.available()


def _preset_part():
    import importlib.util
    import pathlib
    path = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "results" / "preset_part.py"
    spec = importlib.util.spec_from_file_location("preset_part", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_preset_part_is_the_presets_sweep_with_only_its_cells(tmp_path, capsys):
    """scripts/results/preset_part.py: the preset's own spec (so parts merge), only the
    cells named; a bad function is one line before anything is written."""
    import json
    part = _preset_part()
    out = tmp_path / "part"
    with pytest.raises(SystemExit) as exit_:
        part.main(["--preset", "run", "--functions", "99", "--out", str(out)])
    assert exit_.value.code == 2 and not out.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "valid functions" in err[0], err
    want = json.loads(json.dumps(protocols.get("run").spec()))  # float64, as edmo bench
    jax.config.update("jax_enable_x64", False)  # a fresh interpreter's default
    try:
        assert part.main(["--preset", "run", "--functions", "2", "--algorithms", "PSO",
                          "--out", str(out), "-q"]) == 0
    finally:
        jax.config.update("jax_enable_x64", True)  # conftest's, for the other tests
    manifest = json.load(open(out / "manifest.json"))
    assert manifest["spec"] == want and want["x64"]
    assert sorted(manifest["cells"]) == ["PSO__cec2020-F02-D10"]
