"""Tables (Markdown, CSV, LaTeX) and figures of a results directory or its archive.

    from edmo_jax.experiments import report
    report.build("out/")     # out/archive.npz, out/report.md, out/tables/*, out/plots/*
    report.build("docs/results/x/archive.npz", out="tmp/")   # the same, without cells

Every table and plot is made from the archive (`edmo_jax.experiments.archive`): from
a results directory `build` first writes the archive into the output folder, then
reads it back; from an archive (or a folder holding one and no cells) it reads only
that. Both paths give the same bytes.

The main table is laid out like the paper's Tables 4-7: rows function x {Ave, Std}
of the final error f - f*, one column per algorithm, the best of each row in bold,
and bottom rows with the Friedman mean rank, the overall rank and the Wilcoxon
+/=/- of the reference algorithm (EDMO) against each other one (signed-rank test on
the paired runs, alpha = 0.05; "+": the reference is significantly better), each
labelled with its budget: at the sweep's budget (equal iterations, or the
evaluation budget), and at equal evaluations, where each pair (reference R, other
A) is compared on one function at the same count g, the last count of the
archive's evaluation grid <= E = min(median n_evals of R, of A), on every run's
best-so-far error at g (the same test and tie rule, `stats.compare`). Every
comparison is on errors f - f*; only the paper's gamma (Eq. 21) is also given on f.
"""

from __future__ import annotations

import csv
import io
import json
import os
from typing import Dict, List, NamedTuple, Optional, Sequence

import numpy as np

from edmo_jax.experiments import archive, stats, sweep as experiment
from edmo_jax.experiments.sweep import Cell

ABLATION_VARIANTS = ("DMO", "LDMO", "DDMO", "BDMO", "LDDMO", "LBDMO", "DBDMO")


def fmt(v: float) -> str:
    """The paper's number format, 4 decimals in scientific notation (2.7061E+03)."""
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "nan"
    return f"{float(v):.4E}"


# ------------------------------------------------------------------------ the table
class Table:
    """Rows of (first column, second column, cells, bold flags), and a header."""

    def __init__(self, header: List[str], caption: str = ""):
        self.header = header
        self.rows: List[tuple] = []  # (c0, c1, [cells], [bold], rule_before)
        self.caption = caption

    def add(self, c0: str, c1: str, cells: Sequence[str], bold=None, rule: bool = False):
        bold = list(bold) if bold is not None else [False] * len(cells)
        self.rows.append((c0, c1, list(cells), bold, rule))

    def markdown(self) -> str:
        out = ["| " + " | ".join(self.header) + " |",
               "|" + "|".join(["---"] * 2 + ["---:"] * (len(self.header) - 2)) + "|"]
        for c0, c1, cells, bold, _ in self.rows:
            cs = [f"**{c}**" if b else c for c, b in zip(cells, bold)]
            out.append("| " + " | ".join([c0, c1] + cs) + " |")
        return "\n".join(out) + "\n"

    def csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.header)
        for c0, c1, cells, _, _ in self.rows:
            w.writerow([c0, c1] + cells)
        return buf.getvalue()

    def latex(self) -> str:
        n = len(self.header) - 2
        lines = [r"% requires \usepackage{booktabs}", r"\begin{table}[htbp]", r"\centering"]
        if self.caption:
            lines.append(r"\caption{" + _tex(self.caption) + "}")
        lines += [r"\resizebox{\linewidth}{!}{%", r"\begin{tabular}{ll" + "r" * n + "}",
                  r"\toprule",
                  " & ".join(_tex(h) for h in self.header) + r" \\", r"\midrule"]
        for c0, c1, cells, bold, rule in self.rows:
            if rule:
                lines.append(r"\midrule")
            cs = [r"\textbf{" + _tex(c) + "}" if b else _tex(c) for c, b in zip(cells, bold)]
            lines.append(" & ".join([_tex(c0), _tex(c1)] + cs) + r" \\")
        lines += [r"\bottomrule", r"\end{tabular}}", r"\end{table}"]
        return "\n".join(lines) + "\n"


def _tex(s: str) -> str:
    rep = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
           "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\^{}"}
    return "".join(rep.get(ch, ch) for ch in str(s))


