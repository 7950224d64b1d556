"""The report of a results directory or its archive: report.md, tables/ and plots/.

    from edmo_jax.experiments import report
    report.build("out/")     # out/archive.npz, out/report.md, out/tables/*, out/plots/*
    report.build("docs/results/x/archive.npz", out="tmp/")   # the same, without cells

Every table and plot is made from the archive (`edmo_jax.experiments.archive`): from
a results directory `build` first writes the archive into the output folder, then
reads it back; from an archive (or a folder holding one and no cells) it reads only
that. Both paths give the same bytes. The tables are `report_tables`' and the
comparison with the paper's own values `paper_comparison`'s; their names are
re-exported here.
"""

from __future__ import annotations

import json
import os
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from edmo_jax.experiments import archive, files, schema, store
from edmo_jax.experiments.paper_comparison import (PAPER_FACTOR, paper_comparison, paper_error,
                                                   paper_ratio)
from edmo_jax.experiments.report_tables import (ABLATION_VARIANTS, EQUAL_EVALS, AtEvaluations,
                                                Table, budget_label, details_csv,
                                                equal_evals_csv, fmt, gamma_table, headline,
                                                main_table, runs_csv, summaries)
from edmo_jax.experiments.results import load as load_results
from edmo_jax.experiments.spec import Budget, Cell, spec_diff

__all__ = [
    "ABLATION_VARIANTS", "AtEvaluations", "EQUAL_EVALS", "PAPER_FACTOR", "Table",
    "budget_label", "build", "check_target", "details_csv", "equal_evals_csv", "fmt",
    "gamma_table", "headline", "incomplete_message", "main_table", "paper_comparison",
    "paper_error", "paper_ratio", "remove_report", "runs_csv", "source", "summaries",
    "summary_json",
]


def _check_out(out: str) -> None:
    """The report's directory can be made: its nearest existing ancestor is a
    directory (one-line ValueError otherwise, before anything is written)."""
    if not out:  # never the current directory by default
        raise ValueError("the output directory is an empty path; give a directory")
    path = os.path.abspath(out)
    while not os.path.exists(path):
        path = os.path.dirname(path)
    if not os.path.isdir(path):
        raise ValueError(f"cannot write the report into {out}: {path} is a file, not a "
                         "directory; give another output directory")


def incomplete_message(root: str, results) -> Optional[str]:
    """None for a complete sweep, else one line naming what is missing."""
    missing = results.missing()
    if not missing:
        return None
    total = len(results.labels) * len(results.functions) * len(results.dims)
    damaged = [(c.id, why) for c, state, why in missing if state == "damaged"]
    names = ", ".join(c.id for c, _, _ in missing[:3]) + (", ..." if len(missing) > 3 else "")
    extra = (f" ({len(damaged)} damaged, e.g. {damaged[0][0]}: {damaged[0][1]})"
             if damaged else "")
    return (f"{root}: the sweep is incomplete: {len(missing)} of {total} cells missing "
            f"or damaged{extra}: {names}; run the sweep again to finish it, or report the "
            "complete functions only (--partial)")


def _partial_section(results) -> List[str]:
    """What a partial report leaves out: the missing cells, and the finished cells
    of incomplete functions."""
    missing = results.missing()
    lines = ["## Incomplete sweep", "",
             f"{len(missing)} of {len(results.labels) * len(results.functions) * len(results.dims)}"
             " cells are missing or damaged. The tables, tests and ranks cover only the "
             "functions that every algorithm finished.", ""]
    for dim in results.dims:
        _, fns = results.complete(dim)
        gone = [(c, state, why) for c, state, why in missing if c.dim == dim]
        if not gone:
            continue
        left = sorted({c.function for c, _, _ in gone})
        lines.append(f"D = {dim}: functions in the tables: "
                     f"{', '.join('F%d' % f for f in fns) or 'none'}; left out: "
                     f"{', '.join('F%d' % f for f in left)}.")
        lines.append("")
        lines += [f"- missing: `{c.id}`" if state == "missing" else
                  f"- damaged: `{c.id}` ({why})" for c, state, why in gone]
        unused = [f"`{Cell(a, results.suite, f, dim).id}`" for f in left for a in results.labels
                  if results.has(a, f, dim)]
        if unused:
            lines += ["", "Finished but not in the tables (their function is incomplete): "
                      + ", ".join(unused) + "."]
        lines.append("")
    return lines


