"""A compact archive of a results directory: exactly what `report` reads, in one file.

    from edmo_jax.experiments import archive, sweep
    arc = archive.pack(sweep.load("out/"))        # in memory, from the cells
    archive.save(arc, "out/archive.npz")           # one file, small enough to commit
    arc = archive.load("out/archive.npz")          # the same object, without the cells

The cells of a sweep hold every run's whole curve and position (megabytes per
cell); a report needs much less. The archive keeps, for the cells that verify:

    per run   best_fitness and the optimum (so the error f - f*), initial_best,
              n_evals, evals_by_phase (zero past the cell's phases), n_nonfinite
              (float64 / int64, as in the cells: tables from an archive equal
              tables from the cells, bit for bit)
    per cell  the convergence band: at BAND_POINTS iterations linearly spaced from
              the first to the last (every iteration of a shorter run), the median
              over runs of the cumulative evaluations and the 25th, 50th and 75th
              percentiles of the best-so-far error (float32; what the plots draw)
    per run   the best-so-far error on a fixed grid of evaluation counts (float32):
              at each grid count g, the error after the last iteration that had
              spent at most g evaluations (the initial population counts, as the
              point (its evaluations, initial_best) before the first iteration);
              NaN where a run had not finished its first step. The grid of a
              dimension: the counts round(10 ** (k / GRID_PER_DECADE)), k integer,
              between the smallest first count and the largest n_evals of the
              dimension, and the sweep's evaluation budget at that dimension when it
              has one (so an evaluation-budget sweep is compared at its budget).
    the sweep the manifest (spec, versions, reference), with as cell entries the
              archived cells' own metadata; the reference of the report that packed
              it; the state of every cell that is not in the archive ("missing" /
              "damaged" and why), for --partial.

A study's archive (`pack(results, positions=True)`, what `studies/` re-evaluate on
the host) also keeps, per run, the final `best_position` (float64, D per run) and
`key_data`, and per cell the mean over runs of the best-so-far curve
(`curve_mean`, float64); `extra` is a JSON dict the writer records with it (its
`kind`, the command line...), so that a report rebuilt from the archive alone is
the one written from the cells (`Archive.extra`, `kind`).

Format: a zip of .npy members (so `np.load` reads it as an .npz), written with
fixed timestamps (the same results give the same bytes), with a member `meta`
(UTF-8 JSON) and a member `sha256`, the checksum of every other member's bytes;
`load` refuses a truncated or altered archive with a one-line ValueError naming it.
The metadata also records each cell's row digest (`rows_sha256`, `row_digest`), so
that metadata edited on its own cannot give a row another cell's name.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import weakref
import zipfile
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from edmo_jax.experiments import files, schema, store
from edmo_jax.experiments.results import Results, read_spec
from edmo_jax.experiments.spec import Budget, Cell, spec_diff

FORMAT = 1
FILE = "archive.npz"
BAND_POINTS = 50
GRID_PER_DECADE = 4
INIT_PHASE = "init"  # the phase whose evaluations are the initial population's
_FIXED_TIME = (1980, 1, 1, 0, 0, 0)  # zip timestamps: the same archive, the same bytes
PER_RUN = ("best_fitness", "initial_best", "n_evals", "n_nonfinite")
STUDY = ("best_position", "key_data", "curve_mean")  # kept by pack(positions=True)


# ---------------------------------------------------------------------- the archive
class Archive:
    """The archived results, read as `sweep.Results` reads a directory (the same
    attributes and accessors: `errors`, `fitness`, `optimum`, `cell`, `has`,
    `complete`, `missing`, `problem`...), plus the convergence band and the
    evaluation grid."""

    def __init__(self, arrays: Dict[str, np.ndarray], meta: dict, path: str = "",
                 reference: Optional[str] = None):
        self.arrays, self.meta, self.root = arrays, meta, path
        self.manifest = meta["manifest"]
        self.spec = self.manifest["spec"]
        read_spec(self, self.spec, reference, path or "the archive")
        self.reference = (reference or meta.get("reference") or self.manifest.get("reference")
                          or self.labels[0])
        self.name = self.manifest.get("name", "")
        self.extra = meta.get("extra", {})
        self.kind = self.extra.get("kind", "sweep")
        self.positions = "best_position" in arrays
        self._row = {cid: i for i, cid in enumerate(meta["cells"])}
        self._grids = {int(d): np.asarray(g, dtype=np.int64) for d, g in meta["grids"].items()}

    def _index(self, label: str, function: int, dim: int) -> int:
        cid = Cell(label, self.suite, function, dim).id
        if cid not in self._row:
            state, why = self.status(label, function, dim)
            raise ValueError(f"cell {cid} of {self.root or 'the archive'} is {state}" +
                             (f": {why}" if why else "") + "; run the sweep again to "
                             "compute it, then rebuild the report from its directory")
        return self._row[cid]

    # Results' interface
    problem = Results.problem  # rebuilt from the spec, as for the cells

    def dim_of(self, function: int) -> int:
        dims = [d for f, d in self.problems if f == function]
        if len(dims) != 1:
            raise ValueError(f"function {function} has dimensions {dims} in this sweep")
        return dims[0]

    def status(self, label: str, function: int, dim: int) -> Tuple[str, str]:
        cid = Cell(label, self.suite, function, dim).id
        if cid in self._row:
            return "done", ""
        state, why = self.meta["status"].get(cid, ("missing", ""))
        return state, why

    def has(self, label: str, function: int, dim: int) -> bool:
        return Cell(label, self.suite, function, dim).id in self._row

    missing = Results.missing  # over this archive's own `status`

    def complete(self, dim: int) -> Tuple[Tuple[str, ...], Tuple[int, ...]]:
        fns = tuple(f for f in self.functions if all(self.has(a, f, dim) for a in self.labels))
        return self.labels, fns

    def cell(self, label: str, function: int, dim: int) -> Tuple[dict, dict]:
        """The per-run arrays of a cell and its metadata (no curves; a study's
        archive adds best_position (R, D), key_data and curve_mean (T,))."""
        i = self._index(label, function, dim)
        meta = self.manifest["cells"][Cell(label, self.suite, function, dim).id]
        n_phases = len(meta.get("phases", ())) or self.arrays["evals_by_phase"].shape[2]
        arrays = {k: self.arrays[k][i] for k in PER_RUN}
        arrays["evals_by_phase"] = self.arrays["evals_by_phase"][i, :, :n_phases]
        if self.positions:
            arrays["best_position"] = self.arrays["best_position"][i, :, :dim]
            arrays["key_data"] = self.arrays["key_data"][i]
            t = self.arrays["band_iteration"][i].max()  # the curve's length (`_band`)
            arrays["curve_mean"] = self.arrays["curve_mean"][i, :t]
        return arrays, meta

    def optimum(self, label: str, function: int, dim: int) -> float:
        return float(self.arrays["optimum"][self._index(label, function, dim)])

    def fitness(self, label: str, function: int, dim: int) -> np.ndarray:
        return self.arrays["best_fitness"][self._index(label, function, dim)]

    def errors(self, label: str, function: int, dim: int) -> np.ndarray:
        """Final error f - f* per run (float64, as `Results.errors`)."""
        return self.fitness(label, function, dim) - self.optimum(label, function, dim)

    def n_evals(self, label: str, function: int, dim: int) -> np.ndarray:
        return self.arrays["n_evals"][self._index(label, function, dim)]

    # the archive's own
    def band(self, label: str, function: int, dim: int):
        """(iterations, median evaluations, q25, median, q75 of the error) at the
        band's iterations (1-based)."""
        i = self._index(label, function, dim)
        it = self.arrays["band_iteration"][i]
        n = int(np.count_nonzero(it))
        evals, q25, q50, q75 = self.arrays["band"][i, :, :n]
        return it[:n], evals, q25, q50, q75

    def grid(self, dim: int) -> np.ndarray:
        """The evaluation counts at which every run's best-so-far error is kept."""
        return self._grids[dim]

    def at_evaluations(self, label: str, function: int, dim: int,
                       evals: float) -> Tuple[Optional[int], np.ndarray]:
        """(g, errors): every run's best-so-far error at g, the last grid count
        <= `evals` (None and NaNs when the grid starts above `evals`)."""
        grid = self.grid(dim)
        k = int(np.searchsorted(grid, evals, side="right")) - 1
        i = self._index(label, function, dim)
        if k < 0:
            return None, np.full(self.runs, np.nan)
        return int(grid[k]), self.arrays["grid_error"][i, :, k].astype(np.float64)


