"""Issue 16's run-time criteria if results were allowed to change: today's program
against the two result-changing variants measured before, alone and together.

    python benchmarks/speed_if_results_change.py                 # DMO, EDMO on F5, F10, F21
    python benchmarks/speed_if_results_change.py --algorithms DMO --functions 5 --repeats 9

The variants (neither is in the library; both keep every random number and change
the last bits of runs, so adopting them means regenerating every committed result):

- "hash once": every draw's threefry hash computed once instead of inside each of
  its consumers (`hash_rate._hash_once` for draws of every size; benchmarks/hash_rate.py);
- "materialised": the candidates handed to the objective as an array instead of
  fused into its kernels (`materialised_ab.candidates_materialised`;
  benchmarks/materialised_ab.py);
- "both".

Per algorithm and CEC2017 function (D = 30, N = 50, 30 vmapped runs of T' = `--iters`
iterations, `jax.jit(jax.vmap(edmo.run))` with XLA's defaults, as in
benchmarks/edmo_speed.py and dmo_floor.py): each form's program compiled (lowering
and compilation timed once, in-memory caches cleared first), with the real
objective and with the free objective of edmo_speed.py; all of them and the
objective's 15000-point batch called in turn (`timing.alternating`, medians of
`--repeats`). Prints, per form: compile time, the 30 runs' time, for DMO their ratio
to the objective floor (the runs' evaluations at the batch's rate, issue 16's 1.5x
target), for EDMO the objective share (1 - free / real, issue 16's 75% target), and
whether the runs are bit for bit today's.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import sys
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import problems  # noqa: E402
from edmo_jax import edmo  # noqa: E402
from edmo_speed import free_problem  # noqa: E402  (benchmarks/)
from hash_rate import _hash_once, _same, hash_replaced  # noqa: E402
from materialised_ab import candidates_materialised  # noqa: E402
from timing import alternating  # noqa: E402

RUNS, POP, DIM, FLOOR_BATCH = 30, 50, 30, 15000


def _every_hash_once():
    return hash_replaced(functools.partial(_hash_once, once_max=2**31))


@contextlib.contextmanager
def _both():
    with _every_hash_once(), candidates_materialised():
        yield


FORMS = {"today": contextlib.nullcontext, "hash once": _every_hash_once,
         "materialised": candidates_materialised, "both": _both}


def _compiled(form, keys, problem, cfg):
    """The form's 30-run program for `problem`, and its lowering + compile seconds."""
    jax.clear_caches()
    fn = jax.jit(lambda k, p: jax.vmap(edmo.run, in_axes=(0, None, None))(k, p, cfg))
    t0 = time.perf_counter()
    with FORMS[form]():  # traced inside the form; a new function per program
        lowered = fn.lower(keys, problem)
    exe = lowered.compile()
    return exe, time.perf_counter() - t0


def rows(label: str, function: int, iters: int, repeats: int) -> list:
    real = problems.make("cec2017", function, DIM)
    free = free_problem(real)
    cfg = edmo.preset(label, pop_size=POP, max_iters=iters)
    keys = jax.random.split(jax.random.key(0), RUNS)
    programs, outputs, compile_s = {}, {}, {}
    for form in FORMS:
        exe, compile_s[form] = _compiled(form, keys, real, cfg)
        programs[form] = (exe, _compiled(form, keys, free, cfg)[0])
        outputs[form] = jax.device_get(exe(keys, real))
    evaluate = jax.jit(lambda p, x: p(x))
    x = jax.random.uniform(jax.random.key(1), (FLOOR_BATCH, DIM), real.lower.dtype,
                           real.lower, real.upper)
    calls = [lambda e=e, p=p: e(keys, p) for pair in programs.values()
             for e, p in zip(pair, (real, free))]
    times = alternating(calls + [lambda: evaluate(real, x)], repeats)
    floor = int(outputs["today"].n_evals.sum()) * times[-1] / FLOOR_BATCH
    out = []
    for i, form in enumerate(FORMS):
        t_real, t_free = times[2 * i], times[2 * i + 1]
        target = (f"{t_real / floor:.2f}x floor" if label == "DMO"
                  else f"{1 - t_free / t_real:.0%} share")
        out.append(f"| {label} | F{function} | {form} | {compile_s[form]:.2f} | {t_real:.3f} | "
                   f"{times[0] / t_real:.2f}x | {target} | "
                   f"{'yes' if _same(outputs['today'], outputs[form]) else 'no'} |")
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algorithms", nargs="+", default=["DMO", "EDMO"])
    ap.add_argument("--functions", nargs="+", type=int, default=[5, 10, 21])
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=7)
    given = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args(given)
    print("| algorithm | function | form | lowering + compile (s) | 30 runs (s) | speed-up "
          "| issue 16's measure | bit for bit |")
    print("|---|---|---|---:|---:|---:|---|---|")
    for label in args.algorithms:
        for function in args.functions:
            for line in rows(label, function, args.iters, args.repeats):
                print(line, flush=True)
    print(f"\nCEC2017, D = {DIM}, N = {POP}, {RUNS} vmapped runs, T' = {args.iters}, float64, "
          f"{jax.default_backend()}, jax {jax.__version__}; run times: medians of "
          f"{args.repeats} alternating calls; compile: once per program. "
          f"`{' '.join(['python benchmarks/speed_if_results_change.py'] + given)}`")


if __name__ == "__main__":
    main()
