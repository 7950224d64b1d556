"""This checkout's results against another commit's, by their statistics: every
registered algorithm on the 10 CEC2020 functions at D = 10, 30 paired runs, N = 30,
T = 200 (`edmo run`'s budget), final errors f - f* compared per function by the
Wilcoxon signed-rank test on the paired runs (alpha = 0.05).

    python benchmarks/results_old_vs_new.py --before 3f622df

Each side is one `edmo bench` in its own process on its own checkout (the other
commit in a `git worktree`), with the same master seed, so the runs are paired (the
run keys are checked cell by cell). An algorithm of the EDMO family is asked at the
other commit by the same preset (or as EDMO, where the other commit lacks it) with
each reading that differs from this checkout's preset named (`NAME[field=value]`),
so a changed default reading (a results change of its own, documented where it was
made) is not counted here. Algorithms the other commit lacks are listed.
Writes the `results-old-vs-new`
section of docs/results/README.md unless --no-write; exit status 1 when an algorithm's
errors differ significantly on more than --most (2) of the functions.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import subprocess
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from checkouts import here_label, other_commit  # noqa: E402

BUDGET = ["--suite", "cec2020", "--dims", "10", "--runs", "30", "--pop", "30",
          "--iters", "200"]
BUDGET_FIELDS = ("pop_size", "max_iters", "max_evals")


def spelled_out(name: str, before_configs: dict) -> str:
    """`name` as the other commit is asked for it: the same preset, or EDMO where the
    other commit lacks it, with each reading that differs from this checkout's
    preset named (`before_configs`: the other commit's preset configs by name)."""
    from edmo_jax import algorithms
    algorithm = algorithms.get(name)
    if algorithm.module != "edmo_jax.edmo":
        return name
    base = name if name in before_configs else "EDMO"
    config, theirs = algorithm.config(), before_configs[base]
    fields = [f"{f.name}={getattr(config, f.name)}" for f in dataclasses.fields(config)
              if f.name not in BUDGET_FIELDS and theirs.get(f.name) != getattr(config, f.name)]
    return f"{base}[{','.join(fields)}]" if fields else base


def at_checkout(checkout: str, code: str) -> str:
    """What `python -c code` prints when run on `checkout`'s code."""
    return subprocess.run([sys.executable, "-c", code], check=True, text=True,
                          capture_output=True, cwd=checkout,
                          env=dict(os.environ, PYTHONPATH=checkout)).stdout


def preset_configs(checkout: str) -> dict:
    """The EDMO family's preset configs of `checkout`, by name (for `spelled_out`)."""
    return json.loads(at_checkout(checkout, (
        "import dataclasses, json; from edmo_jax import algorithms; "
        "print(json.dumps({n: dataclasses.asdict(a.config()) for n, a in "
        "algorithms.available().items() if a.module == 'edmo_jax.edmo'}))")))


def sweep(checkout: str, scratch: str, tag: str, names) -> str:
    """`edmo bench` of `names` at BUDGET in a fresh process on `checkout`; its folder."""
    out = os.path.join(scratch, f"out-{tag}")
    env = dict(os.environ, PYTHONPATH=checkout, JAX_PLATFORMS="cpu")
    env.pop("EDMO_COMPILE_CACHE", None)
    subprocess.run([sys.executable, "-m", "edmo_jax.cli", "bench", *BUDGET, "--algorithms",
                    *names, "--out", out, "--cache-dir", os.path.join(scratch, f"cache-{tag}"),
                    "--no-plots", "--quiet"], cwd=scratch, env=env, check=True,
                   stdout=subprocess.DEVNULL)
    return out


def compare(before_out: str, here_out: str, pairs) -> list:
    """Per algorithm: (name, significant functions, bit-equal cells, functions)."""
    from edmo_jax.experiments import archive, stats
    a = archive.load(os.path.join(before_out, archive.FILE))
    b = archive.load(os.path.join(here_out, archive.FILE))
    rows = []
    for name, asked in pairs:
        significant, equal = [], 0
        for f, d in b.problems:
            if a.cell(asked, f, d)[1]["keys_sha256"] != b.cell(name, f, d)[1]["keys_sha256"]:
                raise SystemExit(f"{name} F{f}: the runs are not paired (run keys differ)")
            old, new = a.errors(asked, f, d), b.errors(name, f, d)
            equal += bool(np.array_equal(old, new))
            if stats.compare(new, old, paired=True).sign != "=":
                significant.append(f"F{f}")
        rows.append((name, significant, equal, len(b.problems)))
    return rows


def most_differing(rows) -> int:
    """The most functions that differ significantly for one algorithm."""
    return max(len(significant) for _, significant, _, _ in rows)


def summary(rows, before: str, here: str, missing, most: int, command: str) -> str:
    """The section's text: algorithms with the same outcome on one line."""
    groups = {}
    for name, significant, equal, n in rows:
        groups.setdefault((tuple(significant), equal, n), []).append(name)
    lines = ["| algorithms | functions differing (signed-rank, alpha = 0.05) | cells bit for bit |",
             "|---|---|---:|"]
    for (significant, equal, n), names in groups.items():
        lines.append(f"| {', '.join(names)} | {len(significant)} of {n}"
                     f"{' (' + ', '.join(significant) + ')' if significant else ''} | "
                     f"{equal} of {n} |")
    return "\n".join(lines) + (
        f"\n\n{before} against {here}: CEC2020 F1-F10, D = 10, 30 paired runs, N = 30, "
        f"T = 200, float64; the EDMO family asked at {before} with each reading that "
        f"differs from {here}'s preset named (EDMO-guided as EDMO, whose readings it "
        f"holds)." + (f" Not at {before}: {', '.join(missing)}." if missing else "")
        + f" Most functions differing for one algorithm: {most_differing(rows)} (allowed: "
        f"{most}). "
        f"`{command}`\n")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", required=True, help="the commit to compare with")
    ap.add_argument("--algorithms", nargs="+", help="default: every registered algorithm")
    ap.add_argument("--most", type=int, default=2,
                    help="most functions that may differ significantly (default 2)")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    from edmo_jax import algorithms
    names = args.algorithms or list(algorithms.available())
    here = here_label()
    with other_commit(args.before, "edmo-old-new-") as (before, old, scratch):
        known = at_checkout(old, "from edmo_jax import algorithms; "
                                 "print(' '.join(algorithms.available()))").split()
        configs = preset_configs(old)
        missing = [n for n in names if n not in known and
                   algorithms.get(n).module != "edmo_jax.edmo"]
        pairs = [(n, spelled_out(n, configs)) for n in names if n not in missing]
        before_out = sweep(old, scratch, before, [asked for _, asked in pairs])
        here_out = sweep(ROOT, scratch, "here", [n for n, _ in pairs])
        rows = compare(before_out, here_out, pairs)
    body = summary(rows, before, here, missing, args.most,
                   f"python benchmarks/results_old_vs_new.py --before {args.before}")
    print(body)
    if not args.no_write:
        from doc_sections import write_section
        write_section("results-old-vs-new", "#### Results against the commit before, "
                      "by their statistics", body,
                      path=pathlib.Path(ROOT) / "docs" / "results" / "README.md")
    return 1 if most_differing(rows) > args.most else 0


if __name__ == "__main__":
    sys.exit(main())
