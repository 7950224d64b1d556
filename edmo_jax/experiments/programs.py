"""The compiled programs of a sweep: one per (algorithm, dimension, problem shape).

A cell's program is `jax.jit(jax.vmap(algo.run))` over its runs
(`cell_program`), compiled per device by `distributed.Blocks`. Compilation is most
of a short sweep's time (docs/benchmarks.md), so three things keep it off the path:

- `compile_cell` keeps each program for the rest of the process (a resumed or
  repeated sweep in the same process does not compile again);
- `compile_cache` turns JAX's persistent compilation cache on while a sweep runs,
  so another process loads the programs instead of compiling them;
- `Programs` compiles a sweep's programs ahead, in a background thread, while the
  cells of the programs already compiled run: XLA's compiler and the execution of
  a program both release the GIL, so the two overlap (a small gain where the
  compiler already uses every core; docs/benchmarks.md).
  The programs are the same ones, so the results are too (tests/test_programs.py).
"""

from __future__ import annotations

import contextlib
import functools
import os
import time
from concurrent import futures
from typing import Any, Callable, Dict, Hashable, Iterator, List, Sequence, Tuple

import jax
import numpy as np

from edmo_jax.experiments import distributed
from edmo_jax.experiments.store import ARRAYS

# A Result's arrays that a cell keeps besides the store's ARRAYS when its problem has
# targets (bbob: COCO's target levels): the first hit of each, per run.
TARGET_ARRAYS = ("target_evals", "target_values")


def cell_program(algo, config):
    """jit(vmap(algo.run)) over key data, the problem and config fixed per program."""
    batched = jax.vmap(algo.run, in_axes=(0, None, None))

    def program(key_data, problem):
        res = batched(jax.random.wrap_key_data(key_data), problem, config)
        return {name: getattr(res, name) for name in ARRAYS + TARGET_ARRAYS
                if getattr(res, name) is not None}

    return program


def leaf_signature(tree) -> tuple:
    """The tree's structure and its leaves' shapes and dtypes: what a program is
    compiled for."""
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    return treedef, tuple((np.shape(x), str(np.asarray(x).dtype) if not hasattr(x, "dtype")
                           else str(x.dtype)) for x in leaves)


_PROGRAMS: Dict[tuple, Any] = {}  # compiled programs of this process, reused across sweeps


def compile_cell(algo, cfg, mesh, kd, prob):
    """The compiled cell program (kept per process: a resumed or repeated sweep in
    the same process does not compile again; across processes JAX's persistent
    compilation cache, which `sweep.run` turns on, does the same)."""
    try:
        key = (algo.module, algo.options, cfg, tuple(d.id for d in mesh.devices.flat), kd.shape,
               leaf_signature(prob))
        hash(key)
    except TypeError:
        key = None
    if key is not None and key in _PROGRAMS:
        return _PROGRAMS[key]
    exe = distributed.Blocks(cell_program(algo, cfg), mesh, kd, prob)
    if key is not None:
        if len(_PROGRAMS) >= 64:
            _PROGRAMS.pop(next(iter(_PROGRAMS)))
        _PROGRAMS[key] = exe
    return exe


class Programs:
    """The programs of a sweep's cells, compiled in the order the cells first need
    them: ahead, by one background thread (`ahead=True`), or when a cell asks.

    `signature(cell)` names a cell's program (cells with one signature share it);
    `compile(cell)` compiles it. `get(cell)` returns (program, compile seconds,
    the id of the cell it was compiled for, seconds this call waited for it); the
    compile seconds are nonzero for that first cell only. `ready_first(cells)`
    yields the cells in their order, except that while programs are still being
    compiled ahead, cells whose program is ready go before those that would wait.
    Nothing but the order in which cells are computed depends on `ahead`.
    """

    def __init__(self, cells: Sequence, signature: Callable[[Any], Hashable],
                 compile: Callable[[Any], Any], ahead: bool = True):
        self._signature = functools.lru_cache(maxsize=None)(signature)  # once per cell
        self._compile = compile
        self._jobs: Dict[Hashable, futures.Future] = {}
        self._firsts: Dict[Hashable, Any] = {}
        for cell in cells:
            self._firsts.setdefault(self._signature(cell), cell)
        self._pool = futures.ThreadPoolExecutor(1, "edmo-compile") if ahead else None
        if ahead:
            for sig, cell in self._firsts.items():
                self._jobs[sig] = self._pool.submit(self._timed, cell)

    def _timed(self, cell) -> Tuple[Any, float]:
        t0 = time.perf_counter()
        exe = self._compile(cell)
        return exe, time.perf_counter() - t0

    def ready(self, cell) -> bool:
        job = self._jobs.get(self._signature(cell))
        return job is not None and job.done()

    def get(self, cell) -> Tuple[Any, float, str, float]:
        sig = self._signature(cell)
        first = self._firsts.setdefault(sig, cell)
        t0 = time.perf_counter()
        if sig not in self._jobs:  # not compiled ahead: compile it now
            self._jobs[sig] = futures.Future()
            self._jobs[sig].set_result(self._timed(cell))
        exe, seconds = self._jobs[sig].result()
        waited = time.perf_counter() - t0
        return exe, seconds if cell == first else 0.0, first.id, waited

    def ready_first(self, cells: Sequence) -> Iterator:
        if self._pool is None:  # compiled on demand: nothing is ready before it is asked for
            yield from cells
            return
        pending: List = list(cells)
        while pending:
            i = next((i for i, c in enumerate(pending) if self.ready(c)), 0)
            yield pending.pop(i)

    def close(self) -> None:
        """Stop compiling programs no cell has asked for yet (after an error)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)

    def __enter__(self) -> "Programs":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


COMPILE_CACHE_ENV = "EDMO_COMPILE_CACHE"  # "0"/"off": no cache; a path: its directory
DEFAULT_COMPILE_CACHE = os.path.join(os.path.expanduser("~"), ".cache", "edmo-jax")


def compile_cache_dir(setting=None):
    """The persistent compilation cache's directory, or None for no cache.

    `setting`: None (`$EDMO_COMPILE_CACHE`, else ~/.cache/edmo-jax), True (the
    default directory), False or "0"/"off"/"false"/"no" (no cache), or a directory.
    The one reading of the setting, for the CLI and for `compile_cache`."""
    if setting is None:
        setting = os.environ.get(COMPILE_CACHE_ENV, "").strip() or None
    if setting is False or (isinstance(setting, str) and
                            setting.lower() in ("0", "off", "false", "no")):
        return None
    return DEFAULT_COMPILE_CACHE if setting in (None, True) else str(setting)


@contextlib.contextmanager
def compile_cache(setting=None):
    """JAX's persistent compilation cache while a sweep runs, so that a second
    process (a resumed sweep, a notebook restarted, another worker) loads the
    programs instead of compiling them again.

    `setting`: as `compile_cache_dir` reads it. A cache the user configured
    (`jax_compilation_cache_dir` set, as the CLI does) is used as it is. Otherwise
    the directory is set on entry and JAX's configuration is restored on exit:
    nothing global changes on import or after the sweep."""
    path = compile_cache_dir(setting)
    if path is None or jax.config.jax_compilation_cache_dir:
        yield jax.config.jax_compilation_cache_dir or None
        return
    from jax.experimental.compilation_cache import compilation_cache as jax_cache
    os.makedirs(path, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    jax_cache.reset_cache()  # a cache found unset by an earlier compilation is read again
    try:
        yield path
    finally:
        jax.config.update("jax_compilation_cache_dir", None)
        jax_cache.reset_cache()
