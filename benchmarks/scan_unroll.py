"""Does unrolling the iteration scan make DMO or EDMO faster? (issue 16, item 2)

    python benchmarks/scan_unroll.py DMO 5 100     # algorithm preset, CEC2017 function, T

30 vmapped runs at D = 30, N = 50, T iterations, float64, compiled with the sweep's
CPU options; `lax.scan` traced with unroll 1, 2 and 4 (patched during tracing only),
the three programs called in turn 7 times; prints compile time, median run time,
speed-up over unroll 1, and whether the outputs are bit for bit those of unroll 1.
Results: docs/benchmarks.md, "DMO and EDMO speed".
"""
import functools
import sys
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)
import problems
from edmo_jax import edmo
from edmo_jax.experiments import distributed
orig = jax.lax.scan  # edmo_jax.core.loop looks it up when tracing
alg = sys.argv[1]; f = int(sys.argv[2]); T = int(sys.argv[3])
p = problems.make("cec2017", f, 30)
cfg = edmo.preset(alg, pop_size=50, max_iters=T)
keys = jax.random.split(jax.random.key(0), 30)
progs = {}
for u in (1, 2, 4):
    jax.lax.scan = functools.partial(orig, unroll=u)
    fn = jax.jit(jax.vmap(lambda k: edmo.run(k, p, cfg)), compiler_options=distributed.CPU_COMPILER_OPTIONS)
    t = time.perf_counter(); c = fn.lower(keys).compile(); ct = time.perf_counter() - t
    jax.lax.scan = orig
    progs[u] = (c, ct)
outs = {u: jax.block_until_ready(c(keys)) for u, (c, _) in progs.items()}
times = {u: [] for u in progs}
for _ in range(7):
    for u, (c, _) in progs.items():
        t = time.perf_counter(); jax.block_until_ready(c(keys)); times[u].append(time.perf_counter() - t)
for u in progs:
    same = all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(jax.tree.leaves(outs[u]), jax.tree.leaves(outs[1])))
    print(f"{alg} F{f} unroll={u}: compile {progs[u][1]:.2f} s, run median {np.median(times[u]):.3f} s, ratio to 1: {np.median(times[1])/np.median(times[u]):.2f}x, bit-equal {same}", flush=True)