def _write(out: str, path: str, text: str) -> str:
    """`text` into `path` inside the report's directory `out` (`files.write`)."""
    return files.write(path, text, out)


def _timing(results) -> dict:
    cells = results.manifest.get("cells", {})
    comp = sum(c.get("compile_s", 0.0) for c in cells.values())
    run = sum(c.get("run_s", 0.0) for c in cells.values())
    return {"compile_s": comp, "run_s": run, "n_cells": len(cells)}


def source(root: str, reference: Optional[str] = None):
    """What a report reads from `root`: (the archive `root` names, None), or
    (None, the results directory's `sweep.Results`)."""
    path = archive.locate(root)
    if path is not None:
        return archive.load(path, reference), None
    return None, load_results(root, reference)


class _Figures(NamedTuple):
    """Which figures a report draws, and how it saves them."""

    formats: Sequence[str]
    convergence_x: Sequence[str]
    per_function: bool
    dpi: int


def build(root: str, out: Optional[str] = None, plots: bool = True,
          formats: Sequence[str] = ("png", "pdf"), convergence_x: Sequence[str] =
          ("iterations", "evaluations"), per_function_plots: bool = False,
          extra_text: str = "", dpi: int = 110, partial: bool = False,
          reference: Optional[str] = None, overwrite: bool = False) -> Dict[str, List[str]]:
    """Write archive.npz, report.md, tables/ and plots/ for the results in `root`
    (into `out`, default `root`, or the archive's folder). Returns {"archive": [...],
    "tables": [...], "plots": [...], "report": [...]}.

    `root`: a results directory (its archive is written into `out` first, and
    everything is made from that file), or an archive, or a folder holding one
    and no cells (then nothing but the archive is read; it is copied into `out`).
    An incomplete sweep (a cell missing or damaged) is refused unless `partial`;
    then the report lists what is missing and ranks only the complete functions.
    `reference`: the algorithm the tests compare against (default: the manifest's).
    An `out` holding another sweep's archive or results (`check_target`) is
    refused unless `overwrite`; then the files of the old report that this one
    does not write (in tables/ and plots/) are removed. Every file is written
    with `files.write` (inside `out`, never through a link, atomically).
    """
    arc, cells = source(root, reference)
    if out is None:
        out = root if arc is None else os.path.dirname(arc.root) or "."
    incomplete, replaced = _refuse_early(root, out, arc, cells, partial, overwrite,
                                         formats if plots else (), dpi)
    path = _place_archive(arc, cells, out)
    results = archive.load(path, reference)
    written = {"archive": [path], "tables": [], "plots": [], "report": []}
    md = _preamble(results, extra_text)
    if incomplete:
        md += _partial_section(results)
    heads = _complete_summaries(results)
    if heads:
        md += ["## Headline", ""] + [headline(results, d, s) + "\n" for d, s in heads.items()]
    figures = _Figures(formats, convergence_x, per_function_plots, dpi) if plots else None
    for dim in results.dims:
        md += _dimension_section(results, dim, heads.get(dim), out, written, figures)
    written["report"].append(_write(out, os.path.join(out, "report.md"), "\n".join(md)))
    if replaced:  # the old report's files this one did not write
        remove_report(out, [p for paths in written.values() for p in paths])
    return written