def _best(values: Sequence[float]) -> List[bool]:
    v = np.asarray(values, float)
    if not np.isfinite(v).any():
        return [False] * len(v)
    m = np.nanmin(v)
    return [bool(x == m) for x in v]


# ---------------------------------------------------------------------- statistics
class AtEvaluations(NamedTuple):
    """One equal-evaluations comparison of the reference with another algorithm."""

    budget: float  # E = min(median n_evals of the reference, of the other)
    at: Optional[int]  # g: the grid count compared, the last <= E (None: none)
    reference: np.ndarray  # (runs,) best-so-far errors at g
    other: np.ndarray
    test: Optional[stats.Comparison]  # None where a run had not started by g


def budget_label(spec: dict) -> str:
    """The budget at which the final errors compare the algorithms."""
    b = experiment.Budget(**spec["budget"])
    if b.evals_per_dim is not None:
        return f"evaluation budget ({b.evals_per_dim} x D)"
    if b.max_evals is not None:
        return f"evaluation budget ({b.max_evals})"
    return f"equal iterations (T = {b.max_iters})"


EQUAL_EVALS = "equal evaluations"


def _equal_evaluations(arc, dim: int, ref: str, labels, fns, paired: bool) -> dict:
    med = {a: {f: float(np.median(arc.n_evals(a, f, dim))) for f in fns} for a in labels}
    at = {}
    for a in labels:
        if a == ref:
            continue
        at[a] = {}
        for f in fns:
            e = min(med[ref][f], med[a][f])
            g, er = arc.at_evaluations(ref, f, dim, e)
            _, ea = arc.at_evaluations(a, f, dim, e)
            ok = g is not None and not (np.isnan(er).any() or np.isnan(ea).any())
            at[a][f] = AtEvaluations(e, g, er, ea,
                                     stats.compare(er, ea, paired=paired) if ok else None)
    return {"equal_evals": at,
            "tally_evals": {a: stats.tally([x.test.sign for x in at[a].values() if x.test])
                            for a in at},
            "median_evals": {a: float(np.median([arc.n_evals(a, f, dim) for f in fns]))
                             for a in labels}}


def summaries(results, dim: int, paired: bool = True) -> dict:
    """`stats.summary_table` of the final errors, and the equal-evaluations
    comparisons ("equal_evals", "tally_evals") and median evaluations per run."""
    arc = archive.of(results)
    labels, fns = arc.complete(dim)
    errors = {a: {f: arc.errors(a, f, dim) for f in fns} for a in labels}
    ref = arc.reference if arc.reference in labels else labels[0]
    s = stats.summary_table(errors, ref, paired=paired)
    s.update(_equal_evaluations(arc, dim, ref, labels, fns, paired))
    s["budget"] = budget_label(arc.spec)
    return s


def main_table(results, dim: int, summary: Optional[dict] = None) -> Table:
    results = archive.of(results)
    s = summary or summaries(results, dim)
    labels, fns, ref = s["labels"], s["functions"], s["reference"]
    suite = results.suite.upper()
    t = Table(["Function", "Metric"] + labels,
              caption=f"{suite}, D = {dim}: final error f - f* over {results.runs} runs")
    for f in fns:
        aves = [s["describe"][a][f].mean for a in labels]
        stds = [s["describe"][a][f].std for a in labels]
        t.add(f"{suite}-F{f}", "Ave", [fmt(v) for v in aves], _best(aves))
        if results.runs > 1:
            t.add("", "Std", [fmt(v) for v in stds], _best(stds))
        else:  # one run has no spread: no number, nothing in bold
            t.add("", "Std", ["—"] * len(labels))
    fr = s["friedman"]
    t.add("Friedman mean rank", s["budget"], [f"{r:.2f}" for r in fr.mean_ranks],
          _best(fr.mean_ranks), rule=True)
    t.add("Overall rank", s["budget"], [str(int(r)) for r in fr.overall], _best(fr.overall))
    t.add("+/=/- (signed-rank)", s["budget"], [s["tally"].get(a, "—") if a != ref else "—"
                                               for a in labels])
    rs = {a: stats.tally([stats.compare(results.errors(ref, f, dim), results.errors(a, f, dim),
                                        paired=False).sign for f in fns])
          for a in labels if a != ref}
    t.add("+/=/- (rank-sum)", s["budget"], [rs.get(a, "—") for a in labels])
    t.add("+/=/- (signed-rank)", EQUAL_EVALS, [s["tally_evals"].get(a, "—") for a in labels])
    t.add("Evaluations per run", "median", [f"{s['median_evals'][a]:.0f}" for a in labels])
    t.add("Evaluations compared", EQUAL_EVALS + ", median", [
        _median_compared(s["equal_evals"][a]) if a != ref else "—" for a in labels])
    return t


