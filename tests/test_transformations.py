"""Every registered algorithm composes with JAX's own transformations.

A Config is checked when it is made and never when JAX rebuilds it from its leaves
(core/configs.py), so the ahead-of-time path, `eval_shape`, a `tree.map` of the
Config's leaves and a vmap over a float leaf all see a plain pytree.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fast_compile
import problems
from edmo_jax import algorithms, edmo
from edmo_jax.core import configs

PROBLEM = problems.make("cec2017", 5, dim=10)
KEY = jax.random.key(0)
NAMES = sorted(algorithms.available())


def _config(name):
    return algorithms.get(name).config(pop_size=20, max_iters=3)


def _abstract(tree):
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(jnp.shape(x), jnp.result_type(x)), tree)


@pytest.mark.parametrize("name", NAMES)
def test_aot_lowering_eval_shape_and_abstract_configs(name):
    run, config = algorithms.get(name).run, _config(name)
    compiled = jax.jit(run).lower(KEY, PROBLEM, config).compile(fast_compile.OPTIONS)
    res = compiled(KEY, PROBLEM, config)
    assert np.isfinite(float(res.best_fitness))

    shapes = jax.eval_shape(run, KEY, PROBLEM, config)
    assert jax.tree.structure(shapes) == jax.tree.structure(res)
    assert all(s.shape == np.shape(r) for s, r in zip(jax.tree.leaves(shapes),
                                                        jax.tree.leaves(res)))

    abstract = _abstract(config)
    assert type(abstract) is type(config)
    assert all(isinstance(x, jax.ShapeDtypeStruct) for x in jax.tree.leaves(abstract))
    lowered = jax.jit(run).lower(KEY, PROBLEM, abstract)
    assert jax.tree.structure(lowered.out_info) == jax.tree.structure(res)


@pytest.mark.parametrize("name", NAMES)
def test_vmap_over_a_float_leaf(name):
    run, config = algorithms.get(name).run, _config(name)
    leaves, tree = jax.tree.flatten(config)
    if not leaves:
        floats = [n for n, t in configs.field_types(type(config)).items() if t.base is float]
        assert floats == [], f"{name}: float fields {floats} are not leaves"
        pytest.skip(f"{name} has no float hyper-parameter")
    batched = jax.tree.unflatten(tree, [jnp.stack([x, x, x]) for x in leaves])
    out = jax.eval_shape(jax.vmap(run, in_axes=(None, None, 0)), KEY, PROBLEM, batched)
    assert out.best_fitness.shape == (3,)
    runs = jax.eval_shape(jax.jit(jax.vmap(run, in_axes=(0, None, None))),
                          jax.random.split(KEY, 2), PROBLEM, config)
    assert runs.best_fitness.shape == (2,)


def test_a_vmap_over_a_leaf_runs_each_value():
    """EDMO vmapped over two values of `peep` gives the two separate runs."""
    config = edmo.Config(pop_size=10, max_iters=3)
    peeps = jnp.array([1.0, 3.0])
    batched = jax.tree.map(lambda x: jnp.stack([x, x]), config).replace(peep=peeps)
    both = fast_compile.jit(jax.vmap(edmo.run, in_axes=(None, None, 0)))(KEY, PROBLEM, batched)
    one = fast_compile.jit(edmo.run)
    for i, p in enumerate((1.0, 3.0)):
        alone = one(KEY, PROBLEM, config.replace(peep=p))
        np.testing.assert_allclose(both.best_fitness[i], alone.best_fitness, rtol=1e-9)


def test_bad_values_are_still_refused_when_made():
    with pytest.raises(ValueError, match="peep must be finite"):
        edmo.Config(peep=float("nan"))
    with pytest.raises(ValueError, match="peep"):
        edmo.Config().replace(peep="x")
    with pytest.raises(ValueError, match="peep must be finite"):
        edmo.Config(peep=np.array([1.0, np.inf]))
