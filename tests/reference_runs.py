"""Fixed-seed runs that several tests share, compiled and run once per session.

- every EDMO preset (`edmo.PRESETS`) on the shifted sphere and the shifted Rastrigin
  function, D = 10, N = 30, T = 200, key 7: test_edmo checks their quality (errors
  against random search), test_regression their values;
- every baseline (`algorithms.BASELINES`) on the shifted sphere that is NaN outside
  its box, D = 10, N = 30, T = 300, key 0: test_baselines checks their accounting
  and convergence, test_regression their values;
- EDMO and DMO on a composition function (CEC2020 F9, D = 10, N = 30, T = 200,
  key 7): its weighted sum of exponentials is where a change of how XLA fuses the
  objective shows first, in the last bits; test_regression checks their values;
- the cells of a small sweep through the engine that makes every published result
  (`experiments.sweep.run`: its keys, the bundled program of its functions, its
  compiler options): EDMO and DMO on CEC2020 F1 and F9, D = 10, 2 runs, N = 20,
  T = 30; test_regression checks each run's values.

The regression values of these runs (tests/data/regression.json) are written only by
`python scripts/regenerate_regression.py --write`, which prints what changed.
Not a test module (pytest collects test_*.py only); needs float64 (conftest.py, or
the script, turns it on before anything here runs).
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import platform
import tempfile
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import problems
from edmo_jax import algorithms, edmo
from edmo_jax.experiments import sweep

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "regression.json")
REGENERATE = "python scripts/regenerate_regression.py --write"

# -- EDMO presets ---------------------------------------------------------------------

D = 10
PRESET_BUDGET = dict(pop_size=30, max_iters=200)
PRESET_SEED = 7


def _shifted_rastrigin(params, x):
    z = x - params["shift"]
    return jnp.sum(z**2 - params["amplitude"] * (jnp.cos(2 * jnp.pi * z) - 1.0))


def sphere(dim=D, amplitude=0.0):
    """The shifted sphere (amplitude 0) or Rastrigin on [-100, 100]^D, f* = 0. Both
    share one objective (static), so their runs share compiled programs."""
    lower, upper = -100.0 * jnp.ones(dim), 100.0 * jnp.ones(dim)
    shift = jnp.linspace(-40.0, 60.0, dim)
    return problems.Problem(_shifted_rastrigin,
                            dict(shift=shift, amplitude=jnp.asarray(amplitude)),
                            lower, upper, name="shifted-rastrigin", optimum=0.0)


def rastrigin(dim=D):
    return sphere(dim, amplitude=10.0)


PRESET_PROBLEMS = {"sphere": sphere, "rastrigin": rastrigin}


@functools.lru_cache(maxsize=None)
def preset_run(name: str, problem: str):
    """(problem, config, Result) of preset `name` on `problem`."""
    p = PRESET_PROBLEMS[problem]()
    cfg = edmo.preset(name, **PRESET_BUDGET)
    return p, cfg, jax.jit(edmo.run)(jax.random.key(PRESET_SEED), p, cfg)


COMPOSITION = ("cec2020", 9)  # (suite, function)
COMPOSITION_PRESETS = ("EDMO", "DMO")


@functools.lru_cache(maxsize=None)
def composition_run(name: str):
    """Result of preset `name` on the composition function `COMPOSITION` at D."""
    p = problems.make(*COMPOSITION, D)
    cfg = edmo.preset(name, **PRESET_BUDGET)
    return jax.jit(edmo.run)(jax.random.key(PRESET_SEED), p, cfg)


# -- a sweep's cells --------------------------------------------------------------------

SWEEP = sweep.Sweep(suite="cec2020", algorithms=("EDMO", "DMO"), dims=(D,), functions=(1, 9),
                    runs=2, budget=sweep.Budget(pop_size=20, max_iters=30), seed=0)


class Run(NamedTuple):
    """The fields of one run that `entry` stores."""
    best_fitness: np.ndarray
    n_evals: np.ndarray
    curve: np.ndarray


@functools.lru_cache(maxsize=None)
def sweep_cells() -> dict:
    """{(label, function): the cell's arrays} of `SWEEP`, computed by the sweep engine
    in a temporary directory (no persistent compilation cache)."""
    with tempfile.TemporaryDirectory() as root:
        sweep.run(SWEEP, root, progress=False, cache=False)
        results = sweep.load(root)
        return {(a.label, f): results.cell(a.label, f, D)[0]
                for a in SWEEP.algorithms for f in SWEEP.functions}


def sweep_run(label: str, function: int, run: int) -> Run:
    arrays = sweep_cells()[(label, function)]
    return Run(arrays["best_fitness"][run], arrays["n_evals"][run], arrays["curve"][run])


# -- baselines ------------------------------------------------------------------------

LOWER, UPPER = -10.0, 10.0
SHIFT = jnp.linspace(-6.0, 6.0, D)
POP, ITERS = 30, 300
BASELINE_SEED = 0


def _sphere_in_box(x):
    """Shifted sphere, NaN outside the box: an evaluated point outside shows up as
    a non-finite value."""
    inside = jnp.all((x >= LOWER) & (x <= UPPER))
    return jnp.where(inside, jnp.sum((x - SHIFT) ** 2), jnp.nan)


BOXED_SPHERE = problems.from_function(_sphere_in_box, LOWER * np.ones(D), UPPER * np.ones(D),
                                      name="sphere_in_box", optimum=0.0)


@functools.lru_cache(maxsize=None)
def baseline_run(module: str):
    """(module, config, jitted run, Result) of `edmo_jax.baselines.<module>`."""
    m = importlib.import_module(f"edmo_jax.baselines.{module}")
    config = m.Config(pop_size=POP, max_iters=ITERS)
    fn = jax.jit(m.run)
    return m, config, fn, fn(jax.random.key(BASELINE_SEED), BOXED_SPHERE, config)


# -- regression entries ---------------------------------------------------------------

def cases() -> dict:
    """Entry name -> a function returning its Result: every preset on both problems,
    every registered baseline, as the registry lists them now."""
    out = {}
    for name in edmo.PRESETS:
        for problem in PRESET_PROBLEMS:
            out[f"{name}/{problem}"] = functools.partial(
                lambda n, pr: preset_run(n, pr)[2], name, problem)
    for name, module in algorithms.BASELINES.items():
        out[f"{name}/sphere_in_box"] = functools.partial(
            lambda mod: baseline_run(mod)[3], module.rsplit(".", 1)[-1])
    suite, function = COMPOSITION
    for name in COMPOSITION_PRESETS:
        out[f"{name}/{suite}-f{function}"] = functools.partial(composition_run, name)
    for a in SWEEP.algorithms:
        for f in SWEEP.functions:
            for r in range(SWEEP.runs):
                out[f"sweep/{a.label}/{SWEEP.suite}-f{f}/run{r}"] = functools.partial(
                    sweep_run, a.label, f, r)
    return out


def curve_points(n: int):
    """The iterations whose best-so-far is stored: first, 5%, 25%, 50%, last."""
    return sorted({0, n // 20, n // 4, n // 2, n - 1})


def entry(result) -> dict:
    """The stored values of one run."""
    curve = np.asarray(result.curve)
    idx = curve_points(len(curve))
    return {"best_fitness": float(result.best_fitness),
            "n_evals": int(result.n_evals),
            "curve_index": idx,
            "curve": [float(curve[i]) for i in idx]}


def load() -> dict:
    with open(DATA) as fh:
        return json.load(fh)["entries"]


def load_machine() -> dict | None:
    """The `machine()` that wrote the stored values (None for older files)."""
    with open(DATA) as fh:
        return json.load(fh).get("machine")


def _cpuinfo() -> dict:
    """The first processor's fields of /proc/cpuinfo ({} where there is none)."""
    fields = {}
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if not line.strip():
                    break
                key, _, value = line.partition(":")
                fields[key.strip()] = value.strip()
    except OSError:
        pass
    return fields


def _caches() -> list:
    """The first CPU's caches as "level type size" (Linux sysfs; [] elsewhere)."""
    root = "/sys/devices/system/cpu/cpu0/cache"

    def read(*path):
        with open(os.path.join(root, *path)) as fh:
            return fh.read().strip()

    try:
        return [" ".join(read(index, f) for f in ("level", "type", "size"))
                for index in sorted(os.listdir(root)) if index.startswith("index")]
    except OSError:
        return []


def machine() -> dict:
    """What the last bits of a compiled run depend on besides the code: the CPU
    (XLA compiles for the host's model and vector instructions; kernel libraries
    also tile by its caches), the cores the process may use (the thread pools split
    the work by them), the versions of jax, jaxlib and numpy, and XLA_FLAGS. Where
    all agree with the machine that stored the regression values, the runs must
    reproduce those values bit for bit; elsewhere only to rounding (`SCALE_TOL`)."""
    import jaxlib

    cpu = _cpuinfo()
    return {
        "cpu": ([cpu.get(k, "") for k in ("vendor_id", "cpu family", "model", "stepping",
                                           "model name", "cpuid level", "cache size")]
                if cpu else [platform.processor()]),
        "caches": _caches(),
        "flags": sorted(cpu.get("flags", "").split()),
        "machine": platform.machine(),
        "cores": [os.cpu_count(), len(os.sched_getaffinity(0))
                  if hasattr(os, "sched_getaffinity") else None],
        "versions": [jax.__version__, jaxlib.__version__, np.__version__],
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
    }


# How far a stored value may move on another CPU. XLA compiles for the host's vector
# instructions (AVX-512 or AVX2, ...), so sums are added in another order and runs
# part in the last bits; near an optimum that is a large relative change of a tiny
# best (LSHADE-cnEpSin's 5.6e-16 became 2.6e-17 on an AVX2 AMD EPYC), but measured
# against the run's own scale, its initial best, every entry stayed within 1.4e-10
# (36 entries, AVX2 against the AVX-512 machine that stored them). A change of the
# algorithm moves the 5%, 25% and 50% points by far more than 1e-8 of that scale.
SCALE_TOL = 1e-8


def differences(old: dict, new: dict, rtol: float = 1e-9, scale_tol: float = SCALE_TOL,
                exact: bool = False):
    """Fields of `new` that differ from `old`, as text: counts and indices exactly,
    values beyond `rtol` (relative) plus `scale_tol` times the stored initial best
    (absolute: rounding of another CPU, see SCALE_TOL); with `exact`, values that
    are not exactly the same (on the machine that stored them)."""
    if exact:
        rtol, scale_tol = 0.0, 0.0
    out = []
    scale = abs(old["curve"][0]) if old.get("curve") else 0.0
    for field in ("best_fitness", "n_evals", "curve_index", "curve"):
        a, b = old.get(field), new[field]
        if a is None or np.shape(a) != np.shape(b):
            out.append(f"{field}: {a!r} -> {b!r}")
            continue
        if field in ("n_evals", "curve_index"):
            if not np.array_equal(a, b):
                out.append(f"{field}: {a!r} -> {b!r}")
            continue
        a, b = np.asarray(a, float), np.asarray(b, float)
        if not np.allclose(b, a, rtol=rtol, atol=scale_tol * scale, equal_nan=True):
            tiny = np.finfo(float).tiny
            rel = np.max(np.abs(a - b) / np.maximum(np.abs(a), tiny))
            of_scale = np.max(np.abs(a - b)) / max(scale, tiny)
            out.append(f"{field}: {a.tolist()} -> {b.tolist()} (max rel. diff {rel:.3g}, "
                       f"max diff / initial best {of_scale:.3g})")
    return out


# The smallest population some rivals accept: QANA's 10 flocks need two agents
# each, SMO needs its flocks plus two separated agents.
SMALL_POP = {"QANA": 20, "SMO": 12}


def small_pop(name: str, default: int) -> int:
    return max(SMALL_POP.get(name, default), default)