def check_target(out: str, spec: dict, cells: Sequence[str], overwrite: bool = False,
                 kind: str = "sweep", results: bool = True) -> bool:
    """Refuse (one-line ValueError) to write an archive of `spec` holding the cells
    `cells` into `out` when `out` holds another sweep's results, unless `overwrite`:
    a manifest.json (a results directory) of another spec, or one that cannot be
    read (`results`: checked); an archive.npz of another kind or spec, or one that
    cannot be read (but beside the cells it is packed from: that one is rewritten
    from them), or one of this spec holding cells that the new one lacks (they
    would be lost). Returns whether `out` holds another sweep's archive (replaced
    under `overwrite`)."""
    hint = "give another --out, or --overwrite to replace it"
    manifest = os.path.join(out, store.MANIFEST)
    if results and os.path.lexists(manifest):
        try:
            m = schema.manifest(manifest, store.read_json(manifest, "the manifest"))
            why = None if m["spec"] == spec else (
                f"{out} is the results directory of another sweep (its spec differs in "
                f"{spec_diff(m['spec'], spec)})")
        except (ValueError, OSError) as e:
            why = f"{out} holds a manifest that cannot be read ({e})"
        if why and not overwrite:
            raise ValueError(f"{why}; {hint}")
    path = os.path.join(out, archive.FILE)
    if not os.path.lexists(path):
        return False
    own = store.holds_cells(out)
    try:
        old = archive.load(path)
    except (ValueError, OSError) as e:
        if own:
            return False  # rewritten from the cells beside it
        why = f"{path} cannot be read ({e})"
    else:
        lost = sorted(set(old.meta["cells"]) - set(cells))
        if old.kind != kind:
            why = (f"{path} is a {old.kind} archive: writing a {kind} report here would "
                   "replace it")
        elif old.spec != spec:
            why = (f"{path} is the archive of another sweep (its spec differs in "
                   f"{spec_diff(old.spec, spec)})")
        elif lost:
            why = (f"{path} holds {len(lost)} cells that the new archive lacks (e.g. "
                   f"{lost[0]}); they would be lost: merge the parts (`edmo merge`)")
        else:
            return False
    if not overwrite:
        raise ValueError(f"{why}; {hint}")
    return True


def remove_report(out: str, keep: Sequence[str] = ()) -> None:
    """Remove the report in `out` (report.md, the files of tables/ and plots/) but
    for the files `keep`: the report of a sweep whose archive was replaced. A link
    among them is refused (`files.refuse_links`), never followed."""
    names = ("report.md", "tables", "plots")
    files.refuse_links(out, names)
    keep = {os.path.abspath(p) for p in keep}
    paths = [os.path.join(out, names[0])] + [
        os.path.join(out, sub, n) for sub in names[1:] if os.path.isdir(os.path.join(out, sub))
        for n in sorted(os.listdir(os.path.join(out, sub)))]
    for p in paths:
        if os.path.isfile(p) and os.path.abspath(p) not in keep:
            os.remove(p)


def _refuse_early(root: str, out: str, arc, cells, partial: bool, overwrite: bool = False,
                  formats: Sequence[str] = (), dpi: int = 110) -> Tuple[Optional[str], bool]:
    """Refuse, before anything is written: an output directory that cannot be made,
    bad figure formats or resolution, an incomplete sweep (unless `partial`), a
    study's archive, links among the report's files, and an output that holds
    another sweep's archive or results (`check_target`, unless `overwrite`).
    Returns the incomplete message (None: complete), and whether another sweep's
    archive is replaced."""
    _check_out(out)
    if formats:
        from edmo_jax.experiments import plots as P
        P.check_formats(formats)
    if isinstance(dpi, bool) or not isinstance(dpi, int) or dpi < 1:
        raise ValueError(f"dpi must be a positive int, got {dpi!r}")
    res = arc or cells
    incomplete = incomplete_message(root if arc is None else arc.root, res)
    if incomplete and not partial:
        raise ValueError(incomplete)
    if arc is not None and arc.kind != "sweep":
        raise ValueError(f"{arc.root} is a {arc.kind} archive; rebuild it with `edmo report "
                         f"{arc.root}`, which writes that study's own report")
    path = os.path.join(out, archive.FILE)
    rewrite = arc is None or not (os.path.exists(path) and os.path.samefile(path, arc.root))
    files.refuse_links(out, ("report.md", "tables", "plots") + ((archive.FILE,) if rewrite
                                                               else ()))
    done = [Cell(a, res.suite, f, d).id for f, d in res.problems for a in res.labels
            if res.has(a, f, d)]
    replaced = check_target(out, res.spec, done, overwrite) if rewrite else False
    return incomplete, replaced


