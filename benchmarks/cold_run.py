"""Cold `edmo run` (a fresh compilation cache each time), this checkout against another
commit's, in one script: wall time, the cells' summed compile and run times, CPU time,
and whether the two give the same cells.

    python benchmarks/cold_run.py --before de762a9 --repeats 2

Each repeat runs both checkouts in turn, each `python -m edmo_jax.cli run` in its own
process with its own new cache and output directory (the default `edmo run` sweep:
EDMO, DMO and seven baselines on CEC2020 D = 10, 30 runs, N = 30, T = 200, report
and plots included). The other commit is checked out with `git worktree` in a
temporary directory. Medians over repeats; writes the `cold-run` section of
docs/benchmarks.md unless --no-write.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

from checkouts import here_label, other_commit

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def cold_run(checkout: str, scratch: str, tag: str, extra=()) -> dict:
    out, cache = os.path.join(scratch, f"out-{tag}"), os.path.join(scratch, f"cache-{tag}")
    env = dict(os.environ, PYTHONPATH=checkout, JAX_PLATFORMS="cpu")
    env.pop("EDMO_COMPILE_CACHE", None)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "edmo_jax.cli", "run", "--out", out, "--cache-dir",
                    cache, "--quiet", *extra], cwd=scratch, env=env, check=True,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cells = json.load(open(os.path.join(out, "manifest.json")))["cells"]
    return {"wall": wall, "cpu": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "compile": sum(c["compile_s"] for c in cells.values()),
            "run": sum(c["run_s"] for c in cells.values()), "cells": len(cells), "out": out}


def same_cells(a: str, b: str) -> bool:
    names = sorted(n for n in os.listdir(os.path.join(a, "cells")) if n.endswith(".npz"))
    if names != sorted(n for n in os.listdir(os.path.join(b, "cells")) if n.endswith(".npz")):
        return False
    for n in names:
        with np.load(os.path.join(a, "cells", n)) as x, np.load(os.path.join(b, "cells", n)) as y:
            if sorted(x.files) != sorted(y.files) or any(
                    not np.array_equal(x[k], y[k]) for k in x.files):
                return False
    return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", required=True, help="the commit to compare with")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--run-args", default="", help="more `edmo run` arguments (a smoke test: "
                    "'--runs 2 --iters 5 --algorithms DMO PSO'); the section is then not written")
    args = ap.parse_args()
    here = here_label()
    with other_commit(args.before, "edmo-cold-") as (before, old, scratch):
        rows = {before: [], here: []}
        identical = True
        for r in range(args.repeats):
            for name, checkout in ((before, old), (here, ROOT)):
                res = cold_run(checkout, scratch, f"{name}-{r}", args.run_args.split())
                rows[name].append(res)
                print(f"{name} repeat {r}: wall {res['wall']:.1f} s, compile {res['compile']:.1f} s, "
                      f"run {res['run']:.1f} s, cpu {res['cpu']:.1f} s", flush=True)
            identical &= same_cells(rows[before][-1]["out"], rows[here][-1]["out"])
    load = os.getloadavg()[0]
    lines = ["| code | cells | wall (s) | compile, summed over cells (s) | run, summed (s) | "
             "CPU time (s) |", "|---|---:|---:|---:|---:|---:|"]
    for name, rs in rows.items():
        med = {k: statistics.median(x[k] for x in rs) for k in ("wall", "compile", "run", "cpu")}
        lines.append(f"| {name} | {rs[0]['cells']} | {med['wall']:.1f} | {med['compile']:.1f} | "
                     f"{med['run']:.1f} | {med['cpu']:.1f} |")
    ratio = (statistics.median(x["wall"] for x in rows[before])
             / statistics.median(x["wall"] for x in rows[here]))
    body = "\n".join(lines) + (
        f"\n\nMedians of {args.repeats} alternating cold runs each (a new cache and output "
        f"directory per run), load average {load:.1f} at the end; {before} / {here} wall: "
        f"{ratio:.2f}x. Cells bit for bit the same in every repeat: "
        f"{'yes' if identical else 'NO'}. `python benchmarks/cold_run.py --before {args.before} "
        f"--repeats {args.repeats}`\n")
    print(body)
    if not (args.no_write or args.run_args):
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from doc_sections import write_section
        write_section("cold-run", "#### Cold `edmo run`, measured", body)


if __name__ == "__main__":
    main()