def details_csv(results, dim: int, summary: Optional[dict] = None) -> str:
    """Per function and algorithm: best, worst, mean, median, std of the error,
    the tests against the reference, evaluations and times."""
    results = archive.of(results)
    s = summary or summaries(results, dim)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["function", "algorithm", "best", "worst", "mean", "median", "std",
                "p_signedrank", "sign_signedrank", "p_ranksum", "sign_ranksum",
                "mean_evals", "compile_s", "run_s"])
    ref = s["reference"]
    for f in s["functions"]:
        for a in s["labels"]:
            d = s["describe"][a][f]
            meta = results.cell(a, f, dim)[1]
            if a == ref:
                sr = rs = None
            else:
                sr = s["tests"][a][f]
                rs = stats.compare(results.errors(ref, f, dim), results.errors(a, f, dim),
                                   paired=False)
            w.writerow([f, a] + [repr(x) for x in d] +
                       ([f"{sr.p_value:.4g}", sr.sign, f"{rs.p_value:.4g}", rs.sign]
                        if sr else ["", "", "", ""]) +
                       [meta["n_evals"]["mean"], meta["compile_s"], meta["run_s"]])
    return buf.getvalue()


def runs_csv(results, dim: int) -> str:
    """Every run's final error: function, algorithm, run, error."""
    results = archive.of(results)
    labels, fns = results.complete(dim)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["function", "algorithm", "run", "error"])
    for f in fns:
        for a in labels:
            for r, e in enumerate(results.errors(a, f, dim)):
                w.writerow([f, a, r, repr(float(e))])
    return buf.getvalue()


def equal_evals_csv(results, dim: int, summary: Optional[dict] = None) -> str:
    """Per function and algorithm: the equal-evaluations comparison with the
    reference (E, the grid count g compared, the median errors at g, the test)."""
    results = archive.of(results)
    s = summary or summaries(results, dim)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["function", "reference", "algorithm", "median_evals_reference",
                "median_evals", "budget_E", "compared_at", "median_error_reference",
                "median_error", "p_signedrank", "sign_signedrank"])
    ref = s["reference"]
    for f in s["functions"]:
        for a, by_f in s["equal_evals"].items():
            x = by_f[f]
            w.writerow([f, ref, a, repr(float(np.median(results.n_evals(ref, f, dim)))),
                        repr(float(np.median(results.n_evals(a, f, dim)))), repr(x.budget),
                        "" if x.at is None else x.at,
                        repr(float(np.median(x.reference))), repr(float(np.median(x.other))),
                        f"{x.test.p_value:.4g}" if x.test else "",
                        x.test.sign if x.test else "n/a"])
    return buf.getvalue()


def _median_compared(by_function: dict) -> str:
    """The median over functions of the count g both were compared at."""
    gs = [x.at for x in by_function.values() if x.test]
    return f"{np.median(gs):.0f}" if gs else "—"


def headline(results, dim: int, summary: Optional[dict] = None) -> str:
    """The reference against each algorithm under both budgets, with the
    evaluations each spent (one Markdown paragraph)."""
    results = archive.of(results)
    s = summary or summaries(results, dim)
    ref, others = s["reference"], [a for a in s["labels"] if a != s["reference"]]
    if not others:
        return f"D = {dim}: one algorithm, no comparison."
    ev = s["median_evals"]
    n = len(s["functions"])
    final = "; ".join(f"{a} {s['tally'][a]} ({ref} {ev[ref]:.0f}, {a} {ev[a]:.0f} "
                      "evaluations per run)" for a in others)
    at = []
    for a in others:
        skipped = sum(x.test is None for x in s["equal_evals"][a].values())
        at.append(f"{a} {s['tally_evals'][a]} (both at a median of "
                  f"{_median_compared(s['equal_evals'][a])} evaluations per run" +
                  (f"; {skipped} functions not comparable" if skipped else "") + ")")
    return (f"**D = {dim}, {ref} against each algorithm** (Wilcoxon signed-rank on the "
            f"errors f - f*, +/=/- over {n} functions, '+': {ref} significantly better). "
            f"At {s['budget']}: {final}. At {EQUAL_EVALS} (per function, both at the "
            f"last grid count <= the smaller median n_evals): {'; '.join(at)}.")