def _place_archive(arc, cells, out: str) -> str:
    """The report's archive in `out`: packed from the cells, or a copy of the archive
    read (nothing is written where it is that file already); returns its path."""
    path = os.path.join(out, archive.FILE)
    if arc is None:
        archive.save(archive.pack(cells), path, root=out)
    elif not (os.path.exists(path) and os.path.samefile(path, arc.root)):
        data = open(arc.root, "rb").read()
        files.write(path, data, out)
    return path


def _preamble(results, extra_text: str) -> List[str]:
    """The report's title, protocol, how to read its tests, and the time it took."""
    spec = results.spec
    budget = Budget(**spec["budget"]).describe()
    tm = _timing(results)
    md = [f"# {results.name or 'Sweep'}: {results.suite.upper()}, D = "
          f"{', '.join(map(str, results.dims))}", ""]
    md += ["Protocol: " + ", ".join([
        f"algorithms {', '.join(results.labels)}", budget, f"{results.runs} runs",
        f"master seed {spec['seed']}", "float64" if spec["x64"] else "float32",
        f"functions {', '.join('F%d' % f for f in results.functions)}"]) + ".",
           f"Reference for the tests: {results.reference}. Errors are f - f* (f* the "
           "suite's optimum); +/=/-: Wilcoxon test of the reference against each column at "
           "alpha = 0.05, '+' the reference is significantly better. Runs are paired "
           "(same seeds for every algorithm), so the signed-rank row is the main one; "
           "the rank-sum row treats the runs as independent. Each verdict names its "
           f"budget: {budget_label(spec)} (the final errors), or equal evaluations: per "
           "function, both algorithms at one count g, the last of the archive's grid "
           f"(10^(k/{archive.GRID_PER_DECADE}) evaluations, and the sweep's evaluation "
           "budget) <= the smaller of their two median n_evals, on every run's "
           "best-so-far error at g (tables/equal_evals_D*.csv).", "",
           f"Cells: {tm['n_cells']}; compile time {tm['compile_s']:.1f} s, run time "
           f"{tm['run_s']:.1f} s (sum over cells; jax {results.manifest['versions'].get('jax')}, "
           f"{_devices(results)}).", ""]
    if extra_text:
        md += [extra_text.rstrip(), ""]
    return md


def _complete_summaries(results) -> Dict[int, dict]:
    """`summaries` of every dimension that has complete functions."""
    heads = {}
    for dim in results.dims:
        labels, fns = results.complete(dim)
        if labels and fns:
            heads[dim] = summaries(results, dim)
    return heads


def _dimension_section(results, dim: int, s: Optional[dict], out: str,
                       written: Dict[str, List[str]], figures: Optional[_Figures]) -> List[str]:
    """The section of one dimension: its tables written (their paths added to
    `written`), the text around them, the gamma table, the paper comparison, the
    figures (none when `figures` is None)."""
    labels, fns = results.complete(dim)
    if not labels or not fns:
        return [f"No complete cells at D = {dim} yet.", ""]
    t = main_table(results, dim, s)
    written["tables"] += _write_tables(results, dim, s, t, out)
    md = [f"## D = {dim}: final error, mean (Ave) and std over runs", "", t.markdown()]
    md += [_friedman_line(s["friedman"], fns, labels), ""]
    md += [_mean_evaluations_line(results, dim, labels, fns), ""]
    md += _gamma_section(results, dim, s, out, written)
    pc = paper_comparison(results, dim, s)
    if pc:
        md += [f"### Against the paper, D = {dim}", "", pc]
    if figures is not None:
        md += _figures_section(results, dim, labels, fns, s["friedman"], out, written, figures)
    return md


def _write_table(out: str, stem: str, table: Table) -> List[str]:
    """`table` as `<stem>.md`, `.csv` and `.tex`; returns the paths."""
    return [_write(out, stem + ".md", table.markdown()),
            _write(out, stem + ".csv", table.csv()), _write(out, stem + ".tex", table.latex())]


def _write_tables(results, dim: int, s: dict, t: Table, out: str) -> List[str]:
    """tables/: the summary (the main table `t`), details, runs and equal_evals of `dim`."""
    tables = os.path.join(out, "tables")
    return _write_table(out, os.path.join(tables, f"summary_D{dim}"), t) + [
        _write(out, os.path.join(tables, f"details_D{dim}.csv"), details_csv(results, dim, s)),
        _write(out, os.path.join(tables, f"runs_D{dim}.csv"), runs_csv(results, dim)),
        _write(out, os.path.join(tables, f"equal_evals_D{dim}.csv"),
               equal_evals_csv(results, dim, s))]


