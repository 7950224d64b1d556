"""Ask/tell for every algorithm: the caller's own loop evaluates the candidates.

    opt = asktell.AskTell(edmo, problem, config)  # or algorithms.get("EDMO").ask_tell(...)
    state = opt.init(jax.random.key(0))               # population=x0: a warm start
    while not opt.done(state):
        (x, counted), state = opt.ask(state)  # (B, D) points; (B,) the rows that count
        f = np.full(len(x), np.nan)
        f[counted] = my_objective(np.asarray(x)[counted])
        state = opt.tell(state, x, f)
    result = opt.result(state)           # the `loop.Result` that `run` returns

Several runs are driven together from several keys: `opt.init(jax.random.split(key,
30))` asks `(30, B, D)` points and `(30, B)` rows that count at each site (one call
of the caller's objective for all the runs), takes `(30, B)` values, and `result`
is `jax.vmap(run, in_axes=(0, None, None))`'s, to rounding (a vmapped program may
round otherwise than a single run's). The runs make their iterations together;
under a budget each run's rows stop counting where its own `run` stops, and `done`
waits for them all.

Nothing is rewritten per algorithm. Each algorithm's `init` and `step` already
send every evaluation through `accounting.evaluate` (the points of a batch) and
`accounting.evaluate_axis` (BDFSS's stencils), in an order fixed when they are
traced. Those are the *evaluation sites* of an iteration. `ask` replays the
current `init` or `step` against a stand-in of the problem that answers the
sites already told with the values told, and stops at the first site not told:
its points, and the rows the budget lets count, are the ask. `tell` records
the values; after the last site the stand-in answers every site and the
algorithm's own `init` or `step` makes the next state. The keys are split as
`loop.run_scan` splits them, so with the same values the run is `run`'s: the
same counts, evaluations and budget stop, exactly. With the same JAX objective
the values are bit for bit those of `jax.jit(run)(key, problem, config)`: the
sites take the problem and config as arguments, as that `run` does (a box or a
sigma0 folded in as a constant rounds CMA-ES's arithmetic otherwise), and `run`'s
objective reads the points as computed (`accounting.materialised`), as the
caller's does; tested for EDMO, DMO, CMA-ES, L-SHADE and jSO. A program that
fixes the config (a sweep's cell) may round CMA-ES otherwise in the last bits. A
NumPy objective rounds as NumPy does (1e-9; tests/test_asktell.py).

A replay recomputes the iteration's algorithm work up to the site asked (under
`jax.jit` XLA drops what the ask does not need); the objective is evaluated
only by the caller, once per point. A stencil site asks its `B * 2D` points,
row by row `x + delta_k e_k` then `x - delta_k e_k`. Under an evaluation budget
the rows past it are not counted (`counted` is False, their values are
ignored) and `done` is True once the budget is spent; `result` then finishes
the iterations left without evaluating anything, as `run` does.

A problem with a structured stencil (the CEC and bbob functions) evaluates
BDFSS's stencils by its `axis_objective` inside `run`; asked, they are explicit
points, equal to rounding.

`ask` and `tell` are pure and compiled per site (the site reached is static);
they also trace inline in the caller's `jax.jit`. The compiled sites are shared
by every AskTell of the process with the same compiler options (the problem and
config are their arguments): one made again, with another float setting or
another box of the same dimension, compiles nothing. `init`, `done` and `result`
run on the host. On host values `tell` refuses,
with one-line ValueErrors, a tell with no ask awaiting (out of order), values
of the wrong shape or type, points other than those asked, and non-finite points;
values that are not finite in counted rows are the worst fitness, as in `run`.

Not supported, with a one-line ValueError when asked: algorithms that
differentiate the objective (GD-Adam, EDMO with gradient="autodiff") and
evaluations made inside a loop of the algorithm's own (GWCA with
reference_defects, which moves its agents one by one in a `lax.scan`).
"""

from __future__ import annotations

import dataclasses
import functools
from types import ModuleType
from typing import Any, NamedTuple, Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from edmo_jax.core import loop

INIT, STEP = "init", "step"


class _Asked(Exception):
    """Raised by the stand-in at the first site not told: carries the ask."""

    def __init__(self, points, counted):
        super().__init__("ask")
        self.points, self.counted = points, counted


