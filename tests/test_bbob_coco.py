"""COCO's data format (edmo_jax/experiments/coco.py) against COCO's own tools.

- Fed the trace of every evaluation of a random search, the writer writes the lines
  `cocoex`'s observer writes for the same evaluations (.dat, .tdat, .info).
- A tiny bbob experiment (2 functions, D = 2, 2 instances, 300 evaluations) goes
  through the writer and `python -m cocopp` in a subprocess: the ECDF figure exists,
  and cocopp reads every run's evaluations, final error and runtime to each target
  as written.
"""

import json
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

import fast_compile
import problems
from edmo_jax import algorithms
from edmo_jax.experiments import coco

cocoex = pytest.importorskip("cocoex")
pytest.importorskip("cocopp")

TARGETS = (1e2, 10.0, 1.0, 1e-1, 1e-2, 1e-3, 1e-5, 1e-8)


def _blocks(path):
    """Per run of a .dat/.tdat file: the (evaluations, f - fopt) of its lines."""
    out = []
    with open(path) as fh:
        for line in fh:
            if line.startswith("%"):
                out.append([])
            elif line.strip():
                cols = line.split()
                out[-1].append((int(cols[0]), float(cols[2])))
    return out


def _random_search(tmp_path, monkeypatch, functions, dims, instances, n):
    """cocoex's observer on a seeded random search; the values of every evaluation."""
    monkeypatch.chdir(tmp_path)
    suite = cocoex.Suite("bbob", f"instances: {instances}",
                         f"dimensions: {dims} function_indices: {functions}")
    observer = cocoex.Observer("bbob", "result_folder: observer algorithm_name: RS")
    rng = np.random.default_rng(0)
    runs = []
    for p in suite:
        p.observe_with(observer)
        f, d, i = p.id_function, p.dimension, p.id_instance
        y = np.array([p(rng.uniform(-5.0, 5.0, d)) for _ in range(n)])
        fopt = problems.make("bbob", f, dim=d, instance=i).optimum
        runs.append(coco.Run(f, d, i, fopt, np.arange(1, n + 1), y))
        p.free()  # the observer finishes the run's files
    suite.free()
    return runs, tmp_path / "exdata" / "observer"


def test_writer_writes_what_cocoex_observer_writes(tmp_path, monkeypatch):
    # f2 at D = 2 reaches 1e7: COCO's linear targets (steps of 1e5) trigger there too
    runs, theirs = _random_search(tmp_path, monkeypatch, "1,2,3", "2,5", "1-2", 400)
    ours = tmp_path / "ours"
    coco.write(str(ours), "RS", runs)
    for f in (1, 2, 3):
        for d in (2, 5):
            for ext in (".dat", ".tdat"):
                name = f"data_f{f}/bbobexp_f{f}_DIM{d}{ext}"
                want, got = _blocks(theirs / name), _blocks(ours / name)
                assert len(want) == len(got) == 2
                for w, g in zip(want, got):
                    assert [e for e, _ in g] == [e for e, _ in w], (name, g, w)
                    # COCO prints 10 significant digits, the writer 17
                    np.testing.assert_allclose([v for _, v in g], [v for _, v in w],
                                               rtol=1e-9, err_msg=name)
        got = coco.read_info(str(ours / f"bbobexp_f{f}.info"))
        want = coco.read_info(str(theirs / f"bbobexp_f{f}.info"))
        assert [runs for _, runs in got] == [runs for _, runs in want]
        for (g, _), (w, _) in zip(got, want):
            for key in ("suite", "funcId", "DIM", "Precision", "algId", "logger", "data_format"):
                assert g[key] == w[key], key


def _runtimes(run):
    """The runtime to each of TARGETS: the first trace count whose best reaches it."""
    err = np.minimum.accumulate(np.asarray(run.best)) - run.fopt
    return [int(run.evals[np.argmax(err <= t)]) if np.any(err <= t) else None for t in TARGETS]


_READ_BACK = textwrap.dedent("""
    import json, sys, warnings
    warnings.simplefilter("ignore")
    import numpy as np
    import cocopp
    out = []
    for ds in cocopp.load(sys.argv[1]):
        evals = np.asarray(ds.detEvals(json.loads(sys.argv[2])), float)
        out.append({"f": int(ds.funcId), "d": int(ds.dim),
                    "instances": [int(i) for i in ds.instancenumbers],
                    "maxevals": [int(e) for e in ds.maxevals],
                    "final": [float(v) for v in ds.finalfunvals],
                    "runtimes": [[None if np.isnan(v) else int(v) for v in row]
                                 for row in evals.T]})
    print("RESULT " + json.dumps(out))
""")


