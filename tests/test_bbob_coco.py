"""COCO's data format (edmo_jax/experiments/coco.py) against COCO's own tools.

- Fed the trace of every evaluation of a random search, the writer writes the lines
  `cocoex`'s observer writes for the same evaluations (.dat, .tdat, .info).
- CMA-ES and L-SHADE run on cocoex's own problems (a host objective, cocoex's
  observer attached): the evaluations their accounting records as the first to
  reach each of COCO's target levels are those of the trace of every evaluation the
  observer saw, and the .dat written from their `Result` gives every level the
  runtime that the observer's .dat gives.
- bbob's targets as values of f: f <= target exactly when COCO's trigger puts
  f - fopt at that level or below; damaged hits are refused.
- A tiny bbob experiment (2 functions, D = 2, 2 instances, 150 x D evaluations) goes
  through `edmo bench --coco` and `python -m cocopp` in a subprocess: the ECDF figure
  exists, and cocopp reads every run's evaluations, final error and runtime to each
  target as the sweeps stored them (the runtimes: the recorded first hits).
"""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import fast_compile
import jax
import problems
from edmo_jax import algorithms, cli
from edmo_jax.experiments import coco, results
from problems.bbob import targets as bbob_targets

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


def _first_lines(path):
    """Per run of a .dat file: for every COCO level (TOP down to BOTTOM), the count of
    the first line whose error is at or below the level's bound (None: no line)."""
    bounds = np.array(bbob_targets.error_bounds())
    out = []
    for block in _blocks(path):
        e = np.array([c for c, _ in block])
        err = np.minimum.accumulate(np.array([v for _, v in block]))
        out.append([int(e[np.argmax(err <= b)]) if np.any(err <= b) else None for b in bounds])
    return out


class _Observed:
    """cocoex's problem of the moment (its observer attached) as a host objective:
    every row it is sent is evaluated by cocoex in order and its value kept (the trace
    of every evaluation). One objective for all problems, so that a run compiles once
    per dimension."""

    def __init__(self):
        self.cproblem, self.values = None, []

    def __call__(self, x):
        y = np.array([self.cproblem(row) for row in np.asarray(x, np.float64)])
        self.values.extend(y.tolist())
        return y


@pytest.mark.parametrize("name", ["CMA-ES", "L-SHADE"])
def test_recorded_hits_are_the_runtimes_of_cocoex_observer(tmp_path, monkeypatch, name):
    """The host sees exactly the rows that count, in the accounting's order (one
    evaluation site per generation, and L-SHADE's shrinking population masks rows)."""
    monkeypatch.chdir(tmp_path)
    suite = cocoex.Suite("bbob", "instances: 1-2", "dimensions: 2,5 function_indices: 1,7,20")
    observer = cocoex.Observer("bbob", f"result_folder: observer algorithm_name: {name}")
    algo, host, runs, reached = algorithms.get(name), _Observed(), [], 0
    run = fast_compile.jit(algo.run)
    for cp in suite:
        cp.observe_with(observer)
        f, d, i = cp.id_function, cp.dimension, cp.id_instance
        ours = problems.make("bbob", f, dim=d, instance=i)
        host.cproblem, host.values = cp, []
        problem = problems.from_callback(host, -5 * np.ones(d), 5 * np.ones(d)).replace(
            targets=ours.targets)
        res = run(jax.random.key(f + 100 * i), problem,
                  algo.config(pop_size=10, max_evals=300 * d))
        cp.free()  # the observer finishes the run's files
        # the trace of every evaluation, as the host saw them: the first reaching each target
        values = np.minimum.accumulate(np.array(host.values))
        assert len(values) == int(res.n_evals) == 300 * d
        want = [int(np.argmax(values <= t)) + 1 if np.any(values <= t) else 0
                for t in np.asarray(ours.targets)]
        assert np.asarray(res.target_evals).tolist() == want
        hit = np.asarray(res.target_evals) > 0
        np.testing.assert_array_equal(np.asarray(res.target_values)[hit],
                                      values[np.asarray(res.target_evals)[hit] - 1])
        reached += int(hit.sum())
        init = algo.phases.index("init")
        runs.append(coco.run_from_result(
            f, d, i, ours.optimum, res.curve, res.evals, res.initial_best,
            res.evals_by_phase[init], res.target_evals, res.target_values, ours.targets))
    suite.free()
    assert reached > 12 * 40  # a few decades of targets reached on each problem
    coco.write(str(tmp_path / "ours"), name, runs)
    for f in (1, 7, 20):
        for d in (2, 5):
            name_ = f"data_f{f}/bbobexp_f{f}_DIM{d}.dat"
            theirs = _first_lines(tmp_path / "exdata" / "observer" / name_)
            assert _first_lines(tmp_path / "ours" / name_) == theirs, name_


