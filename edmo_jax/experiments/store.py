"""The store: a results directory, written cell by cell, that verifies and resumes.

Open formats, every file written to a temporary name and then renamed
(`files.write`: never through a symbolic link, never outside the directory), so
a killed sweep leaves only whole files:

    manifest.json              the sweep's spec, package versions, devices, and per
                               cell: seeds tag, evaluation counts, compile and wall
                               times (and how long the cell waited for a program
                               compiled ahead), the sha256 of its npz and of its
                               run keys
    cells/<cell>.npz           best_fitness (R,), best_position (R, D), curve (R, T),
                               evals (R, T), n_evals (R,), evals_by_phase (R, P),
                               initial_best (R,), n_nonfinite (R,), key_data (R, 2)
    cells/<cell>.json          that cell's metadata with the npz's sha256 (written
                               after the npz: the cell is done)
    cells/damaged/             cells that failed verification, set aside

Running a sweep on a directory resumes it: cells that verify (`Store.status`: the
checksum, every array, the run keys the spec gives) are skipped, damaged ones are
named, set aside and computed again with the missing ones, and the arrays are the
same as those of an uninterrupted sweep. A cell killed between its files and the
manifest's save gets its manifest entry back from its json. A directory made by a
different spec (other algorithms, budget, seed, runs, problems, problem options,
precision...) is refused with the differences listed (`SpecMismatch`); nothing is
overwritten or mixed.
"""

from __future__ import annotations

import contextlib
import datetime
import hashlib
import io
import json
import os
import re
import sys
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from edmo_jax.experiments import claims, distributed, files, provenance, schema
from edmo_jax.experiments.spec import (FORMAT, Cell, Sweep, problem_tag, run_keys, spec_config,
                                       spec_problem)

MANIFEST = "manifest.json"
CELLS = "cells"
DAMAGED = "damaged"  # cells/damaged/: cells that failed verification, set aside
# The per-run arrays of a cell (with its runs' key_data): what a cell's program returns.
ARRAYS = ("best_fitness", "best_position", "curve", "evals", "n_evals", "evals_by_phase",
          "initial_best", "n_nonfinite")


class SpecMismatch(ValueError):
    """The results directory was made by another sweep specification."""


def _write_json(path: str, obj, root: str) -> None:
    files.write(path, json.dumps(obj, indent=1, sort_keys=False, default=json_default) + "\n",
                root)


def json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _diff(old: dict, new: dict) -> List[str]:
    keys = sorted(set(old) | set(new))
    return [f"{k}: directory has {old.get(k)!r}, this sweep has {new.get(k)!r}"
            for k in keys if old.get(k) != new.get(k)]


def read_json(path: str, what: str):
    """A JSON file; a damaged one is a one-line ValueError naming it."""
    try:
        with open(path) as fh:
            return json.load(fh)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: {what} is not valid JSON ({e.msg}, line {e.lineno}); "
                         "the file is damaged") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: {what} is not a text file; the file is damaged") from None
    except RecursionError:
        raise ValueError(f"{path}: {what} nests too deep; the file is damaged") from None


def holds_cells(folder: str) -> bool:
    """Whether `folder` holds a cell's json (a results directory, not the folder
    of an archive alone)."""
    cells = os.path.join(folder, CELLS)
    return os.path.isdir(cells) and any(n.endswith(".json") for n in os.listdir(cells))


def _same(got, want) -> bool:
    """Equal JSON values, numbers by value (an optimum 0 is 0.0), bools apart."""
    if isinstance(want, float) and not isinstance(got, bool) and isinstance(got, (int, float)):
        return float(got) == want
    return json.dumps(got, sort_keys=True, default=json_default) == \
        json.dumps(want, sort_keys=True, default=json_default)  # 1, 1.0 and true apart


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."


def _array_shapes(arrays: Dict[str, np.ndarray], meta: dict, cell: Cell) -> Optional[str]:
    """Why a cell's arrays do not have the shapes of its runs (None: they do):
    numbers, one value per run, a position of the cell's dimension, curves of one
    length (its json's `iterations`), one column per phase of its json."""
    for name in ARRAYS + ("key_data",):
        if np.asarray(arrays[name]).dtype.kind not in "biuf":
            return f"{name} is not numeric ({arrays[name].dtype})"
    for name in ("best_fitness", "n_evals", "initial_best", "n_nonfinite"):
        if np.ndim(arrays[name]) != 1:
            return f"{name} has shape {np.shape(arrays[name])}, not one value per run"
    for name in ("best_position", "curve", "evals", "evals_by_phase", "key_data"):
        if np.ndim(arrays[name]) != 2:
            return f"{name} has shape {np.shape(arrays[name])}, not one row per run"
    if np.shape(arrays["best_position"])[1] != cell.dim:
        return f"best_position has {np.shape(arrays['best_position'])[1]} columns, not D = {cell.dim}"
    t = np.shape(arrays["curve"])[1]
    if np.shape(arrays["evals"])[1] != t or meta.get("iterations", t) != t:
        return (f"curve, evals and the json's iterations disagree ({t}, "
                f"{np.shape(arrays['evals'])[1]}, {meta.get('iterations')})")
    phases = meta.get("phases")
    if phases is not None and np.shape(arrays["evals_by_phase"])[1] != len(phases):
        return f"evals_by_phase has {np.shape(arrays['evals_by_phase'])[1]} columns for {len(phases)} phases"
    return None


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


