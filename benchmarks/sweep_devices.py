"""Speed-up of the runs axis over two devices against one (edmo_jax.experiments.distributed).

    XLA_FLAGS=--xla_force_host_platform_device_count=2 python benchmarks/sweep_devices.py

Runs the same sweep cell (compiled first, not timed) on a 1-device and a 2-device
mesh, a few repetitions each, and prints the median run times and the ratio. On a
CPU host the "devices" are the forced host platform devices, which share the
machine's cores (XLA's CPU backend already uses several threads for one device).
"""

import argparse
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

import problems  # noqa: E402
from edmo_jax import algorithms
from edmo_jax.experiments import distributed, programs, sweep as experiment  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--algorithm", default="EDMO")
    ap.add_argument("--suite", default="cec2020")
    ap.add_argument("--function", type=int, default=3)
    ap.add_argument("--dim", type=int, default=10)
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--pop", type=int, default=50)
    ap.add_argument("--iters", type=int, default=200)
    ap.add_argument("--reps", type=int, default=3)
    a = ap.parse_args()
    algo = algorithms.get(a.algorithm)
    cfg = algo.config(pop_size=a.pop, max_iters=a.iters)
    problem = problems.make(a.suite, a.function, a.dim)
    times, outs = {}, {}
    for n in (1, 2):
        mesh = distributed.run_mesh(n)
        pad = distributed.padded(a.runs, mesh)
        kd = experiment.run_keys(0, a.suite, a.function, a.dim, pad)
        t = time.perf_counter()
        exe = programs.compile_cell(algo, cfg, mesh, kd, problem)
        comp = time.perf_counter() - t
        ts = []
        for _ in range(a.reps):
            t = time.perf_counter()
            out = exe(kd, problem)
            ts.append(time.perf_counter() - t)
        times[n] = statistics.median(ts)
        outs[n] = out["best_fitness"][: a.runs]
        print(f"{n} device(s): compile {comp:.1f} s, run {times[n]:.2f} s (median of {a.reps})",
              flush=True)
    same = bool((outs[1] == outs[2]).all())
    print(f"speed-up 2 vs 1 devices: {times[1] / times[2]:.2f}x; identical results: {same}")


if __name__ == "__main__":
    main()
