"""How much of DMO's and EDMO's own time is the threefry hash of their draws.

The numbers a step hashes are counted from the code: the `random_bits` and
`random_split` equations of `edmo.step`'s jaxpr (nothing runs), each the hash of
one counter per number drawn or key split (`rng`: a float64 number takes one
2x32 hash, as a 32-bit one does), times the keys it is applied to. Then, in one process,
with the calls alternating (medians):

- `own`: 30 vmapped runs (N = 50, D = 30, T' iterations) with a free objective and a
  free axis path (`edmo_speed.free_problem`): the algorithm's own time, per iteration;
- `hash`: a `lax.scan` of T' iterations that hashes, for 30 vmapped runs, as many
  counters per iteration as the step does, in one call of `rng.threefry2x32` (the
  fewest kernels, so a lower bound of the draws' hash time), per iteration;
- the hash's rate on one flat array of `--flat` counters (ns per counter), the
  machine's vector limit for this code.

The share is hash / own. The draws are the results (issue 16: results change only
with a documented change of a draw), so this part of the own time stays unless
fewer numbers are drawn.

    python benchmarks/hash_rate.py                     # writes its section of docs/benchmarks.md
    python benchmarks/hash_rate.py --no-write
    python benchmarks/hash_rate.py --ab-once --functions 5 21   # small hashes computed once
    python benchmarks/hash_rate.py --sites                      # the hash's cost by draw shape
    python benchmarks/hash_rate.py --compile                    # compile time, hash once

`--sites`: in one process, each algorithm's 30 runs with a free objective, traced
with the hash replaced by a trivial function (wrong numbers, for timing only) for
the draws of one shape at a time (all; the (n,) draws; the (n, D) draws; the (n, 1)
draws; the key splits and everything else), called in turn with the real hash's
program: what the hash of each kind of draw costs where it is computed today.

`--compile`: the 30-run cell program of each algorithm (the sweep's compiler
options, F5, D = 30) lowered and compiled with today's hash and with the
`--ab-once` variant for draws of every size (`--once-max`), in turn, in-memory
caches cleared before each; medians of `--compile-repeats`.

`--ab-once`: a variant of the hash measured and not adopted (`_hash_once`: the
hashes of at most ONCE_MAX counters per run, every small draw and key split,
computed once instead of inside each consumer). In one process, each algorithm's
30 runs traced with today's hash and with the variant, each with the free and the
real objective, the four called in turn; prints the times, the objective shares
and whether the two programs' outputs are bit for bit the same; then which presets'
runs of tests/reference_runs.py (D = 10) differ between the two.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.extend import core as jex_core

jax.config.update("jax_enable_x64", True)

import problems  # noqa: E402
from edmo_jax import edmo  # noqa: E402
from edmo_jax.core import rng  # noqa: E402
from doc_sections import write_section  # noqa: E402  (benchmarks/)
from edmo_speed import free_problem  # noqa: E402  (benchmarks/)
from timing import alternating  # noqa: E402

RUNS, POP, DIM = 30, 50, 30


HASHING = ("random_bits", "random_split")


def _hashed(jaxpr) -> int:
    """Counters hashed by the equations of `jaxpr` and of every jaxpr inside it."""
    total = 0
    for eqn in jaxpr.eqns:
        if eqn.primitive.name in HASHING:
            keys = math.prod(eqn.invars[0].aval.shape)
            total += keys * math.prod(eqn.params["shape"])
        for sub in _jaxprs(list(eqn.params.values())):
            total += _hashed(sub)
    return total


def _jaxprs(values):
    """The jaxprs among equation parameters (scan, cond, pjit, ... bodies)."""
    for v in values:
        if isinstance(v, jex_core.ClosedJaxpr):
            yield v.jaxpr
        elif isinstance(v, jex_core.Jaxpr):
            yield v
        elif isinstance(v, (tuple, list)):
            yield from _jaxprs(v)


def hashed_per_step(problem, cfg) -> int:
    """Counters one run's `edmo.step` hashes (traced, not run)."""
    state = jax.eval_shape(lambda k: edmo.init(k, problem, cfg), jax.random.key(0))
    closed = jax.make_jaxpr(lambda s, k: edmo.step(s, k, problem, cfg))(
        state, jax.random.key(1))
    return _hashed(closed.jaxpr)


