"""A bbob results page: what cocopp reads of every run, in one small archive, and the
page's tables from it alone.

    arc = coco_results.pack({"CMA-ES": "exdata/CMA-ES", "pycma": "exdata/pycma"},
                            evals_per_dim=1000, extra={...})   # COCO data folders
    coco_results.save(arc, "docs/results/bbob/runtimes.npz")
    coco_results.write_report(coco_results.load("docs/results/bbob/runtimes.npz"),
                              "docs/results/bbob")   # report.md and tables/
    # or: edmo report docs/results/bbob

COCO's data of a whole bbob experiment (the `.dat` lines of every run) is tens of
megabytes; the tables need, per run (algorithm, function, dimension, instance), its
runtime to each of cocopp's targets for bbob, `TARGETS` = 10^(2 - k/5) for k = 0..50
(1e2 down to 1e-8, the targets of cocopp's aggregated ECDFs), as cocopp reads it:
the evaluations of the first `.dat` line whose error is at or below the target (0:
not reached); its evaluations (the `.info` file's) and its final error (the best
error of its `.dat` lines). Any folder that COCO's bbob logger or
`edmo_jax.experiments.coco.write` wrote is read so (`read_folder`), ours and cocoex's
alike, and every field is checked: a folder that is not a bbob experiment's data, or
lacks a run of the grid, is a one-line ValueError naming the file.

The archive: a zip of .npy members (`np.load` reads it), fixed timestamps, a `meta`
member (JSON: the grid, the budget, each algorithm's settings and code, the
commands) and a `sha256` member, the checksum of the others; `load` refuses an
altered, truncated or inconsistent file.

The tables (`write_report`): the fraction of (function, instance, target) triples
reached within a budget, what cocopp's aggregated ECDF shows at that budget (its
curve is a bootstrap of the same runs), per dimension, per function group and per
function; the instances solved to 1e-8; and the pair of algorithms `meta["pair"]`
(ours and pycma's CMA-ES) side by side per function.
"""

from __future__ import annotations

import csv
import io
import os
import re
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from edmo_jax.experiments import archive, coco, files

FORMAT = 1
FILE = "runtimes.npz"
KIND = "bbob"
TARGETS = 10.0 ** np.arange(2, -8.2, -0.2)  # cocopp's bbob ECDF targets (testbedsettings)
GROUPS = (("separable", range(1, 6)), ("moderate", range(6, 10)),
          ("ill-conditioned", range(10, 15)), ("multimodal", range(15, 20)),
          ("weakly structured", range(20, 25)))  # COCO's function groups
ARRAYS = ("runtimes", "evals", "final_error")


# ------------------------------------------------------------------ reading COCO data
def _dat_blocks(path: str) -> List[np.ndarray]:
    """The runs of a .dat file: per run an (n, 2) array of (evaluations, error)."""
    blocks: List[list] = []
    try:
        with open(path) as fh:
            for number, line in enumerate(fh, 1):
                if line.startswith("%"):
                    blocks.append([])
                elif line.strip():
                    cols = line.split()
                    if not blocks or len(cols) < 3:
                        raise ValueError(f"line {number} is not `evaluations g error ...`")
                    blocks[-1].append((float(int(cols[0])), float(cols[2])))
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: cannot be read ({type(e).__name__})") from None
    except ValueError as e:
        raise ValueError(f"{path}: not a COCO .dat file ({e})") from None
    out = []
    for b in blocks:
        a = np.array(b, np.float64).reshape(-1, 2)
        if (a.shape[0] == 0 or a[0, 0] < 1 or np.any(np.diff(a[:, 0]) < 0)
                or not np.all(np.isfinite(a))):
            raise ValueError(f"{path}: a run whose evaluation counts do not start at >= 1 "
                             "and increase, or whose errors are not finite")
        out.append(a)
    return out


