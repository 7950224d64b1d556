"""The random draws of an EDMO iteration: JAX's threefry against `edmo_jax.rng.unrolled`.

Each sampler is drawn once per iteration by 30 vmapped runs inside a 500-step
`lax.scan` (the shapes of an EDMO run at N = 50, D = 30: n = 47 members), as in a
run; the time is per run and iteration, median of repeats, both generators in the
same process. The numbers drawn are identical (tests/test_rng.py).

    python benchmarks/rng_speed.py            # writes its section of docs/benchmarks.md
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)

from edmo_jax import rng  # noqa: E402
from doc_sections import write_section  # noqa: E402  (benchmarks/)

N, D = 47, 30
SAMPLERS = {
    "uniform (47, 30), Eq. 3 / 8 / 20 moves": lambda k: jax.random.uniform(k, (N, D), jnp.float64, -1.0, 1.0),
    "normal (47, 30), Eq. 16 jumps": lambda k: jax.random.normal(k, (N, D)),
    "categorical, 47 of 47 (alpha roulette)": lambda k: jax.random.categorical(
        k, jnp.linspace(0.0, 1.0, N), shape=(N,)),
    "randint (47,), partners": lambda k: jax.random.randint(k, (N,), 0, N - 1),
    "split into 6 keys": lambda k: jax.random.key_data(jax.random.split(k, 6)),
}


def per_iteration(draw, wrap, runs, iters, repeats):
    def body(keys, _):
        pair = jax.vmap(jax.random.split)(keys)
        value = jax.vmap(lambda k: jnp.sum(draw(wrap(k))))(pair[:, 1])
        return pair[:, 0], jnp.sum(value)

    fn = jax.jit(lambda keys: jax.lax.scan(body, keys, None, length=iters)[1])
    keys = jax.random.split(jax.random.key(0), runs)
    jax.block_until_ready(fn(keys))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(keys))
        times.append(time.perf_counter() - t0)
    return statistics.median(times) / (runs * iters)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--iters", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    lines = [
        f"Command: `python benchmarks/rng_speed.py --repeats {args.repeats}`. Each sampler drawn "
        f"once per iteration by {args.runs} vmapped runs in a {args.iters}-step `lax.scan`; "
        f"microseconds per run and iteration, median of {args.repeats}; float64, "
        f"JAX {jax.__version__}, {jax.devices()[0].platform}. Both columns draw the same numbers.",
        "",
        "| draw | JAX threefry (us) | `rng.unrolled` (us) | speed-up |",
        "|---|---|---|---|",
    ]
    for name, draw in SAMPLERS.items():
        base = per_iteration(draw, lambda k: k, args.runs, args.iters, args.repeats)
        fast = per_iteration(draw, rng.unrolled, args.runs, args.iters, args.repeats)
        lines.append(f"| {name} | {base * 1e6:.2f} | {fast * 1e6:.2f} | {base / fast:.1f}x |")
        print(lines[-1], flush=True)
    text = "\n".join(lines)
    if not args.no_write:
        write_section("rng_speed", "## Random draws", text)
    print(text)


if __name__ == "__main__":
    main()
