"""Mutation check: do the tests fail when the algorithm is wrong? On demand, not in CI.

Each mutant below is one realistic one-line bug: a file, the exact original text, its
replacement, and the few tests that should catch it. The script copies the tree to a
temporary directory once, then for every mutant writes the mutated file there, runs
the mutant's tests on that copy (PYTHONPATH points at it; the working tree is never
edited), restores the file and records "killed" (a selected test failed), "survived"
(all passed) or "timeout" (counted as killed). Mutants marked `equivalent` cannot
change any result; they are run but left out of the kill rate.

    nice -n 10 python scripts/mutation_check.py                 # all mutants
    python scripts/mutation_check.py --list                     # names and tests
    python scripts/mutation_check.py --check                    # every original text found once?
    nice -n 10 python scripts/mutation_check.py -k lshade       # names containing "lshade"
    nice -n 10 python scripts/mutation_check.py --json out.json # also write the results

Before the mutants it runs every distinct test selection once on the unmutated copy
(--no-baseline skips it): a selection that fails there would "kill" every mutant.
docs/testing.md records the last full run: command, kill rate and survivors.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Optional, Tuple

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@dataclasses.dataclass(frozen=True)
class Mutant:
    name: str
    file: str
    original: str
    replacement: str
    tests: Tuple[str, ...]  # pytest arguments: files or node ids, then one "-k" for all
    equivalent: Optional[str] = None  # why no result can change, if so


def M(name, file, original, replacement, *tests, equivalent=None):
    return Mutant(name, file, original, replacement, tuple(tests), equivalent)


SV = "tests/test_strategy_values.py"
ACC = "tests/test_accounting.py"
MECH = "tests/test_mechanisms.py"
REG = "tests/test_regression.py"
STATS = "tests/test_stats.py"

MUTANTS = [
    # -- the bugs a reviewer found surviving (issue 18, "Why") ---------------------------
    M("fd-gradient-reversed", "edmo_jax/strategies/bdfss.py",
      "g = (f_plus - f_minus) / (2.0 * delta) * scale",
      "g = (f_minus - f_plus) / (2.0 * delta) * scale",
      MECH, SV, "-k", "light_gradient or fd_gradient"),
    M("dqtos-ignores-trigger", "edmo_jax/edmo.py",
      "active=trigger)", "active=None)",
      ACC, "-k", "dqtos"),
    M("dqtos-energy-min", "edmo_jax/strategies/dqtos.py",
      "energy = jnp.mean(v)", "energy = jnp.min(v)",
      SV, "-k", "probability or tunnelled"),
    M("progress-off-by-one", "edmo_jax/core/accounting.py",
      "return tracker.iteration / config.max_iters",
      "return (tracker.iteration + 1) / config.max_iters",
      ACC, "-k", "progress"),
    M("babysitter-restarts-alpha", "edmo_jax/edmo.py",
      "stalled = counters.at[jnp.argmin(f)].set(-1)", "stalled = counters",
      f"{MECH}::test_babysitter_exchange_never_restarts_the_alpha"),
    M("lens-x-times-k", "edmo_jax/strategies/olobl.py",
      "return mid + mid / k - x / k", "return mid + mid / k - x * k",
      SV, "-k", "lens or olobl"),
    M("reflect-becomes-wrap", "edmo_jax/core/bounds.py",
      "y = jnp.mod(x - lower, 2.0 * width)", "y = jnp.mod(x - lower, width)",
      SV, "-k", "reflect"),
    M("random-repair-whole-row", "edmo_jax/core/bounds.py",
      "outside = (x < lower) | (x > upper)",
      "outside = jnp.any((x < lower) | (x > upper), axis=-1, keepdims=True)",
      SV, "-k", "random"),
    M("lshade-archive-never-shrinks", "edmo_jax/baselines/lshade.py",
      "cap = jnp.floor(config.archive_rate * nxt + 0.5).astype(jnp.int32)",
      "cap = jnp.asarray(archive_capacity(config), jnp.int32)",
      ACC, "-k", "lshade"),
    M("lshade-last-generation-not-reduced", "edmo_jax/baselines/lshade.py",
      "g = jnp.minimum(tracker.iteration, sizes.shape[0] - 2)",
      "g = jnp.minimum(tracker.iteration, sizes.shape[0] - 3)",
      ACC, "-k", "lshade"),
    M("lshade-population-not-truncated", "edmo_jax/baselines/lshade.py",
      "x_new, f_new = sort_population(x_new, f_new, jnp.arange(n) < nxt)",
      "x_new, f_new = sort_population(x_new, f_new, jnp.arange(n) < size)",
      ACC, "-k", "lshade"),
    M("wilcoxon-zero-method-pratt", "edmo_jax/experiments/stats.py",
      'zero_method="wilcox"', 'zero_method="pratt"', STATS),
    M("overall-rank-dense", "edmo_jax/experiments/stats.py",
      'overall = sps.rankdata(mean_ranks, method="min")',
      'overall = sps.rankdata(mean_ranks, method="dense")', STATS),
    M("overall-rank-average", "edmo_jax/experiments/stats.py",
      'overall = sps.rankdata(mean_ranks, method="min")',
      'overall = sps.rankdata(mean_ranks, method="average")', STATS),

    # -- DMO moves (Eq. 2-8) --------------------------------------------------------------
    M("food-source-step-scale", "edmo_jax/strategies/dmo.py",
      "phi = (peep / 2.0) * jax.random.uniform", "phi = peep * jax.random.uniform",
      SV, "-k", "food_source"),
    M("mobility-exponent", "edmo_jax/strategies/dmo.py",
      "return jnp.power(1.0 - progress, 2.0 * progress)",
      "return jnp.power(1.0 - progress, progress)", SV, "-k", "mobility"),
    M("scout-rand-per-dimension", "edmo_jax/strategies/dmo.py",
      "r = jax.random.uniform(k_r, x.shape[:1] + (1,), x.dtype)",
      "r = jax.random.uniform(k_r, x.shape, x.dtype)", SV, "-k", "scout_move"),
    M("sleeping-mound-without-abs", "edmo_jax/strategies/dmo.py",
      "denom = jnp.maximum(jnp.abs(f_new), jnp.abs(f_old)) if use_abs else jnp.maximum(f_new, f_old)",
      "denom = jnp.maximum(f_new, f_old)", SV, "-k", "sleeping_mound"),
    M("direction-vector-signed-weight", "edmo_jax/strategies/dmo.py",
      "weight = jnp.sum(jnp.abs(sm))", "weight = jnp.sum(sm)", SV, "-k", "direction_vector"),
    M("alpha-roulette-prefers-worst", "edmo_jax/strategies/dmo.py",
      "logits = -(safe - jnp.min", "logits = (safe - jnp.min",
      SV, "-k", "roulette"),
    M("partner-may-be-self", "edmo_jax/strategies/dmo.py",
      "return jnp.where(k >= i, k + 1, k)", "return jnp.where(k > i, k + 1, k)",
      "tests/test_strategies.py", "-k", "partner"),

    # -- DQTOS (Eq. 14-16) ---------------------------------------------------------------
    M("jump-step-linear", "edmo_jax/strategies/dqtos.py",
      "return 0.5 * (upper - lower) * (1.0 - progress) ** 2",
      "return 0.5 * (upper - lower) * (1.0 - progress)", SV, "-k", "jump"),
    M("temperature-rises", "edmo_jax/strategies/dqtos.py",
      "return jax.nn.sigmoid(-progress / tau_fraction)",
      "return jax.nn.sigmoid(progress / tau_fraction)", SV, "-k", "jump"),
    M("potential-from-worst", "edmo_jax/strategies/dqtos.py",
      "jnp.abs(fitness - lo)", "jnp.abs(fitness - hi)", SV, "-k", "potential"),
    M("tunnel-barrier-without-sqrt", "edmo_jax/strategies/dqtos.py",
      "jnp.exp(-2.0 * jnp.sqrt(barrier) / gamma)", "jnp.exp(-2.0 * barrier / gamma)",
      SV, "-k", "probability or tunnelled"),

    # -- BDFSS (Eq. 17-20) ---------------------------------------------------------------
    M("hybrid-raw-gradient", "edmo_jax/strategies/bdfss.py",
      "photo = (x_bright - x) + xi * unit_direction(grad) * unit",
      "photo = (x_bright - x) + xi * grad * unit", SV, "-k", "hybrid_update"),
    M("hybrid-factor-doubled", "edmo_jax/strategies/bdfss.py",
      "return 0.5 * (1.0 - progress)", "return 1.0 - progress", SV, "-k", "hybrid_update"),
    M("sensitivity-ignores-i-max", "edmo_jax/strategies/bdfss.py",
      "return alpha_min + (alpha_max - alpha_min) * light / i_max",
      "return alpha_min + (alpha_max - alpha_min) * light", SV, "-k", "sensitivity"),

    # -- OLOBL (Eq. 9-13) ----------------------------------------------------------------
    M("lens-factor-linear", "edmo_jax/strategies/olobl.py",
      "return jnp.power(1.0 + progress**2, 10.0)", "return jnp.power(1.0 + progress, 10.0)",
      SV, "-k", "lens_factor or olobl"),
    M("factor-analysis-flipped", "edmo_jax/strategies/olobl.py",
      "(mean1 < mean0 - tol)", "(mean1 > mean0 + tol)", SV, "-k", "olobl"),
    M("olobl-never-improves", "edmo_jax/edmo.py",
      "improved = f_cands[j] < f[b]", "improved = f_cands[j] > f[b]", SV, "-k", "olobl"),

    # -- selection, counters, exchange ---------------------------------------------------
    M("greedy-strict", "edmo_jax/core/selection.py",
      "accept = jnp.isfinite(f_cand) & (f_cand <= f)",
      "accept = jnp.isfinite(f_cand) & (f_cand < f)", ACC, "-k", "every_phase"),
    M("counters-never-reset", "edmo_jax/edmo.py",
      "return jnp.where(accept, 0, counters + fails)",
      "return counters + jnp.where(accept, 0, fails)", SV, "-k", "failure_counters"),
    M("exchange-strict-limit", "edmo_jax/edmo.py",
      "due = counters[idx] >= limit", "due = counters[idx] > limit", SV, "-k", "exchange"),
    M("exchange-limit-without-bs", "edmo_jax/edmo.py",
      "limit = round(config.exchange_factor * problem.dim * bs)",
      "limit = round(config.exchange_factor * problem.dim)", SV, "-k", "exchange"),

    # -- accounting and budgets ----------------------------------------------------------
    M("budget-mask-strict", "edmo_jax/core/accounting.py",
      "return active & (used_after <= max_evals)", "return active & (used_after < max_evals)",
      ACC, "-k", "budget"),
    M("evaluate-charges-masked-rows", "edmo_jax/core/accounting.py",
      "return _record(tracker, phase, jnp.sum(allowed), f, x, allowed)",
      "return _record(tracker, phase, jnp.sum(active), f, x, allowed)",
      ACC, "-k", "every_phase or budget"),
    M("stencil-charged-d-not-2d", "edmo_jax/core/accounting.py",
      "jnp.sum(allowed) * 2 * d,", "jnp.sum(allowed) * d,", ACC, "-k", "every_phase"),
    M("charge-ignores-budget", "edmo_jax/core/accounting.py",
      "allowed = _budget_mask(tracker, active, cost, max_evals)\n    n = jnp.sum(allowed)",
      "allowed = active\n    n = jnp.sum(allowed)", ACC, "-k", "autodiff"),
    M("non-finite-counts-masked-rows", "edmo_jax/core/accounting.py",
      "n_bad = jnp.sum(allowed & ~finite).astype(count_dtype())",
      "n_bad = jnp.sum(~finite).astype(count_dtype())", SV, "-k", "non_finite_jumps"),
    M("scan-length-floor", "edmo_jax/core/loop.py",
      "return max(1, math.ceil((config.max_evals - init_evals)",
      "return max(1, math.floor((config.max_evals - init_evals)", ACC, "-k", "budget"),
    M("evals-per-iteration-without-relocate", "edmo_jax/edmo.py",
      'per += n + (2 * dim * n if config.gradient == "fd" else n)',
      'per += 2 * dim * n if config.gradient == "fd" else n', ACC, "-k", "budget"),
    M("lshade-round-half-even", "edmo_jax/baselines/lshade.py",
      "return int(math.floor(v + 0.5))  # MATLAB's round", "return int(round(v))  # MATLAB's round",
      ACC, "-k", "lshade"),
    M("run-scan-iteration-twice", "edmo_jax/core/loop.py",
      "iteration=state.tracker.iteration + 1)", "iteration=state.tracker.iteration + 2)",
      ACC, "-k", "progress"),

    # -- bounds ----------------------------------------------------------------------------
    M("clip-only-upper", "edmo_jax/core/bounds.py",
      "        return jnp.clip(x, lower, upper)\n    if method == \"reflect\":",
      "        return jnp.minimum(x, upper)\n    if method == \"reflect\":", SV, "-k", "clip"),
    M("non-finite-to-lower-bound", "edmo_jax/core/bounds.py",
      "x = jnp.where(jnp.isfinite(x), x, centre)", "x = jnp.where(jnp.isfinite(x), x, lower)",
      SV, "-k", "centre"),

    # -- baselines -------------------------------------------------------------------------
    M("pso-inertia-grows", "edmo_jax/baselines/pso.py",
      "w = config.w_max - (config.w_max - config.w_min)",
      "w = config.w_min + (config.w_max - config.w_min)", REG, "-k", "PSO"),
    M("de-mutation-from-target", "edmo_jax/baselines/de.py",
      "v = x[r1] + config.f * (x[r2] - x[r3])", "v = x + config.f * (x[r2] - x[r3])",
      REG, "-k", "DE/"),
    M("lshade-pbest-at-least-one", "edmo_jax/baselines/lshade.py",
      "n_p = jnp.maximum(jnp.floor(p_best * size + 0.5), 2)",
      "n_p = jnp.maximum(jnp.floor(p_best * size + 0.5), 1)", REG, "-k", "L-SHADE/"),
    M("crossover-without-j-rand", "edmo_jax/baselines/_common.py",
      "jnp.arange(d)[None, :] == j_rand[:, None])", "jnp.arange(d)[None, :] < 0)",
      REG, "-k", "DE/"),
    M("midpoint-repair-to-bound", "edmo_jax/baselines/_common.py",
      "x = jnp.where(x < lo, 0.5 * (lo + parent), x)", "x = jnp.where(x < lo, lo, x)",
      "tests/test_baselines.py", "-k", "midpoint"),

    # -- statistics ------------------------------------------------------------------------
    M("describe-population-std", "edmo_jax/experiments/stats.py",
      "float(v.std(ddof=1)) if v.size > 1", "float(v.std()) if v.size > 1", STATS),
    M("ranksum-direction", "edmo_jax/experiments/stats.py",
      'Comparison("+" if direction < 0 else "-", p, test)',
      'Comparison("+" if direction > 0 else "-", p, test)', STATS),
    M("friedman-per-function-min-rank", "edmo_jax/experiments/stats.py",
      'sps.rankdata(row, method="average")', 'sps.rankdata(row, method="min")', STATS),

    # -- the sweep store ---------------------------------------------------------------------
    M("run-keys-ignore-problem", "edmo_jax/experiments/sweep.py",
      "base = jax.random.fold_in(jax.random.key(seed), problem_tag(suite, function, dim))",
      "base = jax.random.key(seed)", "tests/test_experiment.py", "-k", "seeds"),
    M("cell-done-without-json", "edmo_jax/experiments/sweep.py",
      'return os.path.exists(self.cell_path(cell, "json")) and os.path.exists(',
      'return os.path.exists(self.cell_path(cell, "json")) or os.path.exists(',
      "tests/test_experiment.py", "-k", "resumes"),
    M("errors-add-the-optimum", "edmo_jax/experiments/sweep.py",
      "return self.fitness(label, function, dim) - self.optimum(label, function, dim)",
      "return self.fitness(label, function, dim) + self.optimum(label, function, dim)",
      "tests/test_experiment.py", "-k", "paired"),
    M("foreign-spec-accepted", "edmo_jax/experiments/sweep.py",
      "                if diff:\n                    raise SpecMismatch(",
      "                if False:\n                    raise SpecMismatch(",
      "tests/test_experiment.py", "-k", "foreign"),

    # -- equivalent by construction (run, but not in the kill rate) ------------------------
    M("charge-cost-dropped", "edmo_jax/core/accounting.py",
      "n = jnp.sum(allowed).astype(count_dtype()) * cost", "n = jnp.sum(allowed).astype(count_dtype())",
      ACC, "-k", "every_phase or autodiff",
      equivalent="every caller (edmo's autodiff gradient, the gradient baseline) passes "
                 "cost = 1"),
    M("stencil-limits-three-passes", "edmo_jax/core/accounting.py",
      "for _ in range(2):  # one ulp", "for _ in range(3):  # one ulp",
      "tests/test_edmo.py", "-k", "stencils",
      equivalent="after the first pass the limits already satisfy both conditions; "
                 "further passes change nothing"),
]


# ------------------------------------------------------------------------- machinery

def _copy_tree(dest: str) -> None:
    """The tracked and untracked-but-not-ignored files of the working tree."""
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard",
                            "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for rel in files.decode().split("\0"):
        if not rel or rel.startswith(("docs/results/", "scripts/results/data/")):
            continue
        src = os.path.join(ROOT, rel)
        if not os.path.isfile(src):
            continue
        os.makedirs(os.path.dirname(os.path.join(dest, rel)), exist_ok=True)
        shutil.copy2(src, os.path.join(dest, rel))


def _env(tree: str) -> dict:
    env = dict(os.environ)
    env.update(PYTHONPATH=tree, JAX_PLATFORMS="cpu", PYTHONDONTWRITEBYTECODE="1",
               PYTHONHASHSEED="0")
    return env


def _pytest(tree: str, tests, timeout: float):
    """(status, failed node ids, seconds) of the selected tests on `tree`."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rfE",
           "--no-header", *tests]
    t0 = time.time()
    try:
        out = subprocess.run(cmd, cwd=tree, env=_env(tree), capture_output=True, text=True,
                             timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", [], time.time() - t0
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", out.stdout, re.M)
    status = {0: "passed", 1: "failed", 2: "failed"}.get(out.returncode, "error")
    if status == "error":
        failed = [out.stdout[-2000:] + out.stderr[-2000:]]
    return status, failed, time.time() - t0


def check(mutants) -> list:
    """Problems with the list: an original that is not found exactly once."""
    bad = []
    for m in mutants:
        with open(os.path.join(ROOT, m.file)) as fh:
            n = fh.read().count(m.original)
        if n != 1:
            bad.append(f"{m.name}: original text found {n} times in {m.file}")
    names = [m.name for m in mutants]
    bad += [f"duplicate name {n}" for n in set(names) if names.count(n) > 1]
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-k", dest="only", help="only mutants whose name contains this text")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per mutant")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args(argv)

    mutants = [m for m in MUTANTS if args.only is None or args.only in m.name]
    problems = check(mutants)
    if problems or args.check:
        print("\n".join(problems) or f"all {len(mutants)} mutants apply")
        return 1 if problems else 0
    if args.list:
        for m in mutants:
            tag = " (equivalent)" if m.equivalent else ""
            print(f"{m.name}{tag}\n    {m.file}: {m.original!r} -> {m.replacement!r}\n"
                  f"    pytest {' '.join(m.tests)}")
        return 0

    results = []
    with tempfile.TemporaryDirectory(prefix="edmo-mutants-") as tree:
        _copy_tree(tree)
        if not args.no_baseline:
            for tests in sorted({m.tests for m in mutants}):
                status, failed, secs = _pytest(tree, tests, args.timeout)
                print(f"baseline {status:7s} {secs:6.1f}s  pytest {' '.join(tests)}", flush=True)
                if status != "passed":
                    print("the unmutated tree fails this selection:", *failed, sep="\n  ")
                    return 2
        for m in mutants:
            path = os.path.join(tree, m.file)
            with open(path) as fh:
                source = fh.read()
            with open(path, "w") as fh:
                fh.write(source.replace(m.original, m.replacement, 1))
            try:
                status, failed, secs = _pytest(tree, m.tests, args.timeout)
            finally:
                with open(path, "w") as fh:
                    fh.write(source)
            outcome = {"failed": "killed", "timeout": "killed (timeout)",
                       "passed": "survived"}.get(status, "error")
            results.append(dict(name=m.name, file=m.file, outcome=outcome, seconds=round(secs, 1),
                                failed=failed, tests=list(m.tests), equivalent=m.equivalent))
            shown = ", ".join(f.split("::")[-1] for f in failed[:3]) if outcome != "error" else ""
            print(f"{outcome:16s} {secs:6.1f}s  {m.name}{' (equivalent)' if m.equivalent else ''}"
                  f"  {shown}", flush=True)

    counted = [r for r in results if not r["equivalent"]]
    killed = [r for r in counted if r["outcome"].startswith("killed")]
    survivors = [r["name"] for r in counted if r["outcome"] == "survived"]
    errors = [r["name"] for r in results if r["outcome"] == "error"]
    rate = len(killed) / len(counted) if counted else float("nan")
    print(f"\nkilled {len(killed)} of {len(counted)} non-equivalent mutants ({rate:.0%}); "
          f"survivors: {survivors or 'none'}; errors: {errors or 'none'}; "
          f"equivalent (not counted): {[r['name'] for r in results if r['equivalent']]}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(kill_rate=rate, results=results), fh, indent=1)
    return 0 if not survivors and not errors else 1


if __name__ == "__main__":
    sys.exit(main())