class Store:
    """A results directory (see the module docstring).

    A cell is done only when it verifies (`status`): its json names it, its npz
    has the checksum the json records (and the manifest, when it has the cell),
    loads, holds every array with one row per run, and its run keys are the
    cell's own. A cell that fails is damaged: `set_aside` moves its files to
    cells/damaged/ and the sweep computes it again.
    """

    def __init__(self, root: str, manifest: dict, shared: bool = False):
        self.root = root
        self.manifest = manifest
        self._keys: Dict[Tuple[str, int, int], np.ndarray] = {}
        self._rebuilt: Dict[tuple, dict] = {}  # `expected`: configs and problems
        self.shared = shared  # other workers write into this directory (save_manifest)
        self._synced = dict(manifest["cells"])  # the entries as last read or written
        self.merged_before: Optional[set] = None  # shared: cells listed before the last save
        self.completed_here = False  # shared: this worker's save completed the sweep

    @property
    def spec(self) -> dict:
        return self.manifest["spec"]

    @classmethod
    def open(cls, root: str, sweep: Optional[Sweep] = None, write: bool = True,
             shared: bool = False) -> "Store":
        """Open `root` for `sweep`: create it, or check that it holds this sweep.
        `shared`: other workers may open and write it at the same time (the
        manifest is created and merged under the directory lock, `claims`)."""
        if shared and not os.path.exists(os.path.join(root, MANIFEST)):
            # Workers starting together: one creates the manifest, under the lock.
            if os.path.exists(root) and os.path.isdir(root) and os.listdir(root) and \
                    not os.path.isdir(os.path.join(root, CELLS)):
                cls.open(root, sweep, write)  # refuses a foreign directory, as below
            files.directory(root, os.path.join(root, CELLS))  # before .lock: not foreign
            with claims.lock(root):
                store = cls.open(root, sweep, write)
            store.shared = True
            return store
        if os.path.exists(root) and not os.path.isdir(root):
            raise ValueError(f"{root} is a file, not a results directory; give a directory "
                             "path (a new one, or one holding this sweep)")
        if os.path.islink(os.path.join(root, CELLS)):
            raise ValueError(f"{os.path.join(root, CELLS)} is a symbolic link; a results "
                             "directory keeps its cells in itself (replace the link by the "
                             "folder)")
        path = os.path.join(root, MANIFEST)
        if os.path.exists(path):
            manifest = schema.manifest(path, read_json(path, "the manifest"))
            if sweep is not None:
                diff = _diff(manifest["spec"], sweep.spec())
                if diff:
                    raise SpecMismatch(
                        f"{root} holds results of a different sweep ({'; '.join(diff)}); "
                        "refusing to mix or overwrite them: use another output directory "
                        "(or delete this one)")
            return cls(root, manifest, shared)
        if sweep is None:
            raise ValueError(f"{root} is not a results directory (no {MANIFEST})")
        if os.path.isdir(root) and os.listdir(root) and not os.path.isdir(
                os.path.join(root, CELLS)):
            raise SpecMismatch(f"{root} exists, is not empty and is not an edmo results "
                               "directory; refusing to write into it")
        if os.path.isdir(os.path.join(root, CELLS)) and os.listdir(os.path.join(root, CELLS)):
            raise SpecMismatch(f"{root}/{CELLS} holds files but there is no {MANIFEST}; "
                               "refusing to mix results")
        manifest = {
            "format": FORMAT,
            "spec": sweep.spec(),
            "name": sweep.name,
            "reference": sweep.reference_label,
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(),
            "versions": provenance.versions(),
            "cells": {},
        }
        store = cls(root, manifest)
        if write and distributed.is_main():
            files.directory(root, os.path.join(root, CELLS))
            store.save_manifest()
        return store

    def save_manifest(self) -> None:
        """Write the manifest. A shared store merges the entries it added, changed or
        dropped since it last read the file into the file's current entries, under
        the directory lock, so that no other worker's entry is lost; it then holds
        the merged manifest (`merged_before`: the cells listed before the merge)."""
        path = os.path.join(self.root, MANIFEST)
        if not self.shared:
            _write_json(path, self.manifest, self.root)
            return
        mine = self.manifest["cells"]
        put = {k: v for k, v in mine.items() if self._synced.get(k) is not v}
        drop = [k for k in self._synced if k not in mine]
        with claims.lock(self.root):
            on_disk = schema.manifest(path, read_json(path, "the manifest"))
            self.merged_before = set(on_disk["cells"])
            on_disk["cells"].update(put)
            for k in drop:
                on_disk["cells"].pop(k, None)
            _write_json(path, on_disk, self.root)
        self.manifest = on_disk
        self._synced = dict(on_disk["cells"])

    def refresh(self) -> None:
        """Read the manifest again (a shared store: other workers' entries)."""
        path = os.path.join(self.root, MANIFEST)
        self.manifest = schema.manifest(path, read_json(path, "the manifest"))
        self._synced = dict(self.manifest["cells"])

    def cell_path(self, cell: Cell, ext: str) -> str:
        return os.path.join(self.root, CELLS, f"{cell.id}.{ext}")

    def expected_keys(self, cell: Cell) -> np.ndarray:
        """The key data of the cell's runs, from the spec (never from its files)."""
        k = (cell.suite, cell.function, cell.dim)
        if k not in self._keys:
            self._keys[k] = run_keys(self.spec["seed"], *k, self.spec["runs"],
                                     impl=self.spec.get("prng_impl"))
        return self._keys[k]

    def expected(self, cell: Cell) -> dict:
        """What a cell of this spec records in its json: its identity, runs and seed
        tag, and, where this code can rebuild them from the spec, the algorithm's
        registry name and config, and the problem's name and optimum."""
        out = {"cell": cell.id, "label": cell.label, "suite": cell.suite,
               "function": cell.function, "dim": cell.dim, "runs": self.spec["runs"],
               "seed_tag": problem_tag(cell.suite, cell.function, cell.dim)}
        for key, build in (((cell.label, cell.dim), self._config),
                           ((cell.function, cell.dim), self._problem)):
            if key not in self._rebuilt:
                try:
                    self._rebuilt[key] = build(*key)
                except Exception:  # noqa: BLE001  (a spec this code cannot rebuild:
                    self._rebuilt[key] = {}  # an unknown suite, algorithm or option)
            out.update(self._rebuilt[key])
        return out

    def _config(self, label: str, dim: int) -> dict:
        name, config = spec_config(self.spec, label, dim)
        return {"algorithm": name, "config": config}

    def _problem(self, function: int, dim: int) -> dict:
        p = spec_problem(self.spec, function, dim)
        return {"problem": p.name, "optimum": None if p.optimum is None else float(p.optimum)}

    def status(self, cell: Cell) -> Tuple[str, str]:
        """`("done", "")`, `("missing", "")` (never finished: no json) or
        `("damaged", why)`: its json does not fit the schema (`schema.CELL`), or
        records another cell, algorithm, config, run count, seed tag or problem than
        the spec gives it (`expected`; a cell of another sweep), or its npz is not
        the file the json and the manifest record, cannot be read, lacks an array
        or has one of another shape, holds other run keys than the cell's, or
        other evaluation counts than its json."""
        jpath, npath = self.cell_path(cell, "json"), self.cell_path(cell, "npz")
        if not os.path.lexists(jpath):
            return "missing", ""
        try:
            meta = read_json(jpath, "the cell's metadata")
            data = open(npath, "rb").read()
        except (ValueError, OSError) as e:
            return "damaged", str(e)
        if not isinstance(meta, dict) or meta.get("cell") != cell.id:
            other = meta.get("cell") if isinstance(meta, dict) else None
            return "damaged", f"{jpath} is the metadata of another cell ({other!r})"
        bad = schema.cell(jpath, meta)
        if bad:
            return "damaged", bad
        for key, want in self.expected(cell).items():
            if key in meta and not _same(meta[key], want):
                return "damaged", (f"{jpath} records {key} {_short(meta[key])}, this sweep's "
                                   f"is {_short(want)} (a cell of another sweep?)")
        if "sha256" in meta and _sha256(data) != meta["sha256"]:
            return "damaged", (f"{npath} does not match the checksum in its json "
                               "(truncated or replaced)")
        listed = self.manifest["cells"].get(cell.id, {}).get("sha256")
        if listed is not None and listed != meta.get("sha256"):
            return "damaged", (f"{npath} is not the file {MANIFEST} recorded "
                               "(copied from another sweep?)")
        try:
            with np.load(io.BytesIO(data)) as z:
                arrays = {k: z[k] for k in z.files}
        except Exception as e:  # noqa: BLE001  (np.load raises many kinds on bad bytes)
            return "damaged", f"{npath} cannot be read ({type(e).__name__}: {e})"
        runs = self.spec["runs"]
        for name in ARRAYS + ("key_data",):
            if name not in arrays or np.shape(arrays[name])[:1] != (runs,):
                return "damaged", f"{npath} lacks {name} with one row per run ({runs})"
        why = _array_shapes(arrays, meta, cell)
        if why:
            return "damaged", f"{npath}: {why}"
        if not np.array_equal(arrays["key_data"], self.expected_keys(cell)):
            return "damaged", f"{npath} holds the runs of another cell (its run keys differ)"
        n = np.asarray(arrays["n_evals"])
        recorded = meta.get("n_evals", {})
        actual = {"min": int(n.min()), "max": int(n.max()), "mean": float(n.mean())}
        for k in recorded:
            if not _same(recorded[k], actual[k]):
                return "damaged", (f"{jpath} records n_evals.{k} {recorded[k]!r}, its npz "
                                   f"{actual[k]!r}")
        return "done", ""

    def is_done(self, cell: Cell) -> bool:
        return self.status(cell)[0] == "done"

    def set_aside(self, cell: Cell) -> str:
        """Move a damaged cell's files to cells/damaged/ (never deleted); returns
        that directory. The manifest forgets the cell."""
        target = files.directory(self.root, os.path.join(self.root, CELLS, DAMAGED))
        for ext in ("npz", "json"):
            src = self.cell_path(cell, ext)
            if os.path.lexists(src):  # a link is moved, never followed
                dst, n = os.path.join(target, f"{cell.id}.{ext}"), 0
                while os.path.lexists(dst):
                    n += 1
                    dst = os.path.join(target, f"{cell.id}.{ext}.{n}")
                with contextlib.suppress(FileNotFoundError):  # another worker moved it
                    os.replace(src, dst)
        if self.manifest["cells"].pop(cell.id, None) is not None:
            self.save_manifest()
        return target

    def reconcile(self, cells: Sequence[Cell], stream=None) -> List[bool]:
        """Which of `cells` are done. Damaged cells are named on `stream` and set
        aside; a done cell missing from the manifest (killed between its files and
        the manifest's save) gets its entry back from its own json."""
        self.remove_stale_temporaries()
        done, changed = [], False
        for cell in cells:
            state, why = self.status(cell)
            if state == "damaged":
                where = self.set_aside(cell)
                (stream or sys.stderr).write(f"damaged cell {cell.id}: {why}; moved to "
                                             f"{where}, computing it again\n")
            elif state == "done" and cell.id not in self.manifest["cells"]:
                self.manifest["cells"][cell.id] = self.read_cell(cell)[1]
                changed = True
            elif state == "missing" and self.manifest["cells"].pop(cell.id, None) is not None:
                changed = True
            done.append(state == "done")
        if changed:
            self.save_manifest()
        return done

    def remove_stale_temporaries(self) -> None:
        """Delete the temporary files (`<name>.tmp-<pid>`) of writers that no longer
        run: a kill during a write leaves one; the file it was for is untouched."""
        for d in (self.root, os.path.join(self.root, CELLS)):
            for name in os.listdir(d) if os.path.isdir(d) else ():
                m = re.fullmatch(r".+\.tmp-(\d+)(?:@(.+))?", name)
                if m and m.group(2) in (None, claims.HOST) and int(m.group(1)) != os.getpid() \
                        and not claims.alive(int(m.group(1))):  # another host's pid: not ours to judge
                    os.remove(os.path.join(d, name))

    def write_cell(self, cell: Cell, arrays: Dict[str, np.ndarray], meta: dict) -> None:
        """npz, then its json with the npz's sha256 (the json marks the cell done),
        then the manifest; each written to a temporary name and renamed."""
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        data = buf.getvalue()
        meta = {**meta, "sha256": _sha256(data),
                "keys_sha256": _sha256(np.ascontiguousarray(arrays["key_data"]).tobytes())}
        files.write(self.cell_path(cell, "npz"), data, self.root)
        _write_json(self.cell_path(cell, "json"), meta, self.root)  # last: marks the cell done
        self.manifest["cells"][cell.id] = meta
        self.save_manifest()

    def read_cell(self, cell: Cell) -> Tuple[Dict[str, np.ndarray], dict]:
        with np.load(self.cell_path(cell, "npz")) as z:
            arrays = {k: z[k] for k in z.files}
        meta = read_json(self.cell_path(cell, "json"), "the cell's metadata")
        return arrays, meta
