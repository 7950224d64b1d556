"""The runs axis of a sweep cell over every local device, and over hosts.

One cell of a sweep is `jax.vmap(algo.run)` over its runs. Here that batch axis is
cut into equal blocks, one per device of a 1-D `Mesh` named ``"runs"``, after
padding the number of runs to a multiple of the device count (the padding runs use
further keys of the same derivation and are dropped after). `Blocks` compiles the
cell's single-device program for each device of this process and runs every block
on its device, all at once (asynchronous dispatch); the problem's arrays are copied
to every device.

Why not `jax.shard_map` over the mesh: the SPMD partitioner moves constants out
of loop and branch bodies and XLA then folds them otherwise, so a sharded run
differed from a single-device run in the last bits, and these optimizers turn a
last-bit difference into another trajectory. Compiled per device, a block runs
exactly the program a single device would run on that many runs, and with
`compiler_options` a run's result does not depend on how many runs share its batch
either: results are bitwise equal for any device count (tests/test_sharding.py).
The price is one compilation per local device (done concurrently).

Across hosts (`jax.distributed`), every process runs the same program: the mesh
spans `jax.devices()` of all processes, each process runs the blocks of its own
devices, and `Blocks` gathers the full result on every process
(`multihost_utils.process_allgather`); only process 0 writes files (see
`edmo_jax.experiments.sweep`).

    from edmo_jax.experiments import distributed
    distributed.initialize("127.0.0.1:12345", num_processes=2, process_id=i)  # per process
    mesh = distributed.run_mesh()          # all devices of all processes
"""

from __future__ import annotations

from concurrent import futures
from typing import Any, Optional

import jax
import numpy as np
from jax.sharding import Mesh

AXIS = "runs"

# XLA:CPU hands large reductions to YNNPACK, whose
# summation order depends on the size of the batch: the same run then gave other
# last bits alone, in a batch of 30, or as one of 15 runs on each of two devices,
# and these optimizers amplify a last-bit difference into another trajectory.
# Keeping YNNPACK for dots only (whose results do not depend on the row count)
# leaves XLA's own sequential reductions, which do not, at no cost in speed
# (docs/benchmarks.md). A per-compilation option, not a global flag: user code
# that calls jax.jit itself is not affected.
CPU_COMPILER_OPTIONS = {"xla_cpu_experimental_ynn_fusion_type": "LIBRARY_FUSION_TYPE_DOT"}


def initialize(coordinator_address: str, num_processes: int, process_id: int,
               cpu_collectives: str = "gloo") -> None:
    """`jax.distributed.initialize`, with CPU collectives (gloo) so that CPU-only
    processes can gather. Call before any other JAX call in the process."""
    if cpu_collectives:
        jax.config.update("jax_cpu_collectives_implementation", cpu_collectives)
    jax.distributed.initialize(coordinator_address=coordinator_address,
                               num_processes=num_processes, process_id=process_id)


def run_mesh(n_devices: Optional[int] = None) -> Mesh:
    """A 1-D mesh over the first `n_devices` of `jax.devices()` (default: all of
    them, every process's included)."""
    devices = jax.devices()
    if n_devices is not None:
        if jax.process_count() > 1 and n_devices != len(devices):
            raise ValueError("with several processes the mesh must span all devices "
                             f"({len(devices)}); got n_devices={n_devices}")
        if not 1 <= n_devices <= len(devices):
            raise ValueError(f"n_devices={n_devices}: this host has {len(devices)} devices")
        devices = devices[:n_devices]
    return Mesh(np.asarray(devices), (AXIS,))


def compiler_options(mesh: Mesh) -> dict:
    """The options that make a cell's results independent of its batch size and
    device count: `CPU_COMPILER_OPTIONS` on a CPU mesh, none elsewhere."""
    if all(d.platform == "cpu" for d in mesh.devices.flat):
        return dict(CPU_COMPILER_OPTIONS)
    return {}


def compile_batch_invariant(fn, options: dict, *args):
    """`jax.jit(fn)` lowered for `args` and compiled with `options`.

    A jaxlib without the options (older than the YNNPACK fusions, which then do
    not exist either) compiles without them."""
    lowered = jax.jit(fn).lower(*args)
    try:
        return lowered.compile(compiler_options=options)
    except Exception as err:  # XlaRuntimeError; its type moved between jaxlib versions
        if not options or not any(name in str(err) for name in options):
            raise
        return lowered.compile()


class Blocks:
    """A cell program `fn(key_data, problem) -> dict of arrays` with the runs axis
    (axis 0 of `key_data` and of every output) cut into one block per mesh device.

    `Blocks(fn, mesh, key_data, problem)` compiles, for each device of this
    process, the single-device program for one block; calling it with the full
    (padded) host `key_data` returns numpy arrays of the full batch on every
    process.
    """

    def __init__(self, fn, mesh: Mesh, key_data: np.ndarray, problem: Any):
        size = mesh.devices.size
        if key_data.shape[0] % size:
            raise ValueError(f"{key_data.shape[0]} runs do not split over {size} devices; "
                             "pad them with `padded`")
        self.block = key_data.shape[0] // size
        me = jax.process_index()
        owned = [i for i, d in enumerate(mesh.devices.flat) if d.process_index == me]
        if owned != list(range(owned[0], owned[0] + len(owned))):
            raise ValueError("this process's devices must be consecutive in the mesh")
        self.first = owned[0]
        self.devices = [mesh.devices.flat[i] for i in owned]
        options = compiler_options(mesh)
        with futures.ThreadPoolExecutor(len(self.devices)) as pool:
            self.executables = list(pool.map(
                lambda d: compile_batch_invariant(
                    fn, options, *self._place(d, key_data[: self.block], problem)),
                self.devices))

    @staticmethod
    def _place(device, key_data, problem):
        return jax.device_put(key_data, device), jax.device_put(problem, device)

    def __call__(self, key_data: np.ndarray, problem: Any) -> Any:
        b = self.block
        outs = []
        for j, (device, exe) in enumerate(zip(self.devices, self.executables)):
            i = self.first + j
            outs.append(exe(*self._place(device, key_data[i * b: (i + 1) * b], problem)))
        local = jax.tree_util.tree_map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]),
                                       *outs)
        if jax.process_count() == 1:
            return local
        from jax.experimental import multihost_utils
        return jax.tree_util.tree_map(
            lambda a: np.asarray(multihost_utils.process_allgather(a, tiled=True)), local)


def padded(n: int, mesh: Mesh) -> int:
    """`n` rounded up to a multiple of the mesh size, with at least two runs per
    device: XLA multiplies a one-row batch with other kernels than a batch of
    several rows, so a lone run would differ in the last bits from the same run
    in a batch."""
    size = mesh.devices.size
    return max(-(-n // size), 2) * size


def is_main() -> bool:
    return jax.process_index() == 0


def broadcast_from_main(values: np.ndarray) -> np.ndarray:
    """Process 0's copy of a small host array, on every process."""
    if jax.process_count() == 1:
        return np.asarray(values)
    from jax.experimental import multihost_utils
    return np.asarray(multihost_utils.broadcast_one_to_all(np.asarray(values)))