def hash_program(per_run: int, iters: int):
    """T' iterations, each hashing `per_run` counters for each of RUNS runs."""
    def one_run(k1, k2, i):
        lo = lax.iota(np.uint32, per_run)
        a, b = rng.threefry2x32(k1 ^ i, k2, jnp.zeros(per_run, np.uint32), lo)
        return lax.reduce(a ^ b, np.uint32(0), lax.bitwise_xor, (0,))

    def body(acc, i):
        return acc ^ jax.vmap(one_run, in_axes=(0, 0, None))(keys[:, 0], keys[:, 1], i), None

    keys = jnp.asarray(np.arange(2 * RUNS, dtype=np.uint32).reshape(RUNS, 2))
    return jax.jit(lambda: lax.scan(body, jnp.zeros(RUNS, np.uint32),
                                    jnp.arange(iters, dtype=np.uint32))[0])


def flat_rate(n: int, repeats: int) -> float:
    """Seconds per counter of one hash over n counters."""
    fn = jax.jit(lambda k: lax.reduce(
        lax.bitwise_xor(*rng.threefry2x32(k[0], k[1], jnp.zeros(n, np.uint32),
                                          lax.iota(np.uint32, n))),
        np.uint32(0), lax.bitwise_xor, (0,)))
    k = jnp.asarray([1, 2], np.uint32)
    (t,) = alternating([lambda: fn(k)], repeats)
    return t / n


def measure(label, iters, repeats) -> dict:
    problem = problems.make("cec2017", 5, DIM)
    cfg = edmo.preset(label, pop_size=POP, max_iters=iters)
    per_run = hashed_per_step(problem, cfg)
    runs = jax.jit(jax.vmap(edmo.run, in_axes=(0, None, None)))
    keys = jax.random.split(jax.random.key(0), RUNS)
    free = free_problem(problem)
    hashes = hash_program(per_run, iters)
    t_own, t_hash = alternating([lambda: runs(keys, free, cfg), hashes], repeats)
    return dict(label=label, per_run=per_run, own=t_own / iters, hash=t_hash / iters)


# The variant measured by --ab-once (not adopted): hashes of at most this many
# counters per run computed once.
ONCE_MAX = 256


def _hash_once(key, shape, once_max=ONCE_MAX):
    """`rng._hash_counters`, divided by a 1 that XLA cannot fold when the draw has
    at most `once_max` counters: XLA's fusion counts an integer division by a non-constant as expensive
    and never copies it into consumers, so the hash stays in one kernel (an
    optimization barrier would not: the CPU compiler removes it before fusion)."""
    b1, b2 = _REAL_HASH(key, shape)
    if math.prod(shape) > once_max:
        return b1, b2
    one = jnp.minimum(key[0], np.uint32(1)) | np.uint32(1)
    return lax.div(b1, one), lax.div(b2, one)


_REAL_HASH = rng._hash_counters


@contextlib.contextmanager
def hash_replaced(hash_fn):
    """`rng._hash_counters` replaced by hash_fn while the programs are traced."""
    rng._hash_counters = hash_fn
    try:
        yield
    finally:
        rng._hash_counters = _REAL_HASH


def _traced(hash_fn, make):
    """make() with `rng._hash_counters` replaced by hash_fn while it traces."""
    with hash_replaced(hash_fn):
        return make()


