"""The store: a results directory, written cell by cell, that verifies and resumes.

Open formats, every file written to a temporary name and then renamed
(`atomic_write`), so a killed sweep leaves only whole files:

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
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from edmo_jax.experiments import claims, distributed, provenance
from edmo_jax.experiments.spec import FORMAT, Cell, Sweep, run_keys

MANIFEST = "manifest.json"
CELLS = "cells"
DAMAGED = "damaged"  # cells/damaged/: cells that failed verification, set aside
# The per-run arrays of a cell (with its runs' key_data): what a cell's program returns.
ARRAYS = ("best_fitness", "best_position", "curve", "evals", "n_evals", "evals_by_phase",
          "initial_best", "n_nonfinite")


class SpecMismatch(ValueError):
    """The results directory was made by another sweep specification."""


def atomic_write(path: str, write: Callable) -> None:
    tmp = f"{path}.tmp-{os.getpid()}@{claims.HOST}"  # the host: a shared directory
    with open(tmp, "wb") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _write_json(path: str, obj) -> None:
    atomic_write(path, lambda fh: fh.write(
        (json.dumps(obj, indent=1, sort_keys=False, default=json_default) + "\n").encode()))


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


def _read_json(path: str, what: str):
    """A JSON file; a damaged one is a one-line ValueError naming it."""
    try:
        with open(path) as fh:
            return json.load(fh)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: {what} is not valid JSON ({e.msg}, line {e.lineno}); "
                         "the file is damaged") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: {what} is not a text file; the file is damaged") from None


def _check_manifest(path: str, manifest) -> dict:
    """The fields a report and a resume read, present and of the right kinds."""
    def bad(what):
        return ValueError(f"{path}: not an edmo manifest ({what}); restore it, or rerun "
                          "the sweep into a new directory")

    if not isinstance(manifest, dict):
        raise bad("not a JSON object")
    spec = manifest.get("spec")
    if not isinstance(spec, dict):
        raise bad("no 'spec' object")
    kinds = {"suite": str, "functions": list, "dims": list, "algorithms": list, "runs": int,
             "budget": dict, "seed": int}
    for k, kind in kinds.items():
        if not isinstance(spec.get(k), kind) or isinstance(spec.get(k), bool):
            raise bad(f"spec.{k} is missing or not a {kind.__name__}")
    for a in spec["algorithms"]:
        if not (isinstance(a, dict) and isinstance(a.get("label"), str)
                and isinstance(a.get("algorithm"), str)):
            raise bad("spec.algorithms holds an entry without a label and an algorithm")
    if not all(isinstance(x, int) for x in spec["functions"] + spec["dims"]):
        raise bad("spec.functions and spec.dims must hold ints")
    for k in ("pop_size", "max_iters", "max_evals", "evals_per_dim"):
        if k not in spec["budget"]:
            raise bad(f"spec.budget.{k} is missing")
    if not isinstance(manifest.get("cells", {}), dict):
        raise bad("'cells' is not an object")
    if not isinstance(manifest.get("versions", {}), dict):
        raise bad("'versions' is not an object")
    manifest.setdefault("cells", {})
    manifest.setdefault("versions", {})
    return manifest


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
            os.makedirs(os.path.join(root, CELLS), exist_ok=True)  # before .lock: not foreign
            with claims.lock(root):
                store = cls.open(root, sweep, write)
            store.shared = True
            return store
        if os.path.exists(root) and not os.path.isdir(root):
            raise ValueError(f"{root} is a file, not a results directory; give a directory "
                             "path (a new one, or one holding this sweep)")
        path = os.path.join(root, MANIFEST)
        if os.path.exists(path):
            manifest = _check_manifest(path, _read_json(path, "the manifest"))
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
            os.makedirs(os.path.join(root, CELLS), exist_ok=True)
            store.save_manifest()
        return store

    def save_manifest(self) -> None:
        """Write the manifest. A shared store merges the entries it added, changed or
        dropped since it last read the file into the file's current entries, under
        the directory lock, so that no other worker's entry is lost; it then holds
        the merged manifest (`merged_before`: the cells listed before the merge)."""
        path = os.path.join(self.root, MANIFEST)
        if not self.shared:
            _write_json(path, self.manifest)
            return
        mine = self.manifest["cells"]
        put = {k: v for k, v in mine.items() if self._synced.get(k) is not v}
        drop = [k for k in self._synced if k not in mine]
        with claims.lock(self.root):
            on_disk = _check_manifest(path, _read_json(path, "the manifest"))
            self.merged_before = set(on_disk["cells"])
            on_disk["cells"].update(put)
            for k in drop:
                on_disk["cells"].pop(k, None)
            _write_json(path, on_disk)
        self.manifest = on_disk
        self._synced = dict(on_disk["cells"])

    def refresh(self) -> None:
        """Read the manifest again (a shared store: other workers' entries)."""
        path = os.path.join(self.root, MANIFEST)
        self.manifest = _check_manifest(path, _read_json(path, "the manifest"))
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

    def status(self, cell: Cell) -> Tuple[str, str]:
        """`("done", "")`, `("missing", "")` (never finished: no json) or
        `("damaged", why)`."""
        jpath, npath = self.cell_path(cell, "json"), self.cell_path(cell, "npz")
        if not os.path.exists(jpath):
            return "missing", ""
        try:
            meta = _read_json(jpath, "the cell's metadata")
            data = open(npath, "rb").read()
        except (ValueError, OSError) as e:
            return "damaged", str(e)
        if not isinstance(meta, dict) or meta.get("cell") != cell.id:
            other = meta.get("cell") if isinstance(meta, dict) else None
            return "damaged", f"{jpath} is the metadata of another cell ({other!r})"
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
        if not np.array_equal(arrays["key_data"], self.expected_keys(cell)):
            return "damaged", f"{npath} holds the runs of another cell (its run keys differ)"
        return "done", ""

    def is_done(self, cell: Cell) -> bool:
        return self.status(cell)[0] == "done"

    def set_aside(self, cell: Cell) -> str:
        """Move a damaged cell's files to cells/damaged/ (never deleted); returns
        that directory. The manifest forgets the cell."""
        target = os.path.join(self.root, CELLS, DAMAGED)
        os.makedirs(target, exist_ok=True)
        for ext in ("npz", "json"):
            src = self.cell_path(cell, ext)
            if os.path.exists(src):
                dst, n = os.path.join(target, f"{cell.id}.{ext}"), 0
                while os.path.exists(dst):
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
        atomic_write(self.cell_path(cell, "npz"), lambda fh: fh.write(data))
        _write_json(self.cell_path(cell, "json"), meta)  # last: marks the cell done
        self.manifest["cells"][cell.id] = meta
        self.save_manifest()

    def read_cell(self, cell: Cell) -> Tuple[Dict[str, np.ndarray], dict]:
        with np.load(self.cell_path(cell, "npz")) as z:
            arrays = {k: z[k] for k in z.files}
        meta = _read_json(self.cell_path(cell, "json"), "the cell's metadata")
        return arrays, meta