def gamma_table(results, dim: int, reference: str = "EDMO") -> Optional[Table]:
    """Eq. 21, gamma = mean f(EDMO) / mean f(variant), for the variants present
    (the paper's, on biased f: to set beside its Table 4 only), and the same
    ratio of the mean errors f - f* (the comparison)."""
    results = archive.of(results)
    labels, fns = results.complete(dim)
    variants = [a for a in labels if a != reference and a in ABLATION_VARIANTS]
    if reference not in labels or not variants:
        return None
    t = Table(["Function", ""] + variants,
              caption=f"Ablation factor gamma = f_{reference} / f_variant (Eq. 21, mean best "
                      f"fitness f) and the same ratio of the mean errors f - f*, "
                      f"{results.suite.upper()} D = {dim}")
    suite = results.suite.upper()
    gammas, ratios = [], []
    for f in fns:
        g = [stats.ablation_gamma(results.fitness(reference, f, dim), results.fitness(a, f, dim))
             for a in variants]
        r = [stats.ablation_gamma(results.errors(reference, f, dim), results.errors(a, f, dim))
             for a in variants]
        gammas.append(g)
        ratios.append(r)
        t.add(f"{suite}-F{f}", "gamma (f)", [f"{x:.2f}" for x in g],
              [x == min(g) and len(g) > 1 for x in g])
        t.add("", "gamma (f - f*)", [f"{x:.2f}" for x in r],
              [x == min(r) and len(r) > 1 for x in r])
    t.add("mean", "gamma (f)", [f"{x:.3f}" for x in np.mean(gammas, axis=0)], rule=True)
    t.add("mean", "gamma (f - f*)", [f"{x:.3f}" for x in np.mean(ratios, axis=0)])
    return t


PAPER_FACTOR = 10.0  # "ours differs from the paper's by more than 10x" (issue 17)


def paper_error(ave: float, optimum: float) -> tuple:
    """The paper's mean error Ave - f*, and its uncertainty: half a unit of the
    fifth significant digit, the precision the paper prints Ave to (2.7061E+03)."""
    import math
    resolution = 0.5 * 10.0 ** (math.floor(math.log10(abs(ave))) - 4) if ave else 0.0
    return ave - optimum, resolution


def paper_ratio(ours: float, paper: float, resolution: float) -> tuple:
    """(ours / paper or None, within PAPER_FACTOR: True, False or None, remark).

    A paper error within its printing resolution of 0 has no ratio: ours agrees if
    it is below PAPER_FACTOR times that resolution. A paper value below f* by more
    than the resolution is impossible (a defect of the table): no verdict."""
    if paper < -resolution:
        return None, None, "paper below f*"
    if paper <= resolution:
        return None, bool(ours <= PAPER_FACTOR * resolution), f"paper at f* (to {resolution:.0E})"
    ratio = ours / paper
    return ratio, bool(1.0 / PAPER_FACTOR <= ratio <= PAPER_FACTOR), ""


def _paper_table(results, dim: int):
    """(table name, {label: {F: (Ave, Std)}}) of the paper for this sweep, or None."""
    from edmo_jax.experiments import paper_tables
    if results.name in paper_tables.TABLES_BY_PRESET:
        return paper_tables.TABLES_BY_PRESET[results.name]
    return paper_tables.TABLES.get((results.suite, dim))