# --------------------------------------------------------------------------- pack
def _band(curve: np.ndarray, evals: np.ndarray, optimum: float, points: int):
    t = curve.shape[1]
    it = np.unique(np.round(np.linspace(1, t, min(points, t))).astype(np.int64))
    err = curve[:, it - 1] - optimum
    q25, q50, q75 = np.percentile(err, [25, 50, 75], axis=0)
    return it, np.stack([np.median(evals[:, it - 1], axis=0), q25, q50, q75])


def _steps(arrays: dict, meta: dict, optimum: float) -> Tuple[np.ndarray, np.ndarray]:
    """Every run's (cumulative evaluations, best-so-far error) after the initial
    population (when the cell names its init phase) and after each iteration."""
    counts = np.asarray(arrays["evals"], dtype=np.int64)
    errors = np.asarray(arrays["curve"], dtype=np.float64) - optimum
    phases = list(meta.get("phases", ()))
    if INIT_PHASE in phases:
        init = np.asarray(arrays["evals_by_phase"])[:, phases.index(INIT_PHASE)]
        counts = np.concatenate([init[:, None].astype(np.int64), counts], axis=1)
        first = np.asarray(arrays["initial_best"], dtype=np.float64) - optimum
        errors = np.concatenate([first[:, None], errors], axis=1)
    return counts, errors