def _friedman_line(fr, fns, labels) -> str:
    if fr.p_value is not None:
        return (f"Friedman test over {len(fns)} functions and {len(labels)} algorithms: "
                f"chi2 = {fr.statistic:.2f}, p = {fr.p_value:.3g}.")
    return "Friedman test: needs at least 3 algorithms and 2 functions."


def _mean_evaluations_line(results, dim: int, labels, fns) -> str:
    return "Mean evaluations per run: " + ", ".join(
        f"{a} {np.mean([float(results.n_evals(a, f, dim).mean()) for f in fns]):.0f}"
        for a in labels) + "."


def _gamma_section(results, dim: int, s: dict, out: str,
                   written: Dict[str, List[str]]) -> List[str]:
    """The ablation factor's table (written to tables/gamma_D<dim>.*) and its text,
    where the sweep has EDMO and ablation variants; else nothing."""
    g = gamma_table(results, dim, results.reference)
    if g is None:
        return []
    written["tables"] += _write_table(out, os.path.join(out, "tables", f"gamma_D{dim}"), g)
    return [f"### Ablation factor gamma (Eq. 21), D = {dim}", "",
            "gamma (f) = mean f(EDMO) / mean f(variant) with f the best fitness, as "
            "the paper (f > 0 on CEC suites), to set beside the paper's Table 4 only: "
            "with the CEC biases (100 F) it is close to 1 wherever the errors are "
            "small next to the bias. gamma (f - f*) is the same ratio of the mean "
            "errors, the comparison. gamma < 1: the variant is worse than EDMO (at "
            f"{s['budget']}).", "", g.markdown()]


def _figures_section(results, dim: int, labels, fns, fr, out: str,
                     written: Dict[str, List[str]], figures: _Figures) -> List[str]:
    """plots/: the Friedman ranks, the convergence grids, the final errors' boxes (and
    one convergence figure per function if asked); returns the report's links."""
    from edmo_jax.experiments import plots as P
    pdir = os.path.join(out, "plots")

    def save(fig, name: str) -> None:
        written["plots"] += P.save(fig, os.path.join(pdir, name), figures.formats, figures.dpi,
                                   root=out)

    save(P.friedman_bar(labels, fr.mean_ranks,
                        f"{results.suite.upper()} D = {dim}: Friedman mean rank"),
         f"friedman_D{dim}")
    for x in figures.convergence_x:
        save(P.convergence_grid(results, dim, x, functions=fns, labels=labels),
             f"convergence_{x}_D{dim}")
    save(P.boxplot_grid(results, dim, functions=fns, labels=labels), f"box_D{dim}")
    if figures.per_function:
        for f in fns:
            save(P.convergence(results, f, dim, labels=labels), f"convergence_D{dim}_F{f}")
    return [f"![Friedman ranks](plots/friedman_D{dim}.png)", "",
            f"![Convergence](plots/convergence_iterations_D{dim}.png)", "",
            f"![Final errors](plots/box_D{dim}.png)", ""]


def _devices(results) -> str:
    cells = results.manifest.get("cells", {})
    if not cells:
        return "no cells"
    c = next(iter(cells.values()))
    return f"{c.get('devices', 1)} device(s), {c.get('processes', 1)} process(es)"


def summary_json(root: str) -> str:
    """A compact JSON of the main statistics (for scripts), complete functions only."""
    arc, cells = source(root)
    results = arc or archive.of(cells)
    out = {}
    for dim in results.dims:
        s = summaries(results, dim)
        out[str(dim)] = {
            "labels": s["labels"], "functions": s["functions"],
            "mean": {a: [s["describe"][a][f].mean for f in s["functions"]] for a in s["labels"]},
            "friedman_mean_ranks": s["friedman"].mean_ranks.tolist(),
            "tally": s["tally"], "tally_equal_evals": s["tally_evals"],
            "median_evals": s["median_evals"]}
    return json.dumps(out, indent=1)
