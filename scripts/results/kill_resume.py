"""A sweep killed with SIGKILL at random points resumes to the bits of an uninterrupted one.

    python scripts/results/kill_resume.py --kills 20          # docs/reliability.md
    python scripts/results/kill_resume.py --kills 2 --small   # tests/test_cell_recovery.py

A small sweep (PSO and DE on a 3-function toy suite at D = 2 and 3: 12 cells, 3 runs
each; `--small`: PSO at D = 2 only, 3 cells) is first run to completion in a
subprocess, timed: that is the reference, and T its wall time (process start and
compilation included). Then, in a fresh directory, the same sweep is started as a
subprocess and sent SIGKILL after a uniform random delay in [0, T]; it is started
again on the same directory (a resume) and killed again, and so on, until a start
runs to completion before its kill. That chain is checked, and a new chain begins
in a fresh directory, until `--kills` kills have hit a running sweep (a kill
arriving after the sweep finished is not counted). A chain passes when

- every cell's npz is bit-equal to the reference's (every array, the run keys
  included), and nothing else is left in cells/ but the jsons (set-aside damaged
  cells go to cells/damaged/, which is reported);
- the manifest lists every cell, each with the sha256 of its npz as it is on disk.

Prints one line per kill and per chain, and a JSON summary (`--json FILE` also
writes it). Exit status 1 when a chain fails.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


# -------------------------------------------------------------------- the sweep
def sweep(small: bool = False):
    """The sweep every worker runs (registers the toy suite "killtoy")."""
    import jax.numpy as jnp

    import problems
    from edmo_jax.experiments import sweep as ex

    funcs = {1: lambda x: jnp.sum((x - 0.5) ** 2) + 100.0,
             2: lambda x: jnp.sum(x ** 2 - 10.0 * jnp.cos(2 * jnp.pi * x) + 10.0) + 200.0,
             3: lambda x: jnp.sum(jnp.abs(x + 1.0)) + 300.0}

    def build(function, dim):
        p = problems.from_function(funcs[function], -5.0 * np.ones(dim), 5.0 * np.ones(dim),
                                   name=f"killtoy F{function}", optimum=100.0 * function)
        return p.replace(suite="killtoy", function=function)

    problems.register("killtoy", build, (1, 2, 3), (2, 3))
    return ex.Sweep(suite="killtoy", algorithms=("PSO",) if small else ("PSO", "DE"),
                    dims=(2,) if small else (2, 3), runs=3,
                    budget=ex.Budget(pop_size=6, max_iters=5), seed=3)


def worker(out: str, small: bool) -> None:
    import jax
    jax.config.update("jax_enable_x64", True)
    from edmo_jax.experiments import sweep as ex
    ex.run(sweep(small), out, progress=False)


# ------------------------------------------------------------------ the checks
SMALL = []  # ["--small"] when the sweep is the small one


def _start(out: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "JAX_PLATFORMS": os.environ.get("JAX_PLATFORMS", "cpu")}
    return subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker", out] + SMALL,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _finish(out: str) -> None:
    p = _start(out)
    _, err = p.communicate()
    if p.returncode != 0:
        raise RuntimeError(f"worker on {out} failed ({p.returncode}):\n{err.decode()[-2000:]}")


def cell_files(out: str) -> dict:
    cells = os.path.join(out, "cells")
    return {n: open(os.path.join(cells, n), "rb").read() for n in sorted(os.listdir(cells))
            if os.path.isfile(os.path.join(cells, n))}


def compare(reference: str, out: str) -> list:
    """Differences of `out` from `reference` (empty when the chain passes)."""
    problems_found = []
    ref, got = cell_files(reference), cell_files(out)
    ref_npz = {n for n in ref if n.endswith(".npz")}
    got_npz = {n for n in got if n.endswith(".npz")}
    if ref_npz != got_npz:
        problems_found.append(f"cells differ: missing {sorted(ref_npz - got_npz)}, "
                              f"extra {sorted(got_npz - ref_npz)}")
    extra = sorted(n for n in got if not n.endswith((".npz", ".json")))
    if extra:
        problems_found.append(f"stray files in cells/: {extra}")
    for n in sorted(ref_npz & got_npz):
        with np.load(os.path.join(reference, "cells", n)) as a, \
                np.load(os.path.join(out, "cells", n)) as b:
            if sorted(a.files) != sorted(b.files) or any(
                    not np.array_equal(a[k], b[k]) or a[k].dtype != b[k].dtype for k in a.files):
                problems_found.append(f"{n}: arrays differ from the uninterrupted run")
    manifest = json.load(open(os.path.join(out, "manifest.json")))
    ids = {n[:-4] for n in ref_npz}
    if set(manifest["cells"]) != ids:
        problems_found.append(f"manifest lists {len(manifest['cells'])} of {len(ids)} cells; "
                              f"lost: {sorted(ids - set(manifest['cells']))}")
    for cid, meta in manifest["cells"].items():
        if cid + ".npz" in got and meta.get("sha256") != hashlib.sha256(
                got[cid + ".npz"]).hexdigest():
            problems_found.append(f"{cid}: manifest checksum is not the file's")
    return problems_found


def _cells_done(out: str) -> int:
    cells = os.path.join(out, "cells")
    return len([n for n in os.listdir(cells) if n.endswith(".json")]) \
        if os.path.isdir(cells) else 0


def chain(reference: str, out: str, wall: float, kills_left: int, rng: random.Random) -> dict:
    """Start, kill at a random time, resume... until a start completes (or no kills
    are left: then a last resume completes); the kills that hit a running sweep."""
    kills = []
    while True:
        p = _start(out)
        if not kills_left - len(kills):
            _, err = p.communicate()
            if p.returncode != 0:
                raise RuntimeError(f"worker on {out} failed:\n{err.decode()[-2000:]}")
            break
        delay = rng.uniform(0.0, wall)
        try:
            p.wait(timeout=delay)
        except subprocess.TimeoutExpired:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
            kills.append(dict(after_s=round(delay, 2), cells_done=_cells_done(out)))
            print(f"  killed after {delay:.1f} s with {kills[-1]['cells_done']} cells done",
                  file=sys.stderr)
            continue
        if p.returncode != 0:
            raise RuntimeError(f"worker on {out} failed ({p.returncode}):\n"
                               f"{p.stderr.read().decode()[-2000:]}")
        break  # finished before the kill
    damaged = os.path.join(out, "cells", "damaged")
    return dict(kills=kills, set_aside=sorted(os.listdir(damaged)) if os.path.isdir(damaged)
                else [], problems=compare(reference, out))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kills", type=int, default=20,
                    help="SIGKILLs that hit a running sweep, in all")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--small", action="store_true", help="PSO at D = 2 only: 3 cells")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        worker(a.worker, a.small)
        return 0
    SMALL[:] = ["--small"] if a.small else []
    rng = random.Random(a.seed)
    base = tempfile.mkdtemp(prefix="kill_resume_")
    try:
        reference = os.path.join(base, "reference")
        t = time.perf_counter()
        _finish(reference)
        wall = time.perf_counter() - t
        print(f"uninterrupted run: {wall:.1f} s, {_cells_done(reference)} cells",
              file=sys.stderr)
        chains, n_kills = [], 0
        while n_kills < a.kills:
            out = os.path.join(base, f"chain{len(chains)}")
            c = chain(reference, out, wall, a.kills - n_kills, rng)
            chains.append(c)
            n_kills += len(c["kills"])
            print(f"chain {len(chains) - 1}: {len(c['kills'])} kills, set aside "
                  f"{c['set_aside']}: " + ("OK" if not c["problems"] else
                                          "FAIL " + "; ".join(c["problems"])),
                  file=sys.stderr)
            shutil.rmtree(out)
        summary = dict(kills=n_kills, chains=len(chains), seed=a.seed, small=a.small,
                       uninterrupted_s=round(wall, 2), n_cells=_cells_done(reference),
                       failed=sum(bool(c["problems"]) for c in chains), chains_detail=chains)
        text = json.dumps(summary, indent=1)
        print(text)
        if a.json:
            with open(a.json, "w") as fh:
                fh.write(text + "\n")
        return 1 if summary["failed"] else 0
    finally:
        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
