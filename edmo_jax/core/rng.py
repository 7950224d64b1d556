"""JAX's threefry2x32 random numbers, bit for bit, without the CPU's rolled loop.

On CPU, JAX lowers the threefry hash as a `fori_loop` of five 4-round blocks. The
loop keeps every draw's state in memory between separate kernels, and it makes
draws slower to run and programs slower to compile than the same hash written out
(measured in docs/benchmarks.md).

`unrolled(key)` re-wraps a threefry key in a PRNG implementation whose hash is
the same 20 rounds, unrolled, with JAX's own counter layout (the
`jax_threefry_partitionable` one, the default), so every `jax.random` function
gives exactly the numbers it gives for the original key; tests/test_rng.py checks
this for every sampler the project uses. Seeding and `fold_in` are JAX's own.
A whole run agrees with the run on JAX's threefry to rounding, not always bit for
bit: the programs differ, and XLA may fuse the arithmetic around the draws
differently (a last-bit difference can appear after the first iteration).
Keys of other implementations (rbg, philox) and the non-partitionable layout are
returned unchanged. `loop.run_scan` applies it, so every algorithm gets it.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.extend import random as jax_random

_THREEFRY = jax_random.threefry_prng_impl
_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_PARITY = np.uint32(0x1BD11BDA)


def _rotate_left(x, d: int):
    return lax.shift_left(x, np.uint32(d)) | lax.shift_right_logical(x, np.uint32(32 - d))


def threefry2x32(k1, k2, x1, x2):
    """The Threefry-2x32 hash, 20 rounds (Salmon et al., SC 2011), as JAX computes it:
    five blocks of four rounds, each block followed by a key injection."""
    ks = (k1, k2, k1 ^ k2 ^ _PARITY)
    x1, x2 = x1 + ks[0], x2 + ks[1]
    for block in range(5):
        for r in _ROTATIONS[block % 2]:
            x1 = x1 + x2
            x2 = x1 ^ _rotate_left(x2, r)
        x1 = x1 + ks[(block + 1) % 3]
        x2 = x2 + ks[(block + 2) % 3] + np.uint32(block + 1)
    return x1, x2


def _hash_counters(key, shape):
    """The hash of the counters 0..prod(shape)-1 laid out in `shape` (the high 32
    bits of the 64-bit counter are 0 below 2^32 draws)."""
    lo = lax.iota(np.uint32, math.prod(shape)).reshape(shape)
    return threefry2x32(key[0], key[1], jnp.zeros(shape, np.uint32), lo)


def _too_large(shape) -> bool:
    return math.prod(shape) >= 2**32


def _split(key, shape):
    if _too_large(shape):
        return _THREEFRY.split(key, shape)
    b1, b2 = _hash_counters(key, shape)
    return jnp.stack([b1, b2], axis=b1.ndim)


def _random_bits(key, bit_width, shape):
    if _too_large(shape):
        return _THREEFRY.random_bits(key, bit_width, shape)
    b1, b2 = _hash_counters(key, shape)
    if bit_width == 64:
        u64 = np.dtype("uint64")
        return lax.shift_left(b1.astype(u64), jnp.asarray(32, u64)) | b2.astype(u64)
    bits = b1 ^ b2
    return bits if bit_width == 32 else bits.astype(np.dtype(f"uint{bit_width}"))


UNROLLED_THREEFRY = jax_random.define_prng_impl(
    key_shape=(2,), seed=_THREEFRY.seed, split=_split, random_bits=_random_bits,
    fold_in=_THREEFRY.fold_in, name="threefry2x32_unrolled", tag="fru")


def unrolled(key: jax.Array) -> jax.Array:
    """The same stream as `key` from the unrolled hash, when `key` is a threefry key
    (typed, or a raw uint32 key of the default implementation); else `key` itself."""
    if not jax.config.jax_threefry_partitionable:
        return key
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        if str(jax.random.key_impl(key)) != "threefry2x32":
            return key
        data = jax.random.key_data(key)
    elif (key.dtype == jnp.uint32 and key.shape[-1:] == (2,)
          and jax.config.jax_default_prng_impl == "threefry2x32"):
        data = key
    else:
        return key
    return jax.random.wrap_key_data(data, impl=UNROLLED_THREEFRY)
