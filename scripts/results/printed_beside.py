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
same function, or this is an error. `--write` puts the table in
`<printed>/beside.md`; without it, the table is printed.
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


def beside(page: str, printed: str) -> str:
    from edmo_jax.experiments import archive, stats
    a = archive.load(os.path.join(page, archive.FILE))
    b = archive.load(os.path.join(printed, archive.FILE))
    _printed_readings(b)
    rows, vs_guided, vs_dmo = [], [], []
    evals = {"EDMO-guided": [], "EDMO as printed": [], "DMO": []}
    for f, d in b.problems:
        keys_a = a.cell("EDMO", f, d)[1]["keys_sha256"]
        keys_b = b.cell("EDMO", f, d)[1]["keys_sha256"]
        if keys_a != keys_b:
            raise SystemExit(f"F{f} D{d}: the runs are not paired (run keys differ)")
        guided, dmo = a.errors("EDMO", f, d), a.errors("DMO", f, d)
        ours = b.errors("EDMO", f, d)
        g = stats.compare(ours, guided, paired=True)
        m = stats.compare(ours, dmo, paired=True)
        vs_guided.append(g.sign)
        vs_dmo.append(m.sign)
        evals["EDMO-guided"].append(np.mean(a.n_evals("EDMO", f, d)))
        evals["EDMO as printed"].append(np.mean(b.n_evals("EDMO", f, d)))
        evals["DMO"].append(np.mean(a.n_evals("DMO", f, d)))
        rows.append(f"| F{f} | {np.mean(ours):.3e} | {np.mean(guided):.3e} | {g.sign} "
                    f"({g.p_value:.2g}) | {np.mean(dmo):.3e} | {m.sign} ({m.p_value:.2g}) |")
    spec = b.spec
    budget = spec["budget"]
    lines = [
        f"# EDMO as printed beside EDMO-guided and DMO: {spec['suite']}, D = "
        f"{', '.join(map(str, b.dims))}", "",
        f"Written by `python scripts/results/printed_beside.py --page {os.path.relpath(page, ROOT)} "
        f"--printed {os.path.relpath(printed, ROOT)} --write` from the two archives alone.",
        f"EDMO as printed (`edmo.Config()`): this folder's archive (`edmo report` "
        f"rebuilds its report), code {_codes(b)}. EDMO-guided and DMO: the page's "
        f"columns `EDMO` (EDMO-guided's readings) and `DMO`, code {_codes(a)}. "
        f"Budget: N = {budget.get('pop_size')}, "
        + (f"T = {budget['max_iters']} iterations" if budget.get("max_iters") else
           f"{budget.get('evals_per_dim')} x D evaluations")
        + f", {spec['runs']} paired runs (the same run keys, checked). Errors are f - f*; "
        "verdicts: Wilcoxon signed-rank on the paired runs, alpha = 0.05, '+' EDMO as "
        "printed better (p in brackets).", "",
        "| F | EDMO as printed, mean | EDMO-guided, mean | printed vs guided | DMO, mean | "
        "printed vs DMO |",
        "|---|---|---|---|---|---|", *rows, "",
        f"EDMO as printed against EDMO-guided: {stats.tally(vs_guided)} (+/=/-); against "
        f"DMO: {stats.tally(vs_dmo)}. Mean evaluations per run, over the functions: "
        + ", ".join(f"{k} {np.mean(v):,.0f}" for k, v in evals.items()) + ".", ""]
    return "\n".join(lines)


def _codes(arc) -> str:
    return ", ".join(sorted({c.get("code", "unknown") for c in arc.manifest["cells"].values()
                             if c.get("label") == "EDMO"}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--page", required=True, help="the committed sweep page")
    ap.add_argument("--printed", required=True, help="the printed EDMO's report folder")
    ap.add_argument("--write", action="store_true", help="write <printed>/beside.md")
    args = ap.parse_args(argv)
    text = beside(os.path.abspath(args.page), os.path.abspath(args.printed))
    if args.write:
        with open(os.path.join(args.printed, "beside.md"), "w") as fh:
            fh.write(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
