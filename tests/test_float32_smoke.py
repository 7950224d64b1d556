"""Without jax_enable_x64 (a fresh interpreter: conftest.py turns it on here), the CEC
functions build and evaluate in float32 and give finite values (compiled as
fast_compile.py does: finiteness does not depend on the last bits)."""

import os
import subprocess
import sys

import fast_compile

SCRIPT = r"""
import jax, jax.numpy as jnp, numpy as np
assert not jax.config.jax_enable_x64
import problems
assert not jax.config.jax_enable_x64, "importing the library must not enable x64"
for suite, fn, dim in [("cec2017", 5, 10), ("cec2017", 20, 30), ("cec2017", 29, 10),
                       ("cec2020", 10, 5), ("cec2020", 7, 10)]:
    p = problems.make(suite, fn, dim=dim)
    x = jnp.asarray(np.random.default_rng(0).uniform(-100, 100, (3, dim)), jnp.float32)
    f, (fp, fm) = jax.jit(lambda q, x: (q(x), q.axis_perturbations(x, 0.5)))(p, x)
    assert f.dtype == jnp.float32 and fp.dtype == jnp.float32, (f.dtype, fp.dtype)
    assert bool(jnp.all(jnp.isfinite(f))) and bool(jnp.all(jnp.isfinite(fp))), (suite, fn, f)
    assert bool(jnp.all(jnp.isfinite(fm))), (suite, fn)
print("ok")
"""


def test_cec_float32_without_x64():
    flags = (os.environ.get("XLA_FLAGS", "") + " " + fast_compile.xla_flags()).strip()
    env = dict(os.environ, JAX_ENABLE_X64="0", JAX_PLATFORMS="cpu", XLA_FLAGS=flags)
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "ok" in out.stdout