def test_bbob_targets_are_coco_levels():
    bounds = bbob_targets.error_bounds()
    levels = range(bbob_targets.TOP, bbob_targets.BOTTOM - 1, -1)
    for k, b in zip(levels, bounds):  # the largest error of each level
        assert bbob_targets.log_level(b) <= k < bbob_targets.log_level(np.nextafter(b, np.inf))
    for fopt in (79.48, -1000.0, 0.0, 394.48):
        t = bbob_targets.values(fopt)
        assert np.all(np.diff(t) < 0) and t[-1] - fopt <= 1e-8 * (1 + 1e-12)
        for k, v in zip(levels, t):
            for f in (np.nextafter(v, -np.inf), v, np.nextafter(v, np.inf)):
                assert (f <= v) == (bbob_targets.log_level(f - fopt) <= k), (fopt, k, f)
    p = problems.make("bbob", 3, dim=5, instance=2)
    np.testing.assert_array_equal(np.asarray(p.targets), bbob_targets.values(p.optimum))


def test_damaged_hits_are_refused():
    """A hit that is not the first evaluation reaching its target in the run's trace
    (wrong count, wrong value, a target the trace never reaches) is a ValueError."""
    targets = np.array([10.0, 5.0, 1.0])
    good = dict(curve=np.array([8.0, 4.0, 4.0]), evals=np.array([20, 30, 40]),
                initial_best=12.0, init_evals=10)
    hits = (np.array([13, 25, 0]), np.array([9.0, 4.5, np.inf]))
    run = coco.run_from_result(1, 2, 1, 0.0, **good, target_evals=hits[0],
                               target_values=hits[1], targets=targets)
    assert run.evals.tolist() == [10, 13, 20, 25, 30, 40]
    assert run.best.tolist() == [12.0, 9.0, 8.0, 4.5, 4.0, 4.0]
    for evals, vals in [([21, 25, 0], [9.0, 4.5, np.inf]),   # after the iteration reaching it
                        ([13, 20, 0], [9.0, 4.5, np.inf]),   # before the iteration reaching it
                        ([13, 25, 0], [11.0, 4.5, np.inf]),  # above its target
                        ([13, 25, 35], [9.0, 4.5, 0.5]),    # a target the trace never reaches
                        ([13, 0, 0], [9.0, np.inf, np.inf]),  # a reached target without a hit
                        ([13, 25], [9.0, 4.5])]:              # not one per target
        with pytest.raises(ValueError, match="coco: run f1 i1 D2"):
            coco.run_from_result(1, 2, 1, 0.0, **good, target_evals=np.array(evals),
                                 target_values=np.array(vals), targets=targets)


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


TINY = ["bench", "--suite", "bbob", "--dims", "2", "--functions", "1", "3",
        "--instances", "1-2", "--evals-per-dim", "150", "--algorithms", "PSO", "--pop", "8",
        "-q", "--no-compile-cache"]