def cocopp_reads(folder, runs, tmp_path):
    """Run `python -m cocopp` on `folder` and read it back with cocopp's own reader
    (each in a subprocess with a non-interactive backend): the ECDF figure exists and
    every run's count, final error and runtimes are those of `runs`."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = tmp_path / "ppdata"
    done = subprocess.run([sys.executable, "-m", "cocopp", "-o", str(out), str(folder)],
                          capture_output=True, text=True, env=env, timeout=300,
                          cwd=str(tmp_path))
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    ecdf = [os.path.join(r, n) for r, _, names in os.walk(out) for n in names
            if n == "pprldmany.svg"]
    assert ecdf and os.path.getsize(ecdf[0]) > 1000, sorted(os.listdir(out))
    read = subprocess.run([sys.executable, "-c", _READ_BACK, str(folder), json.dumps(TARGETS)],
                          capture_output=True, text=True, env=env, timeout=300,
                          cwd=str(tmp_path))
    assert read.returncode == 0, read.stderr[-3000:]
    sets = json.loads(read.stdout.split("RESULT ", 1)[1])
    by_problem = {}
    for r in runs:
        by_problem.setdefault((r.function, r.dim), []).append(r)
    assert sorted((s["f"], s["d"]) for s in sets) == sorted(by_problem)
    for s in sets:
        mine = by_problem[s["f"], s["d"]]
        assert s["instances"] == [r.instance for r in mine]
        assert s["maxevals"] == [int(r.evals[-1]) for r in mine]
        np.testing.assert_allclose(s["final"], [np.min(r.best) - r.fopt for r in mine],
                                   rtol=1e-15, atol=0)
        assert s["runtimes"] == [_runtimes(r) for r in mine], s
    return sets


def test_tiny_experiment_reads_in_cocopp(tmp_path):
    algo = algorithms.get("PSO")
    assert algo.phases[0] == "init"
    config = algo.config(pop_size=8, max_evals=300)
    run = fast_compile.jit(algo.run)  # the counts do not depend on the last bits
    runs = []
    for f in (1, 3):
        for instance in (1, 2):
            p = problems.make("bbob", f, dim=2, instance=instance)
            # one program per function: the name and optimum are per instance
            r = run(jax.random.key(instance), p.replace(name="bbob", optimum=None), config)
            runs.append(coco.run_from_result(f, 2, instance, p.optimum, r.curve, r.evals,
                                             r.initial_best, r.evals_by_phase[0]))
            assert int(r.n_evals) == 300
    folder = tmp_path / "exdata" / "PSO"
    coco.write(str(folder), "PSO", runs, comment="tiny test")
    sets = cocopp_reads(folder, runs, tmp_path)
    assert any(rt[0] is not None for s in sets for rt in s["runtimes"])  # targets reached


def test_run_checks_and_instance_ranges(tmp_path):
    bad = coco.Run(1, 2, 1, 0.0, np.array([3, 2]), np.array([1.0, 0.5]))
    with pytest.raises(ValueError, match="never decrease"):
        coco.write(str(tmp_path), "A", [bad])
    with pytest.raises(ValueError, match="algorithm id"):
        coco.write(str(tmp_path), "it's", [bad._replace(evals=np.array([1, 2]))])
    with pytest.raises(ValueError, match="no runs"):
        coco.write(str(tmp_path), "A", [])
    assert coco.parse_instances("1-3,7") == (1, 2, 3, 7)
    assert coco.parse_instances("1-5 101-102") == (1, 2, 3, 4, 5, 101, 102)
    for text in ("", "3-1", "0-2", "a", "1-2-3", "1.5"):
        with pytest.raises(ValueError, match="bad instances"):
            coco.parse_instances(text)
    with pytest.raises(ValueError, match="<= 10"):
        coco.parse_instances("9-11", valid_max=10)
    # .dat lines: the first point, improvements into a new 1/20 decade (40 and 39.9 share
    # one, 3.0 and 2.9 another), the last point
    errors = np.array([50.0, 40.0, 39.9, 3.0, 3.0, 2.9, 1e-9])
    assert coco.target_lines(errors) == [0, 1, 3, 6]
    assert list(coco.evaluation_triggers(2, 12)) == [1, 2, 3, 4, 5, 6, 7, 8, 10, 11, 12]
