"""The schema of every file read back from a results directory or an archive.

A results directory is untrusted input: a manifest, a cell's json or an
archive's metadata may be damaged, edited, or copied from elsewhere, and a
checksum proves nothing (anyone can recompute it). Each is checked here before
it is used, against what this code writes:

    manifest(path, obj)       manifest.json: MANIFEST (its spec: SPEC; its cells: CELL)
    cell(where, obj)          a cell's json (cells/<cell>.json): CELL
    archive(path, meta, arrays)  an archive's `meta` member and its arrays: ARCHIVE

Every key must be known, of its type and in its range (ints are ints, never
bools or floats; numbers are finite; names that end up in file names are safe:
letters, digits and ``._+-``, no ``/``, no leading ``.``); a required key must be
there. A failure is one ValueError line naming the file, the field and what it
must be. A seed is an int in [0, 2**32) (`SEED_RANGE`, what the key derivation
takes: `spec.run_keys`).
"""

from __future__ import annotations

import math
import re
from typing import Any, Callable, Dict, Optional

import numpy as np

FORMAT = 1
SEED_RANGE = (0, 2 ** 32)
INT32 = 2 ** 31
INT64 = 2 ** 63
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]*")
HEX64 = re.compile(r"[0-9a-f]{64}")


class Invalid(Exception):
    """A field that does not fit the schema (turned into a ValueError naming the file)."""

    def __init__(self, field: str, text: str, value: Any = None, show: bool = True):
        super().__init__(field, text)
        self.field, self.text, self.value, self.show = field, text, value, show

    def line(self) -> str:
        got = f", got {_show(self.value)}" if self.show else ""
        return f"'{self.field}' {self.text}{got}"


