"""The alpha roulette's inverse-CDF draw (Eq. 2; docs/algorithm.md, "Random draws").

`dmo.alpha_roulette` replaced `jax.random.categorical` (Gumbel-max) in issue 16; the
distribution must stay `P(i) = exp(alpha_logits_i) / sum`, and members whose fitness is
not finite must never be chosen.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from edmo_jax.strategies import dmo

# Mixed signs, a wide spread and a tie: the weights range over several decades.
FITNESS = np.array([3.0, -1.0, 0.5, 7.0, 0.5, 12.0, -0.2, 2.0])
KEYS = jax.random.split(jax.random.key(5), 40)
DRAWS = 5000  # per key: 200000 draws in all


def _probabilities(f):
    return np.asarray(jax.nn.softmax(dmo.alpha_logits(jnp.asarray(f))))


def _counts(f):
    idx = jax.vmap(lambda k: dmo.alpha_roulette(k, jnp.asarray(f), DRAWS))(KEYS)
    return np.bincount(np.asarray(idx).ravel(), minlength=len(f))


def test_roulette_frequencies_match_eq2_probabilities():
    counts, p = _counts(FITNESS), _probabilities(FITNESS)
    assert counts.sum() == len(KEYS) * DRAWS
    # Fixed keys: the statistic is deterministic; 1e-3 is a wide margin for a true fit.
    assert stats.chisquare(counts, counts.sum() * p).pvalue > 1e-3
    # The test has the power to see a small error: the same counts against the
    # probabilities with two neighbours' weights swapped are rejected outright.
    wrong = p.copy()
    wrong[[0, 7]] = wrong[[7, 0]]
    assert stats.chisquare(counts, counts.sum() * wrong).pvalue < 1e-12


def test_roulette_never_picks_a_nonfinite_member():
    f = FITNESS.copy()
    f[[0, 3, 7]] = [np.nan, np.inf, -np.inf]  # first, middle and last
    counts, p = _counts(f), _probabilities(f)
    assert np.all(p[[0, 3, 7]] == 0)
    assert np.all(counts[[0, 3, 7]] == 0)
    assert stats.chisquare(counts[p > 0], counts.sum() * p[p > 0]).pvalue > 1e-3


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
def test_inverse_cdf_at_the_ends_of_the_unit_interval(dtype):
    # zero weights at both ends and in the middle; u = 0 and the largest uniform < 1
    w = jnp.asarray([0.0, 0.25, 0.0, 1.0, 0.5, 0.0, 0.0], dtype)
    top = jnp.nextafter(jnp.asarray(1.0, dtype), jnp.asarray(0.0, dtype))
    u = jnp.asarray([0.0, top], dtype)
    np.testing.assert_array_equal(dmo.inverse_cdf(w, u), [1, 4])
    # interior boundaries: u * total on a cumulative sum goes to the next member
    total = 1.75
    u = jnp.asarray([0.25 / total, 1.25 / total, 1.2 / total], dtype)
    np.testing.assert_array_equal(dmo.inverse_cdf(w, u), [3, 4, 3])


def test_inverse_cdf_without_any_weight_gives_a_valid_index():
    w = jnp.zeros(5)
    i = np.asarray(dmo.inverse_cdf(w, jnp.asarray([0.0, 0.5, 0.99])))
    assert np.all((0 <= i) & (i < 5))
    f = jnp.full((5,), jnp.inf)  # a population with no finite fitness
    i = np.asarray(dmo.alpha_roulette(jax.random.key(0), f, 7))
    assert np.all((0 <= i) & (i < 5))