def ab_once(label, function, iters, repeats, once=_hash_once) -> str:
    """One row: the 30 runs with small hashes computed once against fused (above)."""
    real = problems.make("cec2017", function, DIM)
    free = free_problem(real)
    cfg = edmo.preset(label, pop_size=POP, max_iters=iters)
    keys = jax.random.split(jax.random.key(0), RUNS)
    programs, outputs = [], []
    for hash_fn in (_REAL_HASH, once):
        fn = jax.jit(jax.vmap(edmo.run, in_axes=(0, None, None)))
        outputs.append(_traced(hash_fn, lambda: jax.block_until_ready(fn(keys, real, cfg))))
        _traced(hash_fn, lambda: jax.block_until_ready(fn(keys, free, cfg)))
        programs.append(fn)
    calls = [lambda f=f, p=p: f(keys, p, cfg) for f in programs for p in (free, real)]
    f0, r0, f1, r1 = alternating(calls, repeats)
    ms = 1e3 / iters
    return (f"| {label} | F{function} | {f0 * ms:.3f} | {f1 * ms:.3f} | {f0 / f1:.2f}x | "
            f"{r0 * ms:.3f} | {r1 * ms:.3f} | {r0 / r1:.2f}x | {1 - f0 / r0:.0%} | "
            f"{1 - f1 / r1:.0%} | {'yes' if _same(*outputs) else 'no'} |")