def _paper_agreement(label: str, entries, suite: str) -> tuple:
    """Rows `| label | F | ours | paper | ratio | remark |` of one algorithm, and its
    summary [label, within, ours lower, median ratio, flag]; `entries`: (function,
    our mean error, the paper's Ave, f*, suspect row) per function."""
    rows, ratios = [], []
    counted = within = lower = 0
    for f, ours, ave, optimum, suspect in entries:
        paper, res = paper_error(ave, optimum)
        ratio, ok, remark = paper_ratio(ours, paper, res)
        if suspect:
            remark, ok = "; ".join(x for x in ("suspect row", remark) if x), None
        elif ok is not None:
            counted += 1
            within += ok
            lower += ours < paper
            if ratio is not None:
                ratios.append(ratio)
        cell = "—" if ratio is None else f"{ratio:.3g}"
        rows.append(f"| {label} | {suite}-F{f} | {fmt(ours)} | {fmt(paper)} | "
                    f"{'**' + cell + '**' if ok is False else cell} | {remark} |")
    far = counted - within
    flag = (f"**ours differs by more than {PAPER_FACTOR:g}x on {far} of {counted}: to "
            "investigate**" if far > counted / 2 else "")
    return rows, [label, f"{within} of {counted}", f"{lower} of {counted}",
                  f"{np.median(ratios):.3g}" if ratios else "—", flag]


def paper_comparison(results, dim: int, summary: Optional[dict] = None) -> Optional[str]:
    """Our mean final error next to the paper's (Tables 2, 5, 6, 7), on errors only.

    For every algorithm of the sweep that the paper's table has, per function: our
    mean error f - f*, the paper's Ave - f* (f* from the problem registry, the
    suite's standard optimum, 100 F on CEC2017), and ours / paper. Per algorithm:
    on how many functions the two agree within PAPER_FACTOR, and a flag where they
    differ by more on most of them (issue 17 asks the report to investigate those).
    Rows the paper_tables module marks suspect are shown but not counted. None where
    the paper has no table for this sweep or shares no algorithm with it."""
    from edmo_jax.experiments import paper_tables
    import problems
    found = _paper_table(results, dim)
    if found is None:
        return None
    name, table = found
    s = summary or summaries(results, dim)
    common = [a for a in s["labels"] if a in table]
    fns = [f for f in s["functions"] if all(f in table[a] for a in common)]
    if not common or not fns:
        return None
    suite = results.suite.upper()
    suspect = set(paper_tables.SUSPECT.get(name, ()))
    optimum = {f: problems.make(results.suite, f, dim).optimum for f in fns}
    rows, summary_rows = [], []
    for a in common:
        r, line = _paper_agreement(a, [(f, float(s["describe"][a][f].mean), table[a][f][0],
                                        optimum[f], f in suspect) for f in fns], suite)
        rows += r
        summary_rows.append(line)
    ours_m = [[s["describe"][a][f].mean for a in common] for f in fns]
    paper_m = [[table[a][f][0] - optimum[f] for a in common] for f in fns]
    b = results.spec["budget"]
    caveat = ""
    if (b["pop_size"], b["max_iters"], b["max_evals"], b["evals_per_dim"],
            results.runs) != (50, 500, None, None, 30):
        caveat = (f" Caution: this sweep's protocol ({experiment.Budget(**b).describe()}, "
                  f"{results.runs} runs) is not the paper's (N = 50, T = 500, 30 runs).")
    lines = [f"Mean final error f - f* over the runs, ours next to the paper's {name} "
             f"({suite}, D = {dim}), whose error is its Ave minus f* (the suite's optimum "
             f"from the problem registry), to half a unit of its fifth printed digit. "
             f"ratio = ours / paper; agreement: the ratio within {PAPER_FACTOR:g}x either "
             f"way (in bold where it is not).{caveat}", ""]
    if name in paper_tables.NOTES:
        lines += [f"Note: {paper_tables.NOTES[name]}" + (
            f" Suspect rows ({len(suspect & set(fns))} here) are listed but not counted."
            if suspect & set(fns) else ""), ""]
    fo = stats.friedman(np.array(ours_m))
    fp = stats.friedman(np.array(paper_m))
    pf = ({} if results.name in paper_tables.TABLES_BY_PRESET else
          paper_tables.FRIEDMAN.get((results.suite, dim), {}).get("Friedman average", {}))
    lines += [f"| Algorithm | within {PAPER_FACTOR:g}x | ours lower | median ours/paper | "
              "Friedman rank among these, ours | paper's | paper's Friedman average (of 15) | |",
              "|---|---:|---:|---:|---:|---:|---:|---|"]
    for r, ro, rp in zip(summary_rows, fo.mean_ranks, fp.mean_ranks):
        lines.append("| " + " | ".join(r[:4] + [f"{ro:.2f}", f"{rp:.2f}",
                                                 f"{pf[r[0]]:.2f}" if r[0] in pf else "—",
                                                 r[4]]) + " |")
    lines += ["", "| Algorithm | Function | ours | paper | ours / paper | |",
              "|---|---|---:|---:|---:|---|"] + rows
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- build
def _check_out(out: str) -> None:
    """The report's directory can be made: its nearest existing ancestor is a
    directory (one-line ValueError otherwise, before anything is written)."""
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


