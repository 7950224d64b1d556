"""UAV path planning problems (paper Eq. 22-27 and the SPSO study's cost)."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fast_compile
import problems
import problems.uav as uav
from problems.core import generic_axis_perturbations
from problems.uav import terrain

CONFIGS = [
    ("paper", "cartesian", "absolute"),
    ("paper", "cartesian", "agl"),
    ("paper", "spherical", "absolute"),
    ("spso", "cartesian", "agl"),
    ("spso", "spherical", "agl"),
    ("spso", "cartesian", "absolute"),
]


@pytest.fixture(scope="module", params=CONFIGS, ids=["-".join(c) for c in CONFIGS])
def problem(request):
    scenario, encoding, height = request.param
    return uav.make(scenario, encoding=encoding, height=height)


def _sample(problem, n, seed=0):
    """Uniform points plus box corners (every waypoint at one corner, and mixed)."""
    rng = np.random.default_rng(seed)
    lo, up = np.asarray(problem.lower), np.asarray(problem.upper)
    pts = [lo + (up - lo) * rng.random((n, problem.dim))]
    for c in itertools.product([0.0, 1.0], repeat=3):
        pts.append((lo + (up - lo) * np.tile(c, problem.dim // 3))[None])
    pts.append(np.where(rng.random((16, problem.dim)) < 0.5, lo, up))
    pts.append(lo[None])
    pts.append(up[None])
    return jnp.asarray(np.concatenate(pts))


def test_shapes_and_registry():
    p = uav.make("paper")
    assert p.dim == 30 and p.suite == "uav" and p.lower.shape == (30,)
    q = problems.make("uav", 1)
    assert q.dim == 30 and q.name == p.name
    assert problems.make("uav", 2, dim=15).dim == 15
    with pytest.raises(ValueError):
        problems.make("uav", 1, dim=31)
    with pytest.raises(ValueError):
        uav.make("nowhere")
    with pytest.raises(ValueError):
        uav.make("paper", encoding="polar")


def test_straight_line_range_is_exact():
    p = uav.make("paper")
    s, g = np.asarray(p.params["start_abs"]), np.asarray(p.params["goal_abs"])
    exact = np.linalg.norm(g - s)
    t = uav.terms(p, uav.straight_line(p))
    np.testing.assert_allclose(float(t["length"]), exact, rtol=1e-13)
    np.testing.assert_allclose(float(t["f_range"]), 1.0 / 300.0 * exact, rtol=1e-13)
    # A different fuel model scales Eq. 22 exactly.
    p2 = uav.make("paper", fuel_per_km=2.5, fuel_capacity=80.0)
    t2 = uav.terms(p2, uav.straight_line(p2))
    np.testing.assert_allclose(float(t2["f_range"]), 2.5 / 80.0 * exact, rtol=1e-13)
    # SPSO: length over absolute altitudes, heights above ground as decision variables.
    for height in ("agl", "absolute"):
        q = uav.make("spso", height=height)
        s, g = np.asarray(q.params["start_abs"]), np.asarray(q.params["goal_abs"])
        tq = uav.terms(q, uav.straight_line(q))
        np.testing.assert_allclose(float(tq["J_length"]), np.linalg.norm(g - s), rtol=1e-12)


def test_paper_straight_line_is_not_trivial():
    p = uav.make("paper")
    path = uav.path(p, uav.straight_line(p))
    cx, cy, R = uav.PAPER_RISK_AREAS[3]
    # The straight start-target line passes through risk area 4 (at its centre).
    a, b = path[0, :2], path[-1, :2]
    u = np.clip(np.dot([cx, cy] - a, b - a) / np.dot(b - a, b - a), 0, 1)
    assert np.linalg.norm(a + u * (b - a) - [cx, cy]) < R
    assert not bool(uav.terms(p, uav.straight_line(p))["feasible"])  # hits the terrain


def _detour(p, offset, idx):
    """The straight line with waypoints `idx` moved `offset` perpendicular to it."""
    x = uav.straight_line(p).reshape(-1, 3).copy()
    d = np.asarray(p.params["goal_abs"][:2] - p.params["start_abs"][:2])
    nrm = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    x[idx, :2] += offset * nrm
    return x.reshape(-1)


def test_threat_centre_costs_more_than_around_it():
    # Flat ground, so only the range and risk terms differ.
    p = uav.make("paper", peaks=())
    through = uav.straight_line(p)  # crosses the centre of risk area 4
    around = _detour(p, 18.0, [6, 7, 8])  # one side of area 4, clear of area 3
    tt, ta = uav.terms(p, through), uav.terms(p, around)
    assert bool(tt["feasible"]) and bool(ta["feasible"])
    assert float(ta["length"]) > float(tt["length"])
    assert float(ta["f_risk"]) < float(tt["f_risk"])
    assert float(ta["cost"]) < float(tt["cost"])

    # SPSO: one cylinder on the line; through it is a collision, around it is not.
    q = uav.make("spso", threats=((500.0, 450.0, 50.0),))
    through, around = uav.straight_line(q), _detour(q, 120.0, [3, 4, 5, 6])
    tt, ta = uav.terms(q, through), uav.terms(q, around)
    assert not bool(tt["feasible"]) and bool(ta["feasible"])
    assert float(ta["cost"]) < float(tt["cost"])


def test_risk_probability_is_monotone():
    p = uav.make("paper", peaks=(), weights=(0.0, 0.0, 1.0))
    r = [float(uav.terms(p, _detour(p, off, [6, 7, 8]))["f_risk"]) for off in (0, 4, 8, 16, 30)]
    assert all(a > b for a, b in zip(r, r[1:]))


def test_cost_finite_everywhere_and_penalty_keeps_order(problem):
    X = _sample(problem, 256)
    t = uav.terms(problem, X)
    f = np.asarray(t["cost"])
    assert np.all(np.isfinite(f))
    feas = np.asarray(t["feasible"])
    base = float(problem.params["penalty_base"])
    assert np.all(f[feas] < base)
    assert np.all(f[~feas] >= base)
    assert (~feas).any()
    # Decoded paths stay in the box.
    P = jax.jit(jax.vmap(problem.objective.points, in_axes=(None, 0)))(problem.params, X)
    lo, hi = np.asarray(problem.params["box_lo"]), np.asarray(problem.params["box_hi"])
    assert np.all(P[:, 1:-1, :2] >= lo[:2] - 1e-9) and np.all(P[:, 1:-1, :2] <= hi[:2] + 1e-9)


def test_less_infeasible_is_better():
    p = uav.make("paper")
    x = uav.straight_line(p).reshape(-1, 3)
    low, lower = x.copy(), x.copy()
    low[:, 2] = 0.6  # below much of the terrain
    lower[:, 2] = 0.1
    f = uav.terms(p, np.stack([low.reshape(-1), lower.reshape(-1)]))["cost"]
    assert float(f[0]) < float(f[1])


def test_jit_vmap_grad(problem):
    X = _sample(problem, 8, seed=1)
    # The problem passes through jit as an argument; vmap over points.
    f = jax.jit(lambda pr, x: pr(x))(problem, X)
    f0 = jax.jit(problem.objective)(problem.params, X[5])
    np.testing.assert_allclose(f[5], f0, rtol=1e-12)
    grad = fast_compile.jit(jax.vmap(jax.grad(problem.objective, argnums=1), in_axes=(None, 0)))
    g = grad(problem.params, X)
    assert g.shape == X.shape and bool(jnp.all(jnp.isfinite(g)))
    assert bool(jnp.any(g != 0))


def test_gradient_matches_finite_differences():
    p = uav.make("paper", peaks=())
    x = jnp.asarray(_detour(p, 5.0, [6, 7, 8]))  # feasible, smooth there
    assert bool(uav.terms(p, x)["feasible"])
    g = fast_compile.jit(jax.grad(p.objective, argnums=1))(p.params, x)
    h = 1e-6
    E = h * jnp.eye(p.dim)
    f = fast_compile.jit(jax.vmap(p.objective, in_axes=(None, 0)))
    fd = (f(p.params, x + E) - f(p.params, x - E)) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize("height", ["absolute", "agl"])
def test_axis_objective_matches_generic(height):
    p = uav.make("paper", n_waypoints=4, m=3, height=height)  # small: quick to compile
    assert p.axis_objective is not None
    X = _sample(p, 40, seed=2)
    X = jnp.concatenate([X, jnp.asarray(uav.straight_line(p))[None], jnp.asarray(_detour(p, 5.0, [2, 3]))[None]])
    delta = 0.01 * (p.upper - p.lower)
    fp, fm = fast_compile.jit(lambda pr, X: pr.axis_perturbations(X, delta))(p, X)
    gp, gm = fast_compile.jit(lambda pr, X: generic_axis_perturbations(pr, X, delta))(p, X)
    np.testing.assert_allclose(fp, gp, rtol=1e-12)
    np.testing.assert_allclose(fm, gm, rtol=1e-12)
    base = float(p.params["penalty_base"])
    assert np.array_equal(np.asarray(fp) >= base, np.asarray(gp) >= base)  # same feasibility
    # Spherical paths are not segment-local: generic perturbations.
    assert uav.make("paper", encoding="spherical").axis_objective is None


def test_spherical_encoding_follows_the_vectors():
    p = uav.make("paper", encoding="spherical", height="absolute")
    n = p.objective.n
    s = np.asarray(p.params["start_abs"])
    d = np.asarray(p.params["goal_abs"]) - s
    phi0 = np.arctan2(d[1], d[0])
    r = np.linalg.norm(d) / (n + 1)
    x = np.tile([r, np.arctan2(d[2], np.linalg.norm(d[:2])), phi0], n)
    pts = uav.path(p, x)
    np.testing.assert_allclose(pts[1], s + d / (n + 1), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pts[-2], s + n * d / (n + 1), rtol=1e-12, atol=1e-12)


def test_spso_terrain_data():
    ter = terrain.spso_terrain()
    H = ter["heights"]
    assert H.shape == (879, 1045)
    assert 48.0 < H.min() < 50.0 and 295.0 < H.max() < 297.0
    assert (terrain.DATA / "spso_terrain.LICENSE.txt").read_text().startswith("This program is developed by Manh Duong Phung")
    # Nodes: x = column + 1, y = row + 1 (the study's 1-based H(y, x)); bilinear between.
    jj, ii = np.array([0, 10, 878, 400]), np.array([0, 20, 1044, 700])
    z = terrain.height(ter, jnp.asarray(ii + 1.0), jnp.asarray(jj + 1.0))
    np.testing.assert_allclose(z, H[jj, ii], rtol=1e-12)
    zm = terrain.height(ter, jnp.asarray(21.5), jnp.asarray(11.0))
    np.testing.assert_allclose(zm, 0.5 * (H[10, 20] + H[10, 21]), rtol=1e-12)
    # Clamped outside the map.
    np.testing.assert_allclose(terrain.height(ter, jnp.asarray(-50.0), jnp.asarray(-50.0)), H[0, 0])


def test_peak_shapes():
    pk = ((10.0, 20.0, 3.0, 5.0, 4.0),)
    for shape in terrain.PEAK_SHAPES:
        ter = terrain.peaks_terrain(pk, base=1.0, shape=shape)
        np.testing.assert_allclose(terrain.height(ter, jnp.asarray(10.0), jnp.asarray(20.0)), 4.0)
        assert float(terrain.height(ter, jnp.asarray(40.0), jnp.asarray(20.0))) < 1.1
    with pytest.raises(ValueError):
        terrain.peaks_terrain(pk, shape="cone")