def test_tiny_experiment_through_the_cli_reads_in_cocopp(tmp_path, capsys):
    out, exdata = str(tmp_path / "results"), str(tmp_path / "exdata")
    assert cli.main(TINY + ["--out", out, "--coco", exdata]) == 0
    assert "python -m cocopp" in capsys.readouterr().out
    # what the sweeps stored, read here on its own: the initialisation, each iteration
    # and the first hit of each target level
    runs, finer = [], 0
    for instance in (1, 2):
        res = results.load(os.path.join(out, f"instance-{instance}"))
        assert res.runs == 1 and dict(res.problem_options) == {"instance": instance}
        for f in (1, 3):
            arrays, _ = res.cell("PSO", f, 2)
            p = problems.make("bbob", f, dim=2, instance=instance)
            evals = np.concatenate([arrays["evals_by_phase"][0, :1], arrays["evals"][0]])
            best = np.concatenate([arrays["initial_best"][:1], arrays["curve"][0]])
            assert evals[0] == 8 and evals[-1] == 300  # N = 8; 150 x D evaluations
            hits = arrays["target_evals"][0]
            run = coco.Run(f, 2, instance, p.optimum, *coco.merge_hits(
                coco.Run(f, 2, instance, p.optimum, evals, best), hits,
                arrays["target_values"][0], p.targets))
            # each of TARGETS is a level: its runtime is the recorded first hit
            level = [bbob_targets.TOP - round(20 * np.log10(t)) for t in TARGETS]
            assert _runtimes(run) == [int(hits[i]) or None for i in level]
            finer += sum(int(hits[i]) not in evals for i in level if hits[i])
            runs.append(run)
    runs.sort(key=lambda r: r.function)
    sets = cocopp_reads(os.path.join(exdata, "PSO"), runs, tmp_path)
    assert any(rt[1] is not None for s in sets for rt in s["runtimes"])  # targets reached
    assert finer > 0  # runtimes within an iteration
    # a second run resumes every instance's sweep and writes the same files
    before = {p: open(p).read() for p in _files(exdata)}
    assert cli.main(TINY + ["--out", out, "--coco", exdata]) == 0
    assert {p: open(p).read() for p in _files(exdata)} == before


def _files(root):
    return sorted(os.path.join(r, n) for r, _, names in os.walk(root) for n in names)


@pytest.mark.parametrize("change, message", [
    ({"--instances": "0-3"}, "bad instances '0-3'"),
    ({"--instances": "1-x"}, "bad instances"),
    ({"--instances": None}, "needs --instances"),
    ({"--coco": None}, "needs --instances (e.g. 1-15) and --coco DIR"),
    ({"--evals-per-dim": None}, "give --evals-per-dim N"),
    ({"--evals-per-dim": "0"}, "--evals-per-dim must be >= 1"),
    ({"--evals-per-dim": None, "--iters": "5"}, "not --iters or --evals"),
    ({"--runs": "3"}, "one run per instance"),
    ({"--suite": "cec2017", "--dims": "10"}, "on --suite bbob"),
], ids=lambda v: str(v)[:30])
def test_cli_refuses_bad_coco_options(tmp_path, capsys, change, message):
    argv, options = [], {"--suite": "bbob", "--dims": "2", "--instances": "1-2",
               "--evals-per-dim": "150", "--algorithms": "PSO",
               "--coco": str(tmp_path / "exdata"), **change}
    for key, value in options.items():
        if value is not None:
            argv += [key, value]
    assert cli.main(["bench", *argv, "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("edmo: error:") and message in err and err.count("\n") == 1, err
    assert not os.path.exists(tmp_path / "r")  # refused before anything ran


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


def test_an_initialisation_counted_in_several_phases_starts_the_trace(tmp_path):
    """EDMO as printed evaluates its initial population and then OLOBL's opposite
    points in `init` (counted as "init" and "olobl"): the trace starts at init's
    whole count (`init_evals`), so every first hit made there lies within it."""
    from edmo_jax import edmo
    from edmo_jax.experiments import execute, sweep as ex
    one = ex.Sweep(suite="bbob", dims=(2,), functions=(1,), algorithms=("EDMO",), runs=1,
                   budget=ex.Budget(pop_size=10, evals_per_dim=150), seed=0,
                   problem_options=(("instance", 1),))
    root = str(tmp_path / "edmo")
    execute.run(one, root, progress=False)
    res = results.load(root)
    (run,) = coco.runs_from_results(res, "EDMO")
    cfg = edmo.Config(pop_size=10, max_evals=300)
    arrays, _ = res.cell("EDMO", 1, 2)
    n_init = edmo.init_evals(cfg, 2)
    assert n_init > arrays["evals_by_phase"][0, 0]  # init's count is not the init phase's
    at = run.evals.tolist().index(n_init)  # the end of the initialisation, with its best
    assert run.best[at] == arrays["initial_best"][0]
    hits = arrays["target_evals"][0]
    assert np.any((hits > arrays["evals_by_phase"][0, 0]) & (hits <= n_init))  # in OLOBL's