def _write(path: str, text: str) -> str:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        fh.write(text)
    return path


def _timing(results) -> dict:
    cells = results.manifest.get("cells", {})
    comp = sum(c.get("compile_s", 0.0) for c in cells.values())
    run = sum(c.get("run_s", 0.0) for c in cells.values())
    by = {}
    for c in cells.values():
        b = by.setdefault(c["label"], {"compile_s": 0.0, "run_s": 0.0, "evals": []})
        b["compile_s"] += c.get("compile_s", 0.0)
        b["run_s"] += c.get("run_s", 0.0)
        b["evals"].append(c["n_evals"]["mean"])
    return {"compile_s": comp, "run_s": run, "by_label": by, "n_cells": len(cells)}


def source(root: str, reference: Optional[str] = None):
    """What a report reads from `root`: (the archive `root` names, None), or
    (None, the results directory's `sweep.Results`)."""
    path = archive.locate(root)
    if path is not None:
        return archive.load(path, reference), None
    return None, experiment.load(root, reference)


def _study_kind(path: str) -> Optional[str]:
    """The kind of the archive at `path` when it is a study's (not a sweep's); None
    when there is none, or a damaged one (the cells then rebuild it)."""
    try:
        kind = archive.load(path).kind if os.path.exists(path) else "sweep"
    except ValueError:
        return None
    return None if kind == "sweep" else kind


