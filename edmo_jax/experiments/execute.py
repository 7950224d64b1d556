"""Execution: a sweep run cell by cell into its store, resumable, on every device.

A cell is one (algorithm, function, dimension): all its runs are one compiled call,
`jax.jit(jax.vmap(algo.run, in_axes=(0, None, None)))`, with the runs axis laid out
over the devices of `edmo_jax.experiments.distributed`; its programs come from
`edmo_jax.experiments.programs`, and the problems of one dimension share them
(`edmo_jax.experiments.bundling`) unless the sweep says otherwise. Bad input is
refused before anything is written (`check`).
"""

from __future__ import annotations

import functools
import os
import re
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from edmo_jax import algorithms as algorithms_mod
from edmo_jax.experiments import claims, distributed, provenance
from edmo_jax.experiments.bundling import bundle
from edmo_jax.experiments.programs import (Programs, cell_program, compile_cache, compile_cell,
                                           leaf_signature)
from edmo_jax.experiments.spec import Cell, Sweep, config_json, problem_tag, run_keys
from edmo_jax.experiments.store import Store


class Progress:
    """A plain-text progress bar with an ETA on stderr (one line per cell when
    stderr is not a terminal)."""

    def __init__(self, total: int, skipped: int = 0, stream=None, enabled: bool = True,
                 width: int = 24):
        self.total, self.done, self.width = total, skipped, width
        self.stream = stream or sys.stderr
        self.enabled = enabled and distributed.is_main()
        self.start = time.perf_counter()
        self.done_here = 0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        if skipped and self.enabled:
            self.stream.write(f"resuming: {skipped}/{total} cells already done\n")

    @staticmethod
    def _fmt(s: float) -> str:
        s = int(round(s))
        return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"

    def update(self, what: str) -> None:
        self.done += 1
        self.done_here += 1
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        left = self.total - self.done
        eta = elapsed / self.done_here * left
        fill = int(self.width * self.done / max(self.total, 1))
        line = (f"[{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.total} cells  "
                f"elapsed {self._fmt(elapsed)}  ETA {self._fmt(eta)}  {what}")
        if self.tty:
            self.stream.write("\r" + line.ljust(110) + ("\n" if left == 0 else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def configs(sweep: Sweep, dim: int) -> Dict[str, Tuple[Any, Any]]:
    """label -> (Algorithm, Config) at `dim`; raises for unknown names or options."""
    out = {}
    b = sweep.budget
    for a in sweep.algorithms:
        algo = algorithms_mod.get(a.algorithm)
        try:
            cfg = algo.config(pop_size=b.pop_size, max_iters=b.max_iters,
                              max_evals=b.max_evals_at(dim), **dict(a.options))
        except TypeError as e:
            raise ValueError(f"{a.label}: bad option for {a.algorithm}: {e}") from None
        except ValueError as e:
            raise ValueError(f"{a.label} at D = {dim}: {e}") from None
        out[a.label] = (algo, cfg)
    return out


def run(sweep: Sweep, out_dir: str, *, n_devices: Optional[int] = None,
        progress: bool = True, callback: Optional[Callable[[Cell, dict], None]] = None,
        stream=None, shared: bool = False,
        claim_timeout_s: float = claims.TIMEOUT_S, cache=None,
        labels: Optional[Sequence[str]] = None, functions: Optional[Sequence[int]] = None,
        compile_ahead: bool = True) -> Store:
    """Run (or resume) `sweep` into `out_dir`; returns the store.

    `labels`, `functions`: compute only the cells of these algorithm labels and/or
    function numbers in this call (the others stay missing, for a later call or
    another directory whose archive `archive.merge` joins to this one's; the spec,
    and so every shared program and result, is the whole sweep's). Each
    cell's json records the code (`git_state`) that computed it, so a directory
    filled by calls at several commits says which cell came from which.

    `cache`: JAX's persistent compilation cache during the sweep (`compile_cache`:
    default on, in `$EDMO_COMPILE_CACHE` or ~/.cache/edmo-jax; False turns it off;
    a cache the user configured is used as it is).

    `compile_ahead` (default True): one background thread compiles the sweep's
    programs while the cells of those already compiled run, and those cells go
    first (`programs.Programs`); the results are the same, only the order of the
    cells' computation changes. Off for shared workers and jax.distributed.

    `n_devices`: how many local devices carry the runs axis (default all).
    `callback(cell, meta)` is called after each cell this process writes.

    `shared=True`: this process is one of several independent workers on `out_dir`
    (SLURM array tasks, shells; see `claims`). Each cell is claimed before it is
    computed, so no cell is computed twice; cells claimed by live workers are left
    to them; the worker waits, polling, until every cell is done, and takes over a
    claim that expires (`claim_timeout_s` without a heartbeat, or a dead pid of
    this host). The manifest is merged, never overwritten. The returned store's
    `completed_here` is true in exactly one worker: the one whose manifest update
    completed the sweep (the CLI writes the report there). Opt-in: it leaves
    claim files while running, trusts the hosts' clocks to `claim_timeout_s`, and
    cannot be combined with `jax.distributed` (whose processes share each cell).

    Everything is checked before anything is written (`check`): a sweep that fails
    on bad input leaves `out_dir` as it was. On resume, damaged cells are named on
    `stream` (default stderr), set aside in cells/damaged/ and computed again.
    """
    if shared and jax.process_count() > 1:
        raise ValueError("shared=True is for independent processes; with jax.distributed "
                         "all processes compute every cell together (use one or the other)")
    with compile_cache(cache):
        return _run(sweep, out_dir, n_devices, progress, callback, stream, shared,
                    claim_timeout_s, labels, functions, compile_ahead)


def _run(sweep, out_dir, n_devices, progress, callback, stream, shared,
         claim_timeout_s, labels=None, functions=None, compile_ahead=True) -> Store:
    pairs = sweep.problems()
    for what, chosen, valid in (("labels", labels, [a.label for a in sweep.algorithms]),
                                ("functions", functions, sorted({f for f, _ in pairs}))):
        unknown = sorted(set(chosen) - set(valid)) if chosen is not None else []
        if unknown:
            raise ValueError(f"{what} {unknown} are not in the sweep; valid {what}: {valid}")
    dims = sorted({d for _, d in pairs})
    all_configs = {d: configs(sweep, d) for d in dims}  # fail early, write nothing
    built = {p: sweep.build(*p) for p in pairs}
    # Shared programs only among problems of one shape (one dimension).
    shared_programs = dict(built)
    for d in dims:
        group = [p for p in pairs if p[1] == d]
        if sweep.share_compiled and len(group) > 1:
            shared_programs.update(zip(group, bundle([built[p] for p in group])))
    mesh = distributed.run_mesh(n_devices)
    check(all_configs, built)
    store = Store.open(out_dir, sweep, shared=shared)
    cells = sweep.cells()
    if labels is not None:
        cells = [c for c in cells if c.label in set(labels)]
    if functions is not None:
        cells = [c for c in cells if c.function in set(functions)]
    code = provenance.git_state(provenance.versions())
    done = distributed.broadcast_from_main(np.array(
        store.reconcile(cells, stream) if distributed.is_main() else [0] * len(cells),
        dtype=np.int32)).astype(bool)
    n_pad = distributed.padded(sweep.runs, mesh)
    bar = Progress(len(cells), int(done.sum()), stream=stream, enabled=progress)
    todo = [c for c, d in zip(cells, done) if not d]

    def signature(cell: Cell) -> tuple:
        problem = shared_programs[cell.function, cell.dim]
        return cell.label, cell.dim, mesh.devices.size, leaf_signature(problem)

    def compile_for(cell: Cell):
        algo, cfg = all_configs[cell.dim][cell.label]
        return compile_cell(algo, cfg, mesh, run_keys(sweep.seed, cell.suite, cell.function,
                                                      cell.dim, n_pad),
                            shared_programs[cell.function, cell.dim])

    # Compiled ahead only where this process alone picks the order of its cells:
    # not across jax.distributed's processes (they compute each cell together, in
    # one order), nor among shared workers (each claims cells as it goes).
    programs = Programs(todo, signature, compile_for,
                        ahead=compile_ahead and not shared and jax.process_count() == 1)

    def compute(cell: Cell) -> Tuple[Dict[str, np.ndarray], dict]:
        original = built[cell.function, cell.dim]
        problem = shared_programs[cell.function, cell.dim]
        algo, cfg = all_configs[cell.dim][cell.label]
        key_data = run_keys(sweep.seed, cell.suite, cell.function, cell.dim, n_pad)
        exe, compile_s, compiled_by, waited_s = programs.get(cell)
        t1 = time.perf_counter()
        out = exe(key_data, problem)
        run_s = time.perf_counter() - t1
        arrays = {name: np.asarray(v)[: sweep.runs] for name, v in out.items()}
        arrays["key_data"] = key_data[: sweep.runs]
        phases = list(getattr(algo, "phases", ()))
        meta = {
            "cell": cell.id, "label": cell.label, "algorithm": algo.name,
            "suite": cell.suite, "function": cell.function, "dim": cell.dim,
            "problem": original.name, "optimum": original.optimum, "runs": sweep.runs,
            "seed_tag": problem_tag(cell.suite, cell.function, cell.dim),
            "config": config_json(cfg), "phases": phases,
            "n_evals": {"min": int(arrays["n_evals"].min()), "max": int(arrays["n_evals"].max()),
                        "mean": float(arrays["n_evals"].mean())},
            "evals_by_phase": dict(zip(phases, arrays["evals_by_phase"].sum(0).tolist())),
            "iterations": int(arrays["curve"].shape[1]),
            "compile_s": round(compile_s, 3), "run_s": round(run_s, 3),
            "compiled_by": compiled_by, "compile_wait_s": round(waited_s, 3),
            "shared_program": problem is not original,
            "devices": int(mesh.devices.size), "processes": jax.process_count(),
            "device_kind": mesh.devices.flat[0].device_kind,
            "padded_runs": n_pad, "code": code,
        }
        if shared:
            meta["worker"] = f"{claims.HOST}:{os.getpid()}"
        return arrays, meta

    def finish(cell: Cell, meta: dict) -> None:
        bar.update(f"{cell.label} {cell.suite} F{cell.function} D{cell.dim}")
        if callback is not None:
            callback(cell, meta)

    with programs:
        if shared:
            _work_shared(store, todo, cells, compute, finish, claim_timeout_s, stream)
            return store
        for cell in programs.ready_first(todo):
            arrays, meta = compute(cell)
            if distributed.is_main():
                store.write_cell(cell, arrays, meta)
            finish(cell, meta)
    return store


def _work_shared(store: Store, pending: List[Cell], cells: List[Cell], compute, finish,
                 timeout_s: float, stream) -> None:
    """The loop of one worker on a shared directory (see `run`): claim a pending
    cell, check it is still not done, compute it with a heartbeat, write it;
    skip cells that live workers hold; poll until every cell is done."""
    ids = {c.id for c in cells}

    def completes(save) -> bool:  # whether this save turned the manifest complete
        store.merged_before = None
        save()
        before = store.merged_before
        return before is not None and not ids <= before and ids <= set(store.manifest["cells"])

    poll_s = min(2.0, timeout_s / 20)
    while pending:
        held_by_others = []
        for cell in pending:
            if store.is_done(cell):  # another worker wrote it
                continue
            claim = claims.try_claim(store.cell_path(cell, "claim"), store.root, timeout_s)
            if claim is None:
                held_by_others.append(cell)
                continue
            try:
                store.refresh()  # its last writer's manifest entry, before judging it
                if store.is_done(cell):  # written between the check and the claim
                    continue
                with claim.heartbeat(timeout_s / 10):
                    arrays, meta = compute(cell)
                if not claim.held():  # taken over: this worker was presumed dead
                    (stream or sys.stderr).write(f"cell {cell.id}: claim taken over by "
                                                 "another worker; not writing it\n")
                    continue
                store.completed_here |= completes(
                    functools.partial(store.write_cell, cell, arrays, meta))
                finish(cell, meta)
            finally:
                claim.release()
        pending = held_by_others
        if pending:
            time.sleep(poll_s)
    # Every cell is done; entries lost with a worker killed between its cell and
    # its manifest update come back from the cells' own json.
    store.refresh()
    store.completed_here |= completes(lambda: store.reconcile(cells, stream))


def check(all_configs: Dict[int, Dict[str, Tuple[Any, Any]]],
          built: Dict[Tuple[int, int], Any]) -> None:
    """Trace (not compile) every algorithm's program once per dimension, and every
    objective once, so that bad input raises here, before a file is written.
    `built` maps (function, dim) to its problem."""
    kd = jax.ShapeDtypeStruct((1, 2), jnp.uint32)
    for dim in sorted({d for _, d in built}):
        problems_at = [p for (_, d), p in built.items() if d == dim]
        x = jax.ShapeDtypeStruct((dim,), jnp.asarray(problems_at[0].lower).dtype)
        for p in problems_at:
            jax.eval_shape(p, x)  # e.g. a vector-valued objective
        for label, (algo, cfg) in all_configs[dim].items():
            try:
                jax.eval_shape(cell_program(algo, cfg), kd, problems_at[0])
            except ValueError as e:
                raise ValueError(f"{label} at D = {dim}: {e}") from None
            except OverflowError as e:  # a size derived from an option, round(rate * N)
                why = re.sub(r"\d{12,}", lambda m: f"{m.group()[:3]}...({len(m.group())} "
                             "digits)", str(e).split("\n")[0])
                raise ValueError(f"{label} at D = {dim}: a size derived from its options "
                                 f"overflows an integer of the program ({why}); give "
                                 "smaller option values") from None