def runtimes_of(block: np.ndarray, targets: np.ndarray = TARGETS) -> np.ndarray:
    """cocopp's runtime to each target in one run's .dat lines: the evaluations of the
    first line whose error is at or below it (0: none)."""
    best = np.minimum.accumulate(block[:, 1])
    first = np.array([np.argmax(best <= t) if best[-1] <= t else -1 for t in targets])
    return np.where(first >= 0, block[np.maximum(first, 0), 0], 0).astype(np.int64)


def _info_entries(path: str) -> List[Tuple[int, int, str, List[Tuple[int, int]]]]:
    """(function, dim, data file, [(instance, evaluations)]) per block of an .info file."""
    try:
        blocks = coco.read_info(path)
        with open(path) as fh:
            lines = [ln.rstrip("\n") for ln in fh if ln.strip()]
    except (OSError, UnicodeDecodeError, ValueError, IndexError) as e:
        raise ValueError(f"{path}: not a COCO .info file ({type(e).__name__}: {e})") from None
    out = []
    for k, (fields, runs) in enumerate(blocks):
        try:
            function, dim = int(fields["funcId"]), int(fields["DIM"])
        except (KeyError, ValueError):
            raise ValueError(f"{path}: block {k + 1} has no funcId and DIM") from None
        if fields.get("suite", "'bbob'").strip("'") != "bbob":
            raise ValueError(f"{path}: block {k + 1} is of suite {fields['suite']}, not bbob")
        data = lines[3 * k + 2].split(",", 1)[0].strip()
        if not re.fullmatch(r"data_f\d+/bbobexp_f\d+_DIM\d+\.dat", data):
            raise ValueError(f"{path}: block {k + 1} names the data file {data!r}")
        out.append((function, dim, data, [(i, e) for i, e, _ in runs]))
    return out


def read_folder(folder: str) -> Dict[Tuple[int, int, int], Tuple[int, float, np.ndarray]]:
    """{(function, dim, instance): (evaluations, final error, runtimes to TARGETS)} of
    one algorithm's COCO data folder; an instance run twice is refused (the page's
    grid is one run per instance)."""
    infos = sorted(n for n in os.listdir(folder) if re.fullmatch(r"bbobexp_f\d+\.info", n))
    if not infos:
        raise ValueError(f"{folder}: no bbobexp_f<F>.info file: not COCO bbob data")
    runs: Dict[Tuple[int, int, int], Tuple[int, float, np.ndarray]] = {}
    for name in infos:
        path = os.path.join(folder, name)
        for function, dim, data, entries in _info_entries(path):
            dat = os.path.join(folder, data)
            blocks = _dat_blocks(dat)
            if len(blocks) != len(entries):
                raise ValueError(f"{dat}: {len(blocks)} runs, {path} lists {len(entries)}")
            for (instance, evals), block in zip(entries, blocks):
                key = (function, dim, instance)
                if key in runs:
                    raise ValueError(f"{path}: f{function} D{dim} instance {instance} is "
                                     "listed twice (the page takes one run per instance)")
                if evals < block[-1, 0]:
                    raise ValueError(f"{path}: f{function} D{dim} instance {instance} "
                                     f"records {evals} evaluations, its .dat {block[-1, 0]:.0f}")
                runs[key] = (int(evals), float(np.min(block[:, 1])), runtimes_of(block))
    return runs


# ---------------------------------------------------------------------- the archive
class Archive:
    """The runs of a bbob page: arrays over (algorithm, function, dim, instance[,
    target]) and the meta (see the module docstring)."""

    def __init__(self, arrays: Dict[str, np.ndarray], meta: dict, path: str = ""):
        self.arrays, self.meta, self.root = arrays, meta, path
        self.labels = list(meta["labels"])
        self.functions = list(meta["functions"])
        self.dims = list(meta["dims"])
        self.instances = list(meta["instances"])
        self.evals_per_dim = int(meta["evals_per_dim"])

    def reached(self, label: str, functions: Sequence[int], dim: int,
                evals_per_dim: Optional[float] = None) -> float:
        """The fraction of (function, instance, target) triples reached within
        `evals_per_dim` x D evaluations (default: the budget)."""
        budget = (evals_per_dim or self.evals_per_dim) * dim
        rt = self._slice("runtimes", label, functions, dim)
        return float(np.mean((rt > 0) & (rt <= budget)))

    def solved(self, label: str, function: int, dim: int) -> int:
        """The instances that reached the last target, 1e-8."""
        return int(np.sum(self._slice("runtimes", label, [function], dim)[..., -1] > 0))

    def _slice(self, name: str, label: str, functions: Sequence[int], dim: int) -> np.ndarray:
        a, d = self.labels.index(label), self.dims.index(dim)
        fs = [self.functions.index(f) for f in functions]
        return self.arrays[name][a][fs][:, d]