def _tracer_trace(a):
    return a._trace if isinstance(a, jax.core.Tracer) else None


def _outer(state):
    """The trace a replay runs in (None on the host)."""
    return next((t for t in map(_tracer_trace, jax.tree.leaves(state)) if t), None)


def _replay_traces(*trees) -> frozenset:
    """The traces a replay of these arguments runs in, with the traces they are nested
    in (under `vmap` over runs a point computed from the problem alone is a value of
    the enclosing trace): a site evaluated in any other lies inside a loop of the
    algorithm's own."""
    traces = set()
    for t in map(_tracer_trace, jax.tree.leaves(trees)):
        while t is not None and t not in traces:
            traces.add(t)
            t = getattr(t, "parent_trace", None)
    return frozenset(traces)


def _runs_of(key) -> Optional[int]:
    """None for one key, R for R >= 1 keys (a typed key array of shape (R,), or raw
    uint32 keys (R, 2)); anything else is a one-line ValueError."""
    try:
        loop.check_key(key)
        return None
    except ValueError:
        pass
    shape, dtype = getattr(key, "shape", ()), getattr(key, "dtype", None)
    typed = dtype is not None and jax.dtypes.issubdtype(dtype, jax.dtypes.prng_key)
    if (typed and len(shape) == 1) or (dtype == jnp.uint32 and len(shape) == 2
                                       and shape[1] == 2):
        if shape[0] > 0:
            return shape[0]
    raise ValueError(f"ask/tell needs one PRNG key, jax.random.key(seed), or R >= 1 keys, "
                     f"jax.random.split(key, R); got {type(key).__name__} "
                     f"{shape if dtype is not None else key!r}")


def _is_runs(state) -> bool:
    """Whether `state` holds several runs (a leading axis: `init` of several keys)."""
    return state.curve.ndim == 2


class _StandIn:
    """The problem as `init` and `step` see it during a replay: the sites already
    told return their values; the first other site raises `_Asked` (or, with the
    budget `spent`, gets NaN: no row of it counts). Every other attribute is the
    problem's."""

    def __init__(self, problem, told, outer: frozenset, algorithm: str, spent: bool = False):
        self._problem, self._told, self._outer = problem, told, outer
        self._algorithm, self._site, self._spent = algorithm, 0, spent

    def __getattr__(self, name):
        if name in ("objective", "raw_objective"):
            raise ValueError(f"ask/tell cannot drive {self._algorithm} with these settings: "
                             "it differentiates the objective; use run with a JAX objective")
        return getattr(self._problem, name)

    def __call__(self, x):
        raise ValueError(f"ask/tell cannot drive {self._algorithm}: it evaluates the "
                         "objective outside the accounting")

    def _next(self, points, counted):
        trace = _tracer_trace(points)
        if trace is not None and trace not in self._outer:
            raise ValueError(f"ask/tell cannot drive {self._algorithm} with these settings: "
                             "it evaluates inside a loop of its own; use run")
        site, self._site = self._site, self._site + 1
        if site < len(self._told):
            return self._told[site]
        if self._spent:  # the budget is spent: no row counts, any value does
            return jnp.full(points.shape[:1], jnp.nan, points.dtype)
        raise _Asked(points, counted)

    def evaluate(self, x, counts):
        return self._next(x, counts).astype(x.dtype)

    def axis_perturbations(self, x, delta, counts=None):
        b, d = x.shape
        delta = jnp.broadcast_to(jnp.asarray(delta, x.dtype), (d,))
        steps = jnp.diag(delta)
        points = jnp.concatenate([x[:, None, :] + steps[None], x[:, None, :] - steps[None]],
                                 axis=1).reshape(b * 2 * d, d)
        rows = jnp.ones((b,), bool) if counts is None else counts
        f = self._next(points, jnp.repeat(rows, 2 * d)).astype(x.dtype).reshape(b, 2 * d)
        return f[:, :d], f[:, d:]


