"""Lowering and compile time of the `edmo run` programs with the objective traced
once, behind one cached `jax.jit` (`traced_once`), against today's objective traced
inline at every call site of a step (measured in issue 16, not adopted).

    python benchmarks/lowering.py                 # all algorithms of `edmo run`
    python benchmarks/lowering.py EDMO DMO        # some

Each program is the sweep's cell program (`programs.cell_program`: 30 vmapped runs)
on the bundle of the 10 CEC2020 functions at D = 10 that `edmo run` compiles, with
the sweep's CPU compiler options. Both forms are lowered and compiled twice in turn
(in-memory caches cleared before each), medians; the HLO is counted in lines of
`lowered.as_text()`, and the two forms' outputs are compared array by array on
every member of the bundle (each function's cell).

Traced once, the objective is one function of the lowered module per batch shape
instead of one copy per call site, and XLA inlines it back; on CEC2020's
composition functions (F8-F10) the values still differ in the last bit, so the
runs differ from their first iteration on (docs/benchmarks.md, "Compile time").
Writes the `lowering` section of docs/benchmarks.md unless --no-write.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import statistics
import sys
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
from problems import core  # noqa: E402
from edmo_jax.experiments import distributed, protocols, sweep as sw  # noqa: E402
from edmo_jax.experiments.programs import cell_program  # noqa: E402
from doc_sections import write_section  # noqa: E402  (benchmarks/)


@functools.lru_cache(maxsize=256)
def traced_once(objective):
    """`objective` behind one jit: traced once, lowered once per batch shape."""
    return jax.jit(objective)


def _call_traced_once(self, x):
    """`Problem.__call__` with the objective behind `traced_once`."""
    x = jnp.asarray(x)
    self._check_shape(x)
    flat = x.reshape((-1, self.dim))
    return jax.vmap(traced_once(self.objective), in_axes=(None, 0))(
        self.params, flat).reshape(x.shape[:-1])


@contextlib.contextmanager
def objective_traced_once():
    """Trace with `Problem.__call__` evaluating through `traced_once`."""
    saved = core.Problem.__call__
    core.Problem.__call__ = _call_traced_once
    try:
        yield
    finally:
        core.Problem.__call__ = saved


def measure(label, cfgs, kd, members) -> dict:
    algo, cfg = cfgs[label]
    out = {}
    for _ in range(2):
        for form in ("inline", "once"):
            jax.clear_caches()
            traced_once.cache_clear()
            with objective_traced_once() if form == "once" else contextlib.nullcontext():
                t0 = time.perf_counter()
                lowered = jax.jit(cell_program(algo, cfg)).lower(kd, members[0])
                t1 = time.perf_counter()
            exe = lowered.compile(compiler_options=distributed.CPU_COMPILER_OPTIONS)
            t2 = time.perf_counter()
            row = out.setdefault(form, dict(lower=[], compile=[], hlo=0, result=None))
            row["lower"].append(t1 - t0)
            row["compile"].append(t2 - t1)
            row["hlo"] = len(lowered.as_text().splitlines())
            if row["result"] is None:  # one cell per member (function)
                row["result"] = [jax.device_get(exe(kd, m)) for m in members]
    same = [all(np.array_equal(a[k], b[k]) for k in a)
            for a, b in zip(out["inline"]["result"], out["once"]["result"])]
    return {form: dict(lower=statistics.median(r["lower"]), compile=statistics.median(r["compile"]),
                       hlo=r["hlo"]) for form, r in out.items()} | {"same": same}


def _functions(same, functions) -> str:
    apart = [f"F{f}" for f, s in zip(functions, same) if not s]
    return "all" if not apart else "all but " + ", ".join(apart)


def render(rows, functions) -> str:
    lines = ["| algorithm | lowering, inline (s) | lowering, once (s) | HLO lines, inline | once "
             "| compile, inline (s) | compile, once (s) | functions whose 30 runs are bit for bit |",
             "|---|---:|---:|---:|---:|---:|---:|---|"]
    for label, m in rows:
        a, b = m["inline"], m["once"]
        lines.append(f"| {label} | {a['lower']:.2f} | {b['lower']:.2f} | {a['hlo']} | {b['hlo']} | "
                     f"{a['compile']:.2f} | {b['compile']:.2f} | {_functions(m['same'], functions)} |")
    total = {form: sum(m[form]["lower"] + m[form]["compile"] for _, m in rows)
             for form in ("inline", "once")}
    lines += ["", f"Lowering and compile summed over the {len(rows)} programs: {total['inline']:.1f} s "
              f"inline, {total['once']:.1f} s once. The `edmo run` bundle (CEC2020, D = 10, 10 "
              "functions), 30 runs, N = 30, T = 200, float64, cpu, "
              f"jax {jax.__version__}. `python benchmarks/lowering.py`"]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("labels", nargs="*")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    sweep = protocols.get("run")
    pairs = sweep.problems()
    dim = pairs[0][1]
    members = sw.bundle([sweep.build(*p) for p in pairs])
    cfgs = sw.configs(sweep, dim)
    kd = sw.run_keys(sweep.seed, sweep.suite, pairs[0][0], dim, sweep.runs)
    rows = []
    for label in args.labels or list(cfgs):
        rows.append((label, measure(label, cfgs, kd, members)))
        print(label, rows[-1][1], file=sys.stderr, flush=True)
    text = render(rows, [f for f, _ in pairs])
    print(text)
    if not args.no_write and not args.labels:
        write_section("lowering", "#### The objective traced once", text)


if __name__ == "__main__":
    main()