def _show(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


Check = Callable[[Any, str], Any]


# ------------------------------------------------------------------ combinators
def Int(lo: int = 0, hi: int = INT64) -> Check:
    def check(v, field):
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v < hi:
            raise Invalid(field, f"must be an int in [{lo}, {hi})", v)
        return v
    return check


def Num(lo: float = -math.inf) -> Check:
    def check(v, field):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v < lo:
            raise Invalid(field, "must be a finite number" + (f" >= {lo}" if lo > -math.inf
                                                               else ""), v)
        return v
    return check


def Str(pattern: Optional[re.Pattern] = None, what: str = "a string") -> Check:
    def check(v, field):
        if not isinstance(v, str) or (pattern is not None and not pattern.fullmatch(v)):
            raise Invalid(field, f"must be {what}", v)
        return v
    return check


def Bool(v, field):
    if not isinstance(v, bool):
        raise Invalid(field, "must be true or false", v)
    return v


def Const(value) -> Check:
    def check(v, field):
        if v != value or type(v) is not type(value):
            raise Invalid(field, f"must be {value!r}", v)
        return v
    return check


def OneOf(*checks: Check, what: str) -> Check:
    def check(v, field):
        for c in checks:
            try:
                return c(v, field)
            except Invalid:
                pass
        raise Invalid(field, f"must be {what}", v)
    return check


def Null(inner: Check) -> Check:
    def check(v, field):
        return None if v is None else inner(v, field)
    return check


def List(item: Check, min_len: int = 0, unique: bool = False, size: Optional[int] = None
         ) -> Check:
    def check(v, field):
        if not isinstance(v, list):
            raise Invalid(field, "must be a list", v)
        if len(v) < min_len or (size is not None and len(v) != size):
            raise Invalid(field, f"must hold {size if size is not None else f'at least {min_len}'}"
                          " items", v)
        out = [item(x, f"{field}[{i}]") for i, x in enumerate(v)]
        if unique and len(set(map(repr, out))) != len(out):
            raise Invalid(field, "holds an item twice", v)
        return out
    return check


def Map(value: Check, key: Check = Str()) -> Check:
    """A JSON object with any keys that `key` accepts."""
    def check(v, field):
        if not isinstance(v, dict):
            raise Invalid(field, "is not an object", v)
        return {key(k, f"{field} key"): value(x, f"{field}.{k}") for k, x in v.items()}
    return check


def Obj(required: Dict[str, Check], optional: Optional[Dict[str, Check]] = None) -> Check:
    """A JSON object with these keys only: every required one, any optional one."""
    optional = optional or {}

    def check(v, field):
        if not isinstance(v, dict):
            raise Invalid(field, "is not an object", v)
        prefix = f"{field}." if field else ""
        for k in required:
            if k not in v:
                raise Invalid(prefix + k, "is missing", show=False)
        for k in v:
            if k not in required and k not in optional:
                known = sorted(set(required) | set(optional))
                raise Invalid(prefix + str(k), f"is not a known key (known: {', '.join(known)})",
                              show=False)
        return {k: (required.get(k) or optional[k])(x, prefix + k) for k, x in v.items()}
    return check


def _json_value(v, field, depth=0):
    """A problem option: a number, string, bool, None or a (nested) list of them."""
    if isinstance(v, list) and depth < 4:
        return [_json_value(x, f"{field}[{i}]", depth + 1) for i, x in enumerate(v)]
    if v is None or isinstance(v, (bool, str)) or (isinstance(v, (int, float))
                                                   and math.isfinite(v)):
        return v
    raise Invalid(field, "must be a number, string, bool, None or a list of them", v)


def _state(v, field):
    """A cell's state in an archive: ["missing" or "damaged", why]."""
    if not (isinstance(v, list) and len(v) == 2 and v[0] in ("missing", "damaged")
            and isinstance(v[1], str)):
        raise Invalid(field, 'must be ["missing" or "damaged", a reason]', v)
    return v


# ---------------------------------------------------------------------- schemas
Name = Str(NAME, "a name of letters, digits and ._+- (no '/', no leading '.')")
Label = Str(re.compile(r"[^\x00-\x1f]{1,200}"), "a label of 1 to 200 printable characters")
Text = Str()
Hex64 = Str(HEX64, "a sha256 (64 hex digits)")
Function = Int(0, INT32)
Dim = Int(1, INT32)
Count = Int(1, INT32)
Scalar = OneOf(Null(Bool), Int(-INT64, INT64), Num(), Text, what="a number, string or bool")

BUDGET = Obj({"pop_size": Count, "max_iters": Count, "max_evals": Null(Int(1, INT64)),
              "evals_per_dim": Null(Int(1, INT64))})
ALGORITHM = Obj({"label": Label, "algorithm": Label}, {"options": Map(Scalar, Name)})
SPEC = Obj({"format": Const(FORMAT), "suite": Name,
            "functions": List(Function, min_len=1, unique=True),
            "dims": List(Dim, unique=True), "algorithms": List(ALGORITHM, min_len=1),
            "runs": Count, "budget": BUDGET, "seed": Int(*SEED_RANGE),
            "share_compiled": Bool, "x64": Bool, "prng_impl": Name, "seeding": Text},
           {"problem_dims": List(List(Int(0, INT32), size=2), min_len=1, unique=True),
            "problem_options": Map(_json_value, Name)})
N_EVALS = Obj({"mean": Num(0)}, {"min": Int(0), "max": Int(0)})
CELL = Obj({"cell": Name, "label": Label, "suite": Name, "function": Function, "dim": Dim,
            "runs": Count, "optimum": Null(Num()), "compile_s": Num(0), "run_s": Num(0)},
           {"algorithm": Label, "problem": Text, "n_evals": N_EVALS,
            "seed_tag": Int(0, 2 ** 32), "config": Map(Scalar, Name),
            "phases": List(Name, unique=True), "evals_by_phase": Map(Num(0), Name),
            "iterations": Int(0, INT32), "compiled_by": Null(Text), "compile_wait_s": Num(0),
            "shared_program": Bool, "devices": Count, "processes": Count,
            "device_kind": Text, "padded_runs": Count, "code": Text, "sha256": Hex64,
            "keys_sha256": Hex64, "worker": Text})
VERSION = OneOf(Null(Text), List(Text), Num(), Bool, what="a string, a list of strings or a "
                "number")
MANIFEST = Obj({"spec": SPEC, "format": Const(FORMAT)},
               {"cells": Map(CELL, Name), "name": Text, "reference": Null(Label),
                "created": Null(Text), "versions": Map(VERSION),
                "merged_from": List(Obj({"archive": Text}, {"created": Null(Text),
                                                            "versions": Null(Map(VERSION))}))})
EXTRA = Obj({}, {"kind": Name, "command": Null(Text), "results": Null(Text), "part": Name,
                 "wall_s": Num(0), "plots": Bool})
ARCHIVE = Obj({"format": Const(FORMAT), "manifest": MANIFEST, "cells": List(Name, unique=True),
               "status": Map(_state, Name),
               "grids": Map(List(Int(1, INT64), min_len=1), Str(re.compile(r"[1-9][0-9]{0,9}"),
                                                               "a dimension")),
               "reference": Null(Label), "band_points": Int(1, 10 ** 6),
               "grid_per_decade": Int(1, 1000)},
              {"extra": EXTRA, "rows_sha256": Map(Hex64, Name)})
#: The arrays of an archive: their ranks (`archive.PER_RUN`, the band, the grid;
#: a study's archive adds `archive.STUDY`).
ARRAYS = {"optimum": 1, "best_fitness": 2, "initial_best": 2, "n_evals": 2, "n_nonfinite": 2,
          "evals_by_phase": 3, "band_iteration": 2, "band": 3, "grid_error": 3}
STUDY_ARRAYS = {"best_position": 3, "key_data": 3, "curve_mean": 2}


# ------------------------------------------------------------------------ files
def seed(value, what: str = "seed") -> int:
    """`value` as a seed the key derivation takes: an int in [0, 2**32)."""
    lo, hi = SEED_RANGE
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or not lo <= int(value) < hi:
        raise ValueError(f"{what} must be an int in [0, 2**32) (the 32 bits of the key "
                         f"derivation), got {_show(value)}")
    return int(value)


def _spec_rules(spec: dict) -> None:
    """What SPEC cannot say alone: labels unique, one kind of evaluation budget,
    the problems' functions among the spec's."""
    labels = [a["label"] for a in spec["algorithms"]]
    if len(set(labels)) != len(labels):
        raise Invalid("spec.algorithms", "repeats a label", labels)
    b = spec["budget"]
    if b["max_evals"] is not None and b["evals_per_dim"] is not None:
        raise Invalid("spec.budget", "has both max_evals and evals_per_dim", b)
    for i, (f, _) in enumerate(spec.get("problem_dims", ())):
        if f not in spec["functions"]:
            raise Invalid(f"spec.problem_dims[{i}]", "names a function not in spec.functions", f)


def _cell_rules(meta: dict, field: str = "") -> None:
    """What CELL cannot say alone: the phases that the evaluations per phase name
    (the report reads the initial population's count by its phase's name)."""
    prefix = f"{field}." if field else ""
    if "evals_by_phase" in meta and sorted(meta["evals_by_phase"]) != sorted(
            meta.get("phases", ())):
        raise Invalid(prefix + "phases", "must name the phases of 'evals_by_phase'",
                      meta.get("phases"))


def _reference_rule(field: str, reference, spec: dict) -> None:
    labels = [a["label"] for a in spec["algorithms"]]
    if reference is not None and reference not in labels:
        raise Invalid(field, f"must be one of the algorithms {labels}", reference)


def _cells_rules(cells: dict, field: str = "cells") -> None:
    for cid, meta in cells.items():
        if meta["cell"] != cid:
            raise Invalid(f"{field}.{cid}.cell", "must be the entry's own cell id", meta["cell"])
        _cell_rules(meta, f"{field}.{cid}")


def manifest(path: str, obj) -> dict:
    """A manifest that fits MANIFEST (with `cells` and `versions`, default empty)."""
    try:
        out = MANIFEST(obj, "")
        _spec_rules(out["spec"])
        _cells_rules(out.get("cells", {}))
        _reference_rule("reference", out.get("reference"), out["spec"])
    except Invalid as e:
        raise ValueError(f"{path}: not an edmo manifest ({e.line()}); restore it, or rerun "
                         "the sweep into a new directory") from None
    obj.setdefault("cells", {})
    obj.setdefault("versions", {})
    return obj


def cell(where: str, obj) -> Optional[str]:
    """None when a cell's json fits CELL, else why not (a damaged cell)."""
    try:
        _cell_rules(CELL(obj, ""))
    except Invalid as e:
        return f"{where}: not an edmo cell's metadata ({e.line()})"
    return None


def archive(path: str, meta, arrays: Dict[str, np.ndarray]) -> dict:
    """An archive's metadata that fits ARCHIVE and agrees with its spec and its
    arrays (shapes, one row per archived cell); raises a ValueError naming
    `path` and the field."""
    try:
        ARCHIVE(meta, "")
        _spec_rules(meta["manifest"]["spec"])
        _archive_rules(meta, arrays)
    except Invalid as e:
        raise ValueError(f"{path}: not an edmo results archive ({e.line()}); rebuild it with "
                         "`edmo report` from the results directory, or restore it") from None
    meta["manifest"].setdefault("cells", {})
    meta["manifest"].setdefault("versions", {})
    return meta


def _archive_rules(meta: dict, arrays: Dict[str, np.ndarray]) -> None:
    import problems as problems_pkg
    from edmo_jax.experiments.spec import Budget, Cell, spec_problems  # spec imports jax
    from edmo_jax.experiments.archive import evaluation_grid

    m = meta["manifest"]
    spec, cells = m["spec"], m.get("cells", {})
    try:
        valid = problems_pkg.functions(spec["suite"])
    except ValueError:  # a suite this process does not know: its numbers are its own
        valid = None
    bad = [f for f in spec["functions"] if valid is not None and f not in valid]
    if bad:
        raise Invalid("spec.functions", f"must be functions of {spec['suite']} {list(valid)}",
                      bad)
    _cells_rules(cells, "manifest.cells")
    labels = [a["label"] for a in spec["algorithms"]]
    _, _, problems = spec_problems(spec)
    ids = {Cell(a, spec["suite"], f, d).id: (a, f, d) for f, d in problems for a in labels}
    if set(cells) != set(meta["cells"]):
        raise Invalid("manifest.cells", "must hold exactly the cells listed in 'cells'",
                      sorted(set(cells) ^ set(meta["cells"]))[:3])
    for cid in meta["cells"]:
        c = cells[cid]
        if ids.get(cid) != (c["label"], c["function"], c["dim"]) or c["suite"] != spec["suite"] \
                or c["runs"] != spec["runs"]:
            raise Invalid(f"manifest.cells.{cid}", "is not a cell of the spec (its label, "
                          "suite, function, dim and runs)", show=False)
    for cid, state in meta["status"].items():
        if cid not in ids or cid in cells:
            raise Invalid(f"status.{cid}", "must name a cell of the spec that the archive "
                          "does not hold", show=False)
    _reference_rule("reference", meta["reference"], spec)
    _reference_rule("manifest.reference", m.get("reference"), spec)
    dims = {cells[cid]["dim"] for cid in meta["cells"]}
    if {int(d) for d in meta["grids"]} != dims:
        raise Invalid("grids", f"must have one grid per dimension of the archived cells "
                      f"{sorted(dims)}", sorted(meta["grids"]))
    budget = Budget(**spec["budget"])
    for d, grid in meta["grids"].items():
        want = evaluation_grid(grid[0], grid[-1], budget.max_evals_at(int(d)),
                               meta["grid_per_decade"]).tolist()
        if grid != want:
            raise Invalid(f"grids.{d}", "is not an evaluation grid (`archive.evaluation_grid`)",
                          grid)
    _archive_arrays(meta, arrays, cells, spec["runs"])
    _grid_errors(meta, arrays, cells, budget)
    _rows_named(meta, arrays)


def _rows_named(meta, arrays) -> None:
    """Each row is the cell that `cells` names at its place: its digest is the one
    `rows_sha256` records for that cell id (archives written before the digests
    have none to check)."""
    from edmo_jax.experiments.archive import row_digest  # (archive imports this)
    digests = meta.get("rows_sha256")
    if digests is None:
        return
    if set(digests) != set(meta["cells"]):
        raise Invalid("rows_sha256", "must hold one digest per archived cell", show=False)
    for i, cid in enumerate(meta["cells"]):
        if row_digest(arrays, i) != digests[cid]:
            raise Invalid(f"cells[{i}]", f"names {cid}, but row {i} of the arrays is not "
                          "that cell's (rows_sha256)", show=False)


def _grid_errors(meta, arrays, cells, budget) -> None:
    """Each cell's `grid_error` row fits its dimension's grid: a run's error exists
    from its first evaluation on (NaN before, values after), nothing lies past the
    grid, and the grid ends where the dimension's longest run ends. A grid that lost
    or gained a point would read the errors at other evaluation counts."""
    from edmo_jax.experiments.archive import evaluation_grid  # (archive imports this)
    errors, n_evals = arrays["grid_error"], arrays["n_evals"]
    dims = [cells[cid]["dim"] for cid in meta["cells"]]
    for d, grid in meta["grids"].items():
        rows = [i for i, dim in enumerate(dims) if dim == int(d)]
        hi = int(n_evals[rows].max(initial=1))
        if grid != evaluation_grid(grid[0], hi, budget.max_evals_at(int(d)),
                                   meta["grid_per_decade"]).tolist():
            raise Invalid(f"grids.{d}", f"must end where the longest run at D = {d} ends "
                          f"({hi} evaluations)", grid[-3:])
        have = ~np.isnan(errors[rows])  # (cells, runs, G)
        past = have[:, :, len(grid):].any()
        # once a run has an error at a grid point it has one at every later point
        gap = (have[:, :, :-1] & ~have[:, :, 1:])[:, :, :len(grid) - 1].any()
        if past or gap:
            raise Invalid(f"grids.{d}", "does not fit the archived errors on it "
                          "(arrays.grid_error)", show=False)


def _archive_arrays(meta, arrays, cells, runs) -> None:
    ranks = dict(ARRAYS)
    if any(k in arrays for k in STUDY_ARRAYS):
        ranks.update(STUDY_ARRAYS)
    for k in sorted(set(arrays) | set(ranks)):
        if k not in ranks:
            raise Invalid(f"arrays.{k}", "is not an array of an archive", show=False)
        a = arrays.get(k)
        if a is None:
            raise Invalid(f"arrays.{k}", "is missing", show=False)
        if a.ndim != ranks[k] or a.dtype.kind not in "biuf":
            raise Invalid(f"arrays.{k}", f"must be a numeric array of rank {ranks[k]}",
                          f"{a.dtype} {a.shape}")
    C = len(meta["cells"])
    phases = max([len(c.get("phases", ())) for c in cells.values()] + [1])
    grid = max([len(g) for g in meta["grids"].values()] + [1])
    shapes = {"optimum": (C,), "best_fitness": (C, runs), "initial_best": (C, runs),
              "n_evals": (C, runs), "n_nonfinite": (C, runs),
              "evals_by_phase": (C, runs, None), "band_iteration": (C, None),
              "band": (C, 4, arrays["band_iteration"].shape[1]),
              "grid_error": (C, runs, None), "best_position": (C, runs, None),
              "key_data": (C, runs, None), "curve_mean": (C, None)}
    least = {"evals_by_phase": phases, "grid_error": grid, "band_iteration": 1,
             "best_position": max([c["dim"] for c in cells.values()] + [1]),
             "key_data": 1, "curve_mean": int(arrays["band_iteration"].max(initial=1))}
    for k in ranks:
        shape = arrays[k].shape
        want = shapes[k]
        if any(w is not None and s != w for s, w in zip(shape, want)) or \
                (None in want and shape[want.index(None)] < least[k]):
            raise Invalid(f"arrays.{k}", f"has the wrong shape for {C} cells of {runs} runs",
                          shape)
    it = arrays["band_iteration"]
    if it.dtype.kind not in "iu" or (it.size and it.min() < 0):
        raise Invalid("arrays.band_iteration", "must hold iterations (ints >= 0)", str(it.dtype))