def pack(folders: Mapping[str, str], evals_per_dim: int, functions: Sequence[int] = range(1, 25),
         dims: Sequence[int] = (2, 3, 5, 10, 20), instances: Sequence[int] = range(1, 16),
         extra: Optional[dict] = None) -> Archive:
    """The archive of the COCO data folders `{label: folder}` on the grid given; every
    run of the grid must be there, with at most `evals_per_dim` x D evaluations."""
    functions, dims, instances = list(functions), list(dims), list(instances)
    shape = (len(folders), len(functions), len(dims), len(instances))
    runtimes = np.zeros(shape + (len(TARGETS),), np.int32)
    evals = np.zeros(shape, np.int32)
    final = np.zeros(shape, np.float64)
    for a, (label, folder) in enumerate(folders.items()):
        runs = read_folder(folder)
        for fi, f in enumerate(functions):
            for di, d in enumerate(dims):
                for ii, i in enumerate(instances):
                    if (f, d, i) not in runs:
                        raise ValueError(f"{folder}: no run of f{f} D{d} instance {i}; the "
                                         f"page needs every run of its grid")
                    n, err, rt = runs[f, d, i]
                    if n > evals_per_dim * d:
                        raise ValueError(f"{folder}: f{f} D{d} instance {i} made {n} "
                                         f"evaluations, past the budget {evals_per_dim * d}")
                    evals[a, fi, di, ii], final[a, fi, di, ii] = n, err
                    runtimes[a, fi, di, ii] = rt
    meta = dict(extra or {}, format=FORMAT, kind=KIND, labels=list(folders),
                functions=functions, dims=dims, instances=instances,
                evals_per_dim=int(evals_per_dim))
    arrays = {"runtimes": runtimes, "evals": evals, "final_error": final}
    check(arrays, meta, "the packed data")
    return Archive(arrays, meta)


