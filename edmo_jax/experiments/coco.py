"""COCO's data format: the `.info`, `.dat` and `.tdat` files of COCO's bbob logger,
written from the evaluation traces this tool records, so that `cocopp` (COCO's
post-processing: ECDF, ERT and table pages) reads our runs as it reads the archive's.

    from edmo_jax.experiments import coco
    run = coco.Run(function=1, dim=2, instance=1, fopt=p.optimum,
                   evals=trace_evals, best=trace_best)   # or coco.run_from_result(...)
    coco.write("exdata/EDMO", "EDMO", [run, ...])
    # then: python -m cocopp exdata/EDMO [exdata/DMO ...]

    # or COCO's experiment, one run per instance (what `edmo bench --coco` runs):
    coco.bench(sweep, coco.parse_instances("1-15"), "results/bbob", "exdata")

A run is a trace: cumulative evaluation counts and the best value found after
them. From a `Result` (`run_from_result`) it is the initialisation and each
iteration (`Result.evals`, `Result.curve`) merged with the evaluations that first
reached each of the problem's targets (`Result.target_evals`, `target_values`: bbob's
are COCO's target levels, problems/bbob/targets.py). The files are those of COCO's
observer (`logger_bbob.c`, data format "bbob-new2"), laid out as it lays them out:

    <folder>/bbobexp_f<F>.info                  one block per dimension: the header,
                                                a comment, the data file and every
                                                run's `instance:evaluations|f - fopt`
    <folder>/data_f<F>/bbobexp_f<F>_DIM<D>.dat  per run: a line at the first trace
                                                point, one each time the best f - fopt
                                                enters a new target (COCO's triggers:
                                                20 per decade down to 1e-8, and steps
                                                of 1e5 above that) and the last point
    <folder>/data_f<F>/bbobexp_f<F>_DIM<D>.tdat per run: a line where the count passes
                                                one of COCO's evaluation triggers
                                                (20 per decade, and D x {1, 2, 5} x
                                                10^k), and the last point

Each line is `evaluations 0 best-fopt best best` (no constraint evaluations; the
last column is COCO's "best measured fitness"; the coordinates COCO appends are not
recorded by a trace and not written): cocopp reads the first column as the runtime
and the third as the error. Values are written with 17 significant digits, so
cocopp reads the doubles we computed.

Runtimes. cocopp takes the runtime to a target from the first `.dat` line whose
error reaches it. Every level of COCO's log triggers from 1e8 down to 1e-8 is a
target of the problem, so the trace holds the evaluation at which the run first
entered each, with the number the accounting gave it, and that is the `.dat` line
COCO's observer would write there: the runtimes cocopp reads are exact, evaluation
by evaluation (tests/test_bbob_coco.py runs CMA-ES and L-SHADE on cocoex's problems
with its observer attached and compares). The other lines (above 1e8, COCO's linear
triggers, its line at the first improvement, the `.tdat` lines) fall on the points
of the trace: the end of the initialisation or of an iteration where no target was
entered there. Fed a trace of every evaluation, the files are COCO's own, line for
line.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import os
from typing import Dict, Iterable, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from edmo_jax.experiments import files
from problems.bbob.targets import PRECISION, log_level

LIN_PRECISION = 1e5  # COCO's lin_target_precision
EVALS_PER_DECADE = 20  # COCO's number_evaluation_triggers
BASE_EVALUATIONS = (1, 2, 5)  # COCO's base_evaluation_triggers, times D
HEADER = ("% f evaluations | g evaluations | best noise-free fitness - Fopt ({fopt:.12e}) "
          "+ sum g_i+ | measured fitness | best measured fitness or single-digit g-values\n")


class Run(NamedTuple):
    """One run on one bbob problem: after `evals[t]` evaluations (nondecreasing, the
    first >= 1) the best value found was `best[t]`."""

    function: int
    dim: int
    instance: int
    fopt: float
    evals: np.ndarray
    best: np.ndarray


def run_from_result(function: int, dim: int, instance: int, fopt: float, curve, evals,
                    initial_best: float, init_evals: int, target_evals=None,
                    target_values=None, targets=None) -> Run:
    """A `Run` from one run's `Result` arrays (`curve`, `evals` per iteration,
    `initial_best`) and the evaluations of its initialisation (the module's
    `init_evals`; for most algorithms the `init` phase of `Result.evals_by_phase`,
    for EDMO with OLOBL on the initial population more), which go in front, merged
    with the first hits of the
    problem's `targets` (`target_evals`, `target_values`; None: the iterations
    alone). Arrays read from disk are checked: a trace that is not a run's, or hits
    that are not the first reaching their targets in it, are a ValueError."""
    e = np.concatenate([[int(init_evals)], np.asarray(evals, np.int64)])
    b = np.concatenate([[float(initial_best)], np.asarray(curve, np.float64)])
    run = Run(int(function), int(dim), int(instance), float(fopt), e, b)
    if target_evals is None and target_values is None:
        return run
    e, b = merge_hits(run, target_evals, target_values, targets)
    return run._replace(evals=e, best=b)


def merge_hits(run: Run, target_evals, target_values, targets) -> Tuple[np.ndarray, np.ndarray]:
    """The trace of `run` with the first hits of `targets` (values of f) in it, in
    order of evaluation. The hits must be those of the trace: each target reached at
    most at the end of the iteration where the trace first reaches it, after the
    trace point before, at a value at most the target; targets never reached in the
    trace have no hit."""
    where = f"coco: run f{run.function} i{run.instance} D{run.dim}"
    targets = np.asarray(targets, np.float64)
    k = targets.shape
    hit_e, hit_v = np.asarray(target_evals), np.asarray(target_values)
    if (targets.ndim != 1 or hit_e.shape != k or hit_v.shape != k
            or hit_e.dtype.kind not in "iu" or hit_v.dtype.kind != "f"):
        raise ValueError(f"{where}: target_evals and target_values must be one integer and "
                         f"one float per target ({k[0] if targets.ndim == 1 else '?'}), got "
                         f"{hit_e.dtype}{hit_e.shape} and {hit_v.dtype}{hit_v.shape}")
    e, _ = _check(run)
    b = np.minimum.accumulate(np.asarray(run.best, np.float64))
    hit_e = hit_e.astype(np.int64)
    hit_v = hit_v.astype(np.float64)
    reached = hit_e > 0
    # the trace point that first reaches each target, len(e) where none does
    first = np.array([int(np.argmax(b <= t)) if np.any(b <= t) else len(e) for t in targets])
    ok = (hit_e >= 0) & ((first < len(e)) == reached)
    at = np.minimum(first, len(e) - 1)
    before = np.where(first > 0, e[np.maximum(first - 1, 0)], 0)
    ok &= ~reached | ((hit_e <= e[at]) & (hit_e > before) & np.isfinite(hit_v)
                      & (hit_v <= targets) & (hit_v >= b[at]))
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        raise ValueError(f"{where}: the hit of target {i} ({targets[i]!r}: evaluation "
                         f"{hit_e[i]}, value {hit_v[i]!r}) is not the first evaluation "
                         "reaching it in the run's trace (damaged or not this run's data)")
    ev = np.concatenate([e, hit_e[reached]])
    bv = np.concatenate([b, hit_v[reached]])
    order = np.lexsort((bv, ev))  # by evaluation; at one evaluation, the best last
    ev, bv = ev[order], np.minimum.accumulate(bv[order])
    keep = np.append(ev[1:] != ev[:-1], True)  # one point per evaluation count
    return ev[keep], bv[keep]


def _check(run: Run) -> Tuple[np.ndarray, np.ndarray]:
    e = np.asarray(run.evals, np.int64)
    b = np.asarray(run.best, np.float64)
    if e.ndim != 1 or e.shape != b.shape or e.size == 0:
        raise ValueError(f"coco: run f{run.function} i{run.instance} D{run.dim}: evals and "
                         f"best must be 1-D of one length >= 1, got {e.shape} and {b.shape}")
    if e[0] < 1 or np.any(np.diff(e) < 0):
        raise ValueError(f"coco: run f{run.function} i{run.instance} D{run.dim}: the "
                         "evaluation counts must start at >= 1 and never decrease")
    # the best so far, never below fopt (COCO logs max(f, fopt): f20's stated optimum
    # is not the exact one)
    return e, np.maximum(np.minimum.accumulate(b), run.fopt)


# ---------------------------------------------------------------------------------
# COCO's triggers (coco_observer.c)
# ---------------------------------------------------------------------------------
def _lin_target(error: float) -> float:
    """COCO's linear target: the error rounded up to a multiple of 1e5 (down to the
    multiple it is within 1e-12 of)."""
    up = math.ceil(error / LIN_PRECISION) * LIN_PRECISION
    nearest = math.floor(error / LIN_PRECISION + 0.5) * LIN_PRECISION
    if abs(nearest - up) < LIN_PRECISION or abs(error - nearest) >= 1e-12:
        return up
    return nearest


def target_lines(errors: np.ndarray) -> List[int]:
    """Indices of the trace points COCO's .dat logs: the first, each later point whose
    best error improves into a new target (log or linear trigger; the first point
    does not set the triggers, as in COCO), and the last."""
    lines, exponent, lin = [0], math.inf, math.inf
    for t in range(1, len(errors)):
        if not errors[t] < errors[t - 1]:
            continue  # COCO checks its triggers on improvements only
        e, v = log_level(errors[t]), _lin_target(errors[t])
        if e < exponent or v < lin:
            lines.append(t)
        exponent, lin = min(exponent, e), min(lin, v)
    if lines[-1] != len(errors) - 1:
        lines.append(len(errors) - 1)
    return lines


def evaluation_triggers(dim: int, up_to: int) -> np.ndarray:
    """COCO's evaluation triggers up to `up_to`: floor(10^(k/20)) and D x {1, 2, 5} x 10^k."""
    first, k = set(), 0
    while True:
        v = int(math.floor(math.pow(10, k / EVALS_PER_DECADE)))
        if v > up_to:
            break
        first.add(v)
        k += 1
    second, k = set(), 0
    while dim * 10**k <= up_to:
        second.update(dim * b * 10**k for b in BASE_EVALUATIONS if dim * b * 10**k <= up_to)
        k += 1
    return np.array(sorted(first | second), np.int64)