def evaluation_grid(lo: int, hi: int, budget: Optional[int] = None,
                    per_decade: int = GRID_PER_DECADE) -> np.ndarray:
    """round(10 ** (k / per_decade)) within [lo, hi], and `budget` when inside."""
    lo, hi = max(int(lo), 1), max(int(hi), 1)
    ks = range(math.floor(per_decade * math.log10(lo)), math.ceil(per_decade *
                                                                  math.log10(hi)) + 1)
    pts = {int(round(10 ** (k / per_decade))) for k in ks}
    if budget is not None:
        pts.add(int(budget))
    return np.array(sorted(p for p in pts if lo <= p <= hi), dtype=np.int64)


def row_digest(arrays: Dict[str, np.ndarray], row: int) -> str:
    """sha256 of one cell's row of every array (name, dtype, shape and bytes): the
    archive records it per cell id (`rows_sha256`), so that rows and cell names cannot
    part (a reordered `cells` list would give each cell another's results)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name][row])
        h.update(f"{name}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _with_row_digests(meta: dict, arrays: Dict[str, np.ndarray]) -> dict:
    return {**meta, "rows_sha256": {cid: row_digest(arrays, i)
                                    for i, cid in enumerate(meta["cells"])}}


def _at_grid(counts: np.ndarray, errors: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """(R, len(grid)): the error after the last step with counts <= g (NaN: none)."""
    k = np.sum(counts[:, None, :] <= grid[None, :, None], axis=2) - 1  # counts ascend
    vals = np.take_along_axis(errors, np.maximum(k, 0), axis=1)
    return np.where(k >= 0, vals, np.nan)


def _empty(cells: int, runs: int, phases: int, band: int, grid: int) -> Dict[str, np.ndarray]:
    """A report archive's arrays for `cells` cells, before they are filled: zero
    counts, NaN bands and grid errors (past a shorter band or grid they stay so)."""
    C, R = cells, runs
    return {"optimum": np.zeros(C), "best_fitness": np.zeros((C, R)),
            "initial_best": np.zeros((C, R)), "n_evals": np.zeros((C, R), np.int64),
            "n_nonfinite": np.zeros((C, R), np.int64),
            "evals_by_phase": np.zeros((C, R, phases), np.int64),
            "band_iteration": np.zeros((C, band), np.int32),
            "band": np.full((C, 4, band), np.nan, np.float32),
            "grid_error": np.full((C, R, grid), np.nan, np.float32)}


def pack(results, band_points: int = BAND_POINTS, positions: bool = False,
         extra: Optional[dict] = None) -> Archive:
    """The archive of a `sweep.Results` (the cells that verify), in memory;
    `positions`: also what the studies re-evaluate (`STUDY`); `extra`: a JSON
    dict recorded with it (`Archive.extra`)."""
    done = [(a, f, d) for f, d in results.problems for a in results.labels
            if results.has(a, f, d)]
    status = {c.id: [state, why] for c, state, why in results.missing()}
    cells = {key: results.cell(*key) for key in done}
    opts = {key: results.optimum(*key) for key in done}
    steps = {key: _steps(*cells[key], opts[key]) for key in done}
    budget = Budget(**results.spec["budget"])
    grids = {}
    for d in results.dims:
        at = [steps[k] for k in done if k[2] == d]
        if at:
            grids[d] = evaluation_grid(min(int(c[:, 0].min()) for c, _ in at),
                                       max(int(c[:, -1].max()) for c, _ in at),
                                       budget.max_evals_at(d))
    C, R = len(done), results.runs
    G = max([len(g) for g in grids.values()] + [1])
    P = max([np.shape(cells[k][0]["evals_by_phase"])[1] for k in done] + [1])
    bands = {k: _band(np.asarray(cells[k][0]["curve"], np.float64),
                      np.asarray(cells[k][0]["evals"], np.float64), opts[k], band_points)
             for k in done}
    K = max([len(it) for it, _ in bands.values()] + [1])
    arrays = _empty(C, R, P, K, G)
    arrays["optimum"][:] = [opts[k] for k in done]
    for i, k in enumerate(done):
        a = cells[k][0]
        for name in PER_RUN:
            arrays[name][i] = a[name]
        ebp = np.asarray(a["evals_by_phase"])
        arrays["evals_by_phase"][i, :, :ebp.shape[1]] = ebp
        it, band = bands[k]
        arrays["band_iteration"][i, :len(it)] = it
        arrays["band"][i, :, :len(it)] = band
        g = grids[k[2]]
        arrays["grid_error"][i, :, :len(g)] = _at_grid(*steps[k], g)
    if positions:
        arrays.update(_study_arrays([cells[k][0] for k in done], R))
    manifest = dict(results.manifest)
    manifest["cells"] = {Cell(a, results.suite, f, d).id: cells[(a, f, d)][1]
                         for a, f, d in done}
    meta = {"format": FORMAT, "manifest": manifest,
            "cells": [Cell(a, results.suite, f, d).id for a, f, d in done],
            "status": status, "grids": {str(d): g.tolist() for d, g in grids.items()},
            "reference": results.reference,
            "band_points": band_points, "grid_per_decade": GRID_PER_DECADE}
    if extra is not None:
        meta["extra"] = extra
    meta = _with_row_digests(meta, arrays)
    # Through JSON once (keys sorted, as `save` writes them), so an archive in
    # memory equals the same archive loaded, down to the order of its dicts.
    meta = json.loads(json.dumps(meta, default=store.json_default, sort_keys=True))
    return Archive(arrays, meta, getattr(results, "root", ""), results.reference)


def _study_arrays(cells: List[dict], runs: int) -> Dict[str, np.ndarray]:
    """best_position (C, R, max D; NaN past a cell's D), key_data (C, R, K) and
    curve_mean (C, max T; NaN past a cell's T) of the cells' arrays."""
    C = len(cells)
    D = max([np.shape(a["best_position"])[1] for a in cells] + [1])
    T = max([np.shape(a["curve"])[1] for a in cells] + [1])
    K = max([np.shape(a["key_data"])[1] for a in cells] + [1])
    out = {"best_position": np.full((C, runs, D), np.nan),
           "key_data": np.zeros((C, runs, K), np.uint32),
           "curve_mean": np.full((C, T), np.nan)}
    for i, a in enumerate(cells):
        x = np.asarray(a["best_position"])
        out["best_position"][i, :, :x.shape[1]] = x
        out["key_data"][i] = a["key_data"]
        mean = np.asarray(a["curve"]).mean(axis=0)
        out["curve_mean"][i, :len(mean)] = mean
    return out


_PACKED: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def of(results, positions: bool = False) -> Archive:
    """`results` as an archive: itself, or a `sweep.Results` packed (once);
    `positions`: one that keeps what the studies re-evaluate."""
    if isinstance(results, Archive):
        if positions and not results.positions:
            raise ValueError(f"{results.root or 'the archive'} keeps no final positions "
                             "(a report's archive); a study writes its own (`edmo "
                             "engineering` / `edmo uav`), or rebuild it from the results "
                             "directory")
        return results
    packed = _PACKED.setdefault(results, {})
    if positions not in packed:
        packed[positions] = pack(results, positions=positions)
    return packed[positions]


# -------------------------------------------------------------------------- merge
def part(results: Results) -> Archive:
    """The archive of a results directory, as a part of a `merge`. A part may lack
    cells (another job computes them), but one holding a damaged cell, or the file
    of a cell that is not its spec's (a manifest edited, or a cell of another
    sweep), is refused with a one-line ValueError: running the sweep again sets
    such cells aside and computes them."""
    damaged = [(c.id, why) for c, state, why in results.missing() if state == "damaged"]
    if damaged:
        raise ValueError(f"{results.root}: cell {damaged[0][0]} is damaged ({damaged[0][1]}); "
                         "run the sweep again to set it aside and compute it, then merge")
    ids = {Cell(a, results.suite, f, d).id for f, d in results.problems for a in results.labels}
    folder = os.path.join(results.root, store.CELLS)
    stray = sorted(n for n in os.listdir(folder) if n.endswith(".json")
                   and n[:-len(".json")] not in ids) if os.path.isdir(folder) else []
    if stray:
        raise ValueError(f"{folder}/{stray[0]} is not a cell of the sweep in "
                         f"{os.path.join(results.root, store.MANIFEST)} (its spec names "
                         "other cells); restore the manifest, or move the cell away")
    return pack(results)


def merge(archives: List[Archive]) -> Archive:
    """One archive of the cells of several archives of the same sweep (the same
    spec: the parts of a job array split with `sweep.run(functions=...)`, or a
    partial report's archive and the rest computed later). It equals the archive
    packed from one directory holding all those cells (tests/test_archive.py): the
    evaluation grid of a dimension spans every part's, and a part's runs are read at
    a count outside its own grid as `pack` would (NaN below its first count, the
    final error above its last). A cell in two parts must be the same cell (its
    recorded sha256); the manifest is the first part's, with every part's versions
    under `merged_from`."""
    if not archives:
        raise ValueError("merge needs at least one archive")
    first = archives[0]
    for arc in archives:
        name = arc.root or "an archive"
        if arc.kind != "sweep" or arc.positions:
            raise ValueError(f"{name} is a {arc.kind!r} study's archive; only sweep "
                             "archives (a report's) merge")
        if arc.manifest["spec"] != first.manifest["spec"]:
            keys = spec_diff(arc.spec, first.spec)
            raise ValueError(f"{name} is of another sweep than {first.root or 'the first'} "
                             f"(its spec differs in {keys}); only parts of one sweep merge")
        for key in ("band_points", "grid_per_decade", "format"):
            if arc.meta[key] != first.meta[key]:
                raise ValueError(f"{name} has {key} {arc.meta[key]}, the first "
                                 f"{first.meta[key]}; rebuild both with this code")
    source = {}  # cell id -> (archive, row)
    for arc in archives:
        for cid, row in arc._row.items():
            if cid in source:
                other = source[cid][0]
                sha = other.manifest["cells"][cid].get("sha256")
                if sha is None or sha != arc.manifest["cells"][cid].get("sha256"):
                    raise ValueError(f"cell {cid} differs between {other.root} and {arc.root}; "
                                     "a merge takes each cell from one computation")
                continue
            source[cid] = (arc, row)
    suite, runs = first.suite, first.runs
    order = [Cell(a, suite, f, d).id for f, d in first.problems for a in first.labels
             if Cell(a, suite, f, d).id in source]
    budget = Budget(**first.spec["budget"])
    grids = {}
    for d in first.dims:
        parts = [arc.grid(d) for arc in archives if d in arc._grids and len(arc.grid(d))]
        if parts:
            grids[d] = evaluation_grid(min(int(g[0]) for g in parts),
                                       max(int(g[-1]) for g in parts), budget.max_evals_at(d))
    C = len(order)
    G = max([len(g) for g in grids.values()] + [1])
    P = max(arc.arrays["evals_by_phase"].shape[2] for arc in archives)
    K = max(arc.arrays["band"].shape[2] for arc in archives)
    arrays = _empty(C, runs, P, K, G)
    for i, cid in enumerate(order):
        arc, row = source[cid]
        for k in ("optimum",) + PER_RUN:
            arrays[k][i] = arc.arrays[k][row]
        ebp = arc.arrays["evals_by_phase"][row]
        arrays["evals_by_phase"][i, :, :ebp.shape[1]] = ebp
        k_band = arc.arrays["band"].shape[2]
        arrays["band_iteration"][i, :k_band] = arc.arrays["band_iteration"][row]
        arrays["band"][i, :, :k_band] = arc.arrays["band"][row]
        dim = arc.manifest["cells"][cid]["dim"]
        own, grid = arc.grid(dim), grids[dim]
        if not len(own):
            raise ValueError(f"{arc.root}: no evaluation grid at D = {dim}; rebuild it "
                             "from its results directory with this code")
        values = arc.arrays["grid_error"][row, :, :len(own)]
        # the last step with counts <= g: past every step of this part's runs (g above
        # its grid) the final error, before its first step (below) none
        final = (arc.arrays["best_fitness"][row] - arc.arrays["optimum"][row]).astype(np.float32)
        at = np.searchsorted(own, grid)
        found = (at < len(own)) & (own[np.minimum(at, len(own) - 1)] == grid)
        out = np.where(grid[None, :] > own[-1], final[:, None], np.float32(np.nan))
        out[:, found] = values[:, at[found]]
        arrays["grid_error"][i, :, :len(grid)] = out
    manifest = dict(first.manifest)
    manifest["cells"] = {cid: source[cid][0].manifest["cells"][cid] for cid in order}
    manifest["merged_from"] = [{"archive": arc.root, "created": arc.manifest.get("created"),
                                "versions": arc.manifest.get("versions")} for arc in archives]
    status = {}
    for arc in archives:
        for cid, why in arc.meta["status"].items():
            if cid not in source and (cid not in status or status[cid][0] == "missing"):
                status[cid] = why
    meta = {"format": FORMAT, "manifest": manifest, "cells": order, "status": status,
            "grids": {str(d): g.tolist() for d, g in grids.items()},
            "reference": first.meta.get("reference"),
            "band_points": first.meta["band_points"],
            "grid_per_decade": first.meta["grid_per_decade"]}
    meta = _with_row_digests(meta, arrays)
    meta = json.loads(json.dumps(meta, default=store.json_default, sort_keys=True))
    return Archive(arrays, meta, "", first.reference)


# ------------------------------------------------------------------ save and load
def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(a), allow_pickle=False)
    return buf.getvalue()


def _checksum(members: Dict[str, bytes]) -> str:
    h = hashlib.sha256()
    for name in sorted(members):
        h.update(name.encode() + b"\0" + len(members[name]).to_bytes(8, "little"))
        h.update(members[name])
    return h.hexdigest()


def write_npz(path: str, arrays: Dict[str, np.ndarray], meta, root: Optional[str] = None) -> str:
    """`arrays` and the JSON `meta` as a zip of .npy members (`np.load` reads it) with
    fixed timestamps and a `sha256` member, the checksum of the others: the same
    contents, the same bytes. Written by `files.write` (a temporary name, then
    renamed; never through a link, never outside `root`, default the file's folder)."""
    members = {f"{k}.npy": _npy(v) for k, v in sorted(arrays.items())}
    members["meta.npy"] = _npy(np.frombuffer(json.dumps(
        meta, sort_keys=True, separators=(",", ":")).encode(), dtype=np.uint8))
    members["sha256.npy"] = _npy(np.frombuffer(_checksum(members).encode(), dtype=np.uint8))

    def write(fh):
        with zipfile.ZipFile(fh, "w") as z:
            for name, data in members.items():
                info = zipfile.ZipInfo(name, date_time=_FIXED_TIME)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                z.writestr(info, data, compresslevel=9)

    files.write(path, write, root or os.path.dirname(os.path.abspath(path)))
    return path


def read_npz(path: str, bad: Callable[[str], Exception]) -> Tuple[Dict[str, np.ndarray], object]:
    """(arrays, meta) of a file `write_npz` wrote; an unreadable, altered or foreign
    file raises `bad(why)`."""
    try:
        with zipfile.ZipFile(path) as z:
            members = {i.filename: z.read(i.filename) for i in z.infolist()}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as e:
        raise bad(f"not a readable archive ({type(e).__name__}: {e}); truncated?") from None
    except Exception as e:  # noqa: BLE001  (zlib errors on corrupted data)
        raise bad(f"not a readable archive ({type(e).__name__}: {e})") from None
    if "sha256.npy" not in members or "meta.npy" not in members:
        raise bad("not an edmo results archive (no meta or sha256 member)")
    try:
        def read(name):
            return np.lib.format.read_array(io.BytesIO(members[name]), allow_pickle=False)
        recorded = bytes(read("sha256.npy")).decode()
        if _checksum({k: v for k, v in members.items() if k != "sha256.npy"}) != recorded:
            raise bad("its contents do not match the checksum it records (altered or "
                      "damaged)")
        meta = json.loads(bytes(read("meta.npy")).decode())
        arrays = {k[:-4]: read(k) for k in members if k not in ("meta.npy", "sha256.npy")}
    except ValueError as e:
        if str(e).startswith(path):
            raise
        raise bad(f"a member cannot be read ({e})") from None
    return arrays, meta


def save(arc: Archive, path: str, root: Optional[str] = None) -> str:
    """Write `arc` to `path` (`write_npz`); returns `path`."""
    return write_npz(path, arc.arrays, arc.meta, root)


def load(path: str, reference: Optional[str] = None) -> Archive:
    """The archive at `path`; a damaged or foreign file, or metadata that does not
    fit `schema.ARCHIVE` and its arrays, is a one-line ValueError."""
    def bad(why):
        return ValueError(f"{path}: {why}; rebuild it with `edmo report` from the "
                          "results directory, or restore it from the repository")

    arrays, meta = read_npz(path, bad)
    if isinstance(meta, dict) and meta.get("format") != FORMAT:
        raise bad(f"archive format {meta.get('format')!r}, this code reads {FORMAT}")
    schema.archive(path, meta, arrays)
    return Archive(arrays, meta, path, reference)


def keep(arc: Archive, folder: str) -> Archive:
    """`arc` saved as `folder`/archive.npz (unless it is that file) and read back:
    what a study's report is written from, so that it rebuilds from the file alone."""
    path = os.path.join(folder, FILE)
    if not (arc.root and os.path.isfile(arc.root) and os.path.exists(path)
            and os.path.samefile(path, arc.root)):
        save(arc, path)
    return load(path)


def locate(path: str) -> Optional[str]:
    """The archive a report source names: `path` itself when it is a file, or the
    archive a folder holds when it holds no cell; None for a results directory."""
    if os.path.isfile(path):
        return path
    candidate = os.path.join(path, FILE)
    return candidate if os.path.isfile(candidate) and not store.holds_cells(path) else None
