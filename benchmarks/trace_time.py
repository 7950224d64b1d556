"""Tracing time of a protocol's cell programs, this checkout against another commit's,
and whether the two compile to the same program.

    python benchmarks/trace_time.py --before 1670e53                     # `edmo run`
    python benchmarks/trace_time.py --before 1670e53 --protocol paper-cec2017-d30
    python benchmarks/trace_time.py --before 1670e53 --compare-hlo      # + same program?

Each checkout runs in its own process (the other commit from a `git worktree`):
the programs of the protocol's first dimension (`programs.cell_program` over the
bundle of its functions, the sweep's keys), traced one after another in the
sweep's order, as a sweep traces them in one process (`jax.jit(f).trace`, the
Python part of lowering). With `--compare-hlo` each program is also lowered and
compiled with the sweep's CPU options, and the optimised HLO texts of the two
checkouts are compared without their metadata (source lines) and with their
instructions renamed in order of appearance: equal texts are the same program,
so the same bits.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

from cold_run import ROOT, git, here_label  # noqa: E402  (benchmarks/)


def emit(protocol: str, hlo_dir: str | None, algorithms=None) -> dict:
    """Trace (and with `hlo_dir`, compile) the protocol's programs in this process."""
    import jax

    jax.config.update("jax_enable_x64", True)
    from edmo_jax.experiments import distributed, protocols, sweep as sw
    from edmo_jax.experiments.programs import cell_program

    sweep = protocols.get(protocol)
    dim = sweep.problems()[0][1]
    pairs = [p for p in sweep.problems() if p[1] == dim]
    members = sw.bundle([sweep.build(*p) for p in pairs])
    kd = sw.run_keys(sweep.seed, sweep.suite, pairs[0][0], dim, sweep.runs)
    out = {}
    for label, (algo, cfg) in sw.configs(sweep, dim).items():
        if algorithms and label not in algorithms:
            continue
        t0 = time.perf_counter()
        traced = jax.jit(cell_program(algo, cfg)).trace(kd, members[0])
        out[label] = time.perf_counter() - t0
        if hlo_dir:
            exe = traced.lower().compile(compiler_options=distributed.CPU_COMPILER_OPTIONS)
            text = re.sub(r", metadata=\{[^}]*\}", "", exe.as_text())
            # Without the tables of source files, functions and lines between the
            # module's header and its first computation.
            lines = text.splitlines()
            first = next(i for i, line in enumerate(lines) if line.startswith(("%", "ENTRY")))
            text = "\n".join([lines[0], *lines[first:]])
            # Instruction and computation names numbered in order of appearance: their
            # numeric suffixes count what JAX and XLA created before, in this process.
            names: dict = {}
            text = re.sub(r"%[\w.\-]+",
                          lambda m: names.setdefault(m.group(0), f"%v{len(names)}"), text)
            with open(os.path.join(hlo_dir, f"{label}.hlo"), "w") as fh:
                fh.write(text)
    return {"functions": len(pairs), "dim": dim, "trace_s": out}


def run_checkout(checkout: str, protocol: str, hlo_dir: str | None, algorithms=None) -> dict:
    env = dict(os.environ, PYTHONPATH=checkout, JAX_PLATFORMS="cpu")
    cmd = [sys.executable, os.path.abspath(__file__), "--emit", "--protocol", protocol,
           *(["--algorithms", *algorithms] if algorithms else [])]
    if hlo_dir:
        cmd += ["--hlo-dir", hlo_dir]
    res = subprocess.run(cmd, env=env, cwd=checkout, check=True, capture_output=True, text=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", help="the commit to compare with")
    ap.add_argument("--protocol", default="run")
    ap.add_argument("--compare-hlo", action="store_true")
    ap.add_argument("--algorithms", nargs="*", help="some of the protocol's labels (default: all)")
    ap.add_argument("--emit", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--hlo-dir", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.emit:
        print(json.dumps(emit(args.protocol, args.hlo_dir, args.algorithms)))
        return
    if not args.before:
        ap.error("--before COMMIT is required")
    from edmo_jax.experiments import protocols

    labels = [a.label for a in protocols.get(args.protocol).algorithms]
    unknown = sorted(set(args.algorithms or ()) - set(labels))
    if unknown:
        ap.error(f"not in {args.protocol}: {unknown}; its algorithms: {labels}")
    scratch = tempfile.mkdtemp(prefix="edmo-trace-")
    old = os.path.join(scratch, "before")
    before = git("rev-parse", "--short", args.before)
    here = here_label()
    git("worktree", "add", "--detach", old, before)
    try:
        dirs = {}
        if args.compare_hlo:
            for name in (before, here):
                dirs[name] = os.path.join(scratch, f"hlo-{name}")
                os.makedirs(dirs[name])
        rows = {name: run_checkout(checkout, args.protocol, dirs.get(name), args.algorithms)
                for name, checkout in ((before, old), (here, ROOT))}
        same = {}
        if args.compare_hlo:
            for label in rows[here]["trace_s"]:
                texts = [open(os.path.join(dirs[n], f"{label}.hlo")).read() for n in (before, here)]
                same[label] = texts[0] == texts[1]
    finally:
        git("worktree", "remove", "--force", old)
        shutil.rmtree(scratch, ignore_errors=True)
    a, b = rows[before]["trace_s"], rows[here]["trace_s"]
    print(f"| algorithm | trace, {before} (s) | trace, {here} (s) |"
          + (" same optimised HLO |" if same else ""))
    print("|---|---:|---:|" + ("---|" if same else ""))
    for label in b:
        print(f"| {label} | {a.get(label, float('nan')):.2f} | {b[label]:.2f} |"
              + (f" {'yes' if same[label] else 'NO'} |" if same else ""))
    print(f"\nSummed: {sum(a.values()):.1f} s against {sum(b.values()):.1f} s. Protocol "
          f"`{args.protocol}`, the bundle of its {rows[here]['functions']} functions at "
          f"D = {rows[here]['dim']}, the programs traced in one process in the sweep's order. "
          f"`python benchmarks/trace_time.py --before {args.before} --protocol {args.protocol}"
          + (" --compare-hlo" if same else "")
          + (" --algorithms " + " ".join(args.algorithms) if args.algorithms else "") + "`")


if __name__ == "__main__":
    main()
