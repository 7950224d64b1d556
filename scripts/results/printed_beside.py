"""EDMO as printed beside a committed page's EDMO column (EDMO-guided's readings) and
its DMO: per function the mean errors f - f* and the signed-rank verdicts on the
paired runs, from the two archives alone.

    python scripts/results/printed_beside.py --page docs/results/cec2020_d10 \
        --printed docs/results/cec2020_d10/printed [--write]

`--page`: a sweep page whose `EDMO` column holds EDMO-guided's readings (its
README/notes say so). `--printed`: the archive of the same protocol (`edmo bench
--preset ... --algorithms EDMO` at a commit where `edmo.Config()` is EDMO as
printed), written by `edmo report`. The runs must be paired: each printed cell's
run keys (`keys_sha256` in the manifests) are those of the page's EDMO cell of the
same function, or this is an error. `--against`: the page's columns to set it
beside (default `EDMO DMO`; the ablation's page: all eight variants, its printed
cells those of cec2017_d30/printed). `--write` puts the table in `<printed>/beside.md`
(with other columns, in `<page>/printed/beside.md`); without it, the table is printed.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def _printed_readings(arc) -> None:
    """Every EDMO cell of `arc` has the printed readings (edmo.Config()'s)."""
    from edmo_jax import edmo
    printed = edmo.Config()
    fields = ("gradient_term", "alpha_term", "phototaxis_phi", "tunnel_energy", "olobl_init")
    for f, d in arc.problems:
        config = arc.cell("EDMO", f, d)[1]["config"]
        wrong = {k: config.get(k) for k in fields if config.get(k) != getattr(printed, k)}
        if wrong:
            raise SystemExit(f"{arc.root}: EDMO at F{f} D{d} is not EDMO as printed ({wrong})")


AGAINST = ("EDMO", "DMO")


def _name(label: str) -> str:
    """A page column as the table names it: its `EDMO` holds EDMO-guided's readings."""
    return "EDMO-guided" if label == "EDMO" else label


def _and(names) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def beside(page: str, printed: str, against=AGAINST) -> str:
    from edmo_jax.experiments import archive, stats
    a = archive.load(os.path.join(page, archive.FILE))
    b = archive.load(os.path.join(printed, archive.FILE))
    _printed_readings(b)
    names = [_name(x) for x in against]
    rows, tallies = [], {x: [] for x in against}
    evals = {names[0]: [], "EDMO as printed": [], **{n: [] for n in names[1:]}}
    for f, d in b.problems:
        keys = b.cell("EDMO", f, d)[1]["keys_sha256"]
        if any(a.cell(x, f, d)[1]["keys_sha256"] != keys for x in against):
            raise SystemExit(f"F{f} D{d}: the runs are not paired (run keys differ)")
        ours = b.errors("EDMO", f, d)
        evals["EDMO as printed"].append(np.mean(b.n_evals("EDMO", f, d)))
        row = f"| F{f} | {np.mean(ours):.3e} |"
        for x, n in zip(against, names):
            theirs = a.errors(x, f, d)
            verdict = stats.compare(ours, theirs, paired=True)
            tallies[x].append(verdict.sign)
            evals[n].append(np.mean(a.n_evals(x, f, d)))
            row += f" {np.mean(theirs):.3e} | {verdict.sign} ({verdict.p_value:.2g}) |"
        rows.append(row)
    spec = b.spec
    budget = spec["budget"]
    command = (f"python scripts/results/printed_beside.py --page {os.path.relpath(page, ROOT)} "
               f"--printed {os.path.relpath(printed, ROOT)}"
               + ("" if tuple(against) == AGAINST else f" --against {' '.join(against)}")
               + " --write")
    lines = [
        f"# EDMO as printed beside {_and(names)}: {spec['suite']}, D = "
        f"{', '.join(map(str, b.dims))}", "",
        f"Written by `{command}` from the two archives alone.",
        f"EDMO as printed (`edmo.Config()`): the archive in {os.path.relpath(printed, ROOT)} "
        f"(`edmo report` rebuilds its report), code {_codes(b, ('EDMO',))}. "
        f"{_and(names)}: the page's columns "
        + _and([f"`{x}`" + (" (EDMO-guided's readings)" if x == "EDMO" else "")
                for x in against])
        + f", code {_codes(a, against)}. "
        f"Budget: N = {budget.get('pop_size')}, "
        + (f"{budget['evals_per_dim']} x D evaluations" if budget.get("evals_per_dim") else
           f"{budget['max_evals']} evaluations" if budget.get("max_evals") else
           f"T = {budget['max_iters']} iterations")
        + f", {spec['runs']} paired runs (the same run keys, checked). Errors are f - f*; "
        "verdicts: Wilcoxon signed-rank on the paired runs, alpha = 0.05, '+' EDMO as "
        "printed better (p in brackets).", "",
        "| F | EDMO as printed, mean | " + " | ".join(
            f"{n}, mean | printed vs {'guided' if x == 'EDMO' else n}"
            for x, n in zip(against, names)) + " |",
        "|---|---|" + "---|---|" * len(against), *rows, "",
        "EDMO as printed against " + "; against ".join(
            f"{n}: {stats.tally(tallies[x])}" + (" (+/=/-)" if i == 0 else "")
            for i, (x, n) in enumerate(zip(against, names)))
        + ". Mean evaluations per run, over the functions: "
        + ", ".join(f"{k} {np.mean(v):,.0f}" for k, v in evals.items()) + ".", ""]
    return "\n".join(lines)


def _codes(arc, labels) -> str:
    return ", ".join(sorted({c.get("code", "unknown") for c in arc.manifest["cells"].values()
                             if c.get("label") in labels}))


def parse(argv=None) -> argparse.Namespace:
    """The command line (also the one a beside.md names: tests/test_archive.py)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--page", required=True, help="the committed sweep page")
    ap.add_argument("--printed", required=True, help="the printed EDMO's report folder")
    ap.add_argument("--against", nargs="+", default=list(AGAINST),
                    help="the page's columns to set beside it (default: EDMO DMO)")
    ap.add_argument("--write", action="store_true",
                    help="write beside.md in --printed, or with --against other columns, "
                         "in <page>/printed/")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse(argv)
    text = beside(os.path.abspath(args.page), os.path.abspath(args.printed), args.against)
    if args.write:
        folder = (args.printed if tuple(args.against) == AGAINST
                  else os.path.join(args.page, "printed"))
        os.makedirs(folder, exist_ok=True)
        with open(os.path.join(folder, "beside.md"), "w") as fh:
            fh.write(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
