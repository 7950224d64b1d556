"""Tests run in float64 (the CEC oracle is checked to 1e-9). The library never
flips this flag itself; test_float32_smoke.py checks float32 in a subprocess.

XLA's default compiler settings are kept for the process: several tests compare
programs bit for bit (vmap against a loop, sharded against single-device, the stored
regression values), and a lower backend optimisation level changes how batched and
single programs round. Tests whose checks hold whatever the last bits compile their
programs with per-compilation options instead (fast_compile.py).

Sweeps in tests run without JAX's persistent compilation cache
(EDMO_COMPILE_CACHE=off, unless set): a test must not read or write ~/.cache.
"""

import os

import jax

os.environ.setdefault("EDMO_COMPILE_CACHE", "off")

jax.config.update("jax_enable_x64", True)
