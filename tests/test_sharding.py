"""The runs axis over two devices (forced host devices) and over two processes
(jax.distributed on loopback, gloo): results equal to a single-device run."""

import os
import socket
import subprocess
import sys
import textwrap

import chex
import pytest

from edmo_jax.experiments import sweep as ex
from test_experiment_helpers import tiny_sweep  # noqa: F401  (SWEEPS are eval-ed here)

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PRELUDE = f"""
import os, sys
sys.path.insert(0, {HERE!r})
"""
# Two sweeps, as source text for the subprocesses: PSO on the tiny suite (3 runs,
# padded to 4), and EDMO on CEC2017 F5 and F21 (a composition) at D = 10, whose batches
# are large enough for XLA:CPU's size-dependent kernels (YNNPACK reductions) and
# whose results under jax.shard_map differed from a single device's in the last
# bits, then diverged.
SWEEPS = {
    "tiny": "tiny_sweep(algorithms=('PSO',), functions=(1, 2), runs=3)",
    "cec": "ex.Sweep(suite='cec2017', algorithms=ex.algorithms_from(['EDMO']), "
           "dims=(10,), functions=(5, 21), runs=8, budget=ex.Budget(pop_size=20, max_iters=30), "
           "seed=3)",
}
FIRST = {"tiny": ("PSO__tiny-F01-D3", 4), "cec": ("EDMO__cec2017-F05-D10", 8)}


def _env(xla_flags=""):
    """The test process's environment, XLA_FLAGS included (conftest.py may lower
    XLA's optimisation level, which changes the last bits of results), plus
    `xla_flags`."""
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " " + xla_flags).strip()
    env.update(JAX_PLATFORMS="cpu", JAX_ENABLE_X64="1")
    return env


def _cells(root):
    res = ex.load(root)
    return {(a, f, d): res.cell(a, f, d)
            for a in res.labels for f in res.functions for d in res.manifest["spec"]["dims"]}


def _assert_equal(root_a, root_b):
    """Every stored array of every cell, bit for bit."""
    a, b = _cells(root_a), _cells(root_b)
    assert sorted(a) == sorted(b)
    for k in a:
        names = ex.ARRAYS + ("key_data",)
        chex.assert_trees_all_equal({n: a[k][0][n] for n in names},
                                    {n: b[k][0][n] for n in names}, custom_message=str(k))


@pytest.fixture(scope="module", params=sorted(SWEEPS))
def single(request, tmp_path_factory):
    name = request.param
    root = str(tmp_path_factory.mktemp("single"))
    ex.run(eval(SWEEPS[name]), root, progress=False)
    assert ex.load(root).manifest["cells"][FIRST[name][0]]["devices"] == 1
    return name, root


def test_two_local_devices(single, tmp_path):
    name, single_root = single
    script = PRELUDE + textwrap.dedent(f"""
        import jax
        assert len(jax.devices()) == 2, jax.devices()
        from test_experiment_helpers import tiny_sweep
        from edmo_jax.experiments import sweep as ex
        ex.run({SWEEPS[name]}, sys.argv[1], progress=False)
        ex.run({SWEEPS[name]}, sys.argv[2], progress=False, n_devices=1)
    """)
    two, one = str(tmp_path / "two"), str(tmp_path / "one")
    proc = subprocess.run([sys.executable, "-c", script, two, one], cwd=ROOT, timeout=400,
                          env=_env("--xla_force_host_platform_device_count=2"),
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cell, padded = FIRST[name]
    meta = ex.load(two).manifest["cells"][cell]
    assert meta["devices"] == 2 and meta["padded_runs"] == padded
    assert ex.load(one).manifest["cells"][cell]["devices"] == 1
    _assert_equal(two, single_root)
    _assert_equal(one, single_root)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes(single, tmp_path):
    name, single_root = single
    port = _free_port()
    out = str(tmp_path / "multi")
    script = PRELUDE + textwrap.dedent(f"""
        from edmo_jax.experiments import distributed
        pid = int(sys.argv[1])
        distributed.initialize("127.0.0.1:{port}", num_processes=2, process_id=pid)
        import jax
        assert jax.process_count() == 2 and len(jax.devices()) == 2
        from test_experiment_helpers import tiny_sweep
        from edmo_jax.experiments import sweep as ex
        ex.run({SWEEPS[name]}, sys.argv[2], progress=False)
        jax.distributed.shutdown()
    """)
    procs = [subprocess.Popen([sys.executable, "-c", script, str(i), out], cwd=ROOT,
                              env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for i in range(2)]
    try:
        logs = [p.communicate(timeout=400) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for p, (_, err) in zip(procs, logs):
        assert p.returncode == 0, err[-3000:]
    cell, padded = FIRST[name]
    meta = ex.load(out).manifest["cells"][cell]
    assert meta["processes"] == 2 and meta["devices"] == 2 and meta["padded_runs"] == padded
    _assert_equal(out, single_root)