def evaluation_lines(evals: np.ndarray, dim: int) -> List[int]:
    """Indices of the trace points COCO's .tdat logs: each point at which the count
    has passed a trigger not yet logged, and the last point."""
    triggers = evaluation_triggers(dim, int(evals[-1]))
    lines, done = [], 0  # triggers[:done] are logged
    for t, e in enumerate(evals):
        passed = int(np.searchsorted(triggers, e, side="right"))
        if passed > done:
            lines.append(t)
            done = passed
    if not lines or lines[-1] != len(evals) - 1:
        lines.append(len(evals) - 1)
    return lines


# ---------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------
def _line(evals: int, best: float, fopt: float) -> str:
    return f"{int(evals)} 0 {best - fopt:+.16e} {best:+.16e} {best:+.16e}\n"


def _block(run: Run, evals: np.ndarray, best: np.ndarray, lines: Sequence[int]) -> str:
    return HEADER.format(fopt=run.fopt) + "".join(
        _line(evals[t], best[t], run.fopt) for t in lines)


def write(folder: str, alg_id: str, runs: Iterable[Run], comment: str = "",
          suite: str = "bbob", version: str = "") -> List[str]:
    """Write the runs of one algorithm into `folder` in COCO's format (see the module
    docstring) and return the paths written. Runs are grouped by function and
    dimension, in the order given; existing files of the same names are replaced
    (`files.write`: inside `folder`, never through a link, whole files)."""
    if not alg_id or "'" in alg_id or "\n" in alg_id:
        raise ValueError(f"coco: the algorithm id must be a non-empty line without "
                         f"quotes, got {alg_id!r}")
    groups: Dict[int, Dict[int, List[Run]]] = {}
    for run in runs:
        groups.setdefault(int(run.function), {}).setdefault(int(run.dim), []).append(run)
    if not groups:
        raise ValueError("coco: no runs to write")
    written = []
    for function, by_dim in groups.items():
        data_dir = os.path.join(folder, f"data_f{function}")
        blocks = []
        for dim, dim_runs in by_dim.items():
            name = f"bbobexp_f{function}_DIM{dim}"
            dat, tdat, entries = [], [], []
            for run in dim_runs:
                evals, best = _check(run)
                errors = best - run.fopt
                dat.append(_block(run, evals, best, target_lines(errors)))
                tdat.append(_block(run, evals, best, evaluation_lines(evals, dim)))
                entries.append(f"{run.instance}:{int(evals[-1])}|{errors[-1]:.1e}")
            for ext, blocks_of in ((".dat", dat), (".tdat", tdat)):
                path = os.path.join(data_dir, name + ext)
                written.append(files.write(path, "".join(blocks_of), folder))
            header = (f"suite = '{suite}', funcId = {function}, DIM = {dim}, Precision = "
                      f"{PRECISION:.3e}, algId = '{alg_id}', coco_version = '{version}', "
                      "logger = 'bbob', data_format = 'bbob-new2'")
            blocks.append(f"{header}\n% {comment}\ndata_f{function}/{name}.dat, "
                          + ", ".join(entries))
        path = os.path.join(folder, f"bbobexp_f{function}.info")
        written.append(files.write(path, "\n".join(blocks), folder))
    return written


