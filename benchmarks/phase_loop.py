"""An experiment: EDMO's iteration as a loop over its phases, every evaluation of an
iteration through one batch site and one stencil site, against `edmo.step`, where
each phase has a site of its own (eight).

    python benchmarks/phase_loop.py --repeats 3

`phase_step` is `edmo.step` for the default EDMO (fd gradient, no MATLAB defects)
written as nine transitions, each the tell of one phase and the ask of the next,
in a `lax.fori_loop` over them with a `lax.switch`; after each transition the
points asked go through the one batch site (padded to `max(n, M - 1)` rows; the
padded rows are inactive: neither evaluated by a host objective nor counted) or
the one stencil site. `init` is edmo's (its three sites stay). Measured per
program, in one process, the two steps alternating: lowering + compile time
(sweep options, caches cleared), kernels, the run time of 30 runs (median of
alternating calls), and whether the results are bit for bit those of `edmo.run`.
Programs: `edmo run`'s EDMO cell (CEC2020, D = 10, N = 30, T = 200) on its
10-function bundle and on F1, and the D = 30 cell of CEC2017 F5 (N = 50, T = 500).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import statistics
import sys
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import problems  # noqa: E402
from edmo_jax import algorithms, edmo  # noqa: E402
from edmo_jax.core import accounting, bounds, loop, selection  # noqa: E402
from edmo_jax.experiments import distributed, programs, sweep  # noqa: E402
from edmo_jax.experiments.bundling import bundle  # noqa: E402
from edmo_jax.strategies import bdfss, dmo, dqtos, olobl  # noqa: E402

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from timing import alternating  # noqa: E402

E = edmo
ASK_PHASE = (E.FORAGING, E.SCOUT, E.OLOBL, E.OLOBL, E.BDFSS, E.SCOUT, E.DQTOS, E.BABYSITTER)
BATCH, STENCIL, NONE = 0, 1, 2
SITE = (BATCH, BATCH, BATCH, BATCH, STENCIL, BATCH, BATCH, BATCH, NONE)


class Carry(NamedTuple):
    x: jax.Array
    f: jax.Array
    counters: jax.Array
    tracker: accounting.Tracker
    keys: jax.Array
    p: jax.Array
    mound_mean: jax.Array
    # the ask awaiting its values, and what its tell needs
    points: jax.Array  # (B, D)
    active: jax.Array  # (B,)
    f_batch: jax.Array  # (B,)
    f_plus: jax.Array  # (n, D)
    f_minus: jax.Array
    target: jax.Array  # (n,) foraging's leaders
    sm: jax.Array  # (n,)
    new_mean: jax.Array
    retreat: jax.Array
    leader: jax.Array  # OLOBL's
    opposite: jax.Array  # (D,)
    f_trials: jax.Array  # (M,)
    improved: jax.Array
    before: jax.Array  # DQTOS's count before its site
    tunnelled: jax.Array
    accepted: jax.Array
    idx: jax.Array  # (bs,) the exchange's members
    due: jax.Array
    exchanged: jax.Array


def _put(c: Carry, **fields) -> Carry:
    """`c` with `fields` replaced, each in its slot's dtype (every branch of the
    switch returns the same types)."""
    return c._replace(**{k: v if k == "tracker" else jnp.asarray(v, getattr(c, k).dtype)
                         for k, v in fields.items()})


def _ask(c: Carry, pts, active=None) -> Carry:
    b, rows = c.points.shape[0], pts.shape[0]
    act = jnp.ones((rows,), bool) if active is None else active
    return _put(c, points=jnp.zeros_like(c.points).at[:rows].set(pts),
                active=jnp.zeros((b,), bool).at[:rows].set(act))


def transitions(problem, config):
    n, d = config.n_foragers, problem.dim
    array = jnp.asarray(olobl.orthogonal_array(d))
    m = array.shape[0]
    lo, up = problem.lower, problem.upper

    def ask_forage(c):
        k_sel, k_partner, k_move, k_fix = jax.random.split(c.keys[0], 4)
        target = dmo.alpha_roulette(k_sel, c.f, n)
        partner = dmo.partner_indices(k_partner, target, n)
        cand = dmo.food_source(k_move, c.x[target], c.x[partner], config.peep)
        cand = bounds.repair(cand, lo, up, config.boundary, k_fix)
        return _ask(_put(c, target=target), cand)

    def tell_forage_ask_scout(c):
        x, f, target, cand, f_cand = c.x, c.f, c.target, c.points[:n], c.f_batch[:n]
        best = jax.ops.segment_min(f_cand, target, num_segments=n)
        trial = jnp.arange(n)
        winner = jax.ops.segment_min(jnp.where(f_cand == best[target], trial, n), target,
                                     num_segments=n)
        has = winner < n
        x, f_new, accept = selection.greedy(x, f, cand[jnp.where(has, winner, 0)],
                                            jnp.where(has, best, jnp.inf))
        fails = jax.ops.segment_sum((~(f_cand <= f[target])).astype(jnp.int32), target,
                                    num_segments=n)
        counters = jnp.where(accept, 0, c.counters + fails)
        k_partner, k_move, k_fix = jax.random.split(c.keys[1], 3)
        partner = dmo.partner_indices(k_partner, jnp.arange(n), n)
        cand = dmo.food_source(k_move, x, x[partner], config.peep)
        cand = bounds.repair(cand, lo, up, config.boundary, k_fix)
        return _ask(_put(c, x=x, f=f_new, counters=counters), cand)

    def tell_scout_ask_trials(c):
        cand, f_cand = c.points[:n], c.f_batch[:n]
        sm = dmo.sleeping_mound(f_cand, c.f, use_abs=True)
        x, f, accept = selection.greedy(c.x, c.f, cand, f_cand)
        counters = jnp.where(accept, 0, c.counters + 1)
        b = jnp.argmin(f)
        opposite = olobl.lens_opposite(x[b][None], lo, up, olobl.lens_factor(c.p))
        opposite = jnp.clip(opposite, lo, up)[0]
        trials = olobl.trial_solutions(x[b], opposite, array)
        return _ask(_put(c, x=x, f=f, counters=counters, sm=sm, leader=b,
                               opposite=opposite), trials[1:])

    def tell_trials_ask_predicted(c):
        f_trials = jnp.concatenate([c.f[c.leader][None], c.f_batch[:m - 1]])
        levels = olobl.factor_analysis(array, f_trials)
        predicted = jnp.where(levels.astype(bool), c.opposite, c.x[c.leader])
        return _ask(_put(c, f_trials=f_trials), predicted[None])

    def tell_predicted_ask_stencil(c):
        xb = c.x[c.leader]
        trials = olobl.trial_solutions(xb, c.opposite, array)
        predicted = c.points[0]
        cands = jnp.concatenate([trials, predicted[None]])
        f_cands = jnp.concatenate([c.f_trials, c.f_batch[:1]])
        j = jnp.argmin(f_cands)
        improved = f_cands[j] < c.f[c.leader]
        x = c.x.at[c.leader].set(jnp.where(improved, cands[j], xb))
        f = c.f.at[c.leader].set(jnp.where(improved, f_cands[j], c.f[c.leader]))
        return _put(c, x=x, f=f, improved=improved, active=jnp.zeros_like(c.active))

    def tell_stencil_ask_relocate(c):
        x, f = c.x, c.f
        new_mean = jnp.mean(c.sm)
        retreat = new_mean > c.mound_mean
        k_move, k_fix = jax.random.split(c.keys[2])
        mv = dmo.direction_vector(x, c.sm, config.direction)
        cf = dmo.mobility(c.p)
        light = bdfss.population_light(f, config.i_max)
        alpha = bdfss.sensitivity(light, config.i_max, config.alpha_min, config.alpha_max)
        f_best = jnp.min(f)
        f_worst = jnp.max(jnp.where(jnp.isfinite(f), f, -jnp.inf))
        delta = config.fd_step * (up - lo)
        grad = bdfss.fd_gradient(c.f_plus, c.f_minus, delta, f_best, f_worst, config.i_max)
        unit = config.light_step * (up - lo)
        cand = bdfss.hybrid_update(k_move, x, mv, x[jnp.argmin(f)], alpha, grad, cf, c.p,
                                   retreat, unit, phi=config.phototaxis_phi, mound=new_mean,
                                   gradient=config.gradient_term,
                                   sensitivity=config.alpha_term)
        cand = bounds.repair(cand, lo, up, config.boundary, k_fix)
        return _ask(_put(c, new_mean=new_mean, retreat=retreat), cand)

    def tell_relocate_ask_tunnel(c):
        x, f, _ = selection.greedy(c.x, c.f, c.points[:n], c.f_batch[:n])
        k_trigger, k_jump, k_fix = jax.random.split(c.keys[3], 3)
        v = dqtos.potential(f, config.v0)
        energy = dqtos.kinetic_energy(v, f, config.tunnel_energy)
        prob = dqtos.tunnelling_probability(v, config.gamma, energy)
        trigger = jax.random.uniform(k_trigger, f.shape, x.dtype) < prob
        cand = dqtos.jump(k_jump, x, c.p, lo, up, config.tau_fraction)
        cand = bounds.repair(cand, lo, up, config.boundary, k_fix)
        return _ask(_put(c, x=x, f=f, mound_mean=c.new_mean,
                               before=c.tracker.counts[E.DQTOS]), cand, trigger)

    def tell_tunnel_ask_exchange(c):
        x, f, accept = selection.greedy(c.x, c.f, c.points[:n], c.f_batch[:n])
        bs = config.babysitters
        limit = round(config.exchange_factor * d * bs)
        stalled = c.counters.at[jnp.argmin(f)].set(-1)
        _, idx = jax.lax.top_k(stalled, bs)
        due = c.counters[idx] >= limit
        fresh = loop.uniform_population(c.keys[4], problem, bs)
        return _ask(_put(c, x=x, f=f, tunnelled=c.tracker.counts[E.DQTOS] - c.before,
                               accepted=jnp.sum(accept), idx=idx, due=due), fresh, due)

    def tell_exchange(c):
        bs = config.babysitters
        fresh, f_fresh = c.points[:bs], c.f_batch[:bs]
        done = c.due & (f_fresh < jnp.inf)
        x = c.x.at[c.idx].set(jnp.where(done[:, None], fresh, c.x[c.idx]))
        f = c.f.at[c.idx].set(jnp.where(done, f_fresh, c.f[c.idx]))
        counters = c.counters.at[c.idx].set(jnp.where(done, 0, c.counters[c.idx]))
        return _put(c, x=x, f=f, counters=counters, exchanged=jnp.sum(done))

    return (ask_forage, tell_forage_ask_scout, tell_scout_ask_trials,
            tell_trials_ask_predicted, tell_predicted_ask_stencil, tell_stencil_ask_relocate,
            tell_relocate_ask_tunnel, tell_tunnel_ask_exchange, tell_exchange)


def phase_step(state, key, problem, config):
    """`edmo.step` (default EDMO) as a loop over its nine transitions."""
    assert config.olobl and config.dqtos and config.bdfss and config.gradient == "fd"
    assert not config.matlab_defects and config.babysitters > 0
    n, d = config.n_foragers, problem.dim
    m = olobl.n_rows(d)
    b = max(n, m - 1)
    dt, i32 = state.population.dtype, jnp.int32
    zero, no = jnp.zeros((), i32), jnp.zeros((), bool)
    c = Carry(state.population, state.fitness, state.counters, state.tracker,
              jax.random.split(key, 6), accounting.progress(state.tracker, config),
              state.mound_mean, jnp.zeros((b, d), dt), jnp.zeros((b,), bool),
              jnp.zeros((b,), dt), jnp.zeros((n, d), dt), jnp.zeros((n, d), dt),
              jnp.zeros((n,), i32), jnp.zeros((n,), dt), jnp.zeros((), dt), no, zero,
              jnp.zeros((d,), dt), jnp.zeros((m,), dt), no, state.tracker.counts[E.DQTOS],
              state.tracker.counts[E.DQTOS], zero,
              jnp.zeros((config.babysitters,), i32), jnp.zeros((config.babysitters,), bool),
              zero)
    steps = transitions(problem, config)
    phase_of = jnp.asarray(ASK_PHASE + (0,), i32)
    site_of = jnp.asarray(SITE, i32)

    def batch(c, s):
        f, tr = accounting.evaluate(problem, c.tracker, c.points, phase_of[s],
                                    config.max_evals, active=c.active)
        return c._replace(f_batch=f, tracker=tr)

    def stencil(c, s):
        delta = config.fd_step * (problem.upper - problem.lower)
        fp, fm, _, tr = accounting.evaluate_axis(problem, c.tracker, c.x, delta, E.BDFSS,
                                                 config.max_evals)
        return c._replace(f_plus=fp, f_minus=fm, tracker=tr)

    def body(s, c):
        c = jax.lax.switch(s, steps, c)
        return jax.lax.switch(site_of[s], (batch, stencil, lambda c, s: c), c, s)

    c = jax.lax.fori_loop(0, len(steps), body, c)
    info = E.Info(c.tunnelled, c.accepted, c.exchanged, c.improved, c.retreat,
                  c.tracker.n_nonfinite)
    return E.State(c.x, c.f, c.counters, c.mound_mean, c.tracker), info


def phase_run(key, problem, config, free_init=False):
    """`edmo.run` with `phase_step`. `free_init`: a bound, not a run: init evaluates
    `sum(x)` (its three sites' objective bodies made almost free, as if init's
    evaluations went through the loop's sites too; its values are wrong)."""
    E.validate(problem, config)
    init = E.init
    if free_init:
        cheap = dataclasses.replace(problem, objective=_sum, params=(), axis_objective=None)
        init = lambda k, _, cfg, pop: E.init(k, cheap, cfg, pop)  # noqa: E731
    return loop.run_scan(init, phase_step, key, problem, config,
                         E.n_iterations(problem, config))


def _sum(params, x):
    return jnp.sum(x)


class _Algo:
    """`algorithms.get("EDMO")` with its run replaced (for `programs.cell_program`)."""
    run = staticmethod(phase_run)


class _Bound:
    run = staticmethod(lambda key, problem, config: phase_run(key, problem, config, True))


def kernels(exe) -> int:
    return len(re.findall(r"= \S+ (fusion|sort|copy|custom-call|dot|gather|scatter|reduce)\(",
                          exe.as_text()))


def measure(name, problem, suite, function, pop, iters, repeats, bound=False):
    cfg = algorithms.get("EDMO").config(pop_size=pop, max_iters=iters)
    kd = sweep.run_keys(0, suite, function, problem.dim, 30)
    progs = {"edmo.step": programs.cell_program(algorithms.get("EDMO"), cfg),
             "phase loop": programs.cell_program(_Algo, cfg)}
    if bound:
        progs["phase loop, init free (a bound)"] = programs.cell_program(_Bound, cfg)
    took = {k: [] for k in progs}
    exes = {}
    for _ in range(repeats):
        for label, prog in progs.items():
            jax.clear_caches()
            t0 = time.perf_counter()
            exes[label] = jax.jit(prog).lower(kd, problem).compile(
                compiler_options=distributed.CPU_COMPILER_OPTIONS)
            took[label].append(time.perf_counter() - t0)
    runs = alternating([lambda e=e: e(kd, problem) for e in exes.values()], repeats)
    outs = [jax.tree.map(np.asarray, e(kd, problem)) for e in exes.values()]
    err = [float(np.mean(o["best_fitness"])) for o in outs]
    rows = []
    for (label, exe), run, out in zip(exes.items(), runs, outs):
        same = all(np.array_equal(outs[0][k], out[k]) for k in out)
        rows.append(f"| {name} | {label} | {statistics.median(took[label]):.2f} | "
                    f"{kernels(exe)} | {run:.3f} | {err[len(rows)]:.6g} | "
                    f"{'-' if not rows else 'yes' if same else 'no'} |")
        print(rows[-1], flush=True)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    d10 = [problems.make("cec2020", f, 10) for f in range(1, 11)]
    rows = ["| program | step | lower + compile (s) | kernels | 30 runs (s) | mean best f | "
            "bit for bit with edmo.step |", "|---|---|---:|---:|---:|---:|---|"]
    rows += measure("CEC2020 bundle of 10, D = 10, at F1", bundle(d10)[0], "cec2020", 1, 30,
                    200, args.repeats, bound=True)
    rows += measure("CEC2020 F1, D = 10", d10[0], "cec2020", 1, 30, 200, args.repeats)
    rows += measure("CEC2017 F5, D = 30", problems.make("cec2017", 5, 30), "cec2017", 5, 50,
                    500, args.repeats)
    print("\n".join(rows))


if __name__ == "__main__":
    main()