def build(root: str, out: Optional[str] = None, plots: bool = True,
          formats: Sequence[str] = ("png", "pdf"), convergence_x: Sequence[str] =
          ("iterations", "evaluations"), per_function_plots: bool = False,
          extra_text: str = "", dpi: int = 110, partial: bool = False,
          reference: Optional[str] = None) -> Dict[str, List[str]]:
    """Write archive.npz, report.md, tables/ and plots/ for the results in `root`
    (into `out`, default `root`, or the archive's folder). Returns {"archive": [...],
    "tables": [...], "plots": [...], "report": [...]}.

    `root`: a results directory (its archive is written into `out` first, and
    everything is made from that file), or an archive, or a folder holding one
    and no cells (then nothing but the archive is read; it is copied into `out`).
    An incomplete sweep (a cell missing or damaged) is refused unless `partial`;
    then the report lists what is missing and ranks only the complete functions.
    `reference`: the algorithm the tests compare against (default: the manifest's).
    """
    arc, cells = source(root, reference)
    out = out or (root if arc is None else os.path.dirname(arc.root) or ".")
    _check_out(out)
    incomplete = incomplete_message(root if arc is None else arc.root, arc or cells)
    if incomplete and not partial:
        raise ValueError(incomplete)
    path = os.path.join(out, archive.FILE)
    if arc is not None and arc.kind != "sweep":
        raise ValueError(f"{arc.root} is a {arc.kind} archive; rebuild it with `edmo report "
                         f"{arc.root}`, which writes that study's own report")
    if arc is None and _study_kind(path):
        raise ValueError(f"{path} is a {_study_kind(path)} archive: writing a sweep report "
                         "here would replace it; give another --out")
    if arc is None:
        archive.save(archive.pack(cells), path)
    elif not (os.path.exists(path) and os.path.samefile(path, arc.root)):
        data = open(arc.root, "rb").read()
        os.makedirs(out, exist_ok=True)
        experiment._atomic_write(path, lambda fh: fh.write(data))
    results = archive.load(path, reference)
    written = {"archive": [path], "tables": [], "plots": [], "report": []}
    spec = results.spec
    b = spec["budget"]
    budget = experiment.Budget(**b).describe()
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
    if incomplete:
        md += _partial_section(results)
    heads = {}
    for dim in results.dims:
        labels, fns = results.complete(dim)
        if labels and fns:
            heads[dim] = summaries(results, dim)
    if heads:
        md += ["## Headline", ""] + [headline(results, d, s) + "\n" for d, s in heads.items()]
    for dim in results.dims:
        labels, fns = results.complete(dim)
        if not labels or not fns:
            md += [f"No complete cells at D = {dim} yet.", ""]
            continue
        s = heads[dim]
        t = main_table(results, dim, s)
        stem = os.path.join(out, "tables", f"summary_D{dim}")
        written["tables"] += [_write(stem + ".md", t.markdown()), _write(stem + ".csv", t.csv()),
                              _write(stem + ".tex", t.latex())]
        written["tables"].append(_write(os.path.join(out, "tables", f"details_D{dim}.csv"),
                                        details_csv(results, dim, s)))
        written["tables"].append(_write(os.path.join(out, "tables", f"runs_D{dim}.csv"),
                                        runs_csv(results, dim)))
        written["tables"].append(_write(os.path.join(out, "tables", f"equal_evals_D{dim}.csv"),
                                        equal_evals_csv(results, dim, s)))
        md += [f"## D = {dim}: final error, mean (Ave) and std over runs", "", t.markdown()]
        fr = s["friedman"]
        if fr.p_value is not None:
            md.append(f"Friedman test over {len(fns)} functions and {len(labels)} algorithms: "
                      f"chi2 = {fr.statistic:.2f}, p = {fr.p_value:.3g}.")
        else:
            md.append("Friedman test: needs at least 3 algorithms and 2 functions.")
        md.append("")
        md.append("Mean evaluations per run: " + ", ".join(
            f"{a} {np.mean([results.cell(a, f, dim)[1]['n_evals']['mean'] for f in fns]):.0f}"
            for a in labels) + ".")
        md.append("")
        g = gamma_table(results, dim, results.reference)
        if g is not None:
            gs = os.path.join(out, "tables", f"gamma_D{dim}")
            written["tables"] += [_write(gs + ".md", g.markdown()), _write(gs + ".csv", g.csv()),
                                  _write(gs + ".tex", g.latex())]
            md += [f"### Ablation factor gamma (Eq. 21), D = {dim}", "",
                   "gamma (f) = mean f(EDMO) / mean f(variant) with f the best fitness, as "
                   "the paper (f > 0 on CEC suites), to set beside the paper's Table 4 only: "
                   "with the CEC biases (100 F) it is close to 1 wherever the errors are "
                   "small next to the bias. gamma (f - f*) is the same ratio of the mean "
                   "errors, the comparison. gamma < 1: the variant is worse than EDMO (at "
                   f"{s['budget']}).", "", g.markdown()]
        pc = paper_comparison(results, dim, s)
        if pc:
            md += [f"### Against the paper, D = {dim}", "", pc]
        if plots:
            from edmo_jax.experiments import plots as P
            pdir = os.path.join(out, "plots")
            fig = P.friedman_bar(labels, fr.mean_ranks,
                                 f"{results.suite.upper()} D = {dim}: Friedman mean rank")
            written["plots"] += P.save(fig, os.path.join(pdir, f"friedman_D{dim}"), formats, dpi)
            for x in convergence_x:
                fig = P.convergence_grid(results, dim, x, functions=fns, labels=labels)
                written["plots"] += P.save(fig, os.path.join(pdir, f"convergence_{x}_D{dim}"),
                                           formats, dpi)
            fig = P.boxplot_grid(results, dim, functions=fns, labels=labels)
            written["plots"] += P.save(fig, os.path.join(pdir, f"box_D{dim}"), formats, dpi)
            if per_function_plots:
                for f in fns:
                    written["plots"] += P.save(P.convergence(results, f, dim, labels=labels),
                                               os.path.join(pdir, f"convergence_D{dim}_F{f}"),
                                               formats, dpi)
            md += [f"![Friedman ranks](plots/friedman_D{dim}.png)", "",
                   f"![Convergence](plots/convergence_iterations_D{dim}.png)", "",
                   f"![Final errors](plots/box_D{dim}.png)", ""]
    written["report"].append(_write(os.path.join(out, "report.md"), "\n".join(md)))
    return written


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