@jax.tree_util.register_pytree_node_class
class State:
    """An ask/tell run: the algorithm's state (None until `init`'s sites are told),
    the values told in the current `init` or `step`, the `Ask` awaiting its values
    (None before `ask`), the run's keys and its curve. `stage`, the number of
    values told and whether an ask awaits are static (each site traces once)."""

    def __init__(self, inner, told, k_init, keys, population, curve, evals, asked,
                 stage: str):
        self.inner, self.told, self.k_init, self.keys = inner, tuple(told), k_init, keys
        self.population, self.curve, self.evals = population, curve, evals
        self.asked, self.stage = asked, stage

    def tree_flatten(self):
        return ((self.inner, self.told, self.k_init, self.keys, self.population,
                 self.curve, self.evals, self.asked), self.stage)

    @classmethod
    def tree_unflatten(cls, stage, children):
        return cls(*children, stage)

    def _replace(self, **changes) -> "State":
        fields = dict(inner=self.inner, told=self.told, k_init=self.k_init, keys=self.keys,
                      population=self.population, curve=self.curve, evals=self.evals,
                      asked=self.asked, stage=self.stage)
        return State(**{**fields, **changes})


class Ask(NamedTuple):
    points: jax.Array  # (B, D); (R, B, D) for R runs
    counted: jax.Array  # (B,) bool: the rows that count (within the budget); (R, B)


@dataclasses.dataclass(frozen=True)
class _Replay:
    """The replay of one algorithm module's stages, as the compiled sites run it.
    Hashable (the module and a name for messages): the static argument of the sites
    that `_compiled_sites` shares between every AskTell of the module."""

    module: ModuleType
    name: str

    def replay(self, state: State, problem, config, told, spent: bool = False):
        """Run the current stage against the stand-in: `("asked", Ask)` at the first
        site not in `told`, or `("done", next inner state)`."""
        try:
            stand_in = _StandIn(problem, told, _replay_traces(state, problem, config),
                                self.name, spent)
            inner = self.stage(state, stand_in, config)
        except _Asked as asked:
            return "asked", Ask(asked.points, asked.counted)
        return "done", inner

    def stage(self, state: State, stand_in: "_StandIn", config):
        """The algorithm's own `init` or `step` of the current stage, on `stand_in`."""
        if state.stage == INIT:
            return self.module.init(state.k_init, stand_in, config, state.population)
        key = state.keys[state.inner.tracker.iteration]
        return self.module.step(state.inner, key, stand_in, config)[0]

    def ask(self, state: State, problem, config) -> Ask:
        status, out = self.replay(state, problem, config, state.told)
        if status != "asked":  # cannot happen: tell moves on once a stage is done
            raise ValueError("nothing to ask: the stage is complete")
        return out

    def tell(self, n_sites: int, state: State, f: jax.Array, problem, config) -> State:
        """Record `f`; after the stage's last site (`n_sites`), the next stage."""
        state = state._replace(told=state.told + (f,), asked=None)
        if len(state.told) < n_sites:
            return state
        return self.advance(state, self.replay(state, problem, config, state.told)[1], problem)

    def spend(self, state: State, problem, config) -> State:
        return self.advance(state, self.replay(state, problem, config, state.told,
                                               spent=True)[1], problem)

    # Several runs (a leading axis of the state, the values told and the Ask): the
    # one-run methods vmapped; the problem and config are shared.
    def ask_runs(self, state: State, problem, config) -> Ask:
        return jax.vmap(lambda s: self.ask(s, problem, config))(state)

    def tell_runs(self, n_sites: int, state: State, f: jax.Array, problem, config) -> State:
        return jax.vmap(lambda s, v: self.tell(n_sites, s, v, problem, config))(state, f)

    def spend_runs(self, state: State, problem, config) -> State:
        return jax.vmap(lambda s: self.spend(s, problem, config))(state)

    @staticmethod
    def advance(state: State, inner, problem) -> State:
        """The state after a stage is done, as `loop.run_scan` makes it."""
        if state.stage == INIT:
            return state._replace(inner=loop.started(inner, problem), told=(), stage=STEP)
        it = state.inner.tracker.iteration
        inner = loop.next_iteration(inner)
        return state._replace(inner=inner, told=(),
                              curve=state.curve.at[it].set(inner.tracker.best_fitness),
                              evals=state.evals.at[it].set(inner.tracker.total))


class _Sites(NamedTuple):
    ask: Any
    tell: Any
    spend: Any