def check(arrays: Dict[str, np.ndarray], meta, where: str) -> None:
    """The meta and arrays of a page's archive are those of one grid, consistent."""

    def bad(why):
        return ValueError(f"{where}: {why}; restore the file from the repository or pack "
                          "it again from the COCO data")

    if not isinstance(meta, dict):
        raise bad("its meta is not a JSON object")
    if meta.get("format") != FORMAT or meta.get("kind") != KIND:
        raise bad(f"format {meta.get('format')!r} of kind {meta.get('kind')!r}, this code "
                  f"reads format {FORMAT} of kind {KIND!r}")
    for key in ("labels", "functions", "dims", "instances"):
        v = meta.get(key)
        if not isinstance(v, list) or not v or len(set(map(str, v))) != len(v):
            raise bad(f"meta[{key!r}] is not a list of distinct values")
    if not all(isinstance(x, str) and x for x in meta["labels"]):
        raise bad("the labels are not names")
    for key in ("functions", "dims", "instances"):
        if not all(isinstance(x, int) and not isinstance(x, bool) and x >= 1 for x in meta[key]):
            raise bad(f"meta[{key!r}] is not a list of positive ints")
    if not isinstance(meta.get("evals_per_dim"), int) or meta["evals_per_dim"] < 1:
        raise bad("meta['evals_per_dim'] is not a positive int")
    shape = tuple(len(meta[k]) for k in ("labels", "functions", "dims", "instances"))
    want = {"runtimes": (shape + (len(TARGETS),), "i"), "evals": (shape, "i"),
            "final_error": (shape, "f")}
    if sorted(arrays) != sorted(want):
        raise bad(f"members {sorted(arrays)}, expected {sorted(want)}")
    for name, (s, kind) in want.items():
        a = arrays[name]
        if a.shape != s or a.dtype.kind != kind:
            raise bad(f"{name} is {a.dtype}{a.shape}, expected kind {kind!r} of shape {s}")
    rt, ev, err = arrays["runtimes"], arrays["evals"], arrays["final_error"]
    budget = np.array(meta["dims"])[None, None, :, None] * meta["evals_per_dim"]
    if np.any(ev < 1) or np.any(ev > budget):
        raise bad("evaluations outside 1..the budget")
    if not np.all(np.isfinite(err)):
        raise bad("final errors that are not finite")
    reached = rt > 0
    # a smaller target is reached no earlier than a larger one, within the run's evaluations
    if (np.any(rt < 0) or np.any(rt > ev[..., None]) or np.any(reached[..., 1:] & ~reached[..., :-1])
            or np.any(reached[..., 1:] & (rt[..., 1:] < rt[..., :-1]))):
        raise bad("runtimes that are not a run's (negative, past its evaluations, or a "
                  "smaller target reached before a larger one)")
    solved = err <= TARGETS[-1]
    if np.any(solved != reached[..., -1]):
        raise bad("final errors that disagree with the runtimes to 1e-8")


def save(arc: Archive, path: str) -> str:
    """Write the archive (`archive.write_npz`: the same arrays and meta, the same
    bytes); returns `path`."""
    return archive.write_npz(path, {k: arc.arrays[k] for k in ARRAYS}, arc.meta)


def locate(path: str) -> Optional[str]:
    """The page archive `path` names (the file, or a folder's runtimes.npz), or None."""
    candidate = path if path.endswith(".npz") else os.path.join(path, FILE)
    return candidate if os.path.isfile(candidate) and os.path.basename(candidate) == FILE else None


def load(path: str) -> Archive:
    """The archive at `path`; a damaged or foreign file is a one-line ValueError."""
    def bad(why):
        return ValueError(f"{path}: {why}; restore it from the repository or pack it again")

    arrays, meta = archive.read_npz(path, bad)
    if sorted(arrays) != sorted(ARRAYS):
        raise bad(f"not a bbob page archive (members {sorted(arrays)})")
    check(arrays, meta, path)
    return Archive(arrays, meta, path)


# ------------------------------------------------------------------------ the tables
def _fmt(x: float) -> str:
    return f"{x:.2f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def tables(arc: Archive) -> Dict[str, str]:
    """The page's tables: {name: Markdown}."""
    out: Dict[str, str] = {}
    fs, b = arc.functions, arc.evals_per_dim
    header = ["algorithm"] + [f"D = {d}" for d in arc.dims]
    for name, per_dim in (("reached", b), ("reached_tenth", b / 10)):
        out[name] = _table(header, [[label] + [_fmt(arc.reached(label, fs, d, per_dim))
                                               for d in arc.dims] for label in arc.labels])
    for d in [d for d in (5, 20) if d in arc.dims]:
        groups = [(g, [f for f in r if f in fs]) for g, r in GROUPS]
        groups = [(g, members) for g, members in groups if members]
        out[f"groups_D{d}"] = _table(
            ["algorithm"] + [f"{g} (f{m[0]}-{m[-1]})" for g, m in groups],
            [[label] + [_fmt(arc.reached(label, m, d)) for _, m in groups]
             for label in arc.labels])
    d = max(arc.dims)
    out[f"solved_D{d}"] = _table(
        ["f"] + arc.labels,
        [[str(f)] + [str(arc.solved(label, f, d)) for label in arc.labels] for f in fs])
    pair = arc.meta.get("pair")
    if isinstance(pair, list) and len(pair) == 2 and all(p in arc.labels for p in pair):
        rows = [[str(f)] + [f"{_fmt(arc.reached(pair[0], [f], d))} / "
                            f"{_fmt(arc.reached(pair[1], [f], d))}" for d in arc.dims]
                for f in fs]
        rows.append(["all"] + [f"{_fmt(arc.reached(pair[0], fs, d))} / "
                               f"{_fmt(arc.reached(pair[1], fs, d))}" for d in arc.dims])
        out["pair"] = _table(["f"] + [f"D = {d}" for d in arc.dims], rows)
    return out


