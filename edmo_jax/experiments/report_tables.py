"""The tables of a sweep's report (Markdown, CSV, LaTeX), made from its archive.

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
from typing import List, NamedTuple, Optional, Sequence

import numpy as np

from edmo_jax.experiments import archive, stats
from edmo_jax.experiments.spec import Budget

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
    b = Budget(**spec["budget"])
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
                       [float(results.n_evals(a, f, dim).mean()), meta["compile_s"],
                        meta["run_s"]])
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