# Whether the state holds several runs -> the replay's ask, tell and spend for it.
_METHODS = {False: (_Replay.ask, _Replay.tell, _Replay.spend),
            True: (_Replay.ask_runs, _Replay.tell_runs, _Replay.spend_runs)}


@functools.lru_cache(maxsize=None)
def _compiled_sites(options: Tuple[Tuple[str, Any], ...]):
    """`_Replay.ask`, `.tell` and `.spend`, for one run and for several, compiled
    with XLA's `options`, one set per process: an AskTell made again (a notebook's
    cell run twice, another float setting of the same config) finds its sites
    compiled. A site compiles once per replay, stage, values told and the shapes of
    the state, problem and config, which are arguments (static: the replay, and
    tell's number of sites)."""
    jit = functools.partial(jax.jit, compiler_options=dict(options) or None)
    return {runs: _Sites(jit(ask, static_argnums=0), jit(tell, static_argnums=(0, 1)),
                         jit(spend, static_argnums=0))
            for runs, (ask, tell, spend) in _METHODS.items()}


class AskTell:
    """Ask/tell over one algorithm module, problem and config (see the module
    docstring). `algorithms.get(name).ask_tell(problem, config)` makes one by name,
    with the name's preset.

    `problem`: any `problems.Problem`; a replay reads its box, never its objective
    (`problems.box(lower, upper)` is a problem with no objective, for a caller who
    evaluates on the host). `compiler_options`: XLA's, for the compiled sites (as
    `jax.jit`'s)."""

    def __init__(self, module: ModuleType, problem, config=None, name: Optional[str] = None,
                 compiler_options: Optional[dict] = None):
        config = module.Config() if config is None else config
        if not isinstance(config, module.Config):
            raise ValueError(f"config must be a {module.__name__}.Config, got "
                             f"{type(config).__name__}")
        module.validate(problem, config)
        loop.check_counts_fit(config)
        self.module, self.problem, self.config = module, problem, config
        self.name = name or module.__name__.rsplit(".", 1)[-1]
        self.n_iters = module.n_iterations(problem, config)
        self._replay = _Replay(module, self.name)
        # the problem and config are arguments of the sites, as they are of
        # `jax.jit(run)`: folded in as constants they would round the algorithm's
        # arithmetic on them otherwise (CMA-ES's unit-box coordinates, its sigma0)
        self._compiled = _compiled_sites(tuple(sorted((compiler_options or {}).items())))
        self._sites = {}  # stage -> its number of evaluation sites

    def _method(self, state: State, which: str):
        """The replay's `which` for `state`: compiled, or traced inline in a caller's
        trace (whose compiler options, if any, are the caller's to give); for one run
        or several."""
        runs = _is_runs(state)
        if _outer(state) is not None:
            return getattr(_Sites(*_METHODS[runs]), which)
        return getattr(self._compiled[runs], which)

    def init(self, key: jax.Array, population: Optional[jax.Array] = None) -> State:
        """A new run with `key`, split as `run` splits it (`population`: a warm start).

        Several keys (`jax.random.split(key, R)`) start R runs driven together: each
        ask gives `(R, B, D)` points and `(R, B)` rows that count, tell takes `(R, B)`
        values, and `result` is what `jax.vmap(run, in_axes=(0, None, None))` gives.
        `population` is then shared, `(n, D)`, or one per run, `(R, n, D)`."""
        runs = _runs_of(key)
        if population is not None:
            population = jnp.asarray(population)  # a nested list too, as `run` takes it
            loop.check_population_values(self.problem, population)  # on the host, as run
        if runs is None:
            k_init, keys = loop.run_keys(key, self.n_iters)
            lead = ()
        else:
            k_init, keys = jax.vmap(lambda k: loop.run_keys(k, self.n_iters))(key)
            lead = (runs,)
            if population is not None and jnp.ndim(population) == 2:
                population = jnp.broadcast_to(population, lead + jnp.shape(population))
            elif population is not None and jnp.shape(population)[:1] != lead:
                raise ValueError(f"population for {runs} runs must be (n, D), shared, or "
                                 f"({runs}, n, D), one per run; got {jnp.shape(population)}")
        dtype = self.problem.lower.dtype
        return State(None, (), k_init, keys, population,
                     jnp.zeros(lead + (self.n_iters,), dtype),
                     jnp.zeros(lead + (self.n_iters,), loop.count_dtype()), None, INIT)

    def done(self, state: State) -> bool:
        """Every iteration made, or the evaluation budget spent (on the host); of
        every run, for several."""
        if state.inner is None:
            return False
        tracker = state.inner.tracker
        if np.all(np.asarray(tracker.iteration) >= self.n_iters):
            return True  # runs driven together make their iterations together
        used = np.sum(np.asarray(tracker.counts), axis=-1)
        return self.config.max_evals is not None and bool(np.all(used >= self.config.max_evals))

    def ask(self, state: State) -> Tuple[Ask, State]:
        """The points of the next evaluation site and the rows of them that count
        (with a leading axis for several runs), and the state that awaits their
        values."""
        asked = self._method(state, "ask")(self._replay, state, self.problem, self.config)
        return asked, state._replace(asked=asked)

    def tell(self, state: State, x: jax.Array, f: jax.Array) -> State:
        """The values `f (B,)` of the points `x (B, D)` of the last ask (for R runs
        `(R, B)` and `(R, B, D)`)."""
        if state.asked is None:
            raise ValueError("tell before ask: ask for the points first, then tell their "
                             "values")
        f = self._check_tell(state.asked, x, f)
        return self._method(state, "tell")(self._replay, self._n_sites(state), state, f,
                                           self.problem, self.config)

    def _n_sites(self, state: State) -> int:
        """The evaluation sites of the current stage, counted once by tracing it
        (`jax.eval_shape`: nothing is compiled or run)."""
        if state.stage not in self._sites:
            def count(state):
                stand_in = _StandIn(self.problem, (), _replay_traces(state, self.problem,
                                                                     self.config),
                                    self.name, spent=True)
                self._replay.stage(state, stand_in, self.config)
                sites.append(stand_in._site)
            sites = []
            jax.eval_shape(jax.vmap(count) if _is_runs(state) else count, state)
            self._sites[state.stage] = sites[0]
        return self._sites[state.stage]

    def _check_tell(self, asked: Ask, x, f):
        shape = tuple(asked.points.shape)  # (B, D), or (R, B, D) for R runs
        if tuple(np.shape(x)) != shape:
            raise ValueError(f"tell got points of shape {tuple(np.shape(x))}, but the last "
                             f"ask gave {shape}: tell the points of the last ask")
        if tuple(np.shape(f)) != shape[:-1]:
            raise ValueError(f"tell needs one value per point asked, shape {shape[:-1]}, "
                             f"got {tuple(np.shape(f))}")
        if not (jnp.issubdtype(jnp.result_type(f), jnp.floating)
                or jnp.issubdtype(jnp.result_type(f), jnp.integer)):
            raise ValueError(f"tell needs real values, got {jnp.result_type(f)}")
        host = not any(isinstance(a, jax.core.Tracer) for a in (x, f, asked.points))
        if host:
            xs, want = np.asarray(x), np.asarray(asked.points)
            if not np.all(np.isfinite(xs)):
                raise ValueError("tell got non-finite points: tell the points of the last ask")
            if not np.array_equal(xs, want):
                raise ValueError("tell got points other than those of the last ask; tell "
                                 "the points the state's ask gave")
        return jnp.asarray(f, asked.points.dtype)

    def result(self, state: State) -> loop.Result:
        """The `Result` of the run, as `run` returns it (of several runs, as `run`
        vmapped over their keys). With the budget spent, what is left of the run is
        made here (it evaluates nothing: no row counts)."""
        if state.inner is None:
            raise ValueError("no result before the initial population's values are told")
        state = state._replace(asked=None)
        while (made := int(np.min(state.inner.tracker.iteration))) < self.n_iters:
            if not self.done(state):
                raise ValueError(f"the run is not done: {self.n_iters - made} iterations "
                                 "are left to ask and tell")
            state = self._method(state, "spend")(self._replay, state, self.problem,
                                                 self.config)
        make = jax.vmap(loop.make_result) if _is_runs(state) else loop.make_result
        return make(state.inner, state.curve, state.evals)
