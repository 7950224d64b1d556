"""Our results next to the paper's own (Tables 2, 5, 6, 7 of Yu et al.), on errors only.

`paper_comparison` gives, for a sweep the paper has a table for, our mean final
error next to the paper's per algorithm and function, their ratio, and on how many
functions the two agree within `PAPER_FACTOR`; the paper's values are in
`edmo_jax.experiments.paper_tables`.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from edmo_jax.experiments import stats
from edmo_jax.experiments.report_tables import fmt, summaries
from edmo_jax.experiments.spec import Budget


PAPER_FACTOR = 10.0  # agreement: ours within this factor of the paper's, either way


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
    summary [label, median ratio, ours lower, within, flag]; `entries`: (function,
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
    # the ratio of errors first: "within 10x" says little alone (the paper's own columns
    # lie within 10x of one another on many functions: headline_checks.py --part spread)
    return rows, [label, f"{np.median(ratios):.3g}" if ratios else "—",
                  f"{lower} of {counted}", f"{within} of {counted}", flag]


def paper_comparison(results, dim: int, summary: Optional[dict] = None) -> Optional[str]:
    """Our mean final error next to the paper's (Tables 2, 5, 6, 7), on errors only.

    For every algorithm of the sweep that the paper's table has, per function: our
    mean error f - f*, the paper's Ave - f* (f* from the problem registry, the
    suite's standard optimum, 100 F on CEC2017), and ours / paper. Per algorithm:
    on how many functions the two agree within PAPER_FACTOR, and a flag where they
    differ by more on most of them (to investigate).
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
        caveat = (f" Caution: this sweep's protocol ({Budget(**b).describe()}, "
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
    lines += [f"| Algorithm | median ours/paper | ours lower | within {PAPER_FACTOR:g}x | "
              "Friedman rank among these, ours | paper's | paper's Friedman average (of 15) | |",
              "|---|---:|---:|---:|---:|---:|---:|---|"]
    for r, ro, rp in zip(summary_rows, fo.mean_ranks, fp.mean_ranks):
        lines.append("| " + " | ".join(r[:4] + [f"{ro:.2f}", f"{rp:.2f}",
                                                 f"{pf[r[0]]:.2f}" if r[0] in pf else "—",
                                                 r[4]]) + " |")
    lines += ["", "| Algorithm | Function | ours | paper | ours / paper | |",
              "|---|---|---:|---:|---:|---|"] + rows
    return "\n".join(lines) + "\n"