def read_info(path: str) -> List[Tuple[dict, List[Tuple[int, int, float]]]]:
    """The blocks of an .info file: (header fields, [(instance, evaluations, final
    error)]), as written by `write` or COCO's observer."""
    with open(path) as fh:
        lines = [ln.rstrip("\n") for ln in fh if ln.strip()]
    out = []
    for i in range(0, len(lines), 3):
        fields = dict(item.split(" = ", 1) for item in lines[i].split(", "))
        runs = []
        for item in lines[i + 2].split(", ")[1:]:
            inst, rest = item.split(":", 1)
            ev, err = rest.split("|", 1)
            runs.append((int(inst), int(ev), float(err)))
        out.append((fields, runs))
    return out


def parse_instances(text: str, valid_max: Optional[int] = None) -> Tuple[int, ...]:
    """COCO's instance ranges, `1-15` or `1-5,101-110` (commas or spaces), as a tuple
    in the order given; a one-line ValueError for anything else."""
    out: List[int] = []
    for part in text.replace(",", " ").split():
        lo, sep, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise ValueError(f"bad instances {text!r}: expected ranges like 1-15 or "
                             "1-5,101-110") from None
        if a < 1 or b < a or (valid_max is not None and b > valid_max):
            raise ValueError(f"bad instances {text!r}: each range a-b needs 1 <= a <= b"
                             + (f" <= {valid_max}" if valid_max is not None else ""))
        out.extend(range(a, b + 1))
    if not out:
        raise ValueError(f"bad instances {text!r}: expected ranges like 1-15 or 1-5,101-110")
    return tuple(out)