def cells_csv(arc: Archive) -> str:
    """Per algorithm, function and dimension: the fractions of (instance, target)
    pairs reached within the budget and a tenth of it, the instances solved to 1e-8,
    the median final error and the median evaluations."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["algorithm", "function", "dim", "reached", "reached_tenth", "solved",
                "median_final_error", "median_evals"])
    for label in arc.labels:
        for f in arc.functions:
            for d in arc.dims:
                err = arc._slice("final_error", label, [f], d)
                ev = arc._slice("evals", label, [f], d)
                w.writerow([label, f, d, f"{arc.reached(label, [f], d):.4f}",
                            f"{arc.reached(label, [f], d, arc.evals_per_dim / 10):.4f}",
                            arc.solved(label, f, d), f"{np.median(err):.6e}",
                            f"{np.median(ev):.1f}"])
    return buf.getvalue()


def report_text(arc: Archive) -> str:
    """report.md: the grid, the provenance the meta records, and the tables."""
    meta, t, b = arc.meta, tables(arc), arc.evals_per_dim
    lines = ["# bbob: the tables, rebuilt from runtimes.npz", "",
             "Written by `edmo report` from the archive alone (edmo_jax/experiments/"
             "coco_results.py); the page, its figures and their reading: README.md.", "",
             f"Functions f{arc.functions[0]}-f{arc.functions[-1]}, dimensions "
             f"{', '.join(map(str, arc.dims))}, instances {arc.instances[0]}-"
             f"{arc.instances[-1]}, one run per instance, {b} x D evaluations per run. "
             f"Targets: cocopp's {len(TARGETS)} for bbob, 10^(2 - k/5), 1e2 down to 1e-8; "
             "a triple (function, instance, target) is reached when the run's error "
             "gets to the target within the budget; solved: the last target reached.", ""]
    for label in arc.labels:
        about = meta.get("algorithms", {}).get(label, "")
        code = meta.get("code", {}).get(label, "")
        lines.append(f"- {label}: {about}" + (f" (code {code})" if code else ""))
    for key in ("machine", "commands"):
        if key in meta:
            value = meta[key]
            lines += ["", f"{key.capitalize()}: " + ("; ".join(f"`{c}`" for c in value)
                                                      if isinstance(value, list) else value)]
    lines += ["", f"## Targets reached within {b} x D evaluations, all functions", "",
              t["reached"], f"## Within {b // 10} x D evaluations", "", t["reached_tenth"]]
    for d in (5, 20):
        if f"groups_D{d}" in t:
            lines += [f"## By function group, D = {d}, within {b} x D", "", t[f"groups_D{d}"]]
    if "pair" in t:
        p = meta["pair"]
        lines += [f"## {p[0]} / {p[1]}: targets reached per function within {b} x D", "",
                  t["pair"]]
    d = max(arc.dims)
    lines += [f"## Instances solved (1e-8 reached, of {len(arc.instances)}), D = {d}", "",
              t[f"solved_D{d}"]]
    return "\n".join(lines)


def write_report(arc: Archive, out: str) -> List[str]:
    """report.md and tables/bbob_cells.csv in `out`; returns the paths written."""
    return [files.write(os.path.join(out, "report.md"), report_text(arc), out),
            files.write(os.path.join(out, "tables", "bbob_cells.csv"), cells_csv(arc), out)]