def _same(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def small_check(once=_hash_once) -> list:
    """The presets whose runs of tests/reference_runs.py (D = 10, N = 30, T = 200, on
    the shifted Rastrigin function) differ between the two hashes."""
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
    import reference_runs

    differ = []
    for name in edmo.PRESETS:
        p = reference_runs.rastrigin()
        cfg = edmo.preset(name, **reference_runs.PRESET_BUDGET)
        key = jax.random.key(reference_runs.PRESET_SEED)
        # a new function per program: jax.jit(edmo.run) twice would share one trace
        a, b = (_traced(h, lambda: jax.jit(lambda *args: edmo.run(*args))(key, p, cfg))
                for h in (_REAL_HASH, once))
        if not _same(a, b):
            differ.append(name)
    return differ


def _trivial_hash(key, shape):
    """Not a hash: counters xor the key (timing only)."""
    lo = lax.iota(np.uint32, math.prod(shape)).reshape(shape)
    return lo ^ key[0], (lo * np.uint32(2654435761)) ^ key[1]


def main_sites(args) -> None:
    problem = free_problem(problems.make("cec2017", 5, DIM))
    keys = jax.random.split(jax.random.key(0), RUNS)
    for label in args.algorithms:
        cfg = edmo.preset(label, pop_size=POP, max_iters=args.iters)
        n = cfg.n_foragers
        kinds = {"none (the real hash)": lambda s: False, "every draw": lambda s: True,
                 "(n,) draws": lambda s: s == (n,), "(n, D) draws": lambda s: s == (n, DIM),
                 "(n, 1) draws": lambda s: s == (n, 1),
                 "key splits and the rest": lambda s: s not in ((n,), (n, DIM), (n, 1))}
        programs = []
        for trivial in kinds.values():
            fn = jax.jit(jax.vmap(edmo.run, in_axes=(0, None, None)))
            _traced(lambda key, shape, t=trivial:
                    (_trivial_hash if t(shape) else _REAL_HASH)(key, shape),
                    lambda: jax.block_until_ready(fn(keys, problem, cfg)))
            programs.append(fn)
        times = alternating([lambda f=f: f(keys, problem, cfg) for f in programs], args.repeats)
        ms = 1e3 / args.iters
        for name, t in zip(kinds, times):
            print(f"{label}: trivial hash for {name}: own time {t * ms:.3f} ms/iter, "
                  f"{(times[0] - t) * ms:.3f} ms/iter less ({1 - t / times[0]:.0%})", flush=True)
    print(f"CEC2017 F5 with a free objective, D = {DIM}, N = {POP}, {RUNS} vmapped runs, "
          f"T' = {args.iters}, medians of {args.repeats} alternating calls. "
          "`python benchmarks/hash_rate.py --sites`")


def main_compile(args) -> None:
    import statistics
    import time

    from edmo_jax import algorithms
    from edmo_jax.experiments import distributed, programs, sweep

    once_max = 2**31 if args.once_max is None else args.once_max
    once = functools.partial(_hash_once, once_max=once_max)
    problem = problems.make("cec2017", 5, DIM)
    kd = sweep.run_keys(0, "cec2017", 5, DIM, RUNS)
    print("| algorithm | hash | lowering (s) | compile (s) |\n|---|---|---:|---:|")
    for label in args.algorithms:
        algo = algorithms.get(label)
        cfg = algo.config(pop_size=POP, max_iters=args.iters)
        times = {"today": [], "once": []}
        for _ in range(args.compile_repeats):
            for name, hash_fn in (("today", _REAL_HASH), ("once", once)):
                jax.clear_caches()
                program = programs.cell_program(algo, cfg)
                t0 = time.perf_counter()
                lowered = _traced(hash_fn, lambda: jax.jit(program).lower(kd, problem))
                t1 = time.perf_counter()
                lowered.compile(compiler_options=distributed.CPU_COMPILER_OPTIONS)
                times[name].append((t1 - t0, time.perf_counter() - t1))
        for name, ts in times.items():
            print(f"| {label} | {name} | {statistics.median(a for a, _ in ts):.2f} | "
                  f"{statistics.median(b for _, b in ts):.2f} |", flush=True)
    print(f"\nCEC2017 F5, D = {DIM}, N = {POP}, {RUNS} runs, T' = {args.iters}; once: hashes of "
          f"at most {once_max} counters per run; medians of {args.compile_repeats}. "
          "`python benchmarks/hash_rate.py --compile`")


def main_ab_once(args) -> None:
    once_max = ONCE_MAX if args.once_max is None else args.once_max
    once = functools.partial(_hash_once, once_max=once_max)
    print("| algorithm | function | own, fused (ms/iter) | own, once | speed-up | run, fused "
          "(ms/iter) | run, once | speed-up | objective share, fused | once | bit for bit |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for label in args.algorithms:
        for function in args.functions:
            print(ab_once(label, function, args.iters, args.repeats, once), flush=True)
    print(f"\nCEC2017, D = {DIM}, N = {POP}, {RUNS} vmapped runs, T' = {args.iters}, float64; "
          f"medians of {args.repeats} alternating calls; hashes of at most {once_max} counters "
          "per run computed once. "
          "`python benchmarks/hash_rate.py --ab-once`")
    differ = small_check(once)
    print(f"Presets of tests/reference_runs.py (D = 10, Rastrigin) whose runs differ: "
          f"{len(differ)} of {len(edmo.PRESETS)}: {', '.join(differ) or 'none'}")


def render(args, rows, rate) -> str:
    lines = ["| algorithm | numbers hashed per step, one run | own time per iteration, 30 runs (ms) "
             "| their hash per iteration (ms) | hash / own |",
             "|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['per_run']} | {r['own'] * 1e3:.3f} | "
                     f"{r['hash'] * 1e3:.3f} | {r['hash'] / r['own']:.0%} |")
    return "\n".join(lines) + (
        f"\n\nCEC2017 F5, D = {DIM}, N = {POP}, {RUNS} vmapped runs, T' = {args.iters}, float64, "
        f"{jax.devices()[0].platform}, jax {jax.__version__}; medians of {args.repeats} "
        "alternating calls. Own time: the runs with a free objective and a free axis path. "
        "Hash: as many counters per iteration, in one call of the unrolled threefry. "
        f"The hash alone on {args.flat} counters: {rate * 1e9:.2f} ns per counter. "
        "`python benchmarks/hash_rate.py`\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("algorithms", nargs="*", default=["DMO", "EDMO"])
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--flat", type=int, default=1 << 22)
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--ab-once", action="store_true")
    ap.add_argument("--sites", action="store_true")
    ap.add_argument("--compile", action="store_true")
    ap.add_argument("--once-max", type=int, default=None,
                    help=f"default: {ONCE_MAX} with --ab-once, every draw with --compile")
    ap.add_argument("--compile-repeats", type=int, default=3)
    ap.add_argument("--functions", type=int, nargs="+", default=[5, 21])
    args = ap.parse_args(argv)
    if args.ab_once:
        return main_ab_once(args)
    if args.sites:
        return main_sites(args)
    if args.compile:
        return main_compile(args)
    rows = [measure(label, args.iters, args.repeats) for label in args.algorithms]
    rate = flat_rate(args.flat, args.repeats)
    text = render(args, rows, rate)
    print(text)
    if not args.no_write:
        write_section("hash-rate", "#### The draws' hash in the own time", text)


if __name__ == "__main__":
    main()