# ---------------------------------------------------------------------------------
# COCO's experiment: one run per instance
# ---------------------------------------------------------------------------------
def check_bench(suite: Optional[str], instances: Optional[str], coco_dir: Optional[str],
                evals_per_dim: Optional[int], other_budget: bool, runs: Optional[int],
                preset: Optional[str] = None) -> Tuple[int, ...]:
    """The instances of `edmo bench --suite bbob --instances ... --coco DIR`, checked on
    the host (one-line ValueErrors): COCO's budget is evaluations per dimension, and
    COCO's runs are its instances."""
    from problems.bbob import MAX_INSTANCE
    if suite != "bbob" or preset:
        raise ValueError("--instances and --coco run COCO's experiment on --suite bbob "
                         "(no --preset)")
    if not instances or not coco_dir:
        raise ValueError("COCO's experiment needs --instances (e.g. 1-15) and --coco DIR")
    if other_budget or evals_per_dim is None:
        raise ValueError("COCO states budgets per dimension: give --evals-per-dim N "
                         "(not --iters or --evals)")
    if evals_per_dim < 1:
        raise ValueError(f"--evals-per-dim must be >= 1, got {evals_per_dim}")
    if runs is not None:
        raise ValueError("COCO's experiment makes one run per instance: give --instances, "
                         "not --runs (an instance listed twice runs twice)")
    return parse_instances(instances, MAX_INSTANCE)


