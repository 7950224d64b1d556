"""Algorithms by name, for sweeps and the CLI.

`get(name)` returns an `Algorithm`: the module's pure `run(key, problem, config)`,
a config factory and the phase names of its evaluation counts. EDMO and its
variants are presets of `edmo.Config`; baselines register the same way.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Callable, Dict, Optional, Tuple

from edmo_jax.core import asktell


@dataclasses.dataclass(frozen=True)
class Algorithm:
    name: str
    module: str  # e.g. "edmo_jax.edmo"
    options: Tuple[Tuple[str, object], ...] = ()  # fixed config fields (a preset)

    @property
    def mod(self):
        return importlib.import_module(self.module)

    @property
    def run(self) -> Callable:
        return self.mod.run

    @property
    def phases(self) -> Tuple[str, ...]:
        return self.mod.PHASES

    def ask_tell(self, problem, config=None, **options):
        """`core.asktell.AskTell` over this algorithm (`config`: `self.config()`)."""
        return asktell.AskTell(self.mod, problem, self.config() if config is None else config,
                               self.name, **options)

    def config(self, pop_size: int = 50, max_iters: int = 500,
               max_evals: Optional[int] = None, **overrides):
        """The algorithm's Config with the common budget fields and its preset."""
        return self.mod.Config(pop_size=pop_size, max_iters=max_iters, max_evals=max_evals,
                               **{**dict(self.options), **overrides})


def _edmo_variants() -> Dict[str, Algorithm]:
    from edmo_jax.edmo import PRESETS
    return {name: Algorithm(name, "edmo_jax.edmo", tuple(sorted(opts.items())))
            for name, opts in PRESETS.items()}


# Baselines: name -> module exposing Config, run, PHASES (edmo_jax.baselines.*).
BASELINES = {
    "CMA-ES": "edmo_jax.baselines.cmaes",
    "L-SHADE": "edmo_jax.baselines.lshade",
    "LSHADE-cnEpSin": "edmo_jax.baselines.lshade_cnepsin",
    "GSA": "edmo_jax.baselines.gsa",
    "PSO": "edmo_jax.baselines.pso",
    "DE": "edmo_jax.baselines.de",
    "GD-Adam": "edmo_jax.baselines.gradient",
    "jSO": "edmo_jax.baselines.jso",
    "IPO": "edmo_jax.baselines.ipo",
    "GWCA": "edmo_jax.baselines.gwca",
    "OMA": "edmo_jax.baselines.oma",
    "MSMA": "edmo_jax.baselines.msma",
    "QANA": "edmo_jax.baselines.qana",
    "SMO": "edmo_jax.baselines.smo",
    "IAO": "edmo_jax.baselines.iao",
    "BDMSAO": "edmo_jax.baselines.bdmsao",
}


def available() -> Dict[str, Algorithm]:
    """Every registered algorithm, by name. Each module is imported here, so a broken
    one fails loudly instead of vanishing from the list."""
    algos = _edmo_variants()
    for name, module in BASELINES.items():
        importlib.import_module(module)
        algos[name] = Algorithm(name, module)
    return algos


def get(name: str) -> Algorithm:
    algos = available()
    if name not in algos:
        raise ValueError(f"unknown algorithm {name!r}; valid: {sorted(algos)}")
    return algos[name]
