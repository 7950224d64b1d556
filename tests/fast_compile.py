"""`jit`: `jax.jit` with XLA's cheapest CPU compilation, for the tests whose
assertions hold whatever the last bits of a value are.

Most of the suite's time is XLA compiling small programs that then run for
milliseconds. Without LLVM's optimisation (`xla_backend_optimization_level=0`) and
with XLA's elemental emitters instead of its MLIR fusion emitters, the tests'
programs compile in about half the time (docs/testing.md, "Cheaper compilation"). These
options round some elementwise functions otherwise (docs/not-adopted.md,
"Per-compilation options"), so this is for tests that check a property within a
tolerance, or counts, shapes and bounds, inside one program. A test that compares
a program with stored values (tests/test_regression.py) or with another program
(vmap against a loop, sharded against one device, traced against plain) compiles
as the library does: plain `jax.jit`, or the sweep's options.

Per-compilation options, not a global flag: nothing else in the process changes.
Not a test module (pytest collects test_*.py only).
"""

import functools

import jax

WANTED = {"xla_backend_optimization_level": 0, "xla_cpu_use_fusion_emitters": False}


def _accepted(options: dict) -> dict:
    """The options this jaxlib knows: XLA refuses a program with an option it does not
    know, and aborts the process on such an `XLA_FLAGS` entry; a jaxlib that drops
    one then compiles these tests as before instead of failing them."""
    def known(name, value):
        try:
            jax.jit(lambda x: x + 1, compiler_options={name: value}).lower(1.0).compile()
            return True
        except Exception:  # XlaRuntimeError; its type moved between jaxlib versions
            return False
    return {name: value for name, value in options.items() if known(name, value)}


OPTIONS = _accepted(WANTED)


def xla_flags() -> str:
    """`OPTIONS` as `XLA_FLAGS` for a subprocess (a notebook's kernel, the float32
    smoke's interpreter), where the test cannot pass per-compilation options."""
    return " ".join(f"--{name}={str(value).lower()}" for name, value in OPTIONS.items())


def jit(fn=None, **kwargs):
    """`jax.jit(fn, **kwargs)` compiled with `OPTIONS`; also a decorator."""
    if fn is None:
        return functools.partial(jit, **kwargs)
    return jax.jit(fn, compiler_options=OPTIONS, **kwargs)