def instance_sweeps(sweep, instances: Sequence[int]) -> List[Tuple[int, object]]:
    """`(instance, Sweep)` per distinct instance: the sweep on that instance, one run
    per time it is listed, with the seed `seed * (MAX_INSTANCE + 1) + instance` so
    that no two instances (or master seeds) share the runs' keys."""
    from problems.bbob import MAX_INSTANCE
    counts = collections.Counter(int(i) for i in instances)
    return [(i, dataclasses.replace(
        sweep, runs=n, seed=sweep.seed * (MAX_INSTANCE + 1) + i,
        problem_options=dict(sweep.problem_options, instance=i)))
        for i, n in counts.items()]


def instance_dir(out: str, instance: int) -> str:
    return os.path.join(out, f"instance-{instance}")


def runs_from_results(res, label: str) -> List[Run]:
    """The runs of algorithm `label` in a bbob results directory (`results.load`)."""
    from edmo_jax import algorithms
    from edmo_jax.experiments.programs import TARGET_ARRAYS
    algo = algorithms.get({a["label"]: a["algorithm"] for a in res.spec["algorithms"]}[label])
    instance = int(dict(res.problem_options)["instance"])
    out = []
    for function, dim in res.problems:
        arrays, meta = res.cell(label, function, dim)
        # the evaluations before the first iteration: init's, which may count in other
        # phases too (EDMO's OLOBL on the initial population counts as "olobl")
        init_evals = algo.mod.init_evals(algo.config(**meta["config"]), dim)
        problem = res.problem(function, dim)
        targets = None if problem.targets is None else np.asarray(problem.targets)
        hits = [arrays.get(name) for name in TARGET_ARRAYS]
        runs = np.shape(arrays["curve"])[0]
        if targets is not None and any(h is None for h in hits):
            raise ValueError(f"{res.root}: cell {label} f{function} D{dim} has no first hits "
                             f"of its problem's targets ({', '.join(TARGET_ARRAYS)}), so its "
                             "runtimes would be the iterations' and not exact; run the "
                             "sweep again into a new directory")
        if targets is not None and any(np.shape(h)[:1] != (runs,) for h in hits):
            raise ValueError(f"{res.root}: cell {label} f{function} D{dim}: "
                             f"{', '.join(TARGET_ARRAYS)} must have one row per run ({runs}), "
                             f"got shapes {[np.shape(h) for h in hits]}")
        for r in range(runs):
            out.append(run_from_result(
                function, dim, instance, problem.optimum, arrays["curve"][r],
                arrays["evals"][r], arrays["initial_best"][r],
                min(init_evals, int(arrays["n_evals"][r])),
                *([None, None] if targets is None else [h[r] for h in hits]), targets=targets))
    return out


def write_results(roots: Sequence[str], coco_dir: str, comment: str = "") -> List[str]:
    """COCO's data of bbob results directories (one per instance): a folder
    `coco_dir/<label>` per algorithm; returns those folders."""
    from edmo_jax.experiments import results
    loaded = [results.load(root) for root in roots]
    folders = []
    for label in loaded[0].labels:
        runs = [run for res in loaded for run in runs_from_results(res, label)]
        runs.sort(key=lambda r: (r.function, r.dim))  # stable: instances in the given order
        folder = os.path.join(coco_dir, label)
        write(folder, label, runs, comment=comment)
        folders.append(folder)
    return folders


def bench(sweep, instances: Sequence[int], out: str, coco_dir: str, **run_options) -> List[str]:
    """COCO's experiment: `sweep` (bbob, an evaluation budget) once per instance into
    `out/instance-<i>/` (each a results directory that resumes; the programs are
    compiled once per algorithm and dimension for all instances), then COCO's data
    of every algorithm in `coco_dir/<label>` (returned). `run_options` go to
    `edmo_jax.experiments.execute.run`."""
    from edmo_jax.experiments import distributed, execute
    roots = []
    for instance, one in instance_sweeps(sweep, instances):
        roots.append(instance_dir(out, instance))
        execute.run(one, roots[-1], **run_options)
    if not distributed.is_main():
        return []
    return write_results(roots, coco_dir, comment=sweep.budget.describe())
